"""The compile cache is an object: one compilation per static config and shape, reused across traced values."""

import pytest
from design_stub import cached_stub

from lpvjax.sim import CompileCache, Scenario, simulate

SC = {
    "horizon": 2.0,
    "eval_start": 0.5,
    "faults": [{"type": "bias", "sensor": "x", "onset": 1.0, "magnitude": 0.3}],
}


@pytest.mark.slow
def test_own_cache_counts_compiles_and_disturbance_levels_do_not_recompile():
    cache = CompileCache()
    d = cached_stub()
    a = simulate(d, Scenario.from_dict(SC), n=4, seed=0, cache=cache)
    assert cache.compiles == 1
    for amp, _noise in ((0.1, 0.0), (0.9, 0.0)):  # the disturbance amplitude is traced
        r = simulate(
            d, Scenario.from_dict(SC | {"disturbance": {"amplitude": amp}}), n=4, seed=0, cache=cache
        )
        assert not (r.peaks.peak_post == a.peaks.peak_post).all()
    assert cache.compiles == 1
    # sensor noise on/off is a branch (static); its level is traced
    simulate(d, Scenario.from_dict(SC | {"disturbance": {"noise_std": 0.01}}), n=4, seed=0, cache=cache)
    simulate(d, Scenario.from_dict(SC | {"disturbance": {"noise_std": 0.05}}), n=4, seed=0, cache=cache)
    assert cache.compiles == 2
    cache.clear()
    simulate(d, Scenario.from_dict(SC), n=4, seed=0, cache=cache)
    assert cache.compiles == 3
