"""Hostile inputs are refused: no silent wrong result, no traceback, no unbounded run.

Every error made on purpose is one line ``lpvjax: error: ...`` with exit code 2, before any expensive work
(the ``no_work`` fixture makes design resolution, synthesis, sweeps and simulation fail the test).
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from cli_util import one_line_error, run_cli
from fakesim import SPEC, FakeDesign, fake_runner

import lpvjax.evaluate as sweep
from lpvjax.cli.main import main
from lpvjax.errors import ConfigError


def _spec(text=SPEC, source="spec.toml"):
    return sweep.parse_spec(tomllib.loads(text), text, source)


def _sweep(tmp, spec, runner=fake_runner, **kw):
    return sweep.run_sweep(
        spec,
        tmp,
        runner=runner,
        designs={"A": FakeDesign()},
        report=False,
        **kw,
    )


# ------------------------------------------------------------------ the [fault] table reaches the points
@pytest.mark.slow
def test_sweep_points_get_the_fault_table(tmp_path):
    from lpvjax.evaluate.decisions.points import point_scenario

    seen = []

    def runner(design, point, n, seed, thresholds, scenario, **kw):
        if point.fault_sensor >= 0:
            seen.append(point_scenario(point, scenario).faults[0].to_obj())
        return fake_runner(design, point, n, seed, thresholds, scenario, **kw)

    text = SPEC.replace("[grid]", "[fault]\nduration = 0.5\n\n[grid]")
    with_fault = _sweep(tmp_path / "o", _spec(text), runner)
    assert seen
    for f in seen:  # the [fault] table's duration sets the end
        assert f.get("end") == pytest.approx(10.5), f
    plain = _sweep(tmp_path / "o", _spec())  # the same folder: the points without [fault] are other points
    assert plain.skipped == 0 and plain.ran == with_fault.ran


# ------------------------------------------------------------------ a thresholds file fits the run
def _thr_file(path, p=4, **over):
    d = {
        "thresholds": [1.0] * p,
        "persistence": 1,
        "dt": 0.01,
        "detector": "gos",
        "far_target": 0.01,
        "onset_noise": {"mean": [0.1] * p, "std": [0.1] * p},
    } | over
    path.write_text(json.dumps(d))
    return path


def _forbidden_runner(*a, **k):
    raise AssertionError("a point or a tuning flight ran before the error")


@pytest.mark.parametrize(
    "over,grid,needle",
    [
        ({"detector": "cusum"}, "", "'cusum' detector"),  # 2: baseline thresholds as GOS
        ({"dt": 0.02}, "", "tuned at dt = 0.02 s"),  # 3: another step
        ({}, "persistence = [1, 2]\n", "tuned at persistence 1"),  # 3: another persistence
    ],
)
def test_sweep_refuses_a_thresholds_file_of_another_run(tmp_path, over, grid, needle):
    thr = _thr_file(tmp_path / "thr.json", **over)
    text = SPEC.replace("far = 0.05\ntune_n = 400\nvalidate_n = 400\n", f'file = "{thr}"\n')
    text = text.replace("[grid]\n", "[grid]\n" + grid)
    with pytest.raises(ConfigError, match=needle):
        _sweep(tmp_path / "o", _spec(text), _forbidden_runner)
    ok = (
        _sweep(tmp_path / "ok", _spec(text.replace("persistence = [1, 2]\n", "")), fake_runner)
        if not over
        else None
    )
    assert ok is None or ok.ran > 0


def test_simulate_refuses_thresholds_tuned_at_another_dt(design_dir, tmp_path, capsys, monkeypatch):
    import lpvjax.sim.stream

    monkeypatch.setattr(lpvjax.sim.stream, "simulate_to", _forbidden_runner)
    p = int(np.load(Path(design_dir) / "design.npz")["incidence"].shape[0])
    thr = _thr_file(tmp_path / "thr.json", p=p)
    code, _, err = run_cli(
        [
            "simulate",
            "--design",
            design_dir,
            "--scenario",
            "fault-free",
            "--n",
            "2",
            "--dt",
            "0.02",
            "--thresholds",
            thr,
            "--no-verify",
            "--out",
            tmp_path / "o",
        ],
        capsys,
    )
    one_line_error(code, err, "--thresholds", "tuned at dt = 0.01 s", "dt = 0.02 s")


# ------------------------------------------------------------------ the simulator's own check of a design
@pytest.mark.parametrize(
    "damage,needle",
    [
        (lambda a: a["controller_K"].__setitem__((0, 0, 0), np.nan), "controller_K holds 1 non-finite"),
        (lambda a: a.__setitem__("incidence", np.ones_like(a["incidence"])), "incidence"),
        (lambda a: a.__setitem__("sensor_idx", a["sensor_idx"][::-1].copy()), "sensor_idx"),
    ],
)
def test_simulator_refuses_damaged_arrays_before_compiling(default_design, monkeypatch, damage, needle):
    import lpvjax.sim.driver
    from lpvjax.errors import DesignFileError
    from lpvjax.sim import simulate

    arrays = {k: np.array(v, copy=True) for k, v in default_design.arrays.items()}
    damage(arrays)
    monkeypatch.setattr(lpvjax.sim.driver, "run_chunk", _forbidden_runner)
    with pytest.raises(DesignFileError, match=needle) as exc:
        simulate(
            {"arrays": arrays, "meta": default_design.meta}, "fault-free", n=2, horizon=2.0, eval_start=0.0
        )
    assert "\n" not in str(exc.value)


# ------------------------------------------------------------------ refused at parse time
_GRID = 'magnitude = [0.1, 0.3, 1.0]\nsensor = ["x", 2]'


@pytest.mark.parametrize(
    "old,new,needle",
    [
        (
            _GRID,
            _GRID + '\nfault_type = ["bias", "stuck"]',
            r"\[grid\] magnitude: a stuck fault has no magnitude",
        ),  # 5
        ('name = "t"', 'name = "../../escape"', r"spec.toml:2: \[sweep\] name: must be 1-64 letters"),  # 6
        ('name = "t"', 'name = "' + "a" * 300 + '"', r"\[sweep\] name: must be"),  # 6
        ('name = "t"', 'name = "a\\u0000b"', r"\[sweep\] name: must be"),  # 6
        (
            "seed = 3",
            "seed = 9223372036854775807",
            r"spec.toml:4: \[sweep\] seed: a seed is an integer in 0 \.\. 2\*\*62",
        ),  # 9
        ("seed = 3", "seed = -1", r"spec.toml:4: \[sweep\] seed: a seed is an integer in 0"),  # 15
        (
            "tune_n = 400",
            "tune_n = 400\ntune_seed = -5",
            r"\[thresholds\] tune_seed: a seed is an integer",
        ),  # 16
        (
            "n = 40\n",
            "n = 99999999999999999999\n",
            r"spec.toml:3: \[sweep\] n: must be an integer in 1 \.\. 2\*\*32",
        ),  # 14
        (
            _GRID,
            'magnitude = [-0.5, 1.0]\nfault_type = ["sinusoid"]',
            r"\[grid\] magnitude: a sinusoid amplitude must be >= 0",
        ),  # 15
        (_GRID, 'magnitude = [-1.5, 1.0]\nfault_type = ["gain"]', r"\[grid\] magnitude: a gain fault"),  # 15
        (
            _GRID,
            'magnitude = [0.5]\nfault_type = ["sinusoid"]',
            r"\[grid\] fault_type: 'sinusoid' faults need a frequency",
        ),  # 15
        (
            _GRID,
            _GRID + "\nmagnitude_by_type = { drift = [0.05] }",
            r"\[grid\] magnitude_by_type: 'drift' is not in",
        ),  # 15
        (
            "onset = [10.0]\n",
            'onset = [10.0]\nvariant = ["default", "r"]\n\n[variants.r]\nreconfigure = "REPLACE"\n',
            r"spec.toml:\d+: \[variants.r\]: scenario.reconfigure must be one of .*got 'REPLACE'",
        ),
        (
            "eval_start = 2.0",
            'eval_start = 2.0\nstate_feedback = "true"\nreconfigure = "replace"',
            r"spec.toml:15: scenario.reconfigure = 'replace' .* needs state_feedback = 'estimated'",
        ),
        (
            "eval_start = 2.0",
            "eval_start = 2.0\n\n[scenario.imu]\ntilt_std = -1.0",
            r"spec.toml:16: scenario.imu.tilt_std must be",
        ),
        (
            "eval_start = 2.0",
            "eval_start = 2.0\ndisturbance = { thrust_decay = -1.0 }",
            r"spec.toml:14: scenario.disturbance.thrust_decay must be >= 0",
        ),
        (
            "eval_start = 2.0",
            "eval_start = 2.0\n\n[scenario.disturbance]\nmass_step = { time = 1.0, delta = -2.0 }",
            r"spec.toml:16: scenario.disturbance.mass_step.delta must be > -1",
        ),
        (
            "eval_start = 2.0",
            "eval_start = 2.0\n\n[scenario.disturbance.wind]\nmean_speed = -3.0",
            r"spec.toml:15: scenario.disturbance.wind needs an intensity",
        ),
        (
            "onset = [10.0]",
            "onset = [2.0, 10.0]",
            r"spec.toml:18: \[grid\] onset: onset 2.0 s is eval_start: the fault-free twins would have no",
        ),
        (
            'eval_start = 2.0\n\n[grid]\nmagnitude = [0.1, 0.3, 1.0]\nsensor = ["x", 2]\nonset = [10.0]',
            'eval_start = 0.0\n\n[grid]\nmagnitude = [0.1, 0.3, 1.0]\nsensor = ["x", 2]\nonset = [0.0]',
            r"\[grid\] onset: onset 0.0 s is eval_start",
        ),
        ("seed = 3", "seed = 3\nlevel = 0.5", r"spec.toml:5: \[sweep\] level: must be in \(0.5, 1\)"),
        (
            "seed = 3",
            f"seed = 3\nfault_free_n = {2**32 + 1}",
            r"spec.toml:5: \[sweep\] fault_free_n: must be an integer in 1 \.\. 2\*\*32",
        ),
    ],
)
def test_spec_refused_at_parse_time(old, new, needle):
    text = SPEC.replace(old, new)
    assert text != SPEC
    if "sinusoid amplitude" in needle:  # with its frequency: the amplitude is what is wrong
        text = text.replace("[grid]", "[fault]\nfrequency = 0.5\n\n[grid]")
    data = tomllib.loads(text)
    with pytest.raises(ConfigError, match=needle) as exc:
        sweep.parse_spec(data, text, "spec.toml")
    assert "\n" not in str(exc.value)


def test_replace_with_a_paper_residual_design_is_refused_before_tuning(tmp_path):
    # the supervisor replaces the isolated sensor by its IMU-driven estimate: no tuning flight with a design
    # that has none
    def runner(*a, **k):
        raise AssertionError("a flight started before the error")

    text = SPEC.replace(_GRID, _GRID + '\nvariant = ["r"]') + '\n[variants.r]\nreconfigure = "replace"\n'
    with pytest.raises(
        ConfigError, match=r"spec.toml:\d+: \[variants.r\] reconfigure = 'replace' .*design 'A'"
    ):
        _sweep(tmp_path / "o", _spec(text), runner=runner)


def test_an_imu_table_no_design_reads_is_a_warning(tmp_path, recwarn):
    # the paper's residuals read no IMU: an [imu] table does nothing in a sweep of paper designs only
    text = SPEC.replace("eval_start = 2.0", "eval_start = 2.0\nimu = { tilt_std = 0.01 }")
    with pytest.warns(UserWarning, match=r"imu table .* no design of this sweep has them \(A: the paper's"):
        _sweep(tmp_path / "o", _spec(text))
    _sweep(tmp_path / "p", _spec())  # without the table: no warning
    assert not [w for w in recwarn if "imu table" in str(w.message)][1:]


def test_simulate_says_an_imu_table_a_paper_design_does_not_read(design_dir, tmp_path, capsys, monkeypatch):
    import lpvjax.sim.stream

    def stop(*a, **k):
        raise ConfigError("stopped before the flights")

    monkeypatch.setattr(lpvjax.sim.stream, "simulate_to", stop)
    sc = tmp_path / "c.toml"
    sc.write_text("horizon = 4.0\neval_start = 1.0\n[imu]\ntilt_std = 0.01\n")
    with pytest.warns(UserWarning, match=r"the scenario's \[imu\] table models the IMU .* table is not used"):
        code, _, err = run_cli(
            ["simulate", "--scenario", sc, "--design", design_dir, "--n", 2, "--out", tmp_path / "o"], capsys
        )
    assert code == 2 and "stopped before the flights" in err, err


def test_fault_free_n_below_n_is_a_note():
    with pytest.warns(
        UserWarning, match=r"spec.toml:5: \[sweep\] fault_free_n = 8 is below n = 40: the fault"
    ):
        _spec(SPEC.replace("seed = 3", "seed = 3\nfault_free_n = 8"))


def test_a_persistence_longer_than_the_evaluated_samples_is_refused(design_dir, tmp_path, capsys):
    # 30 s flights evaluated from 2 s at dt 0.01: 2800 samples, so a persistence of 2801 can never alarm
    text = SPEC.replace("onset = [10.0]", "onset = [10.0]\npersistence = [1, 2801]")
    with pytest.raises(
        ConfigError, match=r"spec.toml:19: \[grid\] persistence: 2801 exceeds the 2800 samples"
    ):
        _spec(text)
    assert _spec(text.replace("2801", "2800")).grid["persistence"] == [1, 2800]
    args = ["simulate", "--scenario", "fault-free", "--horizon", 4, "--eval-start", 1, "--n", 2]
    code, _, err = run_cli(
        args + ["--persistence", 301, "--design", design_dir, "--out", tmp_path / "o"], capsys
    )
    one_line_error(code, err, "persistence 301 exceeds the 300 samples evaluated")


def test_sweep_dash_reads_the_spec_from_standard_input(tmp_path, capsys, no_work, monkeypatch):
    import io

    from lpvjax.evaluate.sweep.spec import load_spec

    def stdin(text):
        monkeypatch.setattr("sys.stdin", io.TextIOWrapper(io.BytesIO(text.encode())))

    stdin(SPEC)
    (tmp_path / "s.toml").write_text(SPEC)
    assert load_spec("-").config_hash() == load_spec(tmp_path / "s.toml").config_hash()
    stdin(SPEC.replace("\nn = 40\n", "\nn = 0\n"))
    code, _, err = run_cli(["sweep", "-", "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, "<stdin>:3: [sweep] n: must be an integer in 1")


def test_sweep_name_cannot_leave_the_output_folder(tmp_path, capsys, no_work, monkeypatch):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.replace('name = "t"', 'name = "../../escape"'))
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(["sweep", spec], capsys)
    one_line_error(code, err, "[sweep] name")
    assert not (tmp_path.parent.parent / "escape").exists()


def test_sweep_seed_plus_tuning_offset_and_huge_n(tmp_path, capsys, no_work):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.replace("seed = 3", "seed = 9223372036854775807"))
    code, _, err = run_cli(["sweep", spec, "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, "[sweep] seed", "1000003")
    spec.write_text(SPEC)
    code, _, err = run_cli(["sweep", spec, "--n", "100000000000000000000", "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, "--n", "2**32")


@pytest.mark.parametrize(
    "args,needle",
    [
        (
            ["simulate", "--seed", "18446744073709551616"],
            "argument --seed: must be an integer in 0 .. 2**62 - 1",
        ),  # 9
        (
            ["simulate", "--n", "100000000000000000000"],
            "argument --n: must be an integer in 1 .. 2**32",
        ),  # 14
        (["tune", "--n", "10", "--seed", str(2**63)], "argument --seed"),  # 9
        (["tune", "--n", str(2**32 + 1)], "argument --n"),  # 14
        (["tune", "--n", "10", "--validate-seed", str(2**64)], "argument --validate-seed"),  # 9
    ],
)
def test_options_bounded_at_parse_time(tmp_path, capsys, no_work, args, needle):
    with pytest.raises(SystemExit) as exc:
        main([*args, "--out", str(tmp_path / "o")])
    _, err = capsys.readouterr()
    one_line_error(exc.value.code, err, needle)


def test_keys_unique_up_to_the_bound():
    from lpvjax.limits import MAX_REALIZATIONS
    from lpvjax.sim import SimOptions, realization_keys

    assert SimOptions(n=MAX_REALIZATIONS).n == MAX_REALIZATIONS
    with pytest.raises(ConfigError, match="2\\*\\*32"):
        SimOptions(n=MAX_REALIZATIONS + 1)
    k = np.asarray(realization_keys(0, np.array([0, 1, MAX_REALIZATIONS - 1]), 0))
    assert len({tuple(r) for r in k}) == 3  # the last allowed index has a key of its own
    wrapped = np.asarray(realization_keys(0, np.array([0, MAX_REALIZATIONS]), 0))
    assert tuple(wrapped[0]) == tuple(wrapped[1])  # why the bound: index 2**32 would reuse flight 0's key


# ------------------------------------------------------------------ a user file's sys.exit is an error
@pytest.mark.parametrize(
    "body,code_text", [("import sys\nsys.exit(0)\n", "sys.exit(0)"), ("raise SystemExit(3)\n", "sys.exit(3)")]
)
def test_import_control_user_file_exit_is_one_line(design_dir, tmp_path, capsys, body, code_text):
    pytest.importorskip("control")
    f = tmp_path / "user.py"
    f.write_text(body)
    code, _, err = run_cli(["import-control", f, "--base", design_dir, "--out", tmp_path / "d"], capsys)
    one_line_error(code, err, "user.py", code_text)
    assert not (tmp_path / "d" / "design.npz").exists()


# ------------------------------------------------------------------ files that are not small UTF-8 text
@pytest.mark.parametrize("content", [b'[sweep]\nname = "\xe9t\xe9"\n', bytes(range(256)) * 4])
def test_non_utf8_spec_and_scenario_are_one_line(tmp_path, capsys, no_work, content):
    f = tmp_path / "bad.toml"
    f.write_bytes(content)
    code, _, err = run_cli(["sweep", f, "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, "spec file", "not UTF-8")
    code, _, err = run_cli(["simulate", "--scenario", f, "--n", "2", "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, "scenario file", "not UTF-8")


def test_endless_files_are_refused_without_reading_them_whole(tmp_path, capsys, no_work, monkeypatch):
    import lpvjax.io

    monkeypatch.setattr(lpvjax.io.read_config_text, "__defaults__", (1000,))  # a 1000-byte bound, for speed
    big = tmp_path / "big.toml"
    big.write_text("# x\n" * 1000)
    code, _, err = run_cli(["sweep", big, "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, "spec file", "larger than")
    if Path("/dev/zero").exists():
        monkeypatch.setattr(lpvjax.io.read_config_text, "__defaults__", (2**20,))
        code, _, err = run_cli(["sweep", "/dev/zero", "--out", tmp_path / "o"], capsys)
        one_line_error(code, err, "spec file /dev/zero", "larger than")


# ------------------------------------------------------------------ a compile cache that is a file
def test_compile_cache_that_is_a_file(tmp_path, capsys, no_work, monkeypatch):
    import lpvjax.evaluate.sweep.engines as engines
    from lpvjax.runtime import enable_compile_cache

    monkeypatch.setattr(engines, "make_engine", _forbidden_runner)  # no cluster starts before the error
    f = tmp_path / "file"
    f.write_text("x")
    code, _, err = run_cli(["sweep", "--compile-cache", f, "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, "--compile-cache", "not a folder")
    for var, value in (("LPVJAX_CACHE_DIR", f), ("XDG_CACHE_HOME", f), ("HOME", f)):
        monkeypatch.delenv("LPVJAX_CACHE_DIR", raising=False)
        monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
        monkeypatch.setenv(var, str(value))
        code, _, err = run_cli(["sweep", "--engine", "dask", "--out", tmp_path / "o"], capsys)
        one_line_error(code, err, "compile cache", "LPVJAX_CACHE_DIR", "is a file")
    with pytest.raises(ConfigError, match="compile cache"):
        enable_compile_cache(f / "sub")


# ------------------------------------------------------------------ JAX_PLATFORMS naming a missing platform
def test_jax_platforms_cuda_without_a_gpu_is_one_line(tmp_path, capsys, no_work, monkeypatch):
    import jax

    def no_cuda():  # what JAX does for JAX_PLATFORMS=cuda without the CUDA plugin (a bare AssertionError)
        raise AssertionError()

    monkeypatch.setenv("JAX_PLATFORMS", "cuda")
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=2")  # restored after the test
    monkeypatch.setattr(jax, "devices", no_cuda)
    code, _, err = run_cli(
        ["simulate", "--scenario", "fault-free", "--n", "2", "--out", tmp_path / "o"], capsys
    )
    one_line_error(code, err, "JAX_PLATFORMS=cuda", "pip install '.[cuda]'", "unset JAX_PLATFORMS")


# ------------------------------------------------------------------ another spec into a finished sweep folder
def test_another_spec_does_not_replace_a_report_without_force(tmp_path, capsys, monkeypatch):
    from types import SimpleNamespace

    import lpvjax.evaluate.report.outputs as outputs
    import lpvjax.evaluate.run

    out = tmp_path / "o"
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(SPEC)
    b.write_text(SPEC.replace("[grid]\n", '[grid]\nfault_type = ["drift"]\n'))
    monkeypatch.setattr(
        outputs, "_write_outputs", lambda run, sensors, staging: []
    )  # the report's manifest only
    outputs.write_sweep_outputs(SimpleNamespace(out=out, spec=sweep.load_spec(a), design_records={}), [])
    assert json.loads((out / "manifest.json").read_text())["spec_hash"] == sweep.load_spec(a).config_hash()

    def forbidden(*args, **kw):
        raise AssertionError("run_sweep started")

    monkeypatch.setattr(lpvjax.evaluate.run, "run_sweep", forbidden)
    code, _, err = run_cli(["sweep", b, "--out", out], capsys)
    one_line_error(code, err, f"--out {out} holds the report of another spec", "--force")
    for args in ([a, "--out", out], [b, "--out", out, "--force"]):  # the same spec resumes; --force replaces
        with pytest.raises(AssertionError, match="run_sweep started"):
            main(["sweep", *map(str, args)])
    # a folder of the same spec made in float64 (not the default float32): the flag that resumes it is named
    outputs.write_sweep_outputs(
        SimpleNamespace(out=out, spec=sweep.load_spec(a).with_overrides(dtype="float64"), design_records={}),
        [],
    )
    code, _, err = run_cli(["sweep", a, "--out", out], capsys)
    one_line_error(
        code, err, f"--out {out} holds this spec's report in float64", "pass --dtype float64 to resume it"
    )
    with pytest.raises(AssertionError, match="run_sweep started"):
        main(["sweep", str(a), "--out", str(out), "--dtype", "float64"])


@pytest.mark.parametrize("layout", ["absent", "previous"])
def test_a_sweep_folder_of_another_layout_is_refused_in_one_line(tmp_path, capsys, monkeypatch, layout):
    from types import SimpleNamespace

    import lpvjax.evaluate.report.outputs as outputs
    import lpvjax.evaluate.run
    from lpvjax.evaluate.sweep.spec import POINT_LAYOUT

    out = tmp_path / "o"
    a = tmp_path / "a.toml"
    a.write_text(SPEC)
    monkeypatch.setattr(outputs, "_write_outputs", lambda run, sensors, staging: [])
    outputs.write_sweep_outputs(SimpleNamespace(out=out, spec=sweep.load_spec(a), design_records={}), [])
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["layout"] == POINT_LAYOUT
    if layout == "absent":
        del manifest["layout"]
    else:
        manifest["layout"] = POINT_LAYOUT - 1
    (out / "manifest.json").write_text(json.dumps(manifest))

    def forbidden(*args, **kw):
        raise AssertionError("run_sweep started")

    monkeypatch.setattr(lpvjax.evaluate.run, "run_sweep", forbidden)
    code, _, err = run_cli(["sweep", a, "--out", out], capsys)  # the same spec: the layout alone differs
    one_line_error(code, err, f"--out {out} was made by an older version of lpvjax; re-run with --force")
    with pytest.raises(AssertionError, match="run_sweep started"):
        main(["sweep", str(a), "--out", str(out), "--force"])


def test_a_new_report_removes_the_old_reports_files(tmp_path):
    from lpvjax.io import output_set

    with output_set(tmp_path) as st:
        (st / "figures").mkdir()
        (st / "figures" / "detection_bias.png").write_text("old")
        (st / "report.md").write_text("old")
    (tmp_path / "points").mkdir()
    (tmp_path / "points" / "p.parquet").write_text("kept: not of the set")
    with output_set(tmp_path) as st:
        (st / "figures").mkdir()
        (st / "figures" / "detection_drift.png").write_text("new")
        (st / "report.md").write_text("new")
    assert (tmp_path / "report.md").read_text() == "new" and (
        tmp_path / "figures" / "detection_drift.png"
    ).exists()
    assert not (tmp_path / "figures" / "detection_bias.png").exists()
    assert (tmp_path / "points" / "p.parquet").exists()


# ------------------------------------------------------------------ messages
@pytest.mark.parametrize(
    "old,new,needle",
    [
        ("eval_start = 2.0", "eval_start = 2.0\n", None),  # placeholder row: the spec as it is parses
        ("horizon = 30.0", "horizon = 0.0", r"\[scenario\] horizon: must be > 0 s"),
        (
            "eval_start = 2.0",
            "eval_start = 40.0",
            r"\[scenario\] eval_start: eval_start = 40.0 s must be below",
        ),
        (
            "magnitude = [0.1, 0.3, 1.0]",
            "magnitude = [0.1, 0.3, 0.3]",
            r"spec.toml:\d+: \[grid\] magnitude: 0.3 appears twice",
        ),
    ],
)
def test_spec_messages_name_the_key_at_fault(old, new, needle):
    text = SPEC.replace(old, new)
    if needle is None:
        _spec(text)
        return
    with pytest.raises(ConfigError, match=needle):
        _spec(text)


def test_too_few_tuning_flights_name_the_spec_line(tmp_path):
    text = SPEC.replace("tune_n = 400", "tune_n = 10")
    with pytest.raises(
        ConfigError, match=r"^spec.toml:\d+: \[thresholds\] tune_n: 10 fault-free runs are too few"
    ):
        _sweep(tmp_path / "o", _spec(text), _forbidden_runner)


def _simulate_into(design_dir, out, capsys, *extra):
    args = ["simulate", "--design", design_dir, "--scenario", "fault-free", "--n", "4", "--chunk", "4"]
    return run_cli([*args, "--no-verify", "--out", out, *extra], capsys)


def test_resume_with_another_chunk_names_the_chunk(design_dir, tmp_path, capsys, monkeypatch):
    import lpvjax.sim.stream
    from lpvjax.sim.plan import CHUNK_LAYOUT

    monkeypatch.setattr(lpvjax.sim.stream, "simulate_to", _forbidden_runner)
    out = tmp_path / "o"
    out.mkdir()
    run = {"config_hash": "other", "n": 4, "seed": 0, "chunk": 2, "chunk_layout": CHUNK_LAYOUT}
    (out / "run.json").write_text(json.dumps(run))
    code, _, err = _simulate_into(design_dir, out, capsys)
    one_line_error(code, err, "chunk 2 -> 4")
    assert "n=4" not in err


@pytest.mark.parametrize("where", ["run.json", "chunks/config.json"])
def test_a_simulate_folder_of_another_layout_is_refused_in_one_line(
    design_dir, tmp_path, capsys, monkeypatch, where
):
    import lpvjax.sim.stream
    from lpvjax.sim.plan import CHUNK_LAYOUT

    monkeypatch.setattr(lpvjax.sim.stream, "simulate_to", _forbidden_runner)
    out = tmp_path / "o"
    (out / "chunks").mkdir(parents=True)
    conf = {"n": 4, "seed": 0, "chunk": 4, "chunk_layout": CHUNK_LAYOUT - 1}
    record = (
        conf | {"config_hash": "other"} if where == "run.json" else {"config_hash": "other", "config": conf}
    )
    (out / where).write_text(json.dumps(record))
    code, _, err = _simulate_into(design_dir, out, capsys)
    one_line_error(code, err, f"--out {out} was made by an older version of lpvjax; re-run with --force")
    with pytest.raises(AssertionError, match="ran before the error"):  # --force replaces it
        _simulate_into(design_dir, out, capsys, "--force")


def test_more_devices_than_cores_is_said(tmp_path, capsys, no_work, monkeypatch):
    import lpvjax.runtime

    monkeypatch.setattr(lpvjax.runtime, "cpu_cores", lambda: 2)
    monkeypatch.setenv("XLA_FLAGS", "")  # restored after the test (configure sets the device count there)
    code, _, err = run_cli(
        ["simulate", "--scenario", "no-such-scenario", "--devices", "99", "--out", tmp_path / "o"], capsys
    )
    assert code == 2
    assert "lpvjax: warning: --devices 99 is more than the 2 CPU cores" in err, err


def test_read_only_compile_cache_is_one_line(tmp_path, capsys, no_work, monkeypatch):
    import tempfile

    import lpvjax.evaluate.sweep.engines as engines

    monkeypatch.setattr(engines, "make_engine", _forbidden_runner)
    cache = tmp_path / "cache"
    cache.mkdir()
    real = tempfile.mkstemp

    def read_only(*a, dir=None, **k):  # root writes anywhere: a read-only folder, simulated
        if dir is not None and str(dir).startswith(str(cache)):
            raise PermissionError(13, "Permission denied")
        return real(*a, dir=dir, **k)

    monkeypatch.setattr(tempfile, "mkstemp", read_only)
    code, _, err = run_cli(["sweep", "--compile-cache", cache, "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, "--compile-cache", "cannot write")


def _simulate_folder(path, seed, fmt):
    from fakesim import INCIDENCE

    from lpvjax.evaluate.decisions.points import Point

    res = fake_runner(
        FakeDesign(),
        Point(fault_sensor=1, magnitude=0.5, onset=10.0),
        30,
        seed,
        np.ones((4, 1)),
        {"horizon": 30.0, "eval_start": 2.0},
    )
    res.meta["incidence"] = INCIDENCE.tolist()
    res.save(path, fmt=fmt)
    return path


def test_compare_csv_folders_same_seeds_and_two_runs(tmp_path, capsys):
    a = _simulate_folder(tmp_path / "a", 0, "csv")
    b = _simulate_folder(tmp_path / "b", 0, "csv")
    c = _simulate_folder(tmp_path / "c", 1, "parquet")
    code, out, err = run_cli(["compare", a, b], capsys)
    assert code == 0 and "mcnemar" in out, err  # CSV simulate folders are compared like parquet ones
    code, _, err = run_cli(["compare", a, c], capsys)
    one_line_error(code, err, "A has seed 0 but B seed 1")
    code, _, err = run_cli(["compare", a, a], capsys)
    one_line_error(code, err, "A and B are the same folder")


def test_a_full_disk_while_writing_is_one_line_and_leaves_the_files_intact(tmp_path, capsys, monkeypatch):
    # ENOSPC while writing was a traceback; the file is written beside its place, so nothing half-written stays
    a = _simulate_folder(tmp_path / "a", 0, "csv")
    b = _simulate_folder(tmp_path / "b", 0, "csv")
    csv = tmp_path / "t.csv"
    csv.write_text("the previous table")

    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("os.fsync", full)
    code, _, err = run_cli(["compare", a, b, "--csv", csv, "--force"], capsys)
    one_line_error(code, err, "No space left on device", "intact", "re-run the same command")
    assert csv.read_text() == "the previous table" and sorted(p.name for p in tmp_path.iterdir()) == [
        "a",
        "b",
        "t.csv",
    ]


def test_a_second_sweep_into_a_folder_in_use_is_refused(tmp_path, capsys, no_work):
    import fcntl
    import os

    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    out = tmp_path / "o"
    out.mkdir()
    with open(out / ".lpvjax.lock", "a+") as first:  # the first sweep, still working in OUT, holds the lock
        fcntl.flock(first.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        first.write(f"{os.getpid()}\n")
        first.flush()
        code, _, err = run_cli(["sweep", spec, "--out", out], capsys)
    one_line_error(code, err, f"--out {out} is in use by PID {os.getpid()}")
    from lpvjax.io import folder_lock

    with folder_lock(out):  # released when its holder ends: the folder can be locked again
        pass


def test_thresholds_of_another_design_are_said_in_the_report(tmp_path, monkeypatch):
    import lpvjax.evaluate.report.outputs as outputs

    monkeypatch.setattr(
        outputs, "write_figures", lambda *a, **k: []
    )  # the text is what is checked: no figures
    thr = _thr_file(tmp_path / "thr.json", design_hash="0123456789abcdef-other")
    text = SPEC.replace("far = 0.05\ntune_n = 400\nvalidate_n = 400\n", f'file = "{thr}"\n')
    text = text.replace("magnitude = [0.1, 0.3, 1.0]", "magnitude = [1.0]").replace(
        'sensor = ["x", 2]', 'sensor = ["x"]'
    )
    with pytest.warns(UserWarning, match="tuned on design"):
        run = sweep.run_sweep(
            _spec(text),
            tmp_path / "o",
            runner=fake_runner,
            designs={"A": FakeDesign()},
        )
    report = (tmp_path / "o" / "report.md").read_text()
    assert "was tuned on design 0123456789ab..., not on design A" in report, report[:2000]
    assert run.ran > 0
