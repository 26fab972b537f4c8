"""The closed loop as a composition of blocks (lpvjax.sim.blocks): unused blocks carry nothing, and single blocks
against their closed forms."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from design_stub import cached_stub

from lpvjax.sim import SimOptions
from lpvjax.sim.blocks import (
    Ctx,
    Signals,
    detector,
    disturbance,
    evaluation,
    gust,
    scheduling,
    select,
    sensors,
    walk,
    yaw_observer,
)
from lpvjax.sim.driver import make_plan, realization_inputs
from lpvjax.sim.scenarios import Scenario
from lpvjax.sim.step import Params, State, StepInputs, init_state, step

BASE = {"horizon": 2.0, "eval_start": 0.5}
FULL = BASE | {
    "faults": [{"type": "stuck", "sensor": "x", "onset": 1.0}],
    "disturbance": {"noise_std": 0.01, "walk_std": 0.02, "gust": {"std": [0.3, 0.2, 0.1], "tau": 0.5}},
    "input_rotation": "yaw_observer",
}
OPTIONAL = ("sensors", "walk", "gust", "yaw", "supervisor")


def _carry(d: dict):
    """The initial carry, one step's carry and the parameters of a plan of ``d`` (shapes only, nothing compiled)."""
    plan = make_plan(cached_stub(), Scenario.from_dict(d), SimOptions(n=1, chunk=1))
    batch, _ = realization_inputs(plan, 0, 1)
    real = jax.tree_util.tree_map(lambda a: a[0], batch)
    P = plan.params()
    st = jax.eval_shape(lambda *a: init_state(plan.cfg, *a), plan.D, plan.init, real, P)

    def one_step(D, init, real, P, w):
        s = init_state(plan.cfg, D, init, real, P)
        ks, c = jnp.arange(3, 4, dtype=jnp.int32), plan.cfg
        draws = {  # the block draws of the batch of one: sample 3, flight 0
            b.NAME: None if v is None else v[0, ..., 0]
            for b in (disturbance, sensors, walk, gust)
            for v in (b.draw(c, batch, ks),)
        }
        return step(c, D, s, StepInputs(ks[0], w, real, P, init, draws))

    new, out = jax.eval_shape(one_step, plan.D, plan.init, real, P, plan.ws[3])
    return plan, st, new, out, P


def test_unused_blocks_carry_no_state_and_no_parameters():
    plan, st, new, out, P = _carry(BASE | {"input_rotation": "measured"})
    for carry in (st, new):
        assert isinstance(carry, State)
        for name in OPTIONAL:  # no faults, no walk, no gust, no yaw observer, no supervisor
            assert getattr(carry, name) == () and jax.tree_util.tree_leaves(getattr(carry, name)) == [], name
    assert P.walk == () and P.gust == () and P.supervisor == ()
    # the carry is exactly the blocks in use: plant x, observer s, integrator, CUSUM, accumulators and status
    leaves = jax.tree_util.tree_leaves(new)
    n_acc = len(jax.tree_util.tree_leaves(new.evaluation))
    assert len(leaves) == 3 + 1 + n_acc
    assert "mode" not in out and out["gust"].shape == (3,)
    names = {b.NAME for b in select(plan.cfg)[0]}
    assert names.isdisjoint({"walk", "gust", "wind", "yaw", "supervisor", "imu", "kinematic"})


def test_used_blocks_carry_their_state():
    plan, st, new, out, P = _carry(FULL)
    cfg = plan.cfg
    for carry in (st, new):
        assert carry.sensors.stuck.shape == (cfg.n_faults,)
        assert carry.walk.b.shape == (cfg.p,) and carry.gust.a.shape == (3,) and carry.yaw.xi.shape == (2,)
        assert carry.supervisor == ()
    assert isinstance(P, Params) and P.walk.std.shape == (cfg.p,) and P.gust.q.shape == (3,)
    # the tree structure is stable over a step (a scan carry)
    assert jax.tree_util.tree_structure(st) == jax.tree_util.tree_structure(new)


def test_gust_and_walk_blocks_match_their_recursions():
    cfg = type("Cfg", (), {"gust": True, "walk": True, "dt": 0.01, "p": 3})()
    phi, q, s0 = 0.98, np.array([0.1, 0.2, 0.3]), np.array([0.5, 1.0, 1.5])
    Pg = gust.Params(phi=jnp.float64(phi), q=jnp.asarray(q), s0=jnp.asarray(s0))
    rng = np.random.default_rng(0)
    n = rng.standard_normal((5, 3))
    sw = np.array([0.1, 0.0, 0.3])
    ctx = Ctx(cfg, None, Params(gust=Pg, walk=walk.Params(std=jnp.asarray(sw))), None, 0, 0.0)
    st, sig = gust.init(ctx, Signals(x=jnp.zeros(12)))
    a = None
    for k in range(5):
        st, sig = gust.update(ctx._replace(k=jnp.int32(k), draws={"gust": jnp.asarray(n[k])}), st, sig)
        a = s0 * n[k] if k == 0 else phi * a + q * n[k]
        np.testing.assert_allclose(np.asarray(st.a), a, rtol=1e-15)
        np.testing.assert_array_equal(np.asarray(sig.gust), np.asarray(st.a))  # the plant's a_k
    wst, sig = walk.init(ctx, sig)
    np.testing.assert_array_equal(np.asarray(wst.b), np.zeros(3))
    for k in range(5):
        wst, sig = walk.update(ctx._replace(draws={"walk": jnp.asarray(n[k])}), wst, sig)
    np.testing.assert_allclose(np.asarray(wst.b), sw * math.sqrt(0.01) * n.sum(axis=0), rtol=1e-13)
    np.testing.assert_allclose(np.asarray(sig.b), sw * math.sqrt(0.01) * n[:4].sum(axis=0), rtol=1e-13)  # b_k
    off = type("Cfg", (), {"gust": False, "walk": False, "wind": False})()
    assert not gust.used(off) and not walk.used(off)


def test_yaw_observer_block_is_one_euler_step_and_gated():
    cfg = type("Cfg", (), {"input_rotation": "yaw_observer", "dt": 0.02, "psi_sensor": 1})()
    A, B, L = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([0.0, 2.0]), np.array([3.0, 4.0])
    D = type("D", (), {"yaw_A": jnp.asarray(A), "yaw_B": jnp.asarray(B), "yaw_L": jnp.asarray(L)})()
    ctx = Ctx(cfg, D, None, None, 0, 0.0)
    st, _ = yaw_observer.init(ctx, Signals(y=jnp.asarray([0.0, 0.3, 0.0])))
    np.testing.assert_array_equal(np.asarray(st.xi), [0.3, 0.0])
    xi = np.asarray(st.xi)
    sig = Signals(psi_m=jnp.float64(0.5), u=jnp.asarray([0.0, 0.0, 0.0, 0.1]))
    new, _ = yaw_observer.update(ctx, st, sig)
    np.testing.assert_allclose(
        np.asarray(new.xi), xi + 0.02 * (A @ xi + B * 0.1 + L * (0.5 - 0.3)), rtol=1e-15
    )
    gated, _ = yaw_observer.update(ctx, st, sig._replace(reads_psi=jnp.asarray(False)))
    np.testing.assert_allclose(np.asarray(gated.xi), xi + 0.02 * (A @ xi + B * 0.1), rtol=1e-15)
    assert float(yaw_observer.read(ctx, st, sig)[1].psi_y) == 0.3
    # without the yaw observer the scheduling reads the measured yaw
    other = type("Cfg", (), {"input_rotation": "measured", "psi_sensor": 1, "sigma": 1.0})()
    assert not yaw_observer.used(other)
    D2 = type("D", (), {"psi_vertices": jnp.asarray([-1.0, 1.0])})()
    _, s2 = scheduling.update(Ctx(other, D2, None, None, 0, 0.0), (), Signals(y=jnp.asarray([0.0, 0.7, 0.0])))
    assert float(s2.psi_y) == float(s2.psi_m) == 0.7


def test_disturbance_detector_and_status_blocks():
    cfg = type("Cfg", (), {"hold": 1})()
    Pd = disturbance.Params(
        amplitude=jnp.float64(0.5), on_sensors=jnp.float64(1.0), on_dynamics=jnp.float64(0.0)
    )
    dist = disturbance.sample(cfg, Pd, None, 0, jnp.float32(0.75), jnp.float64)
    assert float(dist.d) == 0.25 and float(dist.sensors) == 0.25 and float(dist.dynamics) == 0.0
    # CUSUM: g = max(0, g + (r - mu) scale - drift) when active, 0 before; the GOS statistic is r itself
    Pc = detector.Params(code=jnp.int32(2), mu=jnp.zeros(2), scale=jnp.full(2, 2.0), drift=jnp.float64(0.5))
    r = jnp.asarray([1.0, 0.1])
    stat, st = detector.statistics(
        detector.State(cus=jnp.asarray([0.2, 0.2])), Pc, r, jnp.zeros(2), jnp.asarray(True)
    )
    np.testing.assert_allclose(np.asarray(stat), [1.7, 0.0])
    stat, _ = detector.statistics(st, Pc._replace(code=jnp.int32(0)), r, jnp.zeros(2), jnp.asarray(True))
    np.testing.assert_array_equal(np.asarray(stat), np.asarray(r))
    ev = evaluation.State(acc=None, status=jnp.int32(0))
    x = jnp.zeros(12)
    assert int(evaluation.status(ev, x, jnp.zeros(3)).status) == 0
    assert int(evaluation.status(ev, x.at[4].set(math.pi / 2), jnp.zeros(3)).status) == 1
    assert int(evaluation.status(ev, x, jnp.asarray([0.0, jnp.nan])).status) == 2
    assert (
        int(
            evaluation.status(evaluation.State(acc=None, status=jnp.int32(1)), x, jnp.full(1, jnp.nan)).status
        )
        == 1
    )


@pytest.mark.parametrize("mode", ["bank", "accommodate"])
def test_supervisor_block_state_is_present_only_when_on(mode):
    d = BASE | {
        "reconfigure": mode,
        "faults": [{"type": "bias", "sensor": "x", "onset": 1.0, "magnitude": 0.5}],
    }
    plan = make_plan(
        cached_stub(),
        Scenario.from_dict(d),
        SimOptions(n=1, chunk=1),
        thresholds=np.full(4, 0.3),
        onset_noise=(np.zeros(4), np.ones(4)),
    )
    P = plan.params()
    assert P.supervisor.c.shape == (4,) and P.supervisor.directions.shape == (4, 4)
    batch, _ = realization_inputs(plan, 0, 1)
    real = jax.tree_util.tree_map(lambda a: a[0], batch)
    st = jax.eval_shape(lambda *a: init_state(plan.cfg, *a), plan.D, plan.init, real, P)
    assert st.supervisor.xdr.shape == (plan.cfg.n,)


def test_assemble_does_not_import_the_driver():
    """The import circle assemble <-> driver is cut (not even under TYPE_CHECKING): the plan is a module of its own."""
    import ast
    import importlib

    import lpvjax.sim.assemble as assemble_mod
    import lpvjax.sim.plan as plan_mod

    for mod in (assemble_mod, plan_mod):
        tree = ast.parse(open(mod.__file__).read())
        imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        assert "driver" not in imported and not any(m and m.endswith(".driver") for m in imported), (
            mod.__name__
        )
    assert (
        importlib.import_module("lpvjax.sim.driver").Plan is plan_mod.Plan
    )  # also importable from the driver


def test_a_block_stream_taken_twice_is_refused():
    """A block's random stream must be its own: sharing a core stream or another block's would give two models
    the same random numbers, silently correlated."""
    from types import SimpleNamespace

    from lpvjax.sim import blocks, rng

    mine = SimpleNamespace(NAME="mine", STREAM=max(rng.CORE_STREAMS) + 100)
    blocks.check_streams((mine,))  # a free stream
    with pytest.raises(ValueError, match=r"block twin: random stream \d+ is already block mine's"):
        blocks.check_streams((mine, SimpleNamespace(NAME="twin", STREAM=mine.STREAM)))
    with pytest.raises(ValueError, match="already the core loop's"):
        blocks.check_streams((SimpleNamespace(NAME="noisy", STREAM=rng.NOISE),))
    blocks.check_streams(blocks.BLOCKS)  # the package's blocks
