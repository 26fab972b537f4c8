"""The barometer block: its statistics against closed forms, the JAX loop against the NumPy reference, and a
loop without its table that runs none of it."""

import math
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from design_stub import cached_stub

from lpvjax.errors import ConfigError
from lpvjax.sim import simulate
from lpvjax.sim.blocks import CORE_LOOP, Ctx, Signals, barometer, select
from lpvjax.sim.reference import reference_run
from lpvjax.sim.rng import draw_noise, realization_keys
from lpvjax.sim.scenarios import Scenario

DT = 0.01
TABLE = {"noise": 0.2, "drift": 0.5, "tau": 3.0, "rate": 10.0}


def _readings(table, n_chains=400, K=3000, seed=3):
    """``(baro, g)`` ``(n_chains, K)`` of the block's update alone on a plant at rest at z = -2 m (altitude 2)."""
    period, white, phi, q, s0 = barometer.coefficients(dict(barometer.parse_table(table)), DT)
    P = SimpleNamespace(barometer=barometer.Params(white, phi, q, s0, jnp.int32(period)))
    x = jnp.zeros(12).at[2].set(-2.0)
    keys = realization_keys(seed, np.arange(n_chains), barometer.STREAM)

    def chain(key):
        st, _ = barometer.init(Ctx(None, None, P, None, 0, 0.0), Signals(x=x))

        def body(st, k):
            ctx = Ctx(None, None, P, None, k, 0.0, draws={barometer.NAME: draw_noise(key, k, 2)})
            st, sig = barometer.update(ctx, st, Signals(x=x))
            return st, (sig.baro, st.g)

        return jax.lax.scan(body, st, jnp.arange(K))[1]

    baro, g = jax.vmap(chain)(keys)
    return np.asarray(baro), np.asarray(g), period


def test_readings_hold_between_samples_and_change_at_each():
    baro, _, period = _readings(TABLE, n_chains=4, K=400)
    assert period == 10
    held = baro.reshape(4, -1, period)  # (chain, barometer sample, samples of the hold)
    np.testing.assert_array_equal(held, np.broadcast_to(held[:, :, :1], held.shape))
    assert (np.diff(held[:, :, 0], axis=1) != 0).all()


def test_white_noise_drift_std_and_autocorrelation_match_closed_forms():
    baro, g, period = _readings(TABLE)
    b, g = baro[:, ::period], g[:, ::period]  # one value per barometer sample
    white = b - 2.0 - g  # the reading minus the altitude and the drift
    assert abs(white.std() / TABLE["noise"] - 1.0) < 0.02  # ~120k independent normals: 0.2 % std error
    assert abs(white.mean()) < 0.005
    assert abs(g.std() / TABLE["drift"] - 1.0) < 0.06  # stationary from g_0; ~2000 effective samples
    lag1 = np.mean(g[:, 1:] * g[:, :-1]) / np.mean(g * g)
    assert abs(lag1 - math.exp(-period * DT / TABLE["tau"])) < 0.01  # exp(-dt_b / tau) = 0.967


@pytest.mark.slow  # compiles several shapes: 10-25 s with an empty compile cache
def test_loop_matches_numpy_reference_and_traces_keep_baro():
    sc = Scenario.from_dict({"horizon": 3.0, "eval_start": 1.0, "barometer": {"noise": 0.1, "rate": 20.0}})
    res = simulate(cached_stub(), sc, n=2, seed=5, traces=2)
    tr = res.traces
    assert tr is not None and tr["baro"].shape == (2, sc.n_steps)
    for i in range(2):
        ref = reference_run(cached_stub(), sc, i, 5, res.thresholds, 1, keep_traces=True)
        err = np.max(np.abs(tr["baro"][i] - ref["baro"]))
        assert err <= 1e-9 * max(1.0, float(np.max(np.abs(ref["baro"])))), (i, err)
        # the reading is the altitude within a few noise and drift stds
        assert np.max(np.abs(ref["baro"] + ref["x"][:, 2])) < 5 * (0.1 + 0.5)


@pytest.mark.slow
def test_without_the_table_the_loop_runs_none_of_it_and_the_rest_is_unchanged():
    base = {"horizon": 2.0, "eval_start": 0.5, "disturbance": {"noise_std": 0.01}}
    off = simulate(cached_stub(), Scenario.from_dict(base), n=2, seed=7, traces=2)
    on = simulate(cached_stub(), Scenario.from_dict(base | {"barometer": {}}), n=2, seed=7, traces=2)
    t_on, t_off = on.traces, off.traces
    assert t_on is not None and t_off is not None and "baro" in t_on and "baro" not in t_off
    for key in ("x", "y", "u", "r", "stat"):  # nothing reads the barometer: the rest is bit-identical
        np.testing.assert_array_equal(t_on[key], t_off[key])
    assert on.table.equals(off.table)


def _cfg_like():
    return SimpleNamespace(
        walk=False, gust=False, wind=False, input_rotation="measured", reconfigure="off", residuals="paper"
    )


def test_stages_of_a_configuration_without_the_table_are_the_core_loops():
    cfg = SimpleNamespace(**vars(_cfg_like()), tables=())
    assert all(s in CORE_LOOP for s in select.__wrapped__(cfg)[1])
    on = SimpleNamespace(**vars(_cfg_like()), tables=("barometer",))
    stages = select.__wrapped__(on)[1]
    assert stages.index(barometer.STAGE) == stages.index(barometer.STAGE.after) + 1


@pytest.mark.parametrize(
    "table, field",
    [
        ({"noise": -0.1}, "scenario.barometer.noise"),
        ({"drift": "big"}, "scenario.barometer.drift"),
        ({"tau": 0.0}, "scenario.barometer.tau"),
        ({"rate": float("inf")}, "scenario.barometer.rate"),
        ({"gain": 1.0}, "scenario.barometer: unknown keys"),
    ],
)
def test_bad_table_values_are_one_line_errors_naming_the_field(table, field):
    with pytest.raises(ConfigError, match=field):
        Scenario.from_dict({"barometer": table})


def test_rate_that_is_no_whole_multiple_of_the_step_is_refused():
    with pytest.raises(ConfigError, match="scenario.barometer.rate"):
        barometer.coefficients({"noise": 0.1, "drift": 0.1, "tau": 1.0, "rate": 30.0}, DT)


def test_table_round_trips_and_records_only_when_present():
    sc = Scenario.from_dict({"barometer": {"rate": 5.0}})
    assert sc.to_dict()["barometer"] == barometer.DEFAULTS | {"rate": 5.0}
    assert Scenario.from_dict(sc.to_dict()) == sc
    assert "barometer" not in Scenario().to_dict()
