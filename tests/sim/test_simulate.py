"""Batch simulator: plant RK4 order, reproducibility, chunking, no recompiles, float32, paper scenarios, CLI."""

import copy
import json

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest
from design_stub import cached_stub, real_design

from lpvjax.cli.main import main
from lpvjax.design.model import QuadrotorParams, rk4_step
from lpvjax.errors import ConfigError
from lpvjax.sim import COMPILE_CACHE, SimOptions, disturbance_sequence, load_result, simulate
from lpvjax.sim.scenarios import PAPER_REFERENCE, Scenario, load_scenario

SHORT = {"horizon": 4.0, "eval_start": 1.0}
RANDOM_SHORT = SHORT | {
    "faults": [
        {
            "type": {"choice": ["bias", "drift", "sinusoid", "stuck", "gain", "intermittent"]},
            "sensor": "any",
            "onset": {"uniform": [1.5, 3.0]},
            "magnitude": {"uniform": [0.1, 0.6]},
            "frequency": 1.0,
        }
    ]
}


def _floats(df):
    return df[[c for c in df.columns if df[c].dtype.kind == "f"]].to_numpy(float)


# ------------------------------------------------------------------ plant integrator


def test_rk4_order_on_the_plant():
    prm = QuadrotorParams()
    x0 = jnp.array([0.1, -0.2, 0.3, 1.0, 0.2, -0.15, 0.5, -0.4, 0.2, 0.8, -0.6, 0.7])
    u = jnp.array([prm.mass * prm.g * 1.1, 0.3, -0.2, 0.1])

    def integrate(dt, T=1.0):
        n = int(round(T / dt))
        return jax.lax.fori_loop(0, n, lambda i, x: rk4_step(x, u, dt, prm), x0)

    ref = integrate(1e-3 / 16)
    errs = [float(jnp.max(jnp.abs(integrate(dt) - ref))) for dt in (0.04, 0.02, 0.01)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 3.7) & (orders < 4.3)), (errs, orders)


# ------------------------------------------------------------------ reproducibility


def test_disturbance_range_hold_and_prefix():
    d = disturbance_sequence(3, 5, 600, hold=4, amplitude=0.5)
    assert np.all(np.abs(d) <= 0.5) and d.std() > 0.2
    blocks = d.reshape(-1, 4)
    assert np.all(blocks == blocks[:, :1]) and len(np.unique(blocks[:, 0])) > 100
    np.testing.assert_array_equal(disturbance_sequence(3, 5, 200, 4, 0.5), d[:200])
    assert not np.array_equal(disturbance_sequence(3, 6, 600, 4, 0.5), d)


@pytest.mark.slow
def test_results_do_not_depend_on_chunk_size():
    sc = Scenario.from_dict(RANDOM_SHORT)
    d = cached_stub()
    a = simulate(d, sc, n=12, seed=5, chunk=12)
    b = simulate(d, sc, n=12, seed=5, chunk=5)
    c = simulate(
        d, sc, n=6, seed=5, chunk=5
    )  # a prefix of the run: realization indices, not chunks, set the keys
    # bit-identical: each device's batch is padded to a multiple of ROW_BLOCK rows (lpvjax.sim.driver)
    pd.testing.assert_frame_equal(a.flat_table(), b.flat_table(), check_exact=True)
    pd.testing.assert_frame_equal(a.flat_table().iloc[:6], c.flat_table(), check_exact=True)
    for k in a.alarms._fields:
        np.testing.assert_array_equal(getattr(a.alarms, k), getattr(b.alarms, k))
    assert a.table["fault_sensor"].nunique() > 1 and a.table["magnitude"].nunique() == 12


@pytest.mark.slow
def test_sweep_over_traced_parameters_does_not_recompile():
    d = cached_stub()
    base = SHORT | {"faults": [{"type": "bias", "sensor": "y", "onset": 2.0, "magnitude": 0.1}]}
    first = simulate(d, Scenario.from_dict(base), n=8, seed=0, chunk=8)
    count = COMPILE_CACHE.compiles
    peaks = [first.peaks.peak_post[:, 0].mean()]
    for mag, typ, sensor, onset in (
        (0.3, "bias", "y", 2.0),
        (0.9, "drift", "x", 1.5),
        (0.5, "sinusoid", "psi", 2.5),
    ):
        f = {"type": typ, "sensor": sensor, "onset": onset, "magnitude": mag, "frequency": 0.5}
        thr = np.full(4, 0.05 * mag)
        r = simulate(
            d, Scenario.from_dict(SHORT | {"faults": [f]}), n=8, seed=int(mag * 10), chunk=8, thresholds=thr
        )
        peaks.append(r.peaks.peak_post[:, 0].mean())
        np.testing.assert_allclose(r.thresholds[:, 0], thr)
    assert COMPILE_CACHE.compiles == count, (
        "a sweep over magnitudes/types/sensors/onsets/thresholds recompiled"
    )
    assert len(set(np.round(peaks, 12))) == 4  # the runs did differ
    simulate(
        d, Scenario.from_dict(base), n=8, seed=0, chunk=8, persistence=3
    )  # a static change does recompile
    assert COMPILE_CACHE.compiles == count + 1


@pytest.mark.slow
def test_float32_agrees_with_float64():
    """Documented tolerance (docs/simulator.md): peaks and tracking statistics within 1e-3 relative
    (measured ~1e-4 on 20 s); first-alarm times equal up to one sample where both alarm."""
    sc = load_scenario("paper-sinusoid").replace(horizon=16.0)
    d = real_design()
    a = simulate(d, sc, n=8, seed=2)
    b = simulate(d, sc, n=8, seed=2, dtype="float32")
    A, B = _floats(a.flat_table()), _floats(b.flat_table())
    both = np.isfinite(A) & np.isfinite(B)
    np.testing.assert_array_equal(np.isnan(A), np.isnan(B))
    rel = np.abs(A[both] - B[both]) / np.maximum(np.abs(A[both]), 1e-2)
    assert rel.max() < 1e-3, rel.max()
    fa, fb = a.alarms.first_post, b.alarms.first_post
    fin = np.isfinite(fa) & np.isfinite(fb)
    assert fin.mean() > 0.3
    assert np.mean(np.abs(fa[fin] - fb[fin]) <= 0.0100001) > 0.95


# ------------------------------------------------------------------ paper scenarios (LMI design)


@pytest.mark.slow
def test_paper_fault_free_converges():
    d = real_design()
    sc = load_scenario("paper-fault-free").replace(amplitude=0.0)
    res = simulate(d, sc, n=1, seed=0, traces=1)
    tr = res.traces
    t = tr["t"]
    est = np.abs(tr["x"][0] - tr["xhat"][0]).max(axis=1)
    trk = np.abs(tr["x"][0][:, :4] - tr["w"]).max(axis=1)
    early, late = (t >= 5) & (t < 10), t >= 58
    assert est[late].max() < 0.05 and est[late].max() < 0.02 * est[early].max()
    assert trk[late].max() < 0.02
    # with the disturbance: every realization stays ok and tracks with bounded error
    res = simulate(d, "paper-fault-free", n=16, seed=1)
    assert (res.table["status"] == "ok").all()
    assert res.flat_table().filter(like="track_").filter(like="rmse_pre").to_numpy().max() < 1.0


@pytest.mark.slow
def test_paper_faulty_table_and_signatures():
    d = real_design()
    # both faults (z sinusoid 12-26 s, y bias from 45 s) inside the flight; default loop (measured-yaw rotation)
    res = simulate(d, load_scenario("paper-faulty").replace(horizon=46.0), n=4, seed=3)
    tab = res.table
    assert (tab["fault_sensor"] == 2).all() and (tab["fault_type"] == "sinusoid").all()  # primary = earliest
    assert (tab["onset"] == 12.0).all() and (tab["end"] == 26.0).all() and (tab["n_faults"] == 2).all()
    assert (tab["split"] == 12.0).all() and (tab["status"] == "ok").all()
    # residual signature of the z-sensor sinusoid against a fault-free twin (same seed: same disturbance):
    # every residual but the z-less one reacts (Table 2 column of sensor 3). True-state feedback and the measured
    # yaw in the input rotation, so that the fault does not reach the airframe through the main observer's
    # estimate (docs/simulator.md, "incidence").
    inc = np.asarray(d.incidence)
    base = {
        "reference": PAPER_REFERENCE,
        "state_feedback": "true",
        "input_rotation": "measured",
        "horizon": 30.0,
    }
    fault = {
        "type": "sinusoid",
        "sensor": "z",
        "onset": 12.0,
        "end": 26.0,
        "magnitude": 0.5,
        "frequency": 0.5,
    }
    # an empty fault slot keeps the fault-free run on the faulty run's compiled shape
    free = simulate(
        d, Scenario.from_dict(base | {"faults": [{"type": "none"}]}), n=2, seed=3, traces=2
    ).traces
    faulty = simulate(d, Scenario.from_dict(base | {"faults": [fault]}), n=2, seed=3, traces=2).traces
    t = free["t"]
    w = (t >= 12.0) & (t < 26.0)
    for i in range(2):
        dr = np.abs(faulty["r"][i, w] - free["r"][i, w]).max(axis=0)
        responds = dr > 0.5 * dr.max()
        np.testing.assert_array_equal(responds, inc[:, 2] == 1, err_msg=str(dr))
        assert dr[2] < 0.6 * np.delete(dr, 2).min(), dr


@pytest.mark.slow
def test_status_flags_divergence_and_nonfinite():
    d = cached_stub()
    fall = Scenario.from_dict({"horizon": 20.0, "eval_start": 1.0, "saturation": {"u1": [0.0, 0.5]}})
    assert (simulate(d, fall, n=2, seed=0).table["status"] == "diverged").all()
    huge = Scenario.from_dict(
        SHORT | {"faults": [{"type": "bias", "sensor": "x", "onset": 2.0, "magnitude": 1e308}]}
    )
    res = simulate(d, huge, n=2, seed=0)
    assert (res.table["status"] == "nonfinite").all() and "warning" in res.meta
    ok = simulate(d, Scenario.from_dict(SHORT), n=2, seed=0)
    assert (ok.table["status"] == "ok").all()


def test_simulate_argument_errors():
    d = cached_stub()
    with pytest.raises(ConfigError, match="thresholds"):
        simulate(d, Scenario.from_dict(SHORT), n=2, thresholds=[1.0, 2.0])
    with pytest.raises(ConfigError, match="dt"):
        simulate(d, Scenario.from_dict(SHORT), n=2, dt=0.003)
    with pytest.raises(ConfigError, match="n: must be"):
        simulate(d, Scenario.from_dict(SHORT), n=0)


# ------------------------------------------------------------------ CLI


@pytest.mark.slow  # compiles several shapes: 10-25 s with an empty compile cache
def test_cli_writes_outputs_and_resumes(design_dir, tmp_path, capsys):
    out = tmp_path / "run"
    args = [
        "simulate",
        "--design",
        str(design_dir),
        "--scenario",
        "random",
        "--n",
        "10",
        "--chunk",
        "4",
        "--seed",
        "7",
        "--out",
        str(out),
        "--no-progress",
        "--keep-chunks",
    ]  # chunks: to resume from
    assert main(args) == 0
    tab = pd.read_parquet(out / "realizations.parquet")
    for col in (
        "realization",
        "fault_sensor",
        "fault_type",
        "magnitude",
        "onset",
        "status",
        "r0_peak_pre",
        "r3_peak_post",
        "track_x_rmse_post",
    ):
        assert col in tab.columns
    assert len(tab) == 10 and sorted((out / "chunks").glob("chunk_*.npz")).__len__() == 3
    meta = json.loads((out / "run.json").read_text())
    for key in ("seed", "versions", "design_hash", "wall_s", "realizations_per_s", "scenario", "compile_s"):
        assert key in meta
    first = load_result(out)
    # interrupted run: drop one chunk and the outputs, re-run: only that chunk is recomputed, same numbers
    (out / "chunks" / "chunk_000001.npz").unlink()
    (out / "realizations.parquet").unlink()
    capsys.readouterr()
    assert main(args) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["chunks_resumed"] == 2
    again = load_result(out)
    pd.testing.assert_frame_equal(first.flat_table(), again.flat_table())
    # a different configuration in the same folder is refused
    assert main(args + ["--dt", "0.02"]) == 2
    assert "another configuration" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_thresholds_file_and_csv(design_dir, tmp_path, capsys):
    thr = tmp_path / "thr.json"
    thr.write_text(json.dumps({"thresholds": [0.8, 0.5, 0.9, 0.9], "persistence": 3}))
    out = tmp_path / "run"
    args = [
        "simulate",
        "--design",
        str(design_dir),
        "--scenario",
        "paper-bias",
        "--n",
        "4",
        "--thresholds",
        str(thr),
        "--format",
        "csv",
        "--out",
        str(out),
        "--no-progress",
    ]
    # the default directional rule needs the onset statistics that 'lpvjax tune' records
    assert main(args) == 2
    assert "onset statistics" in capsys.readouterr().err
    assert main(args + ["--rule", "earliest"]) == 0
    # the decisions are counted, a scenario other than the tuning one is warned about
    io = capsys.readouterr()
    assert "decisions: 4 valid faulty flights" in io.out
    summary = json.loads(io.out.strip().splitlines()[-1])
    assert summary["decisions"]["faulty"] == 4
    assert "tuned on scenario 'fault-free', this run flies 'paper-bias'" in io.err
    tab = pd.read_csv(out / "realizations.csv")
    meta = json.loads((out / "run.json").read_text())
    assert meta["persistence"] == 3 and meta["decision_rule"] == "earliest"
    with np.load(out / "alarms.npz") as z:
        np.testing.assert_allclose(z["thresholds"][:, 0], [0.8, 0.5, 0.9, 0.9])
        assert z["first_alarm_post"].shape == (4, 4, z["thresholds"].shape[1])
    for col in ("false_alarm", "detected", "detection_time", "isolated"):
        assert col in tab.columns


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--scenario", "nope"], "unknown scenario"),
        (["--horizon", "60", "--dt", "0.007"], "dt"),
        (["--scenario", "paper-bias", "--horizon", "40"], "onset"),
        (["--thresholds", "/no/such.json"], "thresholds"),
    ],
)  # (option values such as --n 0 are argument errors: tests/cli/test_errors.py)
def test_cli_bad_input_one_line_exit_2(design_dir, tmp_path, capsys, extra, needle):
    rc = main(
        ["simulate", "--design", str(design_dir), "--out", str(tmp_path / "o"), "--no-progress"] + extra
    )
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and needle in err, err


def test_cli_missing_and_incompatible_design(tmp_path, capsys):
    assert main(["simulate", "--design", str(tmp_path / "none"), "--out", str(tmp_path / "o")]) == 2
    assert "not found" in capsys.readouterr().err
    d = tmp_path / "old"
    copy.copy(real_design()).save(d)  # a copy: the session design keeps its folder
    meta = json.loads((d / "design.json").read_text())
    meta["layout_version"] = 99
    (d / "design.json").write_text(json.dumps(meta))
    assert main(["simulate", "--design", str(d), "--out", str(tmp_path / "o")]) == 2
    assert "layout_version" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_reconfigure_needs_thresholds_and_records_the_supervisor(design_dir, tmp_path, capsys):
    # (not a paper-* scenario: their x_hat(0) transient alarms at eval_start and spends the supervisor's decision)
    scen = tmp_path / "ybias.toml"
    scen.write_text(
        'horizon = 40.0\n[[faults]]\ntype = "bias"\nsensor = "y"\nonset = 25.0\nmagnitude = 0.5\n'
    )
    base = [
        "simulate",
        "--design",
        str(design_dir),
        "--scenario",
        str(scen),
        "--n",
        "2",
        "--no-progress",
        "--reconfigure",
        "accommodate",
    ]
    assert main(base + ["--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--thresholds" in err, err
    thr = tmp_path / "thr.json"
    thr.write_text(
        json.dumps(
            {
                "thresholds": [0.24, 0.1, 0.25, 0.26],
                "persistence": 1,
                "onset_noise": {"mean": [0.1, 0.05, 0.1, 0.1], "std": [0.03, 0.02, 0.03, 0.03]},
            }
        )
    )
    out = tmp_path / "b"
    assert main(base + ["--thresholds", str(thr), "--out", str(out)]) == 0
    tab = pd.read_parquet(out / "realizations.parquet")
    meta = json.loads((out / "run.json").read_text())
    assert meta["scenario"]["reconfigure"] == "accommodate" and meta["decision_rule"] == "directional"
    # a 0.5 m y bias at 25 s: the supervisor isolates y on-line and corrects only that sensor
    assert (tab["online_isolated"] == 1).all() and (tab["online_decided"] >= 25.0).all()
    assert (tab["online_correction_x"] == 0).all() and (tab["online_correction_y"].abs() > 0.2).all()


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_simulate_to_writes_what_save_writes_chunk_by_chunk(default_design, tmp_path, fmt):
    from lpvjax.evaluate.decisions.isolation import decide
    from lpvjax.sim.stream import simulate_to

    sc = load_scenario("fault-free").replace(horizon=4.0, eval_start=1.0)
    sc = Scenario.from_dict(
        sc.to_dict()
        | {"faults": [{"type": "bias", "sensor": "any", "onset": 2.0, "magnitude": {"uniform": [0.2, 1.0]}}]}
    )
    opts = SimOptions(n=20, seed=3, chunk=8, traces=2)
    thr = [0.24, 0.1, 0.25, 0.26]
    dec = lambda r: decide(r, 0, incidence=default_design.arrays["incidence"], rule="earliest")  # noqa: E731
    ref = simulate(default_design, sc, opts, thresholds=thr)
    ref.table = dec(ref)
    ref.save(tmp_path / "a", fmt)
    meta = simulate_to(
        default_design,
        sc,
        opts,
        tmp_path / "b",
        thresholds=thr,
        fmt=fmt,
        decide=dec,
        extra_meta={"note": "x"},
    )
    assert meta["streamed"] and meta["note"] == "x" and meta["chunks_computed"] == 3
    a, b = load_result(tmp_path / "a"), load_result(tmp_path / "b")
    pd.testing.assert_frame_equal(a.flat_table(), b.flat_table())
    for f in a.alarms._fields:
        np.testing.assert_array_equal(getattr(a.alarms, f), getattr(b.alarms, f))
    np.testing.assert_array_equal(a.thresholds, b.thresholds)
    np.testing.assert_array_equal(a.traces["x"], b.traces["x"])
    assert a.meta["status_counts"] == b.meta["status_counts"] and b.table["detected"].any()
    # resumed from its chunks: the same files again, nothing recomputed
    meta2 = simulate_to(default_design, sc, opts, tmp_path / "b", thresholds=thr, fmt=fmt, decide=dec)
    assert meta2["chunks_resumed"] == 3 and meta2["chunks_computed"] == 0
    pd.testing.assert_frame_equal(a.flat_table(), load_result(tmp_path / "b").flat_table())
