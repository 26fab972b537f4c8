"""Every bad input is one line on stderr with exit code 2 before any expensive work; outputs stay
consistent when a run is killed; --help and argument errors never load the numerical stack."""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cli_util import one_line_error, run_cli
from fakesim import FakeDesign, fake_runner

from lpvjax.cli.main import COMMANDS, DESCRIPTION, build_parser, main
from lpvjax.io import LOCK_NAME, MANIFEST, check_manifest, recover_output_sets
from lpvjax.progress import Reporter, reporting

#: A tiny fault-free simulation (compiles one shape shared by the tests below: chunk 2, 12 s, 1200 steps).
SIM = ["simulate", "--scenario", "fault-free", "--horizon", "12", "--eval-start", "2", "--chunk", "2"]


# ------------------------------------------------------------------ design files
def _copy_design(design_dir, tmp_path, name="d"):
    d = tmp_path / name
    shutil.copytree(design_dir, d)
    return d


def test_truncated_design_npz_is_a_design_file_error(design_dir, tmp_path, capsys):
    # a one-line design-file error with exit 2, not a zipfile.BadZipFile traceback (simulate and verify)
    bad = _copy_design(design_dir, tmp_path)
    data = (bad / "design.npz").read_bytes()
    (bad / "design.npz").write_bytes(data[: len(data) // 2])
    code, _, err = run_cli(["verify", bad], capsys)
    one_line_error(code, err, "design.npz", "damaged", "re-run 'lpvjax design")
    code, _, err = run_cli(SIM + ["--design", bad, "--n", 2, "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, "design.npz", "damaged")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("key", ["observer_L", "bank0_W", "observer_P"])
def test_design_without_an_array_fails_verify_and_simulate(key, design_dir, tmp_path, capsys):
    # a missing array fails verify (the Lyapunov check needs observer_P, it is not skipped) and simulate
    from lpvjax.design.certificates import verify_arrays

    bad = _copy_design(design_dir, tmp_path)
    with np.load(bad / "design.npz") as z:
        arrays = {k: z[k] for k in z.files if k != key}
    np.savez(bad / "design.npz", **arrays)
    code, _, err = run_cli(["verify", bad], capsys)
    one_line_error(code, err, key, "re-run 'lpvjax design")
    code, _, err = run_cli(SIM + ["--design", bad, "--n", 2, "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, key)
    rep = verify_arrays(arrays)  # in memory too: a failed "layout" check, no certificate run in part
    assert not rep.ok and rep.failed == ["layout"] and key in rep.checks[0].detail


@pytest.fixture(scope="module")
def imu_design_dir(tmp_path_factory):
    """A saved design whose residuals are the IMU-driven kinematic filters (Riccati stub gains, no LMIs)."""
    from design_stub import cached_stub, imu_design

    return imu_design(base=cached_stub()).save(tmp_path_factory.mktemp("imu") / "d")


@pytest.mark.parametrize("drop", ["kinematic_figures", "kinematic_W", "all"])
def test_an_imu_design_without_its_kinematic_arrays_fails_verify_and_simulate(
    drop, imu_design_dir, tmp_path, capsys
):
    # design.json says "imu": every kinematic_* array is required, a missing one is named (not a KeyError),
    # and verify never passes the bank's certificates alone
    bad = _copy_design(imu_design_dir, tmp_path)
    with np.load(bad / "design.npz") as z:
        gone = [k for k in z.files if k.startswith("kinematic_")] if drop == "all" else [drop]
        arrays = {k: z[k] for k in z.files if k not in gone}
    np.savez(bad / "design.npz", **arrays)
    meta = json.loads((bad / "design.json").read_text())
    del meta["design_hash"]  # the arrays were edited on purpose: the hash check is another test
    (bad / "design.json").write_text(json.dumps(meta))
    needle = drop if drop != "all" else "residuals is 'imu'"
    code, _, err = run_cli(["verify", bad], capsys)
    one_line_error(code, err, needle, "re-run 'lpvjax design")
    code, _, err = run_cli(SIM + ["--design", bad, "--n", 2, "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, needle, "re-run 'lpvjax design")


# ------------------------------------------------------------------ --out
OUT_COMMANDS = {
    "simulate": SIM + ["--n", 2],
    "sweep": ["sweep"],
    "paper": ["paper"],
    "design": ["design"],
}


@pytest.mark.parametrize("cmd", sorted(OUT_COMMANDS))
def test_out_is_an_existing_file(cmd, tmp_path, capsys, no_work):
    # one line before any work, not NotADirectoryError or FileExistsError after seconds of computing
    f = tmp_path / "afile"
    f.write_text("keep me")
    code, _, err = run_cli(OUT_COMMANDS[cmd] + ["--out", f], capsys)
    one_line_error(code, err, "--out", "existing file")
    assert f.read_text() == "keep me"


def test_tune_refuses_to_overwrite_its_out_file(tmp_path, capsys, no_work):
    # an existing file is not overwritten without a word
    f = tmp_path / "thr.json"
    f.write_text("{}")
    code, _, err = run_cli(["tune", "--n", 100, "--far", 0.05, "--out", f], capsys)
    one_line_error(code, err, "exists", "--force")
    assert f.read_text() == "{}"


def _read_only_dir(tmp_path, monkeypatch):
    """A folder where nothing can be created: mode 0555, or for root (who ignores the mode bits) sysfs or procfs;
    where even those accept files, the mode-0555 folder with the file system's refusal played by the probe's
    ``mkstemp`` (the errno a read-only mount gives)."""
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    candidates = [str(ro)] if os.geteuid() != 0 else ["/sys", "/proc"]
    for base in candidates:
        try:
            fd, probe = tempfile.mkstemp(dir=base)
        except OSError:
            return base
        os.close(fd)
        os.unlink(probe)
    import lpvjax.cli.common as common

    real = tempfile.mkstemp

    def refusing(*a, dir=None, **k):
        if dir is not None and Path(dir).resolve() == ro.resolve():
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(dir))
        return real(*a, dir=dir, **k)

    monkeypatch.setattr(common.tempfile, "mkstemp", refusing)
    return str(ro)


@pytest.mark.parametrize("cmd", ["simulate", "sweep", "paper", "design", "tune"])
def test_out_in_a_read_only_folder_fails_before_any_work(cmd, tmp_path, capsys, no_work, monkeypatch):
    # one line before any work, not a PermissionError traceback after the results are computed
    ro = _read_only_dir(tmp_path, monkeypatch)
    args = ["tune", "--n", 100, "--far", 0.05] if cmd == "tune" else OUT_COMMANDS[cmd]
    target = os.path.join(ro, "sub", "thr.json" if cmd == "tune" else "out")
    code, _, err = run_cli(args + ["--out", target], capsys)
    one_line_error(code, err, "--out", "cannot write")


#: The commands that write an output, with what they write: a folder, or tune's thresholds file.
WRITERS = {**OUT_COMMANDS, "tune": ["tune", "--n", 100, "--far", 0.05]}


def _target(cmd, folder):
    return folder / "thr.json" if cmd == "tune" else folder


@pytest.mark.parametrize("cmd", sorted(WRITERS))
def test_out_with_a_name_longer_than_a_file_system_allows_is_one_line(cmd, tmp_path, capsys, no_work):
    # ENAMETOOLONG was a traceback from the writability check
    code, _, err = run_cli(WRITERS[cmd] + ["--out", _target(cmd, tmp_path / ("a" * 300))], capsys)
    one_line_error(code, err, "--out", "is 300 bytes, longer than the 255")


def test_design_with_a_name_longer_than_a_file_system_allows_is_one_line(tmp_path, capsys):
    long = tmp_path / ("d" * 300)
    code, _, err = run_cli(["verify", long], capsys)
    one_line_error(code, err, "File name too long", "give the folder of a design")
    code, _, err = run_cli(SIM + ["--n", 2, "--design", long, "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, "File name too long")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("cmd", sorted(WRITERS))
@pytest.mark.parametrize("link", ["dangling", "loop"])
def test_out_a_symbolic_link_that_leads_nowhere_is_one_line(cmd, link, tmp_path, capsys, no_work):
    # a dangling link was a FileExistsError after the work, a loop an ELOOP traceback
    out = tmp_path / "out"
    if link == "dangling":
        out.symlink_to(tmp_path / "missing")
    else:
        out.symlink_to(tmp_path / "other")
        (tmp_path / "other").symlink_to(out)
    code, _, err = run_cli(WRITERS[cmd] + ["--out", _target(cmd, out)], capsys)
    one_line_error(code, err, "--out", "is a symbolic link to", "leads nowhere")
    assert out.is_symlink() and not (tmp_path / "missing").exists()


@pytest.mark.parametrize("cmd", sorted(OUT_COMMANDS))
def test_out_the_file_system_root_is_refused(cmd, tmp_path, capsys, no_work):
    for root in ("/", "/.."):
        code, _, err = run_cli(OUT_COMMANDS[cmd] + ["--out", root], capsys)
        one_line_error(code, err, f"--out {root}: is the root of the file system")
    assert not os.path.exists("/.lpvjax.lock")


@pytest.mark.parametrize("cmd", sorted(WRITERS))
def test_out_empty_is_refused(cmd, tmp_path, capsys, no_work, monkeypatch):
    # '' is not the current folder (nor, for sweep, the default folder)
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(WRITERS[cmd] + ["--out", ""], capsys)
    one_line_error(code, err, "--out '': give a")
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("cmd, sub", [("sweep", "points"), ("sweep", "thresholds"), ("simulate", "chunks")])
def test_a_sub_folder_that_is_a_file_or_read_only_is_refused_before_any_work(
    cmd, sub, tmp_path, capsys, no_work, monkeypatch
):
    import tempfile

    out = tmp_path / "o"
    out.mkdir()
    (out / sub).write_text("not a folder")
    code, _, err = run_cli(OUT_COMMANDS[cmd] + ["--out", out], capsys)
    one_line_error(code, err, f"{out / sub} is a file, where the command writes its folder {sub}/")
    (out / sub).unlink()
    (out / sub).mkdir()
    real = tempfile.mkstemp

    def read_only(*a, dir=None, **k):  # root writes anywhere: a read-only sub-folder, simulated
        if dir is not None and os.path.samefile(dir, out / sub):
            raise OSError(30, "Read-only file system")
        return real(*a, dir=dir, **k)

    monkeypatch.setattr(tempfile, "mkstemp", read_only)
    code, _, err = run_cli(OUT_COMMANDS[cmd] + ["--out", out], capsys)
    one_line_error(code, err, f"cannot write in {out / sub} (Read-only file system)")


# ------------------------------------------------------------------ option values
@pytest.mark.parametrize(
    "extra, option",
    [
        (["--traces", "-1"], "--traces"),  # refused at parse time
        (["--persistence", "0"], "--persistence"),  # not silently run as 1
        (["--window", "-1"], "--window"),  # refused with or without thresholds
        (["--n", "0"], "--n"),
        (["--dt", "0"], "--dt"),
        (["--horizon", "nan"], "--horizon"),
    ],
)
def test_bad_option_values_are_argument_errors(extra, option, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(SIM + extra + ["--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert (
        exc.value.code == 2
        and err.startswith(f"lpvjax: error: argument {option}")
        and len(err.splitlines()) == 1
    )


def test_dt_above_the_stable_limit_is_refused(tmp_path, capsys, no_work):
    # a dt above the stable limit is refused (--dt 1 would diverge every flight)
    from lpvjax.sim.scenarios import MAX_DT

    code, _, err = run_cli(SIM + ["--n", 2, "--dt", 1, "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, "--dt", f"{MAX_DT:g} s")
    code, _, err = run_cli(SIM + ["--n", 2, "--dt", 2 * MAX_DT, "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, "--dt")


@pytest.mark.parametrize("time", ["1e12", "8.0", "7.9999999"])
def test_a_mass_step_at_or_after_the_horizon_is_refused(time, tmp_path, capsys, no_work):
    # beyond 2**31 samples the step index overflowed int32 (a traceback); at or after the horizon the step
    # never comes: both refused in one line before any work, naming the field
    sc = tmp_path / "ms.toml"
    sc.write_text(
        f"horizon = 8.0\neval_start = 1.0\n[disturbance]\nmass_step = {{ time = {time}, delta = 0.2 }}\n"
    )
    code, _, err = run_cli(["simulate", "--scenario", sc, "--n", 2, "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, "scenario.disturbance.mass_step.time", "never changes")
    from lpvjax.sim import Scenario

    ok = Scenario.from_dict(
        {"horizon": 8.0, "eval_start": 1.0, "disturbance": {"mass_step": {"time": 7.99, "delta": 0.2}}}
    )
    assert ok.mass_step == (7.99, 0.2)  # the last step of the flight still has it


def test_a_horizon_of_more_steps_than_a_flight_can_have_is_refused(tmp_path, capsys, no_work):
    # horizon / dt beyond 2**31 - 1 steps (an onset of 1e308 s needs such a horizon) was an OverflowError
    # traceback, or "overflow encountered" warnings: one line before any work, with no warning
    import warnings

    spec = tmp_path / "s.toml"
    spec.write_text(
        "[sweep]\nn = 4\n[grid]\nmagnitude = [0.5]\nonset = [1e308]\n[scenario]\nhorizon = 1.5e308\neval_start = 1.0\n"
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        code, _, err = run_cli(SIM + ["--n", 2, "--horizon", "1e308", "--out", tmp_path / "o"], capsys)
        one_line_error(code, err, "scenario.horizon / dt", "steps, above the 2147483647")
        code, _, err = run_cli(["sweep", spec, "--out", tmp_path / "o"], capsys)
        one_line_error(code, err, "s.toml:7: scenario.horizon / dt", "above the 2147483647")


DIVERGING = """\
name = "yaw-bias"
horizon = 10.0
eval_start = 2.0
[[faults]]
type = "bias"
sensor = "psi"
onset = 3.0
magnitude = 1.5
"""


@pytest.mark.slow
def test_diverged_flights_are_a_warning_on_stderr(design_dir, tmp_path, capsys):
    sc = tmp_path / "yaw.toml"
    sc.write_text(DIVERGING)
    code, out, err = run_cli(
        [
            "simulate",
            "--design",
            design_dir,
            "--scenario",
            sc,
            "--n",
            2,
            "--chunk",
            2,
            "-q",
            "--out",
            tmp_path / "o",
        ],
        capsys,
    )
    assert code == 0 and json.loads(out)["status_counts"]["diverged"] == 2
    assert err.startswith("warning: 2/2 realizations diverged"), err


@pytest.mark.slow
def test_simulate_never_silently_replaces_a_result(design_dir, tmp_path, capsys):
    # a second run with another --n does not replace the result without a word (--force replaces it)
    out = tmp_path / "run"
    base = SIM + ["--design", design_dir, "--out", out]
    code, _, err = run_cli(base + ["--n", 4, "-q"], capsys)
    assert code == 0 and err == ""  # --quiet: no progress, no "compiling" line
    assert len(pd.read_parquet(out / "realizations.parquet")) == 4
    assert not (out / "chunks").exists()  # removed once the result is saved
    code, _, err = run_cli(base + ["--n", 2, "-q"], capsys)
    one_line_error(code, err, "another configuration", "n 4 -> 2", "--force")  # what differs
    assert len(pd.read_parquet(out / "realizations.parquet")) == 4
    code, _, err = run_cli(base + ["--n", 2, "--force", "--keep-chunks"], capsys)
    assert code == 0 and len(pd.read_parquet(out / "realizations.parquet")) == 2
    assert (out / "chunks" / "chunk_000000.npz").exists()
    assert "compiling" not in err and "2/2 realizations" in err  # compiled once above; the bar on stderr
    code, _, err = run_cli(base + ["--n", 2, "-q"], capsys)  # the same configuration: re-run, resumes
    assert code == 0 and err == ""


@pytest.mark.slow
def test_killed_chunk_write_leaves_no_temp_and_damaged_chunk_is_recomputed(design_dir, tmp_path, capsys):
    out = tmp_path / "run"
    base = SIM + ["--design", design_dir, "--out", out, "--n", 4, "--keep-chunks"]
    assert run_cli(base + ["-q"], capsys)[0] == 0
    stale = out / "chunks" / ".chunk_000001.npz.k3j4l5m6.tmp"  # what a SIGKILL during a write leaves:
    stale.write_bytes(b"")  # the temporary file, named in the folder's lock
    (out / LOCK_NAME).write_text("4242\nchunks/.chunk_000001.npz.k3j4l5m6.tmp\n")
    other = out / "chunks" / "notes.tmp"  # not the atomic writer's pattern: kept
    other.write_text("mine")
    unnamed = out / "chunks" / ".notes.abcdefgh.tmp"  # the pattern, but not named in the lock: kept
    unnamed.write_text("mine")
    (out / "chunks" / "chunk_000001.npz").write_bytes(b"garbage")
    code, outp, err = run_cli(base, capsys)
    assert code == 0 and json.loads(outp)["chunks_resumed"] == 1
    assert "chunk_000001.npz is damaged" in err and not stale.exists() and other.exists() and unnamed.exists()


# ------------------------------------------------------------------ sweeps
TINY_SPEC = """\
[sweep]
name = "tiny"
n = 20
seed = 3
rules = ["window"]  # fixed thresholds carry no onset statistics for the directional rule

[thresholds]
file = "{thr}"

[scenario]
horizon = 30.0
eval_start = 2.0

[grid]
magnitude = {mags}
sensor = ["x"]
onset = [10.0]
"""


def _tiny_sweep(tmp_path, monkeypatch, mags="[0.3, 1.0]"):
    """A sweep spec file and the CLI's sweep on the fake simulator (no design, no compile)."""
    import lpvjax.evaluate.run as sw

    thr = tmp_path / "thr.json"
    thr.write_text(json.dumps({"thresholds": [2.0] * 4, "persistence": 1}))
    spec = tmp_path / "tiny.toml"
    spec.write_text(TINY_SPEC.format(thr=thr, mags=mags))
    monkeypatch.setattr(sw, "simulate_point", fake_runner)
    monkeypatch.setattr(sw, "resolve_design", lambda *a, **k: FakeDesign())
    return spec


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_sweep_magnitude_nan_inf_rejected_with_file_and_line(bad, tmp_path, capsys, monkeypatch, no_work):
    # refused before any tuning, with the spec's file and line
    spec = tmp_path / "s.toml"
    spec.write_text(TINY_SPEC.format(thr="t.json", mags=f"[0.3, {bad}]"))
    line = spec.read_text().splitlines().index(f"magnitude = [0.3, {bad}]") + 1
    code, _, err = run_cli(["sweep", spec, "--out", tmp_path / "o"], capsys)
    one_line_error(code, err, f"{spec}:{line}:", "[grid] magnitude", "nan and inf")


@pytest.mark.slow
def test_sweep_damaged_point_and_stale_temp_files(tmp_path, capsys, monkeypatch):
    # a damaged point file is recomputed (no ArrowInvalid traceback); stale *.tmp files are removed
    spec = _tiny_sweep(tmp_path, monkeypatch)
    out = tmp_path / "sw"
    code, stdout, _ = run_cli(["sweep", spec, "--out", out, "-q"], capsys)
    assert code == 0 and stdout.startswith("3 points simulated, 0 reused")
    points = sorted((out / "points").glob("*.parquet"))
    points[0].write_bytes(b"PAR1 not really")
    stale = out / "points" / f".{points[1].name}.Ab3_x9Zq.tmp"  # a killed write: named in the folder's lock
    stale.write_bytes(b"")
    (out / LOCK_NAME).write_text(f"4242\npoints/{stale.name}\n")
    with pytest.warns(UserWarning, match="is damaged .*; recomputing this point") as got:  # with -q too
        code, stdout, err = run_cli(["sweep", spec, "--out", out, "-q"], capsys)
    assert code == 0 and stdout.startswith("1 points simulated, 2 reused")
    assert any(f"{points[0]} is damaged" in str(w.message) for w in got) and not stale.exists()
    assert pd.read_parquet(points[0]).shape[0] == 20


@pytest.mark.slow
def test_sweep_outputs_are_one_consistent_set(tmp_path, capsys, monkeypatch):
    # a kill while the report is written leaves the previous set whole (no new tables beside an old report.md)
    import lpvjax.evaluate.report.outputs as report

    spec = _tiny_sweep(tmp_path, monkeypatch)
    out = tmp_path / "sw"
    assert run_cli(["sweep", spec, "--out", out, "-q"], capsys)[0] == 0
    assert check_manifest(out) == []
    before = {f: (out / f).read_bytes() for f in ("report.md", "results.parquet", "summary.csv", MANIFEST)}
    assert "report.md" in json.loads(before[MANIFEST])["files"]

    def crash(path, text):  # the report writer dies after the tables and figures were written
        raise RuntimeError("killed while writing report.md")

    monkeypatch.setattr(report, "atomic_write_text", crash)
    spec.write_text(spec.read_text().replace("magnitude = [0.3, 1.0]", "magnitude = [0.3, 0.6, 1.0]"))
    with pytest.raises(RuntimeError, match="killed"):
        main(["sweep", str(spec), "--out", str(out), "-q", "--force"])  # another spec: --force
    capsys.readouterr()
    assert {f: (out / f).read_bytes() for f in before} == before  # the previous set, untouched
    assert check_manifest(out) == [] and not list(out.glob(".staging-*"))


def test_interrupted_publication_is_completed_or_discarded(tmp_path):
    out = tmp_path / "o"
    done = out / ".staging-aaa"  # killed during the renames: manifest written, one file already moved
    (done / "figures").mkdir(parents=True)
    (done / "figures" / "f.png").write_bytes(b"png")
    (out / "report.md").write_text("new report")
    from lpvjax.io import file_sha256

    man = {
        "files": {
            "figures/f.png": file_sha256(done / "figures" / "f.png"),
            "report.md": file_sha256(out / "report.md"),
        }
    }
    (done / MANIFEST).write_text(json.dumps(man))
    partial = out / ".staging-bbb"  # killed while writing: no manifest
    partial.mkdir()
    (partial / "results.parquet").write_bytes(b"half")
    assert sorted(recover_output_sets(out)) == ["completed .staging-aaa", "discarded .staging-bbb"]
    assert check_manifest(out) == [] and (out / "figures" / "f.png").read_bytes() == b"png"
    assert not list(out.glob(".staging-*"))


# ------------------------------------------------------------------ bench, designs, help
@pytest.mark.slow
def test_bench_takes_eval_start_for_short_flights(design_dir, capsys):
    # --eval-start lets flights of 10 s or less be benchmarked
    code, out, _ = run_cli(
        [
            "bench",
            "--design",
            design_dir,
            "--n",
            2,
            "--numpy-n",
            2,
            "--horizon",
            4,
            "--eval-start",
            1,
            "--repeat",
            1,
            "-q",
        ],
        capsys,
    )
    summary = json.loads(out.strip().splitlines()[-1])
    assert code == 0 and summary["horizon"] == 4.0 and summary["n_steps"] == 400


def test_commands_find_or_make_the_default_design_once(default_design, tmp_path, monkeypatch):
    import copy

    import lpvjax.design.synthesis as synthesis
    from lpvjax.design.resolve import resolve_design

    made = []
    monkeypatch.setattr(synthesis, "synthesize", lambda *a, **k: made.append(1) or copy.copy(default_design))
    monkeypatch.chdir(tmp_path)
    d1 = resolve_design(None, tmp_path / "run" / "design")
    d2 = resolve_design(None, tmp_path / "run" / "design")  # found there now: not synthesized again
    assert made == [1] and d1.hash == d2.hash == default_design.hash
    shutil.copytree(tmp_path / "run" / "design", tmp_path / "design")
    lines = []
    with reporting(Reporter(lines.append)):
        resolve_design(None, tmp_path / "elsewhere")  # ./design comes first
    assert made == [1] and lines == ["design: using design"]


def test_help_is_one_sentence_and_every_option_says_its_default(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    out = capsys.readouterr().out
    assert exc.value.code == 0 and " ".join(DESCRIPTION.split()) in " ".join(out.split()) and "``" not in out
    for name in COMMANDS:
        sub = build_parser(name)._subparsers._group_actions[0].choices[name]
        for act in sub._actions:
            if act.help in (None, "==SUPPRESS==") and act.dest == "layout":
                continue
            assert act.help, f"{name} {act.option_strings} has no help"
            if act.option_strings and not act.required and act.dest != "help":
                assert "default" in act.help, f"{name} {act.option_strings[-1]}: no default in {act.help!r}"


def test_help_and_argument_errors_load_no_numerical_library():
    code = (
        "import sys\nfrom lpvjax.cli.main import COMMANDS, main\n"
        "for argv in [['--help']] + [[c, '--help'] for c in COMMANDS] + [['simulate', '--traces', '-1', "
        "'--out', 'x'], ['tune', '--n', 'x']]:\n"
        "    try:\n        main(argv)\n    except SystemExit:\n        pass\n"
        "print(sorted(m for m in ('jax', 'cvxpy', 'scipy', 'pandas', 'matplotlib') if m in sys.modules))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"


@pytest.mark.slow
def test_tune_shows_one_bar_over_its_flights_and_the_compile(design_dir, tmp_path, capsys):
    # tuning shows its progress (one bar over its flights) and the compile
    from lpvjax.sim import COMPILE_CACHE

    COMPILE_CACHE.clear()  # so that this run compiles (once: tuning and validation share a shape)
    out = tmp_path / "thr.json"
    code, stdout, err = run_cli(
        [
            "tune",
            "--design",
            design_dir,
            "--n",
            60,
            "--validate-n",
            60,
            "--far",
            0.3,
            "--horizon",
            12,
            "--eval-start",
            2,
            "--out",
            out,
        ],
        capsys,
    )
    assert code == 0 and out.exists() and f"wrote {out}" in stdout
    assert err.count("compiling (one-time") == 1 and "120/120 flights" in err, err


def test_default_design_is_the_imu_one_and_paper_passes_it_over(default_design, tmp_path, monkeypatch):
    """The design commands make when none is given has the IMU-driven residuals; ``lpvjax paper``
    (``config=DesignConfig()``) passes a found IMU design over and makes the paper's own."""
    import copy

    from design_stub import imu_design

    import lpvjax.design.synthesis as synthesis
    from lpvjax.design.file import DesignConfig
    from lpvjax.design.resolve import DEFAULT_CONFIG, resolve_design

    assert DEFAULT_CONFIG.residuals == "imu" and DesignConfig().residuals == "paper"
    made = []
    imu = imu_design(default_design)

    def fake(config, **k):
        made.append(config.residuals)
        return copy.copy(imu if config.residuals == "imu" else default_design)

    monkeypatch.setattr(synthesis, "synthesize", fake)
    monkeypatch.chdir(tmp_path)
    d = resolve_design(None, tmp_path / "run" / "design")
    assert made == ["imu"] and d.meta["residuals"] == "imu"
    shutil.copytree(tmp_path / "run" / "design", tmp_path / "design")
    lines = []
    with reporting(Reporter(lines.append)):
        p = resolve_design(None, tmp_path / "paper" / "design", config=DesignConfig())
    assert made == ["imu", "paper"] and p.meta.get("residuals", "paper") == "paper"
    assert any("has residuals 'imu'" in s and "not used" in s for s in lines)
    assert resolve_design(None, tmp_path / "x").meta["residuals"] == "imu"  # ./design, any residuals
