"""Plain NumPy reference of one realization (a check of the JAX batch, not a fast path).

Everything here is written again from the equations, without the JAX code:
its own Eq. 3 right-hand side, RK4, scheduling (Eq. 47), heading-frame
coordinate maps (paper-notes §15), fault signals (Eq. 33), observers on the raw
design arrays (Eq. 6, 34, 35, not the fused matrices of :mod:`lpvjax.sim.prepare`),
controller (Eq. 9) and the streaming evaluation, in a Python loop over time.
Only the random numbers are shared: the disturbance and noise sequences come
from :func:`lpvjax.sim.rng.disturbance_sequence` / ``noise_sequence`` and the
fault slots from :meth:`lpvjax.sim.scenarios.Scenario.realize`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..design.directions import fault_directions
from ..design.model import QuadrotorParams
from .faults import BIAS, DRIFT, GAIN, INTERMITTENT, NONE, SINUSOID, STUCK, STEP_SLACK
from .rng import disturbance_sequence, gust_sequence, noise_sequence, walk_sequence
from .uncertainty import draw_plant, gust_coefficients, sensor_levels

STATUS = ("ok", "diverged", "nonfinite")


def np_dynamics(x: np.ndarray, u: np.ndarray, prm) -> np.ndarray:
    """Eq. 3 (paper-notes §1–2) in NumPy, state order of Eq. 1."""
    m, g, Ix, Iy, Iz, d = prm.mass, prm.g, prm.Ix, prm.Iy, prm.Iz, prm.arm
    psi, th, ph = x[3], x[4], x[5]
    p, q, r = x[9], x[10], x[11]
    cps, sps = math.cos(psi), math.sin(psi)
    cth, sth = math.cos(th), math.sin(th)
    cph, sph = math.cos(ph), math.sin(ph)
    u1 = u[0]
    return np.array([
        x[6], x[7], x[8],
        (q * sph + r * cph) / cth,
        q * cph - r * sph,
        p + (q * sph + r * cph) * sth / cth,
        -(cph * cps * sth + sph * sps) * u1 / m,
        -(cph * sth * sps - cps * sph) * u1 / m,
        g - cth * cph * u1 / m,
        (Iy - Iz) / Ix * q * r + d / Ix * u[1],
        (Iz - Ix) / Iy * p * r + d / Iy * u[2],
        (Ix - Iy) / Iz * p * q + u[3] / Iz,
    ])


class _Prm:
    """Table 1 attributes of one realization's plant vector (mass, Ix, Iy, Iz, arm, ...)."""

    def __init__(self, pv: np.ndarray, g: float) -> None:
        self.mass, self.Ix, self.Iy, self.Iz, self.arm = (float(v) for v in pv[:5])
        self.g = g


def np_plant(x: np.ndarray, u: np.ndarray, pv: np.ndarray, g: float) -> np.ndarray:
    """The realization's plant: Eq. 3 with its parameters, thrust/torque coefficients and linear drag."""
    ue = np.asarray(u, float) * np.array([pv[5], pv[5], pv[5], pv[6]])
    dx = np_dynamics(x, ue, _Prm(pv, g))
    dx[6:9] -= pv[7] / pv[0] * x[6:9]
    return dx


def np_rk4(x, u, dt, prm, extra, pv=None):
    if pv is None:
        f = lambda z: np_dynamics(z, u, prm) + extra  # noqa: E731
    else:
        f = lambda z: np_plant(z, u, pv, prm.g) + extra  # noqa: E731
    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def np_scheduling(psi: float, verts: np.ndarray, sigma: float) -> np.ndarray:
    mu = np.array([math.exp(-0.5 * ((psi - v) / sigma) ** 2) for v in verts])
    if mu.sum() == 0.0:  # far from every vertex: fall back to the log-domain form
        a = -0.5 * ((psi - verts) / sigma) ** 2
        mu = np.exp(a - a.max())
    return mu / mu.sum()


def _S(psi: float) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, s], [s, -c]])


def np_to_design(x: np.ndarray, coords: str) -> np.ndarray:
    if coords == "paper":
        return x.copy()
    S = _S(x[3])
    xi = x.copy()
    xi[4:6] = -S @ x[[4, 5]]
    xi[9:11] = -S @ x[[10, 9]]
    return xi


def np_from_design(xi: np.ndarray, coords: str) -> np.ndarray:
    if coords == "paper":
        return xi.copy()
    S = _S(xi[3])
    x = xi.copy()
    x[4:6] = -S @ xi[4:6]
    qp = -S @ xi[9:11]
    x[10], x[9] = qp[0], qp[1]
    return x


def np_to_physical(mu: np.ndarray, psi: float, coords: str, prm) -> np.ndarray:
    if coords == "paper":
        return mu.copy()
    ibar = 0.5 * (prm.Ix + prm.Iy)
    w = -_S(psi) @ mu[1:3] * (prm.arm / ibar)
    return np.array([mu[0], w[1] * prm.Ix / prm.arm, w[0] * prm.Iy / prm.arm, mu[3]])


def np_to_design_input(u: np.ndarray, psi: float, coords: str, prm) -> np.ndarray:
    if coords == "paper":
        return u.copy()
    ibar = 0.5 * (prm.Ix + prm.Iy)
    v = -_S(psi) @ np.array([prm.arm / prm.Iy * u[2], prm.arm / prm.Ix * u[1]]) * (ibar / prm.arm)
    return np.array([u[0], v[0], v[1], u[3]])


def np_fault(typ, k, t, k_on, k_end, onset, a, freq, duty, y_s, stuck):
    """Fault signal of one slot (Eq. 33, table in :mod:`lpvjax.sim.faults`)."""
    if k < k_on:
        stuck = y_s
    if typ == NONE or not (k_on <= k < k_end):
        return 0.0, stuck
    tau = t - onset
    if typ == BIAS:
        return a, stuck
    if typ == DRIFT:
        return a * tau, stuck
    if typ == SINUSOID:
        return a * math.sin(2 * math.pi * freq * tau), stuck
    if typ == STUCK:
        return stuck - y_s, stuck
    if typ == GAIN:
        return a * y_s, stuck
    if typ == INTERMITTENT:
        ph = freq * tau
        return (a if ph - math.floor(ph) < duty else 0.0), stuck
    raise ValueError(typ)


def _step_index(t: float, dt: float, K: int) -> int:
    if not math.isfinite(t):
        return K + 1
    return int(min(max(math.ceil(t / dt - STEP_SLACK), 0), K + 1))


def _glr(early: np.ndarray, V: np.ndarray, mu: np.ndarray, sd: np.ndarray) -> int:
    """The directional choice, written again: least squares of the normalized onset response on each
    normalized direction with a non-negative amplitude."""
    z = (early - mu) / sd
    errs = []
    for j in range(V.shape[1]):
        v = V[:, j] / sd
        a = max(float(z @ v), 0.0) / float(v @ v)
        errs.append(float(np.sum((z - a * v) ** 2)))
    return int(np.argmin(errs))


def reference_run(design, scenario, index: int, seed: int, thresholds: np.ndarray, persistence: int,
                  keep_traces: bool = False, plant: str = "nonlinear", early_window: float = 0.1,
                  onset_noise: tuple | None = None, detector: str = "gos", calibration: dict | None = None,
                  cusum_drift: float = 0.5) -> dict[str, Any]:
    """Simulate realization ``index`` of ``scenario`` with a Python loop.

    ``plant="nonlinear"`` (default) integrates Eq. 3 as the JAX batch does;
    ``plant="linear"`` integrates the design's own LPV model (Eq. 4) in
    design coordinates, ``xi' = sum_i rho_i(psi) (A_i xi + B_i mu~ + R_i d)``,
    with the design input applied exactly: on it the GOS residuals are
    exactly decoupled from the input and from the sensor each member omits.

    With ``scenario.reconfigure`` not ``"off"`` the on-line supervisor of :mod:`lpvjax.sim.supervisor` is
    written again here (operating thresholds: column 0 of ``thresholds``; ``onset_noise = (mean, std)``).
    ``detector`` (with ``calibration``, :mod:`lpvjax.sim.detectors`) chooses the statistic the evaluation
    scores; the plant parameters, white and random-walk sensor errors and the gust of
    :mod:`lpvjax.sim.uncertainty` are applied from their equations.

    Returns a dict with ``status``, ``peak_pre``, ``peak_post``, ``ppeak_pre``, ``ppeak_post``, ``peak_early`` (p,),
    ``first_alarm_pre``, ``first_alarm_post``, ``alarm_time_pre`` (p, J),
    ``track_rmse_pre``, ``track_rmse_post``, ``track_peak_pre``, ``track_peak_post`` (t,),
    and, with ``keep_traces``, ``x``, ``y``, ``u``, ``r`` (K, ...).
    """
    A = {k: np.asarray(v) for k, v in design.arrays.items()}
    meta = design.meta
    prm = QuadrotorParams(**meta["config"]["params"])
    pv = draw_plant(scenario.plant, prm, seed, index, 1)[0]      # the realization's plant
    coords = meta.get("coordinates", "heading")
    sensors = list(meta["sensors"])
    tracked = list(meta["tracked"])
    sidx = [int(i) for i in A["sensor_idx"]]
    tidx = [int(i) for i in A["tracked_idx"]]
    p, n = A["C"].shape
    t_n = len(tidx)
    verts, sigma = A["psi_vertices"], float(A["sigma"])
    u_eq = A["u_eq"]
    Dd = A["Dd"][:, 0]
    Rphys = A["R"][0, :, 0]
    K = scenario.n_steps
    dt = scenario.dt
    psi_i = sensors.index("psi")
    drawn = scenario.realize(sensors, index, 1, seed)
    F = drawn["type"].shape[1]
    slots = [dict(type=int(drawn["type"][0, i]), sensor=int(drawn["sensor"][0, i]),
                  onset=float(drawn["onset"][0, i]), end=float(drawn["end"][0, i]),
                  a=float(drawn["magnitude"][0, i]), freq=float(drawn["frequency"][0, i]),
                  duty=float(drawn["duty"][0, i])) for i in range(F)]
    for s in slots:
        act = s["type"] != NONE
        s["k_on"] = _step_index(s["onset"] if act else math.inf, dt, K)
        s["k_end"] = _step_index(s["end"] if act else math.inf, dt, K)
        if not act:
            s["onset"] = 0.0
    k_onset = min([s["k_on"] for s in slots if s["type"] != NONE], default=K + 1)
    k_onset = min(k_onset, _step_index(scenario.split_at, dt, K))   # the split: min(onsets, split_at)
    k_early = int(round(early_window / dt))
    k_start = _step_index(scenario.eval_start, dt, K)
    ds = 1.0 if scenario.disturbance_on in ("both", "sensors") else 0.0    # where d enters
    dd = 1.0 if scenario.disturbance_on in ("both", "dynamics") else 0.0
    d_seq = disturbance_sequence(seed, index, K, scenario.hold_steps, scenario.amplitude)
    n_seq = noise_sequence(seed, index, K, p, sensor_levels(scenario.noise_std, sensors, "noise_std"))
    b_seq = walk_sequence(seed, index, K, p, sensor_levels(scenario.walk_std, sensors, "walk_std"), dt)
    if scenario.gusty:
        g_seq = gust_sequence(seed, index, K, *gust_coefficients(scenario.gust_std, scenario.gust_tau, dt))
    else:
        g_seq = np.zeros((K, 3))
    if detector == "innovation":
        det_mu, det_sc = np.zeros(p), 1.0 / np.asarray(calibration["innov_rms"], float)
    elif detector == "cusum":
        det_mu, det_sc = np.asarray(calibration["r_mean"], float), 1.0 / np.asarray(calibration["r_std"], float)
    cus = np.zeros(p)
    mom = np.zeros((3, p))
    w_seq = scenario.reference_at(np.arange(K) * dt, tracked)
    bounds = scenario.saturation_bounds()
    members = [{"N": A[f"bank{k}_N"], "G": A[f"bank{k}_G"], "L": A[f"bank{k}_L"], "T2": A[f"bank{k}_T2"],
                "W": A[f"bank{k}_W"], "C": A[f"bank{k}_C"], "Q": A[f"bank{k}_Q"],
                "sel": A[f"bank{k}_sensors"].astype(int)} for k in range(p)]
    Kc = A["controller_K"]
    N0, G0, L0, T2 = A["observer_N"], A["observer_G"], A["observer_L"], A["observer_T2"]

    def sense(x, k, stuck):
        t = k * dt
        yc = x[sidx] + Dd * (ds * d_seq[k]) + n_seq[k] + b_seq[k]
        y = yc.copy()
        for i, s in enumerate(slots):
            if s["type"] == NONE:
                continue
            f, stuck[i] = np_fault(s["type"], k, t, s["k_on"], s["k_end"], s["onset"], s["a"], s["freq"],
                                   s["duty"], yc[s["sensor"]], stuck[i])
            y[s["sensor"]] += f
        return y, stuck

    x = np.asarray(drawn["x0"][0], float).copy()
    yc0 = x[sidx] + Dd * (ds * d_seq[0]) + n_seq[0] + b_seq[0]
    stuck = [yc0[s["sensor"]] if s["type"] != NONE else 0.0 for s in slots]
    y0, stuck = sense(x, 0, stuck)
    xhat0 = np.asarray(scenario.xhat0, float).copy()
    if scenario.estimate_init == "measured":   # measured components of x_hat(0) from y(0)
        xhat0[sidx] = y0
    xi_hat0 = np_to_design(xhat0, coords)
    yaw = np.array([y0[psi_i], 0.0])          # yaw-channel observer [psi_hat, r_hat]
    z = xi_hat0 - T2 @ y0
    zb = [mb["Q"].T @ xi_hat0 - mb["T2"] @ y0[mb["sel"]] for mb in members]
    eps = np.zeros(t_n)
    if scenario.integrator_init == "bumpless":   # mu~(0) = 0 (docs/interfaces.md)
        rho0 = np_scheduling(y0[psi_i], verts, sigma)
        Kb = sum(rho0[j] * Kc[j] for j in range(len(rho0)))
        fb0 = np_to_design(x, coords) if scenario.state_feedback == "true" else z + T2 @ y0
        eps = -np.linalg.solve(Kb[:, n:], Kb[:, :n] @ fb0)
    J = thresholds.shape[1]
    rc = getattr(scenario, "reconfigure", "off")
    if rc != "off":   # the on-line supervisor (lpvjax.sim.supervisor)
        Vd = fault_directions(A)
        s_mu, s_sd = (np.asarray(v, float) for v in onset_noise)
        s_c = thresholds[:, 0]
        Pv = [np.eye(n) - mb["Q"] @ mb["Q"].T for mb in members]
    mode, k_alarm, iso, n_dec = 0, K + 1, -1, 0
    early_on = np.full(p, -np.inf)
    binn, corr = np.zeros(p), np.zeros(p)
    t_alarm = t_dec = math.inf
    xdr = z + T2 @ y0
    tilt_pre = tilt_post = -np.inf
    hist: list[np.ndarray] = []
    out = {"peak_pre": np.full(p, -np.inf), "peak_post": np.full(p, -np.inf), "ppeak_pre": np.full(p, -np.inf),
           "ppeak_post": np.full(p, -np.inf), "peak_early": np.full(p, -np.inf), "first_alarm_pre": np.full((p, J), np.inf),
           "first_alarm_post": np.full((p, J), np.inf), "alarm_time_pre": np.zeros((p, J))}
    sse_pre, sse_post = np.zeros(t_n), np.zeros(t_n)
    tpk_pre, tpk_post = np.full(t_n, -np.inf), np.full(t_n, -np.inf)
    n_pre = n_post = 0
    status = 0
    tr: dict[str, list] = {"x": [], "y": [], "u": [], "r": []}
    for k in range(K):
        t = k * dt
        y, stuck = sense(x, k, stuck)
        y = y - corr
        use_yaw = scenario.input_rotation == "yaw_observer"
        rho = np_scheduling(yaw[0] if use_yaw else y[psi_i], verts, sigma)
        xhat = z + T2 @ y
        r = np.zeros(p)
        for j, mb in enumerate(members):
            yk = y[mb["sel"]]
            zhat = zb[j] + mb["T2"] @ yk
            r[j] = np.linalg.norm(mb["W"] @ (yk - mb["C"] @ zhat))          # Eq. 35
        innov = y - A["C"] @ xhat                                           # main observer's output error
        if detector == "innovation":
            q = np.abs(innov) * det_sc
        elif detector == "cusum":
            cus = np.maximum(cus + (r - det_mu) * det_sc - cusum_drift, 0.0) if k >= k_start else np.zeros(p)
            q = cus.copy()
        else:
            q = r
        nominal, decided = True, False
        if rc != "off":
            win = (hist + [r])[-persistence:]
            win = win + [np.zeros(p)] * (persistence - len(win))
            pr_now = np.min(np.array(win), axis=0)
            if k >= k_start and mode == 0 and np.any(pr_now > s_c):
                mode, k_alarm, t_alarm = 1, k, t
            if mode == 1:
                early_on = np.maximum(early_on, r)
                binn = binn + (y - xdr[sidx])
                if k >= k_alarm + k_early - 1:
                    decided, iso, t_dec, n_dec = True, _glr(early_on, Vd, s_mu, s_sd), t, n_dec + 1
                    mode = 3 if rc == "accommodate" else 2
                    if rc == "accommodate":
                        corr[iso] += binn[iso] / (k - k_alarm + 1)
            nominal = mode == 0 or (mode == 3 and not decided)
        if nominal:
            fb = np_to_design(x, coords) if scenario.state_feedback == "true" else xhat
        elif mode == 2:
            mb = members[iso]
            fb = mb["Q"] @ (zb[iso] + mb["T2"] @ y[mb["sel"]]) + Pv[iso] @ xdr
        else:
            fb = xdr
        xc = np.concatenate([fb, eps])
        mu = sum(rho[j] * (Kc[j] @ xc) for j in range(len(rho)))              # Eq. 9
        psi_u = {"estimated": xhat[3], "yaw_observer": yaw[0], "true": x[3]}.get(scenario.input_rotation, y[psi_i])
        if not nominal and scenario.input_rotation in ("measured", "estimated"):
            psi_u = fb[3]
        u = np_to_physical(u_eq + mu, psi_u, coords, prm)
        if bounds is not None:
            u = np.clip(u, bounds[0], bounds[1])
            mu = np_to_design_input(u, psi_u, coords, prm) - u_eq
        y_t = np.array([y[sidx.index(i)] if i in sidx else xhat[i] for i in tidx]) if nominal else fb[tidx]
        # evaluation at t_k
        in_pre = k_start <= k < k_onset
        in_post = k >= max(k_onset, k_start)
        hist.append(q)
        if len(hist) > persistence:
            hist.pop(0)
        window = hist if len(hist) == persistence else hist + [np.zeros(p)] * (persistence - len(hist))
        pr = np.min(np.array(window), axis=0)
        alarm = pr[:, None] > thresholds
        if in_pre:
            mom += np.array([r, r * r, innov * innov])
            out["peak_pre"] = np.maximum(out["peak_pre"], q)
            out["ppeak_pre"] = np.maximum(out["ppeak_pre"], pr)
            out["first_alarm_pre"] = np.where(alarm & np.isinf(out["first_alarm_pre"]), t, out["first_alarm_pre"])
            out["alarm_time_pre"] = out["alarm_time_pre"] + np.where(alarm, dt, 0.0)
        if in_post and k < k_onset + k_early:
            out["peak_early"] = np.maximum(out["peak_early"], q)
        if in_post:
            out["peak_post"] = np.maximum(out["peak_post"], q)
            out["ppeak_post"] = np.maximum(out["ppeak_post"], pr)
            out["first_alarm_post"] = np.where(alarm & np.isinf(out["first_alarm_post"]), t, out["first_alarm_post"])
        e = x[tidx] - w_seq[k]
        tilt = max(abs(x[4]), abs(x[5]))
        if in_pre:
            tilt_pre = max(tilt_pre, tilt)
        if in_post:
            tilt_post = max(tilt_post, tilt)
        if in_pre:
            sse_pre += e * e
            tpk_pre = np.maximum(tpk_pre, np.abs(e))
            n_pre += 1
        if in_post:
            sse_post += e * e
            tpk_post = np.maximum(tpk_post, np.abs(e))
            n_post += 1
        if keep_traces:
            tr["x"].append(x.copy()), tr["y"].append(y.copy()), tr["u"].append(u.copy()), tr["r"].append(r.copy())
        # updates (plant RK4; observers and integrator explicit Euler)
        if plant == "linear":
            xi = np_to_design(x, coords)
            dk = dd * d_seq[k]

            def flin(v):
                rr = np_scheduling(v[3], verts, sigma)
                return sum(rr[i] * (A["A"][i] @ v + A["B"][i] @ mu + A["R"][i][:, 0] * dk) for i in range(len(rr)))

            k1 = flin(xi)
            k2 = flin(xi + 0.5 * dt * k1)
            k3 = flin(xi + 0.5 * dt * k2)
            k4 = flin(xi + dt * k3)
            x_new = np_from_design(xi + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), coords)
        else:
            gust = np.concatenate([np.zeros(6), g_seq[k], np.zeros(3)])
            x_new = np_rk4(x, u, dt, prm, Rphys * (dd * d_seq[k]) + gust, pv=pv)
        z = z + dt * sum(rho[i] * (N0[i] @ z + G0[i] @ mu + L0[i] @ y) for i in range(len(rho)))
        for j, mb in enumerate(members):
            yk = y[mb["sel"]]
            zb[j] = zb[j] + dt * sum(rho[i] * (mb["N"][i] @ zb[j] + mb["G"][i] @ mu + mb["L"][i] @ yk)
                                     for i in range(len(rho)))
        eps = eps + dt * (w_seq[k] - y_t)
        if use_yaw:
            trust = nominal or (mode == 2 and iso != psi_i)
            innov = (y[psi_i] - yaw[0]) if trust else 0.0
            yaw = yaw + dt * (A["yaw_A"] @ yaw + A["yaw_B"][:, 0] * u[3] + A["yaw_L"][:, 0] * innov)
        if rc != "off":   # the model prediction (Eq. 4) from x_hat (nominal) or from itself, driven by fb
            xdr = (xhat if nominal else xdr) + dt * sum(rho[i] * (A["A"][i] @ fb + A["B"][i] @ mu)
                                                        for i in range(len(rho)))
            if decided and rc == "accommodate":   # observers restart at the prediction, corrected sensors
                yc = y - corr
                z = xdr - T2 @ yc
                zb = [mb["Q"].T @ xdr - mb["T2"] @ yc[mb["sel"]] for mb in members]
        x = x_new
        if status == 0:
            allv = np.concatenate([x, z, *zb, eps])
            if not np.all(np.isfinite(allv)):
                status = 2
            elif np.max(np.abs(x[:3])) > 1e3 or np.max(np.abs(x[4:6])) >= 0.5 * math.pi:
                status = 1
    nan = lambda v: np.where(np.isneginf(v), np.nan, v)  # noqa: E731
    res = {k: nan(v) if k.startswith(("peak", "ppeak")) else v for k, v in out.items()}
    res["status"] = STATUS[status]
    with np.errstate(invalid="ignore", divide="ignore"):
        res["track_rmse_pre"] = np.sqrt(sse_pre / n_pre) if n_pre else np.full(t_n, np.nan)
        res["track_rmse_post"] = np.sqrt(sse_post / n_post) if n_post else np.full(t_n, np.nan)
    res["tilt_peak_pre"], res["tilt_peak_post"] = (float(nan(np.array(v))) for v in (tilt_pre, tilt_post))
    if rc != "off":
        res.update({"online_alarm": t_alarm, "online_isolated": iso, "online_decided": t_dec,
                    "online_decisions": n_dec, "online_correction": corr.copy()})
    with np.errstate(invalid="ignore", divide="ignore"):
        res["moments"] = mom / n_pre if n_pre else np.full((3, p), np.nan)
    res["plant"] = pv
    res["track_peak_pre"] = nan(tpk_pre)
    res["track_peak_post"] = nan(tpk_post)
    if keep_traces:
        res.update({k: np.array(v) for k, v in tr.items()})
    return res
