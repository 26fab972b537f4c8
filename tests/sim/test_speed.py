"""Speed paths that must not change results: vertex collapse, sharding over devices, one compile per shape."""

import numpy as np
import pandas as pd
import pytest
from design_stub import cached_stub, real_design

from lpvjax.design.lpv import scheduling
from lpvjax.errors import ConfigError
from lpvjax.sim import CompileCache, Scenario, prepare_design, simulate

SHORT = {
    "horizon": 3.0,
    "eval_start": 1.0,
    "faults": [{"type": "sinusoid", "sensor": "z", "onset": 1.5, "magnitude": 0.4, "frequency": 0.5}],
}


def _floats(df):
    return df[[c for c in df.columns if df[c].dtype.kind == "f"]].to_numpy(float)


@pytest.mark.slow
def test_default_design_collapses_to_one_vertex_and_matches_the_polytopic_run():
    d = real_design()
    _, info = prepare_design(d)
    c = info.collapse
    assert info.h == 1 and c["collapsed"] and c["h_design"] == 3 and c["max_rel"] <= c["rtol"] == 1e-12
    sc = Scenario.from_dict(SHORT)
    a = simulate(d, sc, n=3, seed=1, traces=2)
    b = simulate(d, sc, n=3, seed=1, traces=2, collapse=False)
    assert a.meta["vertex_collapse"]["collapsed"] and not b.meta["vertex_collapse"]["collapsed"]
    pd.testing.assert_frame_equal(a.flat_table(), b.flat_table(), rtol=1e-12, atol=1e-13)
    for k in ("first_pre", "first_post", "time_pre"):
        np.testing.assert_array_equal(getattr(a.alarms, k), getattr(b.alarms, k))
    np.testing.assert_allclose(a.alarms.early, b.alarms.early, rtol=1e-12, atol=1e-13)  # residual values
    for k in ("x", "r", "u"):
        np.testing.assert_allclose(a.traces[k], b.traces[k], rtol=1e-12, atol=1e-12)
    # traces still report the design's three scheduling weights (Eq. 47 of the scheduling yaw)
    rho = a.traces["rho"]
    assert rho.shape == (2, a.traces["t"].size, 3)
    ref = np.asarray(scheduling(a.traces["psi_s"], np.asarray(d.model.psi_vertices, float), info.sigma))
    np.testing.assert_allclose(rho, ref, rtol=0, atol=1e-15)
    np.testing.assert_allclose(rho, b.traces["rho"], rtol=0, atol=1e-12)


def test_distinct_vertices_keep_the_polytopic_path():
    d = cached_stub()  # Riccati gains differ per vertex
    D, info = prepare_design(d)
    assert info.h == 3 and not info.collapse["collapsed"] and info.collapse["max_rel"] > 1e-3
    D2, _ = prepare_design(d, collapse=False)
    for x, y in zip(D, D2):
        np.testing.assert_array_equal(x, y)


@pytest.mark.slow
def test_results_do_not_depend_on_the_device_count():
    """The conftest exposes two host devices; one device and two (chunk 5 padded to 6) give the same bits."""
    sc = Scenario.from_dict(
        SHORT
        | {
            "faults": [
                {
                    "type": {"choice": ["bias", "drift", "stuck"]},
                    "sensor": "any",
                    "onset": {"uniform": [1.2, 2.5]},
                    "magnitude": 0.3,
                }
            ]
        }
    )
    d = cached_stub()
    one = simulate(d, sc, n=7, seed=3, chunk=5, devices=1)
    two = simulate(d, sc, n=7, seed=3, chunk=5)  # default: every local device
    assert one.meta["devices"] == 1 and two.meta["devices"] == 2
    np.testing.assert_array_equal(_floats(one.flat_table()), _floats(two.flat_table()))
    for k in one.alarms._fields:
        np.testing.assert_array_equal(getattr(one.alarms, k), getattr(two.alarms, k))
    with pytest.raises(ConfigError, match="^devices = 3 but JAX has 2 local devices"):
        simulate(d, sc, n=2, devices=3)


@pytest.mark.slow
def test_one_compile_for_every_traced_parameter_and_any_n():
    """Amplitudes, noise levels, fault magnitudes, types, sensors, onsets, thresholds and N (chunk fixed)."""
    cache = CompileCache()
    d = cached_stub()
    base = {"horizon": 2.0, "eval_start": 0.5, "disturbance": {"noise_std": 0.01}}
    peaks = []
    runs = [
        (0.5, 0.01, "bias", "x", 1.0, 0.3, 0.05, 8),
        (0.1, 0.03, "bias", "y", 1.5, 0.9, 0.2, 8),
        (0.9, 0.02, "drift", "z", 0.8, 0.5, 0.01, 13),
        (0.3, 0.05, "sinusoid", "psi", 1.2, 0.2, 1.0, 20),
    ]
    for amp, noise, typ, sensor, onset, mag, thr, n in runs:
        sc = Scenario.from_dict(
            base
            | {
                "disturbance": {"amplitude": amp, "noise_std": noise},
                "faults": [
                    {"type": typ, "sensor": sensor, "onset": onset, "magnitude": mag, "frequency": 0.5}
                ],
            }
        )
        r = simulate(d, sc, n=n, seed=0, chunk=8, thresholds=np.full(4, thr), cache=cache)
        peaks.append(float(np.nanmean(r.peaks.peak_post)))
        assert len(r.table) == n
    assert cache.compiles == 1
    assert len(set(np.round(peaks, 12))) == len(runs)  # the runs did differ


@pytest.mark.slow
def test_one_compile_for_plant_noise_gust_levels_and_detectors():
    """Plant uncertainty, per-sensor noise, random-walk and gust levels and the detector are traced: one compile
    (the models are on in every run; a model switched off entirely is a different static branch)."""
    cache = CompileCache()
    d = cached_stub()
    cal = {"r_mean": [0.1] * 4, "r_std": [0.05] * 4, "innov_rms": [0.1] * 4}
    runs = [
        ({"mass": {"relative": 0.1}}, 0.01, 0.001, 0.05, "gos"),
        ({"mass": {"uniform": [0.6, 0.65]}, "drag": 0.1}, {"x": 0.02}, {"z": 0.01}, 0.2, "innovation"),
        ({"Ix": {"lognormal": [1.241, 0.2]}, "k_thrust": 0.9}, 0.03, 0.002, 0.1, "cusum"),
    ]
    peaks = []
    for plant, noise, walk, gust, det in runs:
        sc = Scenario.from_dict(
            {
                "horizon": 2.0,
                "eval_start": 0.5,
                "plant": plant,
                "disturbance": {"noise_std": noise, "walk_std": walk, "gust": {"std": gust, "tau": 0.5}},
            }
        )
        r = simulate(d, sc, n=8, seed=0, chunk=8, cache=cache, detector=det, calibration=cal)
        peaks.append(float(np.nanmean(r.peaks.peak_pre)))
    assert cache.compiles == 1
    assert len(set(np.round(peaks, 12))) == len(runs)
