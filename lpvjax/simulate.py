"""Batch closed-loop simulator: nonlinear quadrotor + LPV observer + GOS bank + tracking controller.

One realization (equations in ``docs/simulator.md``), sample ``k`` at
``t_k = k dt``, ``k = 0 .. K-1`` with ``K = T / dt``:

1. disturbance ``d_k`` uniform in ``[-a, a]``, held ``hold_steps`` samples;
2. sensors (Eq. 33) ``y_k = x_k[sensor_idx] + D_d d_k + noise_k + D_f f(t_k)``;
3. scheduling (Eq. 47, ERRATA 3-4) ``rho = rho(psi_m)`` on the measured yaw;
4. main observer estimate ``x_hat = z + T2 y`` (Eq. 6-7), bank residuals
   ``||r^k|| = ||W^k (y^k - C^k (zeta^k + T2^k y^k))||`` (Eq. 34-35);
5. controller (Eq. 9) ``mu~ = sum_j rho_j K_j [x_hat; eps]``,
   ``u = to_physical_input(u_eq + mu~, psi_hat)`` with the main observer's yaw
   ``psi_hat = x_hat[3]`` (option: the measured yaw), optionally saturated;
   ``eps(0) = -K2^-1 K1 x_hat(0)`` (bumpless start, option 0);
6. plant: one RK4 step of Eq. 3 with ``u`` and ``R d_k`` held over the step;
   observers and integrator: explicit Euler
   ``z += dt sum_i rho_i (N_i z + G_i mu~ + L_i y)`` (Eq. 6, 34), ``eps += dt (w - y_t)`` (Eq. 8);
7. streaming evaluation at ``t_k`` (residual peaks, persistent peaks, first
   alarm times on a threshold grid, time in alarm, tracking errors, status).

The step is written for one realization (:func:`step`), scanned over time
(``lax.scan``), vmapped over realizations and jitted once per shape.  Fault
parameters, thresholds, initial states and keys are traced arguments: a
sweep over them never recompiles (:data:`TRACE_COUNT` counts traces).

Random streams: realization ``r`` uses ``key_r = fold_in(PRNGKey(seed), r)``;
stream 0 is the disturbance (``d_k = a (2 U(fold_in(key_r0, k // hold)) - 1)``,
``U`` a float32 uniform, so float32 and float64 runs see the same
disturbance), stream 1 the sensor noise, stream 2 the scenario's random
draws.  Results therefore do not depend on the chunk size.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable, NamedTuple, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from .errors import ConfigError, DesignFileError
from .faults import FAULT_TYPES, NONE, FaultParams, apply_faults, onset_step, to_params
from .lpv import from_design_state, scheduling, to_design_input, to_design_state, to_physical_input
from .model import STATE_NAMES, QuadrotorParams, rk4_step
from .residuals import Accumulators, init_accumulators, residual_norms, update_accumulators
from .scenarios import Scenario, load_scenario

jax.config.update("jax_enable_x64", True)

#: Number of times the batched scan has been traced (a sweep over traced parameters must not raise it).
TRACE_COUNT = {"batch": 0, "trace": 0}
STATUS = ("ok", "diverged", "nonfinite")
#: A realization is "diverged" when a position exceeds this (m) or a tilt angle reaches pi/2.
DIVERGE_POSITION = 1e3
DEFAULT_PERSISTENCE = 1
DEFAULT_J = 32
LAYOUTS = ("fused", "blocks")


def default_threshold_grid(p: int, J: int = DEFAULT_J) -> np.ndarray:
    """Log-spaced candidate thresholds ``1e-3 .. 10`` (sensor units), the same for every residual: ``(p, J)``."""
    return np.tile(np.logspace(-3, 1, J), (p, 1))


def threshold_grid(p: int, thresholds: Any = None, J: int = DEFAULT_J) -> np.ndarray:
    """The ``(p, J)`` grid: ``None`` -> default; ``(p,)`` -> column 0, default grid in columns 1..J-1; ``(p, J)`` as is.

    Raises
    ------
    ConfigError
        Wrong shape, negative or non-finite thresholds.
    """
    if thresholds is None:
        return default_threshold_grid(p, J)
    thr = np.asarray(thresholds, dtype=float)
    if thr.ndim == 1:
        if thr.shape[0] != p:
            raise ConfigError(f"thresholds: expected {p} values (one per residual), got {thr.shape[0]}")
        thr = np.concatenate([thr[:, None], default_threshold_grid(p, J)[:, 1:]], axis=1)
    if thr.ndim != 2 or thr.shape[0] != p or thr.shape[1] < 1:
        raise ConfigError(f"thresholds: expected shape ({p},) or ({p}, J), got {thr.shape}")
    if not np.all(np.isfinite(thr)) or np.any(thr < 0):
        raise ConfigError("thresholds must be finite and >= 0")
    return thr


def realization_keys(seed: int, index: np.ndarray, stream: int):
    """Keys ``fold_in(fold_in(PRNGKey(seed), r), stream)`` for every realization index ``r``: ``(N, 2)`` uint32."""
    base = jax.random.PRNGKey(int(seed))
    idx = jnp.asarray(np.asarray(index, dtype=np.int64))
    return jax.vmap(lambda r: jax.random.fold_in(jax.random.fold_in(base, r), stream))(idx)


def disturbance_sequence(seed: int, index: int, n_steps: int, hold: int, amplitude: float) -> np.ndarray:
    """The disturbance ``d_k`` (k = 0..n_steps-1) of realization ``index``, as the simulator draws it (float64)."""
    key = realization_keys(seed, np.array([index]), 0)[0]
    j = jnp.arange(n_steps) // hold
    u = jax.vmap(lambda jj: jax.random.uniform(jax.random.fold_in(key, jj), (), dtype=jnp.float32))(j)
    return amplitude * (2.0 * np.asarray(u, dtype=np.float64) - 1.0)


def noise_sequence(seed: int, index: int, n_steps: int, p: int, std: float) -> np.ndarray:
    """The extra sensor noise ``(n_steps, p)`` of realization ``index`` (zeros when ``std == 0``)."""
    if std == 0:
        return np.zeros((n_steps, p))
    key = realization_keys(seed, np.array([index]), 1)[0]
    v = jax.vmap(lambda k: jax.random.normal(jax.random.fold_in(key, k), (p,), dtype=jnp.float32))(jnp.arange(n_steps))
    return std * np.asarray(v, dtype=np.float64)


# ====================================================================== design preparation


@dataclasses.dataclass(frozen=True)
class StepConfig:
    """Static (compile-time) configuration of :func:`step` (hashable)."""

    dt: float
    n_steps: int
    params: QuadrotorParams
    coordinates: str
    sigma: float
    n: int
    m: int
    p: int
    t: int
    h: int
    n_obs: int                      # n + sum n_k
    bank_dims: tuple[int, ...]
    psi_sensor: int                 # index of psi in y
    sensor_idx: tuple[int, ...]     # physical state of each sensor
    tracked_idx: tuple[int, ...]
    r_phys: tuple[float, ...]       # R d entering the physical state derivative (R = e1)
    hold: int
    amplitude: float
    noise: bool
    noise_std: float
    state_feedback: str
    input_rotation: str
    integrator_init: str
    saturation: tuple[tuple[float, ...], tuple[float, ...]] | None
    persistence: int
    n_faults: int
    J: int
    dtype: str
    layout: str


class SimDesign(NamedTuple):
    """Design matrices arranged for the on-line step (row-vector convention ``v @ M``)."""

    psi_vertices: Any   # (h,)
    Dd: Any             # (p,)   D_d (q = 1)
    u_eq: Any           # (m,)
    M1: Any             # (n_obs + t + p [+ n], h m + p (p-1)): controller per vertex and residual vectors
    M2: Any             # fused: (n_obs + m + p, h n_obs); blocks: tuple of (n_k + m + p, h n_k)
    Mt: Any             # (n_obs + p, t): tracked outputs (measured, or estimated when not a sensor)
    T2psi: Any          # (p,) row 3 of T2: psi_hat = z[3] + T2psi @ y
    K: Any              # (h, m, n + t) controller vertices (bumpless eps(0))


def _arr(design) -> dict[str, np.ndarray]:
    return design.arrays if hasattr(design, "arrays") else design["arrays"]


def _meta(design) -> dict[str, Any]:
    return design.meta if hasattr(design, "meta") else design["meta"]


def design_hash(design) -> str:
    h = getattr(design, "hash", None)
    if h is None and isinstance(design, dict):
        h = design.get("hash")
    return str(h) if h is not None else ""


def design_names(design) -> tuple[list[str], list[str]]:
    """Sensor and tracked-output names of a design."""
    meta, a = _meta(design), _arr(design)
    sensors = meta.get("sensors") or [STATE_NAMES[i] for i in a["sensor_idx"]]
    tracked = meta.get("tracked") or [STATE_NAMES[i] for i in a["tracked_idx"]]
    return list(sensors), list(tracked)


def design_params(design) -> QuadrotorParams:
    meta = _meta(design)
    cfg = meta.get("config", {})
    return QuadrotorParams(**cfg.get("params", meta.get("params", {})))


def check_design(design) -> None:
    """Shape checks of the arrays the simulator uses (one-line :class:`DesignFileError`)."""
    a = _arr(design)
    meta = _meta(design)
    if meta.get("layout_version") != 1:
        raise DesignFileError(f"design layout_version {meta.get('layout_version')!r} is not 1; re-run 'lpvjax design'")
    need = ["psi_vertices", "sigma", "R", "C", "Dd", "sensor_idx", "tracked_idx", "u_eq", "observer_N",
            "observer_G", "observer_L", "observer_T2", "observer_W", "controller_K", "incidence"]
    missing = [k for k in need if k not in a]
    if missing:
        raise DesignFileError(f"design lacks arrays {missing}; re-run 'lpvjax design'")
    p = a["C"].shape[0]
    for k in range(p):
        for s in ("N", "G", "L", "T2", "W", "C", "Q", "sensors"):
            if f"bank{k}_{s}" not in a:
                raise DesignFileError(f"design lacks bank{k}_{s} (GOS member without sensor {k}); re-run 'lpvjax design'")
    if a["Dd"].shape[1] != 1:
        raise DesignFileError(f"design Dd has {a['Dd'].shape[1]} disturbance columns; the simulator supports q = 1")
    h, n, _ = a["observer_N"].shape
    if a["controller_K"].shape != (h, a["u_eq"].shape[0], n + len(a["tracked_idx"])):
        raise DesignFileError(f"design controller_K has shape {a['controller_K'].shape}, expected "
                              f"({h}, {a['u_eq'].shape[0]}, {n + len(a['tracked_idx'])})")
    sensors, _ = design_names(design)
    if "psi" not in sensors:
        raise DesignFileError("design sensors do not include 'psi' (the observers are scheduled on the measured yaw)")
    R = np.asarray(a["R"])
    if not np.allclose(R, R[:1]):
        raise DesignFileError("design R differs between vertices; the simulator needs one R")
    rotated = [4, 5, 9, 10]
    if meta.get("coordinates", "heading") == "heading" and np.any(R[0, rotated] != 0):
        raise DesignFileError("design R acts on rotated (tilt) states; the simulator needs R on unrotated states")


def prepare_design(design, state_feedback: str = "estimated", layout: str = "fused",
                   dtype: str = "float64") -> tuple[SimDesign, dict[str, Any]]:
    """Arrange a design for :func:`step`: ``(SimDesign of NumPy arrays, static info)``.

    The matrices fold the coordinate selections of ``docs/interfaces.md`` into
    a few dense products: ``[s; eps; y] @ M1`` gives every vertex controller
    output ``mu~_j`` and every residual vector, ``[s; mu~; y] @ M2`` every
    vertex's observer derivative; the ``rho`` blend follows the products.
    """
    check_design(design)
    if layout not in LAYOUTS:
        raise ConfigError(f"layout must be one of {LAYOUTS}, got {layout!r}")
    a = {k: np.asarray(v) for k, v in _arr(design).items()}
    h, n, _ = a["observer_N"].shape
    m = a["u_eq"].shape[0]
    p = a["C"].shape[0]
    t = len(a["tracked_idx"])
    dims = [a[f"bank{k}_N"].shape[1] for k in range(p)]
    offs = np.cumsum([n] + dims)[:-1].tolist()    # offset of each member in s
    n_obs = n + sum(dims)
    sel = []
    for k in range(p):
        S = np.zeros((p - 1, p))
        S[np.arange(p - 1), a[f"bank{k}_sensors"].astype(int)] = 1.0
        sel.append(S)
    K = a["controller_K"]
    T2 = a["observer_T2"]
    true_fb = state_feedback == "true"
    rows1 = n_obs + t + p + (n if true_fb else 0)
    M1 = np.zeros((rows1, h * m + p * (p - 1)))
    ie, iy, ix = n_obs, n_obs + t, n_obs + t + p
    for j in range(h):
        Kx, Ke = K[j][:, :n], K[j][:, n:]
        c = slice(j * m, (j + 1) * m)
        if true_fb:
            M1[ix:ix + n, c] = Kx.T
        else:
            M1[:n, c] = Kx.T
            M1[iy:iy + p, c] = (Kx @ T2).T
        M1[ie:ie + t, c] = Ke.T
    for k in range(p):
        W, Ck, T2k = a[f"bank{k}_W"], a[f"bank{k}_C"], a[f"bank{k}_T2"]
        c = slice(h * m + k * (p - 1), h * m + (k + 1) * (p - 1))
        M1[offs[k]:offs[k] + dims[k], c] = -(W @ Ck).T
        M1[iy:iy + p, c] = (W @ (np.eye(p - 1) - Ck @ T2k) @ sel[k]).T
    # observer derivatives (Eq. 6, 34)
    members = [(0, n, a["observer_N"], a["observer_G"], a["observer_L"], np.eye(p))]
    members += [(offs[k], dims[k], a[f"bank{k}_N"], a[f"bank{k}_G"], a[f"bank{k}_L"], sel[k]) for k in range(p)]
    if layout == "fused":
        M2 = np.zeros((n_obs + m + p, h * n_obs))
        for off, dim, N, G, L, S in members:
            for i in range(h):
                c = slice(i * n_obs + off, i * n_obs + off + dim)
                M2[off:off + dim, c] = N[i].T
                M2[n_obs:n_obs + m, c] = G[i].T
                M2[n_obs + m:, c] = (L[i] @ S).T
    else:
        blocks = []
        for off, dim, N, G, L, S in members:
            B = np.zeros((dim + m + p, h * dim))
            for i in range(h):
                c = slice(i * dim, (i + 1) * dim)
                B[:dim, c] = N[i].T
                B[dim:dim + m, c] = G[i].T
                B[dim + m:, c] = (L[i] @ S).T
            blocks.append(B)
        M2 = tuple(blocks)
    # tracked outputs (Eq. 8): measured when a sensor, else the main estimate z + T2 y
    sidx = [int(i) for i in a["sensor_idx"]]
    Mt = np.zeros((n_obs + p, t))
    for j, i in enumerate(int(v) for v in a["tracked_idx"]):
        if i in sidx:
            Mt[n_obs + sidx.index(i), j] = 1.0
        else:
            Mt[i, j] = 1.0
            Mt[n_obs:, j] = T2[i]
    np_dtype = np.dtype(dtype)
    cast = lambda v: v.astype(np_dtype)  # noqa: E731
    sd = SimDesign(
        psi_vertices=cast(a["psi_vertices"].astype(float)), Dd=cast(a["Dd"][:, 0]), u_eq=cast(a["u_eq"]),
        M1=cast(M1), M2=tuple(cast(b) for b in M2) if isinstance(M2, tuple) else cast(M2), Mt=cast(Mt),
        T2psi=cast(T2[3]), K=cast(K),
    )
    sensors, tracked = design_names(design)
    info = {
        "h": h, "n": n, "m": m, "p": p, "t": t, "n_obs": n_obs, "bank_dims": tuple(dims), "offsets": offs,
        "sigma": float(a["sigma"]), "psi_sensor": sensors.index("psi"), "sensor_idx": tuple(sidx),
        "tracked_idx": tuple(int(v) for v in a["tracked_idx"]), "r_phys": tuple(float(v) for v in a["R"][0, :, 0]),
        "coordinates": _meta(design).get("coordinates", "heading"), "params": design_params(design),
        "sensors": sensors, "tracked": tracked, "T2": T2,
        "Q": [a[f"bank{k}_Q"] for k in range(p)], "T2k": [a[f"bank{k}_T2"] for k in range(p)], "sel": sel,
    }
    return sd, info


# ====================================================================== the step


class State(NamedTuple):
    """Carry of one realization."""

    x: Any        # (12,) physical plant state (Eq. 1)
    s: Any        # (n_obs,) observer states [z; zeta^0; ...; zeta^{p-1}]
    eps: Any      # (t,) integrator of Eq. 8
    stuck: Any    # (F,) value held by stuck-at faults
    rbuf: Any     # (P, p) last P residual norms (circular)
    pk: Any       # (4, p) peak_pre, peak_post, ppeak_pre, ppeak_post
    alarm: Any    # 3 x (p, J): first_alarm_pre, first_alarm_post, alarm_time_pre (tuple: separate carry leaves)
    trk: Any      # (4, t) sse_pre, sse_post, peak_pre, peak_post (tracking error)
    status: Any   # () int32: 0 ok, 1 diverged, 2 nonfinite


class RealInputs(NamedTuple):
    """Per-realization constants (batched over realizations)."""

    key_d: Any        # (2,) uint32
    key_n: Any        # (2,) uint32
    faults: FaultParams
    k_onset: Any      # () int32: first sample of the "post" window
    x0: Any           # (12,)


class StepInputs(NamedTuple):
    k: Any            # () int32 sample index
    w: Any            # (t,) reference at t_k
    real: RealInputs
    shared: Any       # (thresholds (p, J), k_start (), noise_std ())
    u01: Any = None   # () float32 disturbance uniform of sample k (None: drawn in the step)
    nz: Any = None    # (p,) float32 standard normal noise of sample k (None: drawn in the step)


def draw_uniform(cfg: StepConfig, key_d, k):
    """Disturbance uniform ``U(fold_in(key_d, k // hold))`` of sample(s) ``k`` (float32, the random stream)."""
    return jax.random.uniform(jax.random.fold_in(key_d, k // cfg.hold), (), dtype=jnp.float32)


def draw_noise(cfg: StepConfig, key_n, k):
    """Standard normal sensor noise ``N(fold_in(key_n, k))`` of sample ``k``: ``(p,)`` float32."""
    return jax.random.normal(jax.random.fold_in(key_n, k), (cfg.p,), dtype=jnp.float32)


def measure(cfg: StepConfig, D: SimDesign, x, k, t, real: RealInputs, stuck, noise_std, u01=None, nz=None):
    """Sensors of Eq. 33 at sample ``k``: returns ``(y, d, f_slots, stuck)``.

    ``u01`` / ``nz``: the sample's random numbers when drawn ahead (:func:`draw_uniform`, :func:`draw_noise`).
    """
    dt = x.dtype
    if u01 is None:
        u01 = draw_uniform(cfg, real.key_d, k)
    d = (cfg.amplitude * (2.0 * u01.astype(dt) - 1.0)).astype(dt)
    y = x[jnp.asarray(cfg.sensor_idx)] + D.Dd * d
    if cfg.noise:
        if nz is None:
            nz = draw_noise(cfg, real.key_n, k)
        y = y + noise_std * nz.astype(dt)
    if cfg.n_faults:
        y, f, stuck = apply_faults(real.faults, k, t, y, stuck)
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
        Per-sample signals (kept only by :func:`simulate_traces`).
    """
    x, s, eps = state.x, state.s, state.eps
    dtp = x.dtype
    thr, k_start, noise_std = inp.shared
    k = inp.k
    t = k.astype(dtp) * cfg.dt
    y, d, f, stuck = measure(cfg, D, x, k, t, inp.real, state.stuck, noise_std, inp.u01, inp.nz)
    psi_m = y[cfg.psi_sensor]
    rho = scheduling(psi_m, D.psi_vertices, cfg.sigma)                       # Eq. 47
    h, m, p = cfg.h, cfg.m, cfg.p
    if cfg.state_feedback == "true":
        v1 = jnp.concatenate([s, eps, y, to_design_state(x, cfg.coordinates)])
    else:
        v1 = jnp.concatenate([s, eps, y])
    o1 = v1 @ D.M1
    mu = jnp.sum(rho[:, None] * o1[:h * m].reshape(h, m), axis=0)            # Eq. 9, blended after the product
    rvec = o1[h * m:].reshape(p, p - 1)
    r = residual_norms(rvec)                                                  # Eq. 35
    psi_u = s[3] + D.T2psi @ y if cfg.input_rotation == "estimated" else psi_m   # yaw of the input rotation
    u = to_physical_input(D.u_eq + mu, psi_u, cfg.coordinates, cfg.params)
    if cfg.saturation is not None:
        lo, hi = (jnp.asarray(b, dtp) for b in cfg.saturation)
        u = jnp.clip(u, lo, hi)
        mu = to_design_input(u, psi_u, cfg.coordinates, cfg.params) - D.u_eq
    v2 = jnp.concatenate([s, mu, y])
    if cfg.layout == "fused":
        o2 = (v2 @ D.M2).reshape(h, cfg.n_obs)
        sdot = jnp.sum(rho[:, None] * o2, axis=0)                            # Eq. 6, 34
    else:
        parts, off = [], 0
        for B, dim in zip(D.M2, (cfg.n,) + cfg.bank_dims):
            vk = jnp.concatenate([s[off:off + dim], mu, y])
            parts.append(jnp.sum(rho[:, None] * (vk @ B).reshape(h, dim), axis=0))
            off += dim
        sdot = jnp.concatenate(parts)
    y_t = jnp.concatenate([s, y]) @ D.Mt
    extra = jnp.asarray(cfg.r_phys, dtp) * d                                  # R d (R = e1)
    x_new = rk4_step(x, u, cfg.dt, cfg.params, extra)                         # Eq. 3, RK4
    s_new = s + cfg.dt * sdot
    eps_new = eps + cfg.dt * (inp.w - y_t)                                    # Eq. 8

    # ---- streaming evaluation at t_k (lpvjax.residuals)
    in_pre = (k >= k_start) & (k < inp.real.k_onset)
    in_post = k >= jnp.maximum(inp.real.k_onset, k_start)
    e = x[jnp.asarray(cfg.tracked_idx)] - inp.w
    acc = update_accumulators(Accumulators(state.rbuf, state.pk, state.alarm, state.trk), r, e, k, t, in_pre,
                              in_post, thr, cfg.dt)
    finite = jnp.all(jnp.isfinite(x_new)) & jnp.all(jnp.isfinite(s_new)) & jnp.all(jnp.isfinite(eps_new))
    diverged = (jnp.max(jnp.abs(x_new[:3])) > DIVERGE_POSITION) | (jnp.max(jnp.abs(x_new[4:6])) >= 0.5 * math.pi)
    code = jnp.where(~finite, 2, jnp.where(diverged, 1, 0)).astype(jnp.int32)
    status = jnp.where(state.status == 0, code, state.status)
    new = State(x=x_new, s=s_new, eps=eps_new, stuck=stuck, rbuf=acc.rbuf, pk=acc.pk, alarm=acc.alarm,
                trk=acc.trk, status=status)
    out = {"x": x, "y": y, "u": u, "r": r, "d": d, "f": f, "rho": rho, "s": s, "mu": mu}
    return new, out


def init_state(cfg: StepConfig, D: SimDesign, init: dict[str, Any], real: RealInputs, shared) -> State:
    """Initial carry: ``z(0) = xi_hat0 - T2 y(0)``, ``zeta^k(0) = Q_k^T xi_hat0 - T2^k y^k(0)`` (interfaces.md)."""
    dtp = real.x0.dtype
    x0 = real.x0
    k0 = jnp.asarray(0, jnp.int32)
    # stuck-at slots start at their sensor's fault-free value y(0)
    y_clean, _, _, _ = measure(dataclasses.replace(cfg, n_faults=0), D, x0, k0, jnp.asarray(0.0, dtp), real,
                               None, shared[2])
    if cfg.n_faults:
        onehot = (real.faults.sensor[:, None] == jnp.arange(cfg.p)[None, :]).astype(dtp)
        stuck = onehot @ y_clean
        y0, _, _, stuck = measure(cfg, D, x0, k0, jnp.asarray(0.0, dtp), real, stuck, shared[2])
    else:
        stuck = jnp.zeros((0,), dtp)
        y0 = y_clean
    s0 = init["s_const"] - init["s_from_y"] @ y0
    eps0 = jnp.zeros((cfg.t,), dtp)
    if cfg.integrator_init == "bumpless":
        # eps(0) = -Kbar2^-1 Kbar1 x_fb(0), Kbar = sum_j rho_j(psi_m(0)) K_j: mu~(0) = 0 (docs/interfaces.md)
        rho0 = scheduling(y0[cfg.psi_sensor], D.psi_vertices, cfg.sigma)
        Kb = jnp.sum(rho0[:, None, None] * D.K, axis=0)
        x_fb = to_design_state(x0, cfg.coordinates) if cfg.state_feedback == "true" else s0[:cfg.n] + init["T2"] @ y0
        eps0 = -jnp.linalg.solve(Kb[:, cfg.n:], Kb[:, :cfg.n] @ x_fb)
    acc = init_accumulators(cfg.persistence, cfg.p, cfg.J, cfg.t, dtp)
    return State(x=x0, s=s0, eps=eps0, stuck=stuck, rbuf=acc.rbuf, pk=acc.pk, alarm=tuple(acc.alarm),
                 trk=acc.trk, status=jnp.asarray(0, jnp.int32))


#: Samples per block of random numbers drawn ahead of the inner time scan (see :func:`_run_one`).
RNG_BLOCK = 100
#: ``unroll`` of the inner time scan (2: ~10 % faster, bit-identical; measured in docs/simulator.md).
SCAN_UNROLL = 2


def _run_one(cfg: StepConfig, D: SimDesign, init: dict, real: RealInputs, shared, ks, ws, keep: bool):
    """Scan :func:`step` over the horizon for one realization.

    The time axis is cut into blocks of :data:`RNG_BLOCK` samples (outer scan); each block first draws its
    disturbance uniforms (and noise) for all its samples at once -- the same keys and values as a draw
    inside the step, so results are bit-identical and independent of the block and chunk sizes -- then
    scans the steps (inner scan).  One vectorized threefry per block replaces two small threefry loops
    per step.
    """
    st = init_state(cfg, D, init, real, shared)

    def body(carry, xs):
        k, w, u01, nz = xs
        new, out = step(cfg, D, carry, StepInputs(k=k, w=w, real=real, shared=shared, u01=u01, nz=nz))
        return new, (out if keep else None)

    def block(carry, xs):
        kb, wb = xs
        u01 = jax.vmap(lambda k: draw_uniform(cfg, real.key_d, k))(kb)
        nz = jax.vmap(lambda k: draw_noise(cfg, real.key_n, k))(kb) if cfg.noise else None
        return jax.lax.scan(body, carry, (kb, wb, u01, nz), unroll=SCAN_UNROLL)

    K = ks.shape[0]
    B = min(RNG_BLOCK, K)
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


def _batch(cfg: StepConfig, D, init, real, shared, ks, ws):
    TRACE_COUNT["batch"] += 1
    f = jax.vmap(lambda r: _run_one(cfg, D, init, r, shared, ks, ws, False)[0])
    return f(real)


def _batch_traces(cfg: StepConfig, D, init, real, shared, ks, ws):
    TRACE_COUNT["trace"] += 1
    return jax.vmap(lambda r: _run_one(cfg, D, init, r, shared, ks, ws, True))(real)


_batch_jit = jax.jit(_batch, static_argnums=0)
_trace_jit = jax.jit(_batch_traces, static_argnums=0)
_COMPILED: dict[Any, Any] = {}


# ====================================================================== result


@dataclasses.dataclass
class SimResult:
    """Result of :func:`simulate` (layout in ``docs/interfaces.md`` section 2).

    Attributes
    ----------
    table : pandas.DataFrame
        One row per realization.
    alarms : dict of ndarray
        ``thresholds`` (p, J), ``first_alarm_pre``, ``first_alarm_post``, ``alarm_time_pre`` (N, p, J).
    meta : dict
        Configuration, seed, versions, design hash, timings.
    traces : dict of ndarray or None
        Full time series of the first few realizations (``traces=k``).
    """

    table: pd.DataFrame
    alarms: dict[str, np.ndarray]
    meta: dict[str, Any]
    traces: dict[str, np.ndarray] | None = None

    def save(self, out: str | Path, fmt: str = "parquet") -> Path:
        """Write ``realizations.parquet`` (or ``.csv``), ``alarms.npz``, ``run.json`` (and ``traces.npz``)."""
        from .io import atomic_savez, atomic_write_json, atomic_write_table

        out = Path(out)
        if fmt not in ("parquet", "csv"):
            raise ConfigError(f"format must be parquet or csv, got {fmt!r}")
        atomic_write_table(out / f"realizations.{fmt}", self.table, fmt)
        atomic_savez(out / "alarms.npz", **self.alarms)
        if self.traces is not None:
            atomic_savez(out / "traces.npz", **self.traces)
        atomic_write_json(out / "run.json", self.meta)
        return out


def load_result(path: str | Path) -> SimResult:
    """Read a folder written by :meth:`SimResult.save` / ``lpvjax simulate``.

    Raises
    ------
    ConfigError
        Missing files.
    """
    import json

    path = Path(path)
    tab = path / "realizations.parquet"
    if not tab.exists():
        tab = path / "realizations.csv"
    for f in (tab, path / "alarms.npz", path / "run.json"):
        if not f.exists():
            raise ConfigError(f"simulation result {f} not found; run 'lpvjax simulate --out {path}' first")
    table = pd.read_parquet(tab) if tab.suffix == ".parquet" else pd.read_csv(tab)
    with np.load(path / "alarms.npz") as z:
        alarms = {k: z[k] for k in z.files}
    traces = None
    if (path / "traces.npz").exists():
        with np.load(path / "traces.npz") as z:
            traces = {k: z[k] for k in z.files}
    return SimResult(table=table, alarms=alarms, meta=json.loads((path / "run.json").read_text()), traces=traces)


# ====================================================================== driver


@dataclasses.dataclass
class Plan:
    """Everything needed to run any chunk of a simulation (built once by :func:`make_plan`)."""

    scenario: Scenario
    cfg: StepConfig
    D: SimDesign
    init: dict
    info: dict
    thresholds: np.ndarray
    ks: np.ndarray
    ws: np.ndarray
    k_start: int
    seed: int
    n: int
    chunk: int
    design_hash: str
    devices: int

    def config(self) -> dict[str, Any]:
        """JSON-able configuration (hashed to guard resumed runs)."""
        c = self.cfg
        return {
            "scenario": self.scenario.to_dict(), "seed": self.seed, "n": self.n, "chunk": self.chunk,
            "persistence": c.persistence, "dtype": c.dtype, "layout": c.layout, "design_hash": self.design_hash,
            "thresholds": self.thresholds.tolist(), "n_steps": c.n_steps, "dt": c.dt,
        }


def make_plan(design, scenario: Scenario | str, n: int, seed: int = 0, *, chunk: int = 1024,
              thresholds: Any = None, persistence: int = DEFAULT_PERSISTENCE, dtype: str = "float64",
              horizon: float | None = None, dt: float | None = None, eval_start: float | None = None,
              layout: str = "fused", devices: int = 1) -> Plan:
    """Validate the inputs and prepare the compiled-shape configuration of a run.

    Raises
    ------
    ConfigError, DesignFileError
        Naming the offending field.
    """
    sc = load_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario
    sc = sc.replace(horizon=horizon, dt=dt, eval_start=eval_start)
    for name, v in (("n", n), ("chunk", chunk), ("persistence", persistence), ("devices", devices)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ConfigError(f"{name} must be an integer >= 1, got {v!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed must be an integer >= 0, got {seed!r}")
    if dtype not in ("float64", "float32"):
        raise ConfigError(f"dtype must be float64 or float32, got {dtype!r}")
    if persistence > sc.n_steps:
        raise ConfigError(f"persistence {persistence} exceeds the number of steps {sc.n_steps}")
    D, info = prepare_design(design, sc.state_feedback, layout, dtype)
    sensors, tracked = info["sensors"], info["tracked"]
    # validate faults and references against the design now (one-line errors before any compile)
    sc.realize(sensors, 0, 1, seed)
    times, vals = sc.reference_table(tracked)
    p = info["p"]
    thr = threshold_grid(p, thresholds)
    K = sc.n_steps
    ks = np.arange(K, dtype=np.int32)
    ws = sc.reference_at(ks * sc.dt, tracked)
    sat = sc.saturation_bounds()
    chunk = int(min(chunk, n))
    if devices > 1:
        if jax.local_device_count() < devices:
            raise ConfigError(f"devices = {devices} but JAX sees {jax.local_device_count()} devices; set "
                              f"XLA_FLAGS=--xla_force_host_platform_device_count={devices} before starting")
        chunk = int(math.ceil(chunk / devices) * devices)
    cfg = StepConfig(
        dt=float(sc.dt), n_steps=K, params=info["params"], coordinates=info["coordinates"], sigma=info["sigma"],
        n=info["n"], m=info["m"], p=p, t=info["t"], h=info["h"], n_obs=info["n_obs"], bank_dims=info["bank_dims"],
        psi_sensor=info["psi_sensor"], sensor_idx=info["sensor_idx"], tracked_idx=info["tracked_idx"],
        r_phys=info["r_phys"], hold=sc.hold_steps, amplitude=float(sc.amplitude), noise=sc.noise_std > 0,
        noise_std=float(sc.noise_std), state_feedback=sc.state_feedback, input_rotation=sc.input_rotation,
        integrator_init=sc.integrator_init,
        saturation=None if sat is None else (tuple(sat[0].tolist()), tuple(sat[1].tolist())),
        persistence=int(persistence), n_faults=len(sc.faults), J=thr.shape[1], dtype=dtype, layout=layout,
    )
    # initial observer states: s(0) = s_const - s_from_y @ y(0)
    xi_hat0 = np.asarray(to_design_state(np.asarray(sc.xhat0, float), info["coordinates"]))
    n, n_obs = info["n"], info["n_obs"]
    s_const = np.zeros(n_obs)
    s_from_y = np.zeros((n_obs, p))
    s_const[:n] = xi_hat0
    s_from_y[:n] = info["T2"]
    for k in range(p):
        off, dim = info["offsets"][k], info["bank_dims"][k]
        s_const[off:off + dim] = info["Q"][k].T @ xi_hat0
        s_from_y[off:off + dim] = info["T2k"][k] @ info["sel"][k]
    np_dt = np.dtype(dtype)
    init = {"s_const": s_const.astype(np_dt), "s_from_y": s_from_y.astype(np_dt), "T2": info["T2"].astype(np_dt)}
    if sc.integrator_init == "bumpless" and info["m"] != info["t"]:
        raise ConfigError(f"scenario.integrator_init = 'bumpless' needs as many inputs as tracked outputs "
                          f"({info['m']} vs {info['t']}); use 'zero'")
    return Plan(scenario=sc, cfg=cfg, D=D, init=init, info=info, thresholds=thr, ks=ks, ws=ws.astype(np_dt),
                k_start=int(onset_step(sc.eval_start, sc.dt, K)), seed=int(seed), n=int(n), chunk=chunk,
                design_hash=design_hash(design), devices=int(devices))


def realization_inputs(plan: Plan, start: int, count: int) -> tuple[RealInputs, dict[str, np.ndarray]]:
    """Per-realization inputs of realizations ``start .. start+count-1`` and their drawn parameters."""
    sc, cfg = plan.scenario, plan.cfg
    drawn = sc.realize(plan.info["sensors"], start, count, plan.seed)
    fp = to_params(drawn, cfg.dt, cfg.n_steps, np.dtype(cfg.dtype))
    idx = np.arange(start, start + count)
    k_on = fp.k_on.min(axis=1) if cfg.n_faults else np.full(count, cfg.n_steps + 1, np.int32)
    real = RealInputs(
        key_d=np.asarray(realization_keys(plan.seed, idx, 0)), key_n=np.asarray(realization_keys(plan.seed, idx, 1)),
        faults=fp, k_onset=k_on.astype(np.int32), x0=drawn["x0"].astype(np.dtype(cfg.dtype)),
    )
    return real, drawn


def _pad(tree, size: int):
    def f(a):
        a = np.asarray(a)
        if a.shape[0] == size:
            return a
        reps = np.repeat(a[-1:], size - a.shape[0], axis=0)
        return np.concatenate([a, reps], axis=0)

    return jax.tree_util.tree_map(f, tree)


def _shared(plan: Plan):
    dt_ = np.dtype(plan.cfg.dtype)
    return (plan.thresholds.astype(dt_), np.int32(plan.k_start), dt_.type(plan.scenario.noise_std))


def _compiled(plan: Plan, args) -> tuple[Callable, float]:
    """AOT-compiled batch function for this shape (cached), and the seconds spent compiling now."""
    shapes = jax.tree_util.tree_map(lambda a: (np.shape(a), np.asarray(a).dtype.str), args)
    key = (plan.cfg, plan.devices, str(shapes))
    if key in _COMPILED:
        return _COMPILED[key], 0.0
    t0 = time.perf_counter()
    if plan.devices > 1:
        fn = jax.pmap(lambda D, init, real, shared, ks, ws: _batch(plan.cfg, D, init, real, shared, ks, ws),
                      in_axes=(None, None, 0, None, None, None))
        compiled = fn.lower(*args).compile()
    else:
        compiled = _batch_jit.lower(plan.cfg, *args).compile()
    _COMPILED[key] = compiled
    return compiled, time.perf_counter() - t0


def run_chunk(plan: Plan, start: int, count: int) -> dict[str, np.ndarray]:
    """Simulate realizations ``start .. start+count-1`` (padded to the plan's chunk size).

    Returns NumPy arrays: ``status (n,)``, ``pk (n, 4, p)``, ``alarm (n, 3, p, J)``,
    ``trk (n, 4, t)`` and the drawn fault parameters, plus ``compile_s``.
    """
    real, drawn = realization_inputs(plan, start, count)
    C = plan.chunk
    real_p = _pad(real, C)
    if plan.devices > 1:
        real_p = jax.tree_util.tree_map(lambda a: a.reshape((plan.devices, C // plan.devices) + a.shape[1:]), real_p)
    args = (plan.D, plan.init, real_p, _shared(plan), plan.ks, plan.ws)
    fn, comp = _compiled(plan, args)
    st = fn(*args)
    ax = 2 if plan.devices > 1 else 1
    out = {"status": st.status, "pk": st.pk, "alarm": np.stack([np.asarray(a) for a in st.alarm], axis=ax),
           "trk": st.trk}
    out = {k: np.asarray(v).reshape((C,) + np.shape(v)[(2 if plan.devices > 1 else 1):])[:count]
           for k, v in out.items()}
    out.update({f"fault_{k}": v for k, v in drawn.items() if k != "x0"})
    out["k_onset"] = real.k_onset
    out["compile_s"] = np.array(comp)
    return out


def _progress_printer(total: int, stream=None) -> Callable[[int, int, float], None]:
    stream = stream or sys.stderr
    tty = hasattr(stream, "isatty") and stream.isatty()

    def show(done: int, n_done: int, elapsed: float) -> None:
        width = 30
        frac = n_done / max(total, 1)
        bar = "#" * int(width * frac) + "." * (width - int(width * frac))
        rate = n_done / elapsed if elapsed > 0 else 0.0
        msg = f"[{bar}] {n_done}/{total} realizations, {rate:.0f}/s"
        stream.write(("\r" + msg) if tty else (msg + "\n"))
        if tty and n_done >= total:
            stream.write("\n")
        stream.flush()

    return show


def assemble(plan: Plan, parts: Sequence[dict[str, np.ndarray]], start: int = 0) -> tuple[pd.DataFrame, dict]:
    """Build the result table and alarm arrays from chunk outputs (in order)."""
    cat = {k: np.concatenate([p_[k] for p_ in parts], axis=0) for k in parts[0] if k != "compile_s"}
    cfg, info = plan.cfg, plan.info
    N = cat["status"].shape[0]
    p = cfg.p
    K = cfg.n_steps
    tab: dict[str, Any] = {"realization": np.arange(start, start + N)}
    F = cfg.n_faults
    typ = cat["fault_type"].reshape(N, F)
    if F:
        act = typ != NONE
        on = np.where(act, cat["fault_onset"].reshape(N, F), np.inf)
        prim = np.argmin(on, axis=1)
        rows = np.arange(N)
        has = act[rows, prim]
        g = lambda key: cat[key].reshape(N, F)[rows, prim]  # noqa: E731
        tab["fault_sensor"] = np.where(has, g("fault_sensor"), -1).astype(int)
        tab["fault_type"] = np.where(has, np.array(FAULT_TYPES, dtype=object)[g("fault_type")], "none")
        tab["magnitude"] = np.where(has, g("fault_magnitude"), 0.0)
        tab["onset"] = np.where(has, g("fault_onset"), np.inf)
        tab["end"] = np.where(has, g("fault_end"), np.inf)
        tab["frequency"] = np.where(has, g("fault_frequency"), 0.0)
        tab["n_faults"] = act.sum(axis=1)
    else:
        tab.update({"fault_sensor": np.full(N, -1), "fault_type": np.full(N, "none", dtype=object),
                    "magnitude": np.zeros(N), "onset": np.full(N, np.inf), "end": np.full(N, np.inf),
                    "frequency": np.zeros(N), "n_faults": np.zeros(N, int)})
    tab["status"] = np.array(STATUS, dtype=object)[cat["status"]]
    nan_if_empty = lambda v: np.where(np.isneginf(v), np.nan, v)  # noqa: E731
    pk = np.asarray(cat["pk"], dtype=float)
    for k in range(p):
        tab[f"r{k}_peak_pre"] = nan_if_empty(pk[:, 0, k])
        tab[f"r{k}_peak_post"] = nan_if_empty(pk[:, 1, k])
        tab[f"r{k}_ppeak_pre"] = nan_if_empty(pk[:, 2, k])
        tab[f"r{k}_ppeak_post"] = nan_if_empty(pk[:, 3, k])
    k_on = np.minimum(cat["k_onset"].astype(np.int64), K)
    n_pre = np.clip(k_on - plan.k_start, 0, None)
    n_post = K - np.maximum(k_on, plan.k_start)
    trk = np.asarray(cat["trk"], dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        for j, name in enumerate(info["tracked"]):
            tab[f"track_{name}_rmse_pre"] = np.where(n_pre > 0, np.sqrt(trk[:, 0, j] / np.maximum(n_pre, 1)), np.nan)
            tab[f"track_{name}_rmse_post"] = np.where(n_post > 0, np.sqrt(trk[:, 1, j] / np.maximum(n_post, 1)),
                                                      np.nan)
            tab[f"track_{name}_peak_pre"] = nan_if_empty(trk[:, 2, j])
            tab[f"track_{name}_peak_post"] = nan_if_empty(trk[:, 3, j])
    if F > 1:
        for i in range(F):
            tab[f"slot{i}_type"] = np.array(FAULT_TYPES, dtype=object)[typ[:, i]]
            for fld in ("sensor", "magnitude", "onset", "end", "frequency"):
                tab[f"slot{i}_{fld}"] = cat[f"fault_{fld}"].reshape(N, F)[:, i]
    table = pd.DataFrame(tab)
    al = np.asarray(cat["alarm"], dtype=float)
    alarms = {"thresholds": plan.thresholds.copy(), "first_alarm_pre": al[:, 0], "first_alarm_post": al[:, 1],
              "alarm_time_pre": al[:, 2]}
    return table, alarms


def simulate_traces(plan: Plan, count: int, start: int = 0) -> dict[str, np.ndarray]:
    """Full time series of realizations ``start .. start+count-1`` (for plots; memory ``count x K``).

    Returns arrays ``t (K,)``, ``w (K, t)``, ``x`` (count, K, 12, physical), ``xhat``
    (count, K, 12, physical, from the main observer), ``y`` (count, K, p),
    ``u`` (count, K, 4), ``r`` (count, K, p), ``d`` (count, K), ``rho`` (count, K, h),
    ``f`` (count, K, F).
    """
    real, _ = realization_inputs(plan, start, count)
    args = (plan.D, plan.init, real, _shared(plan), plan.ks, plan.ws)
    _, out = _trace_jit(plan.cfg, *args)
    n = plan.cfg.n
    T2 = jnp.asarray(plan.info["T2"], out["s"].dtype)
    xi_hat = out["s"][..., :n] + out["y"] @ T2.T
    coords = plan.cfg.coordinates
    xhat = jax.vmap(jax.vmap(lambda v: from_design_state(v, coords)))(xi_hat)
    res = {k: np.asarray(out[k]) for k in ("x", "y", "u", "r", "d", "f", "rho")}
    res["xhat"] = np.asarray(xhat)
    res["t"] = plan.ks * plan.cfg.dt
    res["w"] = np.asarray(plan.ws)
    return res


def simulate(design, scenario: Scenario | str, n: int, seed: int = 0, *, chunk: int = 1024,
             thresholds: Any = None, persistence: int = DEFAULT_PERSISTENCE, dtype: str = "float64",
             traces: int = 0, horizon: float | None = None, dt: float | None = None,
             eval_start: float | None = None, layout: str = "fused", devices: int = 1,
             chunk_dir: str | Path | None = None, progress: bool | Callable | None = None) -> SimResult:
    """Monte Carlo closed-loop simulation of ``n`` realizations of a scenario.

    Parameters
    ----------
    design : Design
        Loaded or synthesized design (``.arrays``, ``.meta``, ``.hash``).
    scenario : Scenario or str
        A :class:`~lpvjax.scenarios.Scenario`, a built-in name or a TOML path.
    n : int
        Number of realizations (indices ``0 .. n-1``).
    seed : int
        Base seed (realization ``r`` uses ``fold_in(PRNGKey(seed), r)``).
    chunk : int
        Realizations per compiled call (memory is bounded by ``chunk``; results do not depend on it).
    thresholds : array_like, optional
        ``(p,)`` thresholds (column 0 of the grid) or a full ``(p, J)`` grid; default log-spaced grid.
    persistence : int
        Consecutive samples above a threshold that raise an alarm (static).
    dtype : {"float64", "float32"}
    traces : int
        Also return full time series of the first ``traces`` realizations.
    horizon, dt, eval_start : float, optional
        Override the scenario's values.
    layout : {"fused", "blocks"}
        Observer update as one fused block product or one product per observer (same numbers).
    devices : int
        Split each chunk over this many JAX devices with ``pmap`` (CPU: needs
        ``XLA_FLAGS=--xla_force_host_platform_device_count=N``).
    chunk_dir : path, optional
        Save each finished chunk there (atomically) and reuse chunks already
        there (resume); refuses chunks of a different configuration.
    progress : bool or callable, optional
        ``True``: progress bar on stderr; a callable gets ``(chunks_done, realizations_done, elapsed_s)``.

    Returns
    -------
    SimResult

    Raises
    ------
    ConfigError, DesignFileError, SimulationError
    """
    from .io import atomic_savez, atomic_write_json, config_hash, versions

    t_wall = time.perf_counter()
    plan = make_plan(design, scenario, n, seed, chunk=chunk, thresholds=thresholds, persistence=persistence,
                     dtype=dtype, horizon=horizon, dt=dt, eval_start=eval_start, layout=layout, devices=devices)
    conf = plan.config()
    chash = config_hash(conf)
    store = None
    if chunk_dir is not None:
        store = Path(chunk_dir)
        store.mkdir(parents=True, exist_ok=True)
        cfile = store / "config.json"
        if cfile.exists():
            import json

            old = json.loads(cfile.read_text()).get("config_hash")
            if old != chash:
                raise ConfigError(f"{store} holds chunks of another configuration (hash {old}, now {chash}); "
                                  "use a fresh --out folder or delete its chunks/")
        else:
            atomic_write_json(cfile, {"config_hash": chash, "config": conf})
    show = _progress_printer(n) if progress is True else (progress if callable(progress) else None)
    parts, compile_s, computed, resumed = [], 0.0, 0, 0
    starts = list(range(0, n, plan.chunk))
    t_run = time.perf_counter()
    done = 0
    for ci, a in enumerate(starts):
        cnt = min(plan.chunk, n - a)
        path = store / f"chunk_{ci:06d}.npz" if store is not None else None
        if path is not None and path.exists():
            with np.load(path, allow_pickle=False) as z:
                part = {k: z[k] for k in z.files}
            resumed += 1
        else:
            part = run_chunk(plan, a, cnt)
            compile_s += float(part["compile_s"])
            computed += 1
            if path is not None:
                atomic_savez(path, **part)
        parts.append(part)
        done += cnt
        if show is not None:
            show(ci + 1, done, time.perf_counter() - t_run)
    table, alarms = assemble(plan, parts)
    del parts
    bad = table["status"] != "ok"
    wall = time.perf_counter() - t_wall
    run_s = max(time.perf_counter() - t_run - compile_s, 1e-12)
    meta = {
        "persistence": plan.cfg.persistence, "eval_start": plan.scenario.eval_start,
        "horizon": plan.scenario.horizon, "dt": plan.scenario.dt, "n_steps": plan.cfg.n_steps, "seed": plan.seed,
        "n": n, "chunk": plan.chunk, "dtype": dtype, "layout": layout, "devices": devices,
        "scenario": plan.scenario.to_dict(), "scenario_name": plan.scenario.name,
        "design_hash": plan.design_hash, "config_hash": chash,
        "sensors": plan.info["sensors"], "tracked": plan.info["tracked"],
        "incidence": np.asarray(_arr(design)["incidence"]).tolist(),
        "status_counts": {s: int((table["status"] == s).sum()) for s in STATUS},
        "versions": versions(), "wall_s": wall, "compile_s": compile_s,
        "realizations_per_s": (n - resumed * plan.chunk) / run_s if computed else None,
        "chunks_computed": computed, "chunks_resumed": resumed,
    }
    if bad.any():
        meta["warning"] = f"{int(bad.sum())} realizations not ok (diverged/nonfinite): flagged in 'status'"
    tr = simulate_traces(plan, min(traces, n)) if traces else None
    return SimResult(table=table, alarms=alarms, meta=meta, traces=tr)
