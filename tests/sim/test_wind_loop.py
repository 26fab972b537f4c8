"""The wind block and rotor drag in the closed loop: the JAX batch against the NumPy reference loop (float64,
1e-9 as tests/sim/test_reference.py), and one compile for every wind level (traced per-flight parameters)."""

import numpy as np
import pytest
from design_stub import cached_stub

from lpvjax.sim import simulate
from lpvjax.sim.cache import CompileCache
from lpvjax.sim.reference import reference_run
from lpvjax.sim.scenarios import Scenario

TOL = 1e-9
WINDY = {
    "horizon": 1.5,
    "eval_start": 0.5,
    "reference": {"x": [[0.0, 0.2], [0.5, 0.6]]},
    "plant": {"drag": 0.05, "mass": {"relative": 0.1}},
    "disturbance": {
        "wind": {
            "preset": "moderate",
            "altitude": 10.0,
            "mean_speed": {"uniform": [0.0, 5.0]},
            "direction": {"uniform": [0.0, 360.0]},
            "drag_xy": {"uniform": [0.2, 0.45]},
            "drag_z": 0.1,
            "drag_quad": 0.013,
        }
    },
    "faults": [{"type": "bias", "sensor": "y", "onset": 1.0, "magnitude": 0.3}],
}


@pytest.mark.slow  # the NumPy loop over 2 x 150 samples and a traces compile: about 12 s with a warm cache
def test_wind_and_rotor_drag_match_the_reference_loop():
    design, sc, n, seed = cached_stub(), Scenario.from_dict(WINDY), 2, 3
    assert Scenario.from_dict(sc.to_dict()) == sc
    res = simulate(design, sc, n=n, seed=seed, traces=n)
    calm = Scenario.from_dict({k: v for k, v in WINDY.items() if k != "disturbance"})
    for i in range(n):
        ref = reference_run(design, sc, i, seed, res.thresholds, 1, keep_traces=True)
        for key in ("x", "y", "u", "r"):
            scale = max(1.0, float(np.max(np.abs(ref[key]))))
            err = np.max(np.abs(res.traces[key][i] - ref[key]))
            assert err <= TOL * scale, (i, key, err)
        assert res.table.iloc[i]["status"] == ref["status"] == "ok"
    # the wind is felt: the velocities differ from the calm flight's (reference loop) by more than 1 cm/s
    still = reference_run(design, calm, 0, seed, res.thresholds, 1, keep_traces=True)
    assert np.max(np.abs(res.traces["x"][0, :, 6:9] - still["x"][:, 6:9])) > 0.01
    w = res.traces["wind"]
    assert w.shape == (n, sc.n_steps, 3) and np.all(np.isfinite(w)) and np.std(w[:, :, 2]) > 0


@pytest.mark.slow
def test_one_compile_serves_every_wind_level():
    cache, d = CompileCache(), cached_stub()
    peaks = []
    for wind in (
        {"preset": "light"},
        {"preset": "severe", "mean_speed": 4.0, "direction": 30.0},
        {
            "w20": 20.0,
            "altitude": 30.0,
            "mean_speed": {"uniform": [1.0, 3.0]},
            "drag_xy": 0.4,
            "min_speed": 2.0,
            "drag_quad": 0.01,
        },
    ):
        sc = Scenario.from_dict({"horizon": 2.0, "eval_start": 0.5, "disturbance": {"wind": wind}})
        r = simulate(d, sc, n=8, seed=0, chunk=8, cache=cache)
        peaks.append(float(np.nanmean(r.peaks.peak_pre)))
    assert cache.compiles == 1
    assert len(set(np.round(peaks, 12))) == 3  # the runs did differ
