"""The pure closed-loop step of ONE realization as a composition of blocks, its time scan, and the batched, jitted
entry points.

One realization (equations in ``docs/simulator.md``), sample ``k`` at ``t_k = k dt``, ``k = 0 .. K-1``; each line
is one block of :mod:`lpvjax.sim.blocks`, called in this order by :func:`step`:

1. ``disturbance``: ``d_k`` uniform in ``[-a, a]``, held ``hold`` samples (:mod:`lpvjax.sim.rng`);
2. ``sensors`` (Eq. 33) ``y_k = x_k[sensor_idx] + D_d d_k + noise_k + b_k + D_f f(t_k)`` (white noise, the
   random-walk error ``b_k`` of ``walk``, the faults), less the supervisor's accommodated bias;
3. ``scheduling`` (Eq. 47) ``rho = rho(psi)`` on the measured yaw, or on the ``yaw_observer``'s estimate;
4. ``observer``: the products of the main observer estimate ``x_hat = z + T2 y`` (Eq. 6-7) and the bank
   residuals ``||r^k|| = ||W^k (y^k - C^k (zeta^k + T2^k y^k))||`` (Eq. 34-35); ``detector``: the statistic
   the evaluation scores (:mod:`lpvjax.sim.detectors`); ``supervisor`` (``reconfigure`` on): the estimate the
   controller reads (:mod:`lpvjax.sim.supervisor`);
5. ``controller`` (Eq. 9) ``mu~ = sum_j rho_j K_j [x_hat; eps]``, ``u = to_physical_input(u_eq + mu~, psi_u)``
   (scenario option ``input_rotation``), optionally saturated;
6. observers and integrator: explicit Euler ``z += dt sum_i rho_i (N_i z + G_i mu~ + L_i y)`` (Eq. 6, 34),
   ``eps += dt (w - y_t)`` (Eq. 8), the yaw observer; ``walk`` and ``gust`` advance; ``plant``: one RK4 step of
   Eq. 3 with the realization's parameters (:mod:`lpvjax.sim.plant`), ``u``, ``R d_k`` and the gust held over
   the step;
   With a design whose residuals are ``"imu"`` (:mod:`lpvjax.design.kinematic`), ``kinematic`` replaces the bank's
   residual norms of step 4 by the IMU-driven filters' (``||W_k nu_{-k}||``), and after the plant ``imu`` measures
   the step (delta velocity, specific force, attitude-estimate error) and the filters update and predict;
7. ``evaluation``: the streaming accumulators at ``t_k`` (:mod:`lpvjax.sim.residuals`) and the status (ok /
   diverged / nonfinite); the supervisor's model prediction (Eq. 4) and, accommodating, the observers' restart.

The carry :class:`State` and the parameters :class:`Params` have one field per block, ``()`` for a block the
configuration does not use.  :func:`step` is written for one realization; :func:`run_batch` scans it over the
horizon, vmapped over the realizations (only the random numbers are drawn for the whole batch at once, with
the realizations as their minor axis); ``jit`` is applied only by :data:`batch` and :data:`batch_traces`, the only
jitted functions of the package.  Shapes and branches are static (:class:`~lpvjax.sim.prepare.StepConfig`); thresholds,
fault parameters, initial states, keys, noise levels and the detector are traced, so sweeps over them never
recompile.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from .blocks import (
    controller,
    detector,
    disturbance,
    evaluation,
    gust,
    imu,
    kinematic,
    observer,
    plant,
    scheduling,
    sensors,
    supervisor,
    walk,
    wind,
    yaw_observer,
)
from .blocks.evaluation import DIVERGE_POSITION, STATUS
from .blocks.observer import Init
from .faults import FaultParams
from .prepare import SimDesign, StepConfig
from .residuals import alarm_times

__all__ = [
    "STATUS",
    "DIVERGE_POSITION",
    "RNG_BLOCK",
    "SCAN_UNROLL",
    "State",
    "RealInputs",
    "Params",
    "Init",
    "StepInputs",
    "step",
    "init_state",
    "run_batch",
    "batch",
    "batch_traces",
]

#: Samples per block of random numbers drawn ahead of the inner time scan (see :func:`run_batch`).
RNG_BLOCK = 100
#: ``unroll`` of the inner time scan (2: ~10 % faster, bit-identical; measured in docs/simulator.md).
SCAN_UNROLL = 2


class State(NamedTuple):
    """Carry of one realization: one field per block (``()`` for a block the configuration does not use)."""

    plant: plant.State
    sensors: sensors.State | tuple
    walk: walk.State | tuple
    gust: gust.State | tuple
    observer: observer.State
    yaw: yaw_observer.State | tuple
    controller: controller.State
    detector: detector.State
    supervisor: supervisor.State | tuple
    evaluation: evaluation.State
    wind: wind.State | tuple = ()
    imu: imu.State | tuple = ()
    kinematic: kinematic.State | tuple = ()


class RealInputs(NamedTuple):
    """Per-realization constants (batched over realizations)."""

    key_d: Any  # (2,) uint32, disturbance stream
    key_n: Any  # (2,) uint32, noise stream
    faults: FaultParams
    k_split: Any  # () int32: first sample of the "post" window (earliest onset or split time)
    x0: Any  # (12,)
    plant: Any = None  # (8,) the realization's plant parameters (lpvjax.sim.uncertainty.PLANT_FIELDS)
    key_w: Any = None  # (2,) uint32, random-walk sensor error stream
    key_g: Any = None  # (2,) uint32, gust stream
    key_t: Any = None  # (2,) uint32, turbulence stream (lpvjax.sim.rng.TURBULENCE)
    wind: Any = None  # lpvjax.sim.dryden.DrydenParams of the realization's wind (traced)
    rotor: Any = None  # lpvjax.sim.aero.DragCoefficients of the realization (traced)
    key_i: Any = None  # (2,) uint32, IMU stream (lpvjax.sim.rng.IMU)
    key_a: Any = None  # (2,) uint32, attitude-estimate error stream (lpvjax.sim.rng.TILT)


class Params(NamedTuple):
    """Traced parameters shared by every realization of a run, one field per block (``()``: none)."""

    disturbance: disturbance.Params
    sensors: sensors.Params
    walk: walk.Params | tuple
    gust: gust.Params | tuple
    detector: detector.Params
    supervisor: supervisor.Params | tuple
    evaluation: evaluation.Params
    plant: Any = ()  # lpvjax.sim.events.EventParams (thrust decay, mass step), () without events
    imu: imu.Params | tuple = ()


class StepInputs(NamedTuple):
    k: Any  # () int32 sample index
    w: Any  # (t,) reference at t_k
    real: RealInputs
    params: Params
    u01: Any = None  # () disturbance uniform of sample k (None: drawn in the step)
    nz: Any = None  # (p,) standard normal sensor noise of sample k (None: drawn in the step)
    nw: Any = None  # (p,) standard normal of the random walk's increment at sample k
    ng: Any = None  # (3,) standard normal of the gust at sample k
    nt: Any = None  # (5,) standard normals of the turbulence at sample k
    ni: Any = None  # ((12,), (3,)) standard normals of the IMU and the attitude error at sample k


def step(cfg: StepConfig, D: SimDesign, st: State, inp: StepInputs) -> tuple[State, dict[str, Any]]:
    """Advance one realization by one sample: the blocks in order (pure; equations in the module docstring).

    Returns the carry at sample ``k + 1`` (accumulators include sample ``k``) and the per-sample signals (kept
    only by :data:`batch_traces`).
    """
    P, real, k, x = inp.params, inp.real, inp.k, st.plant.x
    t = k.astype(x.dtype) * cfg.dt
    active = k >= P.evaluation.k_start  # evaluated, detector and supervisor armed
    dist = disturbance.sample(cfg, P.disturbance, real, k, inp.u01, x.dtype)
    y, f, sens = sensors.update(
        cfg, D, st.sensors, P.sensors, x, k, t, real, dist, inp.nz, walk.error(st.walk)
    )  # Eq. 33
    y_raw = y
    pred = kinematic.predicted(cfg, D, st.kinematic) if cfg.reconfigure == "replace" else None
    y = supervisor.correct(cfg, st.supervisor, y, pred)  # accommodated bias, replaced sensors
    psi_m = y[cfg.psi_sensor]
    psi_y = yaw_observer.estimate(cfg, st.yaw, psi_m)  # psi_hat, or psi_m without the yaw observer
    rho = scheduling.weights(cfg, D, psi_y)  # Eq. 47
    pr = observer.products(cfg, D, st.observer, st.controller.eps, y, x)  # Eq. 9, 34-35, 6-7
    if cfg.residuals == "imu":  # the IMU-driven residuals replace Eq. 35's
        # replacement: the residuals (and the decision) read the sensors, the loop their replacements
        r_kin, nu = kinematic.residuals(cfg, D, st.kinematic, y_raw if cfg.reconfigure == "replace" else y)
        pr = pr._replace(r=r_kin)
    stat, det = detector.update(st.detector, P.detector, pr.r, pr.innov, active, cfg.detectors)
    sup, fb = supervisor.update(
        cfg,
        D,
        st.supervisor,
        P.supervisor,
        st.observer,
        y,
        pr.r,
        st.evaluation.acc.rbuf,
        k,
        t,
        active,
        P.evaluation.k_early,
    )
    psi_u = controller.rotation_yaw(cfg, D, st.observer, y, psi_m, psi_y, x, fb)
    u, mu = controller.command(cfg, D, st.controller, pr.mu_vertices, rho, fb, psi_u)  # Eq. 9
    obs = observer.update(cfg, D, st.observer, mu, y, rho)  # Eq. 6, 34
    ctl = controller.update(cfg, D, st.controller, st.observer, y, inp.w, fb)  # Eq. 8
    yaw = yaw_observer.update(
        cfg, D, st.yaw, psi_m, u[3], supervisor.reads_sensor(cfg, sup, fb, cfg.psi_sensor)
    )  # gated
    wlk = walk.update(cfg, st.walk, P.walk, inp.nw)  # b_{k+1}
    gst = gust.update(cfg, st.gust, P.gust, k, inp.ng)  # a_k
    wnd = wind.update(cfg, st.wind, real, k, inp.nt)  # w_k (docs/disturbances.md)
    plt = plant.update(
        cfg,
        st.plant,
        u,
        plant.at_sample(cfg, real.plant, P.plant, k, t),
        dist,
        gust.acceleration(gst),
        wind=wind.velocity(wnd),
        rotor=real.rotor,
    )  # Eq. 3, RK4
    imu_st, kin = st.imu, st.kinematic
    if cfg.residuals == "imu":  # IMU over the step, then the filters
        imu_st, u_m, dR = imu.measure(cfg, st.imu, P.imu, x, plt.x, inp.ni)
        kin = kinematic.update(cfg, D, st.kinematic, nu, k, u_m, dR, supervisor.holds(cfg, sup, fb))
    ev = evaluation.record(
        cfg, st.evaluation, P.evaluation, k, t, real.k_split, x, inp.w, stat, pr.r, pr.innov
    )
    sup, obs = supervisor.predict(cfg, D, sup, fb, mu, rho, y, obs)  # Eq. 4 prediction, observer restart
    ev = evaluation.check(ev, plt.x, obs.s, ctl.eps)
    new = State(
        plant=plt,
        sensors=sens,
        walk=wlk,
        gust=gst,
        observer=obs,
        yaw=yaw,
        controller=ctl,
        detector=det,
        supervisor=sup,
        evaluation=ev,
        wind=wnd,
        imu=imu_st,
        kinematic=kin,
    )
    out = {
        "x": x,
        "y": y,
        "u": u,
        "r": pr.r,
        "d": dist.d,
        "f": f,
        "rho": rho,
        "psi_s": psi_y,
        "s": st.observer.s,
        "mu": mu,
        "stat": stat,
        "gust": gust.value(gst, x.dtype),
        "wind": wind.value(wnd, x.dtype),
    }
    if fb is not None:
        out["mode"] = sup.mode
    if cfg.residuals == "imu":
        out["nu"] = nu  # the kinematic filters' innovations
        out["u_m"], out["dR"] = u_m, dR  # the IMU input and attitude change
    return new, out


def init_state(cfg: StepConfig, D: SimDesign, init: Init, real: RealInputs, P: Params) -> State:
    """Initial carry: every block's ``init`` (the observers and the integrator start from ``y(0)``)."""
    dtp, x0 = real.x0.dtype, real.x0
    sens, y0 = sensors.init(cfg, D, P.sensors, P.disturbance, x0, real)
    obs = observer.init(cfg, D, init, y0)
    return State(
        plant=plant.init(x0),
        sensors=sens,
        walk=walk.init(cfg, dtp),
        gust=gust.init(cfg, dtp),
        observer=obs,
        yaw=yaw_observer.init(cfg, y0),
        controller=controller.init(cfg, D, init, x0, y0, obs),
        detector=detector.init(cfg, dtp),
        supervisor=supervisor.init(cfg, obs.s[: cfg.n] + init.T2 @ y0, dtp),  # x_dr(0) = x_hat(0)
        evaluation=evaluation.init(cfg, dtp),
        wind=wind.init(cfg, dtp),
        imu=imu.init(cfg, P.imu, real, x0),
        kinematic=kinematic.init(cfg, D, init.xhat0, y0),
    )


def run_batch(
    cfg: StepConfig, D: SimDesign, init: Init, real: RealInputs, params: Params, ks, ws, keep: bool
):
    """Scan :func:`step` over the horizon for a batch of realizations (``real`` batched on its leading axis).

    The time axis is cut into blocks of :data:`RNG_BLOCK` samples (outer scan); each block first draws the
    random numbers of every block of the loop (disturbance uniforms, noise, random walk, gust, wind, IMU) for all
    its samples and realizations at once, with the realizations as the minor axis (:mod:`lpvjax.sim.threefry`:
    the same values as a draw inside the step, so results are independent of the block and chunk sizes), then
    scans the steps (inner scan), each :func:`step` of one realization vmapped over the batch.  This is
    ``vmap(scan(step))`` with the scan and the vmap exchanged (what ``vmap`` of a scan compiles to), except
    for the draws: drawn per realization, their minor axis would be the 3-12 numbers of a sample, on which
    XLA:CPU ran the hash and ``erf_inv`` several times slower (docs/simulator.md).

    Returns the final carries (batched) and, with ``keep``, the per-sample signals ``(N, K, ...)``.
    """
    st = jax.vmap(lambda r: init_state(cfg, D, init, r, params))(real)

    def one(carry, r, k, w, d):
        u01, nz, nw, ng, nt, ni = d
        return step(
            cfg,
            D,
            carry,
            StepInputs(k=k, w=w, real=r, params=params, u01=u01, nz=nz, nw=nw, ng=ng, nt=nt, ni=ni),
        )

    step_all = jax.vmap(one, in_axes=(0, 0, None, None, -1))  # the draws' realizations are their last axis

    def body(carry, xs):
        k, w, d = xs
        new, out = step_all(carry, real, k, w, d)
        return new, (out if keep else None)

    def block(carry, xs):
        kb, wb = xs
        draws = (
            disturbance.draw(cfg, real, kb),
            sensors.draw(cfg, real, kb),
            walk.draw(cfg, real, kb),
            gust.draw(cfg, real, kb),
            wind.draw(cfg, real, kb),
            imu.draw(cfg, real, kb),
        )
        return jax.lax.scan(body, carry, (kb, wb, draws), unroll=SCAN_UNROLL)

    K = ks.shape[0]
    B = min(RNG_BLOCK, K)
    st, out = _scan_blocks(block, st, ks, ws, K, B, keep)
    st = jax.vmap(
        lambda s: s._replace(
            evaluation=s.evaluation._replace(
                acc=s.evaluation.acc._replace(
                    alarms=alarm_times(s.evaluation.acc.alarms, cfg.dt, s.plant.x.dtype)
                )
            )
        )
    )(st)
    if keep:
        out = jax.tree_util.tree_map(lambda a: jnp.swapaxes(a, 0, 1), out)  # (K, N, ...) -> (N, K, ...)
    return st, out


def _scan_blocks(block, st, ks, ws, K, B, keep):
    """The outer scan over blocks of ``B`` samples (and the remainder), of :func:`run_batch`."""
    nb, rem = divmod(K, B)
    split = lambda a, lo, n: a[lo : lo + n * B].reshape((n, B) + a.shape[1:])  # noqa: E731
    st, out = jax.lax.scan(block, st, (split(ks, 0, nb), split(ws, 0, nb)))
    if keep:
        out = jax.tree_util.tree_map(lambda a: a.reshape((nb * B,) + a.shape[2:]), out)
    if rem:
        st, out2 = block(st, (ks[nb * B :], ws[nb * B :]))
        if keep:
            out = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), out, out2)
    return st, out


def _batch(cfg: StepConfig, D, init, real, params, ks, ws) -> State:
    return run_batch(cfg, D, init, real, params, ks, ws, False)[0]


def _batch_traces(cfg: StepConfig, D, init, real, params, ks, ws):
    return run_batch(cfg, D, init, real, params, ks, ws, True)


#: Final carries of a batch of realizations (vmapped over ``real``), jitted once per static config and shape.
batch = jax.jit(_batch, static_argnums=0)
#: Final carries and full time series (for plots), jitted likewise.
batch_traces = jax.jit(_batch_traces, static_argnums=0)
