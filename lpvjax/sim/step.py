"""The pure closed-loop step of ONE realization, its time scan, and the batched, jitted entry points.

One realization (equations in ``docs/simulator.md``), sample ``k`` at ``t_k = k dt``, ``k = 0 .. K-1``:

1. disturbance ``d_k`` uniform in ``[-a, a]``, held ``hold`` samples (:mod:`lpvjax.sim.rng`);
2. sensors (Eq. 33) ``y_k = x_k[sensor_idx] + D_d d_k + noise_k + b_k + D_f f(t_k)`` (white noise per sensor and
   the random-walk error ``b_k`` of :mod:`lpvjax.sim.uncertainty`);
3. scheduling (Eq. 47) ``rho = rho(psi_m)`` on the measured yaw;
4. main observer estimate ``x_hat = z + T2 y`` (Eq. 6-7), bank residuals
   ``||r^k|| = ||W^k (y^k - C^k (zeta^k + T2^k y^k))||`` (Eq. 34-35);
5. controller (Eq. 9) ``mu~ = sum_j rho_j K_j [x_hat; eps]``,
   ``u = to_physical_input(u_eq + mu~, psi_u)`` with ``psi_u`` the measured yaw, the main observer's
   ``psi_hat = x_hat[3]``, the yaw-channel observer's estimate or the true yaw (scenario option
   ``input_rotation``, paper-notes §23-24), optionally saturated; with ``reconfigure = "bank"`` the
   on-line supervisor (:mod:`lpvjax.sim.supervisor`) chooses the estimate the controller reads;
6. plant: one RK4 step of Eq. 3 with the realization's parameters (:mod:`lpvjax.sim.plant`), ``u``, ``R d_k`` and
   the gust acceleration held over the step;
   observers and integrator: explicit Euler
   ``z += dt sum_i rho_i (N_i z + G_i mu~ + L_i y)`` (Eq. 6, 34), ``eps += dt (w - y_t)`` (Eq. 8);
7. streaming evaluation at ``t_k`` (:mod:`lpvjax.sim.residuals`) of the detector's statistic
   (:mod:`lpvjax.sim.detectors`: the residual norms, or a baseline) and the status (ok / diverged / nonfinite).

:func:`step` is written for one realization; :func:`run_one` scans it over the horizon; ``vmap`` and
``jit`` are applied only by :data:`batch` and :data:`batch_traces`, the only jitted functions of the
package.  Shapes and branches are static (:class:`~lpvjax.sim.prepare.StepConfig`); thresholds, fault
parameters, initial states, keys and the noise level are traced, so sweeps over them never recompile.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from ..design.lpv import scheduling, to_design_input, to_design_state, to_physical_input
from .detectors import statistic
from .faults import FaultParams, apply_faults
from .plant import plant_step
from .prepare import SimDesign, StepConfig
from .residuals import (Accumulators, alarm_times, init_accumulators, persistent_values, residual_norms,
                        update_accumulators)
from .rng import draw_noise, draw_uniform
from .supervisor import Supervisor, feedback_estimate, init_supervisor, nominal_loop, predict, supervise

__all__ = ["STATUS", "DIVERGE_POSITION", "RNG_BLOCK", "SCAN_UNROLL", "State", "RealInputs", "Shared", "Init",
           "StepInputs", "measure", "step", "init_state", "run_one", "batch", "batch_traces"]

STATUS = ("ok", "diverged", "nonfinite")
#: A realization is "diverged" when a position exceeds this (m) or a tilt angle reaches pi/2.
DIVERGE_POSITION = 1e3
#: Samples per block of random numbers drawn ahead of the inner time scan (see :func:`run_one`).
RNG_BLOCK = 100
#: ``unroll`` of the inner time scan (2: ~10 % faster, bit-identical; measured in docs/simulator.md).
SCAN_UNROLL = 2


class State(NamedTuple):
    """Carry of one realization."""

    x: Any             # (12,) physical plant state (Eq. 1)
    s: Any             # (n_obs,) observer states [z; zeta^0; ...; zeta^{p-1}]
    eps: Any           # (t,) integrator of Eq. 8
    stuck: Any         # (F,) value held by stuck-at faults
    acc: Accumulators  # streaming evaluation (peaks, alarms, tracking)
    status: Any        # () int32: 0 ok, 1 diverged, 2 nonfinite
    yaw: Any           # (2,) yaw-channel observer [psi_hat, r_hat] (carried unchanged unless it is used)
    sup: Supervisor | None = None   # on-line supervisor (reconfigure = "bank" only)
    walk: Any = None    # (p,) random-walk sensor error b_k (lpvjax.sim.uncertainty)
    gust: Any = None    # (3,) gust acceleration of the previous sample a_{k-1}
    cus: Any = None     # (p,) CUSUM state (detector "cusum")


class RealInputs(NamedTuple):
    """Per-realization constants (batched over realizations)."""

    key_d: Any          # (2,) uint32, disturbance stream
    key_n: Any          # (2,) uint32, noise stream
    faults: FaultParams
    k_split: Any        # () int32: first sample of the "post" window (earliest onset or split time)
    x0: Any             # (12,)
    plant: Any = None   # (8,) the realization's plant parameters (lpvjax.sim.uncertainty.PLANT_FIELDS)
    key_w: Any = None   # (2,) uint32, random-walk sensor error stream
    key_g: Any = None   # (2,) uint32, gust stream


class Shared(NamedTuple):
    """Traced arrays shared by every realization of a run."""

    thresholds: Any     # (p, J) threshold grid
    k_start: Any        # () int32 first evaluated sample
    noise_std: Any      # (p,) white sensor noise standard deviations
    amplitude: Any      # () disturbance amplitude a (d uniform in [-a, a])
    k_early: Any        # () int32 samples of the early window after the split
    d_sensors: Any      # () 1 or 0: d enters the sensors (D_d d)
    d_dynamics: Any     # () 1 or 0: d enters the dynamics (R d)
    sup_c: Any = None   # (p,) supervisor's operating thresholds (inf: disarmed)
    sup_dir: Any = None  # (p, p) fault directions V (lpvjax.design.directions)
    sup_mu: Any = None  # (p,) fault-free onset mean (normalizes the on-line directional choice)
    sup_sd: Any = None  # (p,) fault-free onset standard deviation
    walk_std: Any = None  # (p,) random-walk sensor error per sqrt(s)
    gust_phi: Any = None  # () exp(-dt / tau) of the gust
    gust_q: Any = None    # (3,) gust innovation std, sigma sqrt(1 - phi^2)
    gust_s0: Any = None   # (3,) stationary gust std (a_0)
    det_mu: Any = None    # (p,) detector calibration: fault-free mean of the residual norms (cusum)
    det_scale: Any = None  # (p,) 1 / fault-free std (cusum) or 1 / innovation RMS (innovation)
    det_drift: Any = None  # () CUSUM drift
    det_code: Any = None   # () int32 detector (index in lpvjax.sim.detectors.DETECTORS; traced)


class Init(NamedTuple):
    """Initial observer states ``s(0) = s_const - s_from_y @ y(0)`` (docs/interfaces.md)."""

    s_const: Any        # (n_obs,)
    s_from_y: Any       # (n_obs, p)
    T2: Any             # (n, p) main observer's T2 (bumpless integrator start)
    Smap: Any           # (n_obs, n) xi_hat0 -> s_const (estimate_init "measured")
    xhat0: Any          # (12,) physical initial estimate (its measured components replaced by y(0) if asked)


class StepInputs(NamedTuple):
    k: Any              # () int32 sample index
    w: Any              # (t,) reference at t_k
    real: RealInputs
    shared: Shared
    u01: Any = None     # () float32 disturbance uniform of sample k (None: drawn in the step)
    nz: Any = None      # (p,) float32 standard normal noise of sample k (None: drawn in the step)
    nw: Any = None      # (p,) float32 standard normal of the random walk's increment at sample k
    ng: Any = None      # (3,) float32 standard normal of the gust at sample k


def measure(cfg: StepConfig, D: SimDesign, x, k, t, real: RealInputs, stuck, shared: Shared, u01=None, nz=None,
            walk=None):
    """Sensors of Eq. 33 at sample ``k``: returns ``(y, d, f_slots, stuck)``.

    ``u01`` / ``nz``: the sample's random numbers when drawn ahead (:func:`~lpvjax.sim.rng.draw_uniform`,
    :func:`~lpvjax.sim.rng.draw_noise`); ``walk``: the random-walk sensor error ``b_k`` (added when given).
    """
    dt = x.dtype
    if u01 is None:
        u01 = draw_uniform(real.key_d, k, cfg.hold)
    d = (shared.amplitude.astype(dt) * (2.0 * u01.astype(dt) - 1.0)).astype(dt)
    y = x[jnp.asarray(cfg.sensor_idx)] + D.Dd * (shared.d_sensors.astype(dt) * d)   # Eq. 33
    if cfg.noise:
        if nz is None:
            nz = draw_noise(real.key_n, k, cfg.p)
        y = y + shared.noise_std.astype(dt) * nz.astype(dt)
    if walk is not None:
        y = y + walk
    if cfg.n_faults:
        y, f, stuck = apply_faults(real.faults, k, t, y, stuck)               # D_f f (Eq. 33)
    else:
        f = jnp.zeros((0,), dt)
    return y, d, f, stuck


def step(cfg: StepConfig, D: SimDesign, state: State, inp: StepInputs) -> tuple[State, dict[str, Any]]:
    """Advance one realization by one sample (pure; see the module docstring for the equations).

    Parameters
    ----------
    cfg : StepConfig
        Static configuration.
    D : SimDesign
        Prepared design matrices.
    state : State
        Carry at sample ``k``.
    inp : StepInputs
        Sample index, reference, per-realization constants and shared arrays.

    Returns
    -------
    state : State
        Carry at sample ``k + 1`` (accumulators include sample ``k``).
    out : dict
        Per-sample signals (kept only by :data:`batch_traces`).
    """
    x, s, eps = state.x, state.s, state.eps
    dtp = x.dtype
    shared = inp.shared
    k = inp.k
    t = k.astype(dtp) * cfg.dt
    y, d, f, stuck = measure(cfg, D, x, k, t, inp.real, state.stuck, shared, inp.u01, inp.nz,
                             state.walk if cfg.walk else None)
    if cfg.reconfigure != "off":
        y = y - state.sup.corr                    # accommodation: the isolated sensor's estimated bias
    psi_m = y[cfg.psi_sensor]
    psi_y = state.yaw[0]                                                      # yaw observer (paper-notes §24)
    # scheduled on the measured yaw (paper-notes §4), or on the yaw observer's estimate when it is in use
    psi_s = psi_y if cfg.input_rotation == "yaw_observer" else psi_m
    rho = scheduling(psi_s, D.psi_vertices, cfg.sigma)                       # Eq. 47 (traces keep the design's h)
    h, m, p = cfg.h, cfg.m, cfg.p
    # collapsed vertices (prepare_design): nothing to blend; the weights above then only feed the traces
    blend = (lambda o: o[0]) if h == 1 else (lambda o: jnp.sum(rho[:, None] * o, axis=0))
    if cfg.state_feedback == "true":
        v1 = jnp.concatenate([s, eps, y, to_design_state(x, cfg.coordinates)])
    else:
        v1 = jnp.concatenate([s, eps, y])
    o1 = v1 @ D.M1
    mu = blend(o1[:h * m].reshape(h, m))                                      # Eq. 9, blended after the product
    rvec = o1[h * m:].reshape(p, p - 1)                                       # Eq. 34
    r = residual_norms(rvec)                                                  # Eq. 35
    y_err = jnp.concatenate([s, y]) @ D.Mi                                    # y - C x_hat (Eq. 6-7)
    stat, cus = statistic(shared.det_code, r, y_err, state.cus, k >= shared.k_start, shared.det_mu,
                          shared.det_scale, shared.det_drift)                 # lpvjax.sim.detectors
    sup = state.sup
    if cfg.reconfigure != "off":   # on-line supervisor (lpvjax.sim.supervisor): hold, isolate, reconfigure
        n = cfg.n
        xhat = s[:n] + y @ D.T2t
        # every member's full-state estimate: needed only to switch to one (bank), not to accommodate
        xbank = (jnp.concatenate([s, y]) @ D.Mb).reshape(p, n) if cfg.reconfigure == "bank" else None
        _, pr = persistent_values(state.acc.rbuf, r, k)
        sup, decided = supervise(sup, pr, r, k, t, k >= shared.k_start, shared.sup_c, shared.k_early,
                                 shared.sup_dir, shared.sup_mu, shared.sup_sd,
                                 y - sup.xdr[jnp.asarray(cfg.sensor_idx)], cfg.reconfigure == "accommodate")
        nominal = nominal_loop(sup, decided)
        xfb = feedback_estimate(sup, xhat, xbank, D.Pv, nominal)
        wts = rho if h > 1 else jnp.ones((1,), rho.dtype)                     # collapsed: one vertex
        Kb = jnp.sum(wts[:, None, None] * D.K, axis=0)                       # Eq. 9 on x_fb
        mu = jnp.where(nominal, mu, Kb @ jnp.concatenate([xfb, eps]))
    if cfg.input_rotation == "estimated":        # yaw of the input rotation (static choice)
        psi_u = s[3] + D.T2psi @ y
    elif cfg.input_rotation == "yaw_observer":
        psi_u = psi_y
    elif cfg.input_rotation == "true":           # idealized bound, attribution only
        psi_u = x[3]
    else:
        psi_u = psi_m
    if cfg.reconfigure != "off" and cfg.input_rotation in ("measured", "estimated"):
        psi_u = jnp.where(nominal, psi_u, xfb[3])   # the yaw sensor is not trusted after an alarm
    u = to_physical_input(D.u_eq + mu, psi_u, cfg.coordinates, cfg.params)
    if cfg.saturation is not None:
        lo, hi = (jnp.asarray(b, dtp) for b in cfg.saturation)
        u = jnp.clip(u, lo, hi)
        mu = to_design_input(u, psi_u, cfg.coordinates, cfg.params) - D.u_eq
    v2 = jnp.concatenate([s, mu, y])
    if cfg.layout == "fused":
        o2 = (v2 @ D.M2).reshape(h, cfg.n_obs)
        sdot = blend(o2)                                                      # Eq. 6, 34
    else:
        parts, off = [], 0
        for B, dim in zip(D.M2, (cfg.n,) + cfg.bank_dims):
            vk = jnp.concatenate([s[off:off + dim], mu, y])
            parts.append(blend((vk @ B).reshape(h, dim)))
            off += dim
        sdot = jnp.concatenate(parts)
    y_t = jnp.concatenate([s, y]) @ D.Mt
    if cfg.reconfigure != "off":
        y_t = jnp.where(nominal, y_t, xfb[jnp.asarray(cfg.tracked_idx)])
    extra = jnp.asarray(cfg.r_phys, dtp) * (shared.d_dynamics.astype(dtp) * d)  # R d (R = e1)
    gust = state.gust
    if cfg.gust:   # Gauss-Markov gust acceleration a_k on du/dt, dv/dt, dw/dt (lpvjax.sim.uncertainty)
        ng = inp.ng.astype(dtp)
        gust = jnp.where(k == 0, shared.gust_s0 * ng, shared.gust_phi * state.gust + shared.gust_q * ng)
        extra = extra + jnp.concatenate([jnp.zeros(6, dtp), gust, jnp.zeros(3, dtp)])
    x_new = plant_step(x, u, cfg.dt, inp.real.plant, cfg.params.g, extra)     # Eq. 3 (the realization's plant), RK4
    walk = state.walk
    if cfg.walk:   # b_{k+1} = b_k + sigma_w sqrt(dt) n_k
        walk = walk + shared.walk_std * (math.sqrt(cfg.dt) * inp.nw.astype(dtp))
    s_new = s + cfg.dt * sdot
    eps_new = eps + cfg.dt * (inp.w - y_t)                                    # Eq. 8
    if cfg.input_rotation == "yaw_observer":   # xi' = A xi + B u4 + L (psi_m - psi_hat), explicit Euler
        innov = psi_m - psi_y
        if cfg.reconfigure != "off":   # the yaw sensor is not read while alarmed, nor after it is isolated
            innov = jnp.where(nominal | ((sup.mode == 2) & (sup.iso != cfg.psi_sensor)), innov, 0.0)
        yaw_new = state.yaw + cfg.dt * (D.yaw_A @ state.yaw + D.yaw_B * u[3] + D.yaw_L * innov)
    else:
        yaw_new = state.yaw

    # ---- streaming evaluation at t_k (lpvjax.sim.residuals)
    in_pre = (k >= shared.k_start) & (k < inp.real.k_split)
    in_post = k >= jnp.maximum(inp.real.k_split, shared.k_start)
    e = x[jnp.asarray(cfg.tracked_idx)] - inp.w
    in_early = in_post & (k < inp.real.k_split + shared.k_early)
    tilt = jnp.maximum(jnp.abs(x[4]), jnp.abs(x[5]))
    acc = update_accumulators(state.acc, stat, e, k, t, in_pre, in_post, shared.thresholds, cfg.dt, in_early, tilt,
                              moments=(r, y_err))
    if cfg.reconfigure != "off":
        sup = predict(sup, xhat, xfb, mu, wts, D.Mdr, cfg.dt, h, n, nominal)
        if cfg.reconfigure == "accommodate":   # restart the observers from the prediction, corrected sensors
            s_new = jnp.where(decided, D.Smap @ sup.xdr - D.Sy @ (y - sup.corr), s_new)
    finite = jnp.all(jnp.isfinite(x_new)) & jnp.all(jnp.isfinite(s_new)) & jnp.all(jnp.isfinite(eps_new))
    diverged = (jnp.max(jnp.abs(x_new[:3])) > DIVERGE_POSITION) | (jnp.max(jnp.abs(x_new[4:6])) >= 0.5 * math.pi)
    code = jnp.where(~finite, 2, jnp.where(diverged, 1, 0)).astype(jnp.int32)
    status = jnp.where(state.status == 0, code, state.status)
    new = State(x=x_new, s=s_new, eps=eps_new, stuck=stuck, acc=acc, status=status, yaw=yaw_new, sup=sup,
                walk=walk, gust=gust, cus=cus)
    out = {"x": x, "y": y, "u": u, "r": r, "d": d, "f": f, "rho": rho, "psi_s": psi_s, "s": s, "mu": mu,
           "stat": stat, "gust": gust}
    if cfg.reconfigure != "off":
        out["mode"] = sup.mode
    return new, out


def init_state(cfg: StepConfig, D: SimDesign, init: Init, real: RealInputs, shared: Shared) -> State:
    """Initial carry: ``z(0) = xi_hat0 - T2 y(0)``, ``zeta^k(0) = Q_k^T xi_hat0 - T2^k y^k(0)`` (interfaces.md)."""
    dtp = real.x0.dtype
    x0 = real.x0
    k0 = jnp.asarray(0, jnp.int32)
    # stuck-at slots start at their sensor's fault-free value y(0)
    y_clean, _, _, _ = measure(dataclasses.replace(cfg, n_faults=0), D, x0, k0, jnp.asarray(0.0, dtp), real,
                               None, shared)
    if cfg.n_faults:
        onehot = (real.faults.sensor[:, None] == jnp.arange(cfg.p)[None, :]).astype(dtp)
        stuck = onehot @ y_clean
        y0, _, _, stuck = measure(cfg, D, x0, k0, jnp.asarray(0.0, dtp), real, stuck, shared)
    else:
        stuck = jnp.zeros((0,), dtp)
        y0 = y_clean
    if cfg.estimate_init == "measured":
        # a real start: the measured components of x_hat(0) from y(0) (paper-notes §21)
        xh0 = init.xhat0.at[jnp.asarray(cfg.sensor_idx)].set(y0)
        s0 = init.Smap @ to_design_state(xh0, cfg.coordinates) - init.s_from_y @ y0
    else:
        s0 = init.s_const - init.s_from_y @ y0
    eps0 = jnp.zeros((cfg.t,), dtp)
    if cfg.integrator_init == "bumpless":
        # eps(0) = -Kbar2^-1 Kbar1 x_fb(0), Kbar = sum_j rho_j(psi_m(0)) K_j: mu~(0) = 0 (docs/interfaces.md)
        if cfg.h == 1:   # collapsed vertices
            Kb = D.K[0]
        else:
            rho0 = scheduling(y0[cfg.psi_sensor], D.psi_vertices, cfg.sigma)
            Kb = jnp.sum(rho0[:, None, None] * D.K, axis=0)
        x_fb = to_design_state(x0, cfg.coordinates) if cfg.state_feedback == "true" else s0[:cfg.n] + init.T2 @ y0
        eps0 = -jnp.linalg.solve(Kb[:, cfg.n:], Kb[:, :cfg.n] @ x_fb)
    acc = init_accumulators(cfg.persistence, cfg.p, cfg.J, cfg.t, dtp)
    yaw0 = jnp.stack([y0[cfg.psi_sensor], jnp.zeros((), dtp)])   # psi_hat(0) = psi_m(0), r_hat(0) = 0
    sup = None
    if cfg.reconfigure != "off":
        sup = init_supervisor(cfg.p, cfg.n, cfg.n_steps, s0[:cfg.n] + init.T2 @ y0, dtp)
    return State(x=x0, s=s0, eps=eps0, stuck=stuck, acc=acc, status=jnp.asarray(0, jnp.int32), yaw=yaw0, sup=sup,
                 walk=jnp.zeros((cfg.p,), dtp), gust=jnp.zeros((3,), dtp), cus=jnp.zeros((cfg.p,), dtp))


def run_one(cfg: StepConfig, D: SimDesign, init: Init, real: RealInputs, shared: Shared, ks, ws, keep: bool):
    """Scan :func:`step` over the horizon for one realization.

    The time axis is cut into blocks of :data:`RNG_BLOCK` samples (outer scan); each block first draws its
    disturbance uniforms (and noise) for all its samples at once -- the same keys and values as a draw
    inside the step, so results are bit-identical and independent of the block and chunk sizes -- then
    scans the steps (inner scan).  One vectorized threefry per block replaces two small threefry loops
    per step.
    """
    st = init_state(cfg, D, init, real, shared)

    def body(carry, xs):
        k, w, u01, nz, nw, ng = xs
        new, out = step(cfg, D, carry, StepInputs(k=k, w=w, real=real, shared=shared, u01=u01, nz=nz, nw=nw, ng=ng))
        return new, (out if keep else None)

    def block(carry, xs):
        kb, wb = xs
        u01 = jax.vmap(lambda k: draw_uniform(real.key_d, k, cfg.hold))(kb)
        nz = jax.vmap(lambda k: draw_noise(real.key_n, k, cfg.p))(kb) if cfg.noise else None
        nw = jax.vmap(lambda k: draw_noise(real.key_w, k, cfg.p))(kb) if cfg.walk else None
        ng = jax.vmap(lambda k: draw_noise(real.key_g, k, 3))(kb) if cfg.gust else None
        return jax.lax.scan(body, carry, (kb, wb, u01, nz, nw, ng), unroll=SCAN_UNROLL)

    K = ks.shape[0]
    B = min(RNG_BLOCK, K)
    st, out = _scan_blocks(block, st, ks, ws, K, B, keep)
    acc = st.acc._replace(alarms=alarm_times(st.acc.alarms, cfg.dt, st.x.dtype))
    return st._replace(acc=acc), out


def _scan_blocks(block, st, ks, ws, K, B, keep):
    """The outer scan over blocks of ``B`` samples (and the remainder), of :func:`run_one`."""
    nb, rem = divmod(K, B)
    split = lambda a, lo, n: a[lo:lo + n * B].reshape((n, B) + a.shape[1:])  # noqa: E731
    st, out = jax.lax.scan(block, st, (split(ks, 0, nb), split(ws, 0, nb)))
    if keep:
        out = jax.tree_util.tree_map(lambda a: a.reshape((nb * B,) + a.shape[2:]), out)
    if rem:
        st, out2 = block(st, (ks[nb * B:], ws[nb * B:]))
        if keep:
            out = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), out, out2)
    return st, out


def _batch(cfg: StepConfig, D, init, real, shared, ks, ws) -> State:
    return jax.vmap(lambda r: run_one(cfg, D, init, r, shared, ks, ws, False)[0])(real)


def _batch_traces(cfg: StepConfig, D, init, real, shared, ks, ws):
    return jax.vmap(lambda r: run_one(cfg, D, init, r, shared, ks, ws, True))(real)


#: Final carries of a batch of realizations (vmapped over ``real``), jitted once per static config and shape.
batch = jax.jit(_batch, static_argnums=0)
#: Final carries and full time series (for plots), jitted likewise.
batch_traces = jax.jit(_batch_traces, static_argnums=0)
