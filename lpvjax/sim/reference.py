"""Plain NumPy reference of one realization (a check of the JAX batch, not a fast path).

Everything here is written again from the equations, without the JAX code:
its own Eq. 3 right-hand side, RK4, scheduling (Eq. 47), heading-frame
coordinate maps (paper-notes §15), fault signals (Eq. 33), observers on the
design's own matrices (Eq. 6, 34, 35, not the fused matrices of :mod:`lpvjax.sim.prepare`),
controller (Eq. 9) and the streaming evaluation, in a Python loop over time.
Only the random numbers are shared: the disturbance and noise sequences come
from :func:`lpvjax.sim.rng.disturbance_sequence` / ``noise_sequence`` and the
fault slots from :meth:`lpvjax.sim.scenarios.Scenario.realize`.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np

from ..choices import (
    Detector,
    DisturbanceOn,
    EstimateInit,
    InputRotation,
    IntegratorInit,
    Reconfigure,
    Residuals,
    StateFeedback,
    SupervisorMode,
)
from ..design.directions import fault_directions
from ..design.file import as_design
from ..design.model import QuadrotorParams
from ..errors import ConfigError
from .blocks import (
    Signals,
    blocks_for,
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
    stages_for,
    supervisor,
    walk,
    wind,
    yaw_observer,
)
from .blocks import cfar as np_cfar
from .blocks import kinematic_reference as np_kin
from .blocks.plant import DragCoefficients, PlantParams
from .blocks.wind import DrydenParams, reference_sequence, turbulence_normals, wind_params
from .faults import NONE, fault_targets
from .reference_eqs import (
    np_fault,
    np_from_design,
    np_glr,
    np_rk4,
    np_scheduling,
    np_step_index,
    np_to_design,
    np_to_design_input,
    np_to_physical,
)
from .rng import disturbance_sequence, gust_sequence, noise_sequence, walk_sequence
from .uncertainty import draw_plant, gust_coefficients, sensor_levels

STATUS = ("ok", "diverged", "nonfinite")


def reference_run(
    design,
    scenario,
    index: int,
    seed: int,
    thresholds: np.ndarray,
    persistence: int,
    keep_traces: bool = False,
    plant: str = "nonlinear",
    early_window: float = 0.1,
    onset_noise: tuple | None = None,
    detector: str = Detector.GOS,
    calibration: dict | None = None,
    cusum_drift: float = 0.5,
    cfar: tuple[float, float, float] = (np_cfar.DEFAULT_WINDOW, np_cfar.DEFAULT_GUARD, np_cfar.DEFAULT_CLIP),
) -> dict[str, Any]:
    """Simulate realization ``index`` of ``scenario`` with a Python loop.

    ``plant="nonlinear"`` (default) integrates Eq. 3 as the JAX batch does;
    ``plant="linear"`` integrates the design's own LPV model (Eq. 4) in
    design coordinates, ``xi' = sum_i rho_i(psi) (A_i xi + B_i mu~ + R_i d)``,
    with the design input applied exactly: on it the GOS residuals are
    exactly decoupled from the input and from the sensor each member omits.

    With ``scenario.reconfigure`` not ``"off"`` the on-line supervisor of :mod:`lpvjax.sim.blocks.supervisor` is
    written again here (operating thresholds: column 0 of ``thresholds``; ``onset_noise = (mean, std)``).
    ``detector`` (with ``calibration``, :mod:`lpvjax.sim.blocks.detector`) chooses the statistic the evaluation
    scores (``cfar``: the CFARs' window and guard (s) and censoring level); the plant parameters, white and random-walk sensor errors and the gust of
    :mod:`lpvjax.sim.uncertainty` are applied from their equations.

    Returns a dict with ``status``, ``peak_pre``, ``peak_post``, ``ppeak_pre``, ``ppeak_post``, ``peak_early`` (p,),
    ``first_alarm_pre``, ``first_alarm_post``, ``alarm_time_pre``, ``early_alarm`` (the largest statistic over
    the ``early_window`` from each column's first alarm; NaN: none) (p, J),
    ``track_rmse_pre``, ``track_rmse_post``, ``track_peak_pre``, ``track_peak_post`` (t,),
    and, with ``keep_traces``, ``x``, ``y``, ``u``, ``r`` (K, ...).
    """
    c = _setup(
        design,
        scenario,
        index,
        seed,
        thresholds,
        persistence,
        plant,
        early_window,
        onset_noise,
        detector,
        calibration,
        cusum_drift,
        cfar,
    )
    st = _np_init(c)
    ev = _np_init_evaluation(c)
    extra = [name for b in blocks_for(c.used) for name in getattr(b, "TRACES", ())]  # the blocks' own traces
    tr: dict[str, list] = {n: [] for n in ["x", "y", "u", "r", *extra]} if keep_traces else {}
    stages = [(s, reference_of(s)) for s in stages_for(c.used)]  # the JAX step's stages, each written again
    for k in range(c.K):
        sig = SimpleNamespace(**dict.fromkeys(Signals._fields), k=k, t=k * c.dt, nominal=True, decided=False)
        for _, fn in stages:
            fn(c, st, ev, sig)
        for name, v in tr.items():
            if getattr(sig, name) is not None:  # a block's signal this configuration does not make
                v.append(np.array(getattr(sig, name), float))
    return _np_result(c, st, ev, {k: v for k, v in tr.items() if v} if keep_traces else None)


def _setup(
    design,
    scenario,
    index,
    seed,
    thresholds,
    persistence,
    plant,
    early_window,
    onset_noise,
    detector,
    calibration,
    cusum_drift,
    cfar: tuple[float, float, float] = (np_cfar.DEFAULT_WINDOW, np_cfar.DEFAULT_GUARD, np_cfar.DEFAULT_CLIP),
) -> SimpleNamespace:
    """Everything the loop reads: the design's parts, the realization's faults, plant and random sequences."""
    d = as_design(design)
    meta, mdl = d.meta, d.model
    c = SimpleNamespace(
        model=mdl,
        yaw=d.yaw,
        thresholds=thresholds,
        persistence=persistence,
        plant=plant,
        sc=scenario,
        detector=detector,
        cusum_drift=cusum_drift,
    )
    c.prm = QuadrotorParams(**meta["config"]["params"])
    row = draw_plant(scenario.plant, c.prm, seed, index, 1)[0]
    c.pv = PlantParams.from_table(row)  # the realization's plant
    c.coords = meta.get("coordinates", "heading")
    sensors = list(meta["sensors"])
    c.sidx = [int(i) for i in mdl.sensor_idx]
    c.tidx = [int(i) for i in mdl.tracked_idx]
    c.p, c.n = np.shape(mdl.C)
    c.verts, c.sigma, c.u_eq = np.asarray(mdl.psi_vertices), float(mdl.sigma), np.asarray(mdl.u_eq)
    c.Dd, c.Rphys = np.asarray(mdl.Dd)[:, 0], np.asarray(mdl.R)[0, :, 0]
    K = c.K = scenario.n_steps
    dt = c.dt = scenario.dt
    c.psi_i = sensors.index("psi")
    c.use_yaw = scenario.input_rotation == InputRotation.YAW_OBSERVER
    reads_imu = d.residuals == Residuals.IMU
    c.slots, c.x0 = _fault_slots(scenario, sensors, fault_targets(sensors, reads_imu), index, seed, dt, K)
    k_onset = min([s["k_on"] for s in c.slots if s["type"] != NONE], default=K + 1)
    c.k_onset = min(k_onset, np_step_index(scenario.split_at, dt, K))  # the split: min(onsets, split_at)
    c.k_early = int(round(early_window / dt))
    c.k_start = np_step_index(scenario.eval_start, dt, K)
    c.ds = (
        1.0 if scenario.disturbance_on in (DisturbanceOn.BOTH, DisturbanceOn.SENSORS) else 0.0
    )  # where d enters
    c.dd = 1.0 if scenario.disturbance_on in (DisturbanceOn.BOTH, DisturbanceOn.DYNAMICS) else 0.0
    c.d_seq = disturbance_sequence(seed, index, K, scenario.hold_steps, scenario.amplitude)
    c.n_seq = noise_sequence(seed, index, K, c.p, sensor_levels(scenario.noise_std, sensors, "noise_std"))
    c.b_seq = walk_sequence(seed, index, K, c.p, sensor_levels(scenario.walk_std, sensors, "walk_std"), dt)
    if scenario.gusty:
        c.g_seq = gust_sequence(seed, index, K, *gust_coefficients(scenario.gust_std, scenario.gust_tau, dt))
    else:
        c.g_seq = np.zeros((K, 3))
    c.wind_seq, c.rotor = None, None
    if (
        getattr(scenario, "wind", None) is not None
    ):  # the realization's Dryden filters, its normals, the NumPy loop
        prm, rotor = wind_params(scenario.wind, seed, index, 1, dt)
        c.wind_seq = reference_sequence(
            DrydenParams(*(np.asarray(a)[0] for a in prm)), turbulence_normals(seed, index, K)
        )
        c.rotor = DragCoefficients(*(float(np.asarray(a)[0]) for a in rotor))
    if detector == Detector.INNOVATION:
        c.det_mu, c.det_sc = np.zeros(c.p), 1.0 / np.asarray(calibration["innov_rms"], float)
    elif detector == Detector.CUSUM:
        c.det_mu, c.det_sc = (
            np.asarray(calibration["r_mean"], float),
            1.0 / np.asarray(calibration["r_std"], float),
        )
    elif detector in np_cfar.WINDOWED:  # the windows over the whole flight, from their definition
        c.det_sc = np_cfar.nominal_rms(calibration, c.p)
        c.cfar_w, c.cfar_g = np_cfar.window_steps(cfar[0], cfar[1], dt)
        c.cfar_clip = cfar[2]
        c.cfar_q, c.cfar_kept = np.zeros((K, c.p)), np.zeros((K, c.p))
    c.w_seq = scenario.reference_at(np.arange(K) * dt, list(meta["tracked"]))
    c.bounds = scenario.saturation_bounds()
    c.members = d.bank  # MemberDesign: N, G, L, T2, W, C, Q and the sensors it reads (selection)
    c.Kc = d.controller.K
    c.N0, c.G0, c.L0, c.T2 = d.observer.N, d.observer.G, d.observer.L, d.observer.T2
    c.rc = getattr(scenario, "reconfigure", Reconfigure.OFF)
    if c.rc != Reconfigure.OFF:  # the on-line supervisor (lpvjax.sim.blocks.supervisor)
        c.Vd = fault_directions(d)
        c.s_mu, c.s_sd = (np.asarray(v, float) for v in onset_noise)
        c.s_c = thresholds[:, 0]
        c.Pv = [np.eye(c.n) - mb.Q @ mb.Q.T for mb in c.members]
    np_kin.setup(c, design, scenario, seed, index)
    if c.rc == Reconfigure.REPLACE and c.kin is None:
        raise ConfigError("scenario.reconfigure = 'replace' needs a design with residuals 'imu'")
    c.used = SimpleNamespace(  # what picks the blocks (their ``used``)
        walk=scenario.walking,
        gust=scenario.gusty,
        wind=getattr(scenario, "wind", None) is not None,
        input_rotation=scenario.input_rotation,
        reconfigure=c.rc,
        residuals="paper" if c.kin is None else "imu",
        tables=tuple(name for name, _ in getattr(scenario, "tables", ())),
    )
    for b in blocks_for(c.used):  # the blocks that declare their own NumPy set-up
        if hasattr(b, "reference_setup"):
            b.reference_setup(c, scenario, seed, index)
    return c


def _fault_slots(scenario, sensors, targets, index, seed, dt, K):
    """The realization's fault slots (with their onset and end samples) and initial state."""
    drawn = scenario.realize(sensors, index, 1, seed, targets)
    F = drawn["type"].shape[1]
    slots = [
        dict(
            type=int(drawn["type"][0, i]),
            sensor=int(drawn["sensor"][0, i]),
            onset=float(drawn["onset"][0, i]),
            end=float(drawn["end"][0, i]),
            a=float(drawn["magnitude"][0, i]),
            freq=float(drawn["frequency"][0, i]),
            duty=float(drawn["duty"][0, i]),
        )
        for i in range(F)
    ]
    for s in slots:
        act = s["type"] != NONE
        s["k_on"] = np_step_index(s["onset"] if act else math.inf, dt, K)
        s["k_end"] = np_step_index(s["end"] if act else math.inf, dt, K)
        if not act:
            s["onset"] = 0.0
    return slots, np.asarray(drawn["x0"][0], float).copy()


def _np_clean(c, x, k):
    """Eq. 33 without the faults."""
    return x[c.sidx] + c.Dd * (c.ds * c.d_seq[k]) + c.n_seq[k] + c.b_seq[k]


def _np_sense(c, x, k, stuck):
    """Eq. 33: the sensors at sample ``k`` and the stuck-at values."""
    t = k * c.dt
    yc = _np_clean(c, x, k)
    y = yc.copy()
    for i, s in enumerate(c.slots):
        if s["type"] == NONE or s["sensor"] >= c.p:  # the IMU's slots: _np_imu_faults
            continue
        f, stuck[i] = np_fault(
            s["type"],
            k,
            t,
            s["k_on"],
            s["k_end"],
            s["onset"],
            s["a"],
            s["freq"],
            s["duty"],
            yc[s["sensor"]],
            stuck[i],
        )
        y[s["sensor"]] += f
    return y, stuck


def _np_init(c) -> SimpleNamespace:
    """The initial states of the plant, sensors, observers, integrator, yaw observer and supervisor."""
    x = c.x0.copy()
    yc0 = _np_clean(c, x, 0)
    stuck = [yc0[s["sensor"]] if s["type"] != NONE and s["sensor"] < c.p else 0.0 for s in c.slots]
    y0, stuck = _np_sense(c, x, 0, stuck)
    xhat0 = np.asarray(c.sc.xhat0, float).copy()
    if c.sc.estimate_init == EstimateInit.MEASURED:  # measured components of x_hat(0) from y(0)
        xhat0[c.sidx] = y0
    xi_hat0 = np_to_design(xhat0, c.coords)
    z = xi_hat0 - c.T2 @ y0
    st = SimpleNamespace(
        x=x,
        stuck=stuck,
        z=z,
        status=0,
        cus=np.zeros(c.p),
        zb=[mb.Q.T @ xi_hat0 - mb.T2 @ y0[mb.selection] for mb in c.members],
        eps=np.zeros(len(c.tidx)),
        yaw=np.array([y0[c.psi_i], 0.0]),  # [psi_hat, r_hat]
        mode=SupervisorMode.NOMINAL,
        k_alarm=c.K + 1,
        iso=-1,
        n_dec=0,
        early_on=np.full(c.p, -np.inf),
        binn=np.zeros(c.p),
        corr=np.zeros(c.p),
        t_alarm=math.inf,
        t_dec=math.inf,
        xdr=z + c.T2 @ y0,
    )
    np_kin.init(c, st, y0, xhat0)
    if c.sc.integrator_init == IntegratorInit.BUMPLESS:  # mu~(0) = 0 (docs/interfaces.md)
        rho0 = np_scheduling(y0[c.psi_i], c.verts, c.sigma)
        Kb: Any = sum(rho0[j] * c.Kc[j] for j in range(len(rho0)))  # an array: sum's stub says int
        fb0 = np_to_design(x, c.coords) if c.sc.state_feedback == StateFeedback.TRUE else z + c.T2 @ y0
        st.eps = -np.linalg.solve(Kb[:, c.n :], Kb[:, : c.n] @ fb0)
    return st


def _np_residuals(c, st, y):
    """``x_hat = z + T2 y`` (Eq. 7), the GOS residual norms (Eq. 34-35) and the innovation ``y - C x_hat``."""
    xhat = st.z + c.T2 @ y
    r = np.zeros(c.p)
    for j, mb in enumerate(c.members):
        yk = y[mb.selection]
        zhat = st.zb[j] + mb.T2 @ yk
        r[j] = np.linalg.norm(mb.W @ (yk - mb.C @ zhat))  # Eq. 35
    return xhat, r, y - c.model.C @ xhat


def _np_statistic(c, st, r, innov, k):
    """The detector's statistic (lpvjax.sim.blocks.detector)."""
    if c.detector == Detector.INNOVATION:
        return np.abs(innov) * c.det_sc
    if c.detector == Detector.CUSUM:
        active = k >= c.k_start
        st.cus = (
            np.maximum(st.cus + (r - c.det_mu) * c.det_sc - c.cusum_drift, 0.0) if active else np.zeros(c.p)
        )
        return st.cus.copy()
    if c.detector in np_cfar.WINDOWED:
        c.cfar_q[k] = r * r
        sigma = np_cfar.reference_at(c.cfar_q, c.cfar_kept, k, c.cfar_w, c.cfar_g, c.cfar_clip, c.k_start)
        s = sigma[np_cfar.WINDOWED.index(c.detector)]
        return np.where(s > 0, r * c.det_sc / np.where(s > 0, s, 1.0), r)
    return r


def _np_supervise(c, st, hist, r, y, k, t):
    """The supervisor's transitions at sample ``k`` (``hist``: the last statistics): ``(nominal, decided)``."""
    if c.rc == Reconfigure.OFF:
        return True, False
    P = c.persistence
    win = (hist + [r])[-P:]
    win = win + [np.zeros(c.p)] * (P - len(win))
    pr_now = np.min(np.array(win), axis=0)
    decided = False
    if k >= c.k_start and st.mode == SupervisorMode.NOMINAL and np.any(pr_now > c.s_c):
        st.mode, st.k_alarm, st.t_alarm = SupervisorMode.ALARMED, k, t
    if st.mode == SupervisorMode.ALARMED:
        st.early_on = np.maximum(st.early_on, r)
        st.binn = st.binn + (y - st.xdr[c.sidx])
        if k >= st.k_alarm + c.k_early - 1:
            decided, st.iso, st.t_dec, st.n_dec = (
                True,
                np_glr(st.early_on, c.Vd, c.s_mu, c.s_sd),
                t,
                st.n_dec + 1,
            )
            st.mode = (
                SupervisorMode.ACCOMMODATED
                if c.rc in (Reconfigure.ACCOMMODATE, Reconfigure.REPLACE)
                else SupervisorMode.MEMBER
            )
            if c.rc == Reconfigure.ACCOMMODATE:
                st.corr[st.iso] += st.binn[st.iso] / (k - st.k_alarm + 1)
    if c.rc == Reconfigure.REPLACE:  # the loop stays nominal: the sensors are replaced, not the estimate
        return True, decided
    return st.mode == SupervisorMode.NOMINAL or (
        st.mode == SupervisorMode.ACCOMMODATED and not decided
    ), decided


def _np_feedback(c, st, xhat, y, nominal):
    """The estimate the controller reads: x_hat (or the true state), the bank member's or the prediction."""
    if nominal:
        return np_to_design(st.x, c.coords) if c.sc.state_feedback == StateFeedback.TRUE else xhat
    if st.mode == SupervisorMode.MEMBER:
        mb = c.members[st.iso]
        return mb.Q @ (st.zb[st.iso] + mb.T2 @ y[mb.selection]) + c.Pv[st.iso] @ st.xdr
    return st.xdr


def _np_control(c, st, fb, rho, xhat, y, nominal):
    """Eq. 9, the input rotation and saturation: ``(u, mu~, y_t)`` (``y_t``: the tracked outputs, Eq. 8)."""
    xc = np.concatenate([fb, st.eps])
    mu = sum(rho[j] * (c.Kc[j] @ xc) for j in range(len(rho)))  # Eq. 9
    rot = c.sc.input_rotation
    psi_u = {"estimated": xhat[3], "yaw_observer": st.yaw[0], "true": st.x[3]}.get(rot, y[c.psi_i])
    if not nominal and rot in (InputRotation.MEASURED, InputRotation.ESTIMATED):
        psi_u = fb[3]
    u = np_to_physical(c.u_eq + mu, psi_u, c.coords, c.prm)
    if c.bounds is not None:
        u = np.clip(u, c.bounds[0], c.bounds[1])
        mu = np_to_design_input(u, psi_u, c.coords, c.prm) - c.u_eq
    if nominal:
        y_t = np.array([y[c.sidx.index(i)] if i in c.sidx else xhat[i] for i in c.tidx])
    else:
        y_t = fb[c.tidx]
    return u, mu, y_t


def _np_init_evaluation(c) -> SimpleNamespace:
    p, J, t_n = c.p, c.thresholds.shape[1], len(c.tidx)
    ninf = lambda *s: np.full(s, -np.inf)  # noqa: E731
    return SimpleNamespace(
        out={
            "peak_pre": ninf(p),
            "peak_post": ninf(p),
            "ppeak_pre": ninf(p),
            "ppeak_post": ninf(p),
            "peak_early": ninf(p),
            "first_alarm_pre": np.full((p, J), np.inf),
            "first_alarm_post": np.full((p, J), np.inf),
            "alarm_time_pre": np.zeros((p, J)),
            "early_alarm": ninf(p, J),
        },
        k_alarm=[None] * J,
        hist=[],
        mom=np.zeros((3, p)),
        sse_pre=np.zeros(t_n),
        sse_post=np.zeros(t_n),
        tpk_pre=ninf(t_n),
        tpk_post=ninf(t_n),
        n_pre=0,
        n_post=0,
        tilt_pre=-np.inf,
        tilt_post=-np.inf,
    )


def _np_evaluate(c, ev, q, r, innov, x, k, t):
    """The streaming evaluation at ``t_k`` (lpvjax.sim.blocks.evaluation)."""
    out, P = ev.out, c.persistence
    in_pre = c.k_start <= k < c.k_onset
    in_post = k >= max(c.k_onset, c.k_start)
    ev.hist.append(q)
    if len(ev.hist) > P:
        ev.hist.pop(0)
    window = ev.hist if len(ev.hist) == P else ev.hist + [np.zeros(c.p)] * (P - len(ev.hist))
    pr = np.min(np.array(window), axis=0)
    alarm = pr[:, None] > c.thresholds
    e = x[c.tidx] - c.w_seq[k]
    tilt = max(abs(x[4]), abs(x[5]))
    if in_pre:
        ev.mom += np.array([r, r * r, innov * innov])
        out["peak_pre"] = np.maximum(out["peak_pre"], q)
        out["ppeak_pre"] = np.maximum(out["ppeak_pre"], pr)
        out["first_alarm_pre"] = np.where(alarm & np.isinf(out["first_alarm_pre"]), t, out["first_alarm_pre"])
        out["alarm_time_pre"] = out["alarm_time_pre"] + np.where(alarm, c.dt, 0.0)
        ev.tilt_pre = max(ev.tilt_pre, tilt)
        ev.sse_pre += e * e
        ev.tpk_pre = np.maximum(ev.tpk_pre, np.abs(e))
        ev.n_pre += 1
    if in_post and k < c.k_onset + c.k_early:
        out["peak_early"] = np.maximum(out["peak_early"], q)
    for j in range(
        c.thresholds.shape[1]
    ):  # alarm-anchored onset response: k_early samples from column j's alarm
        if ev.k_alarm[j] is None and k >= c.k_start and alarm[:, j].any():
            ev.k_alarm[j] = k
        if ev.k_alarm[j] is not None and k < ev.k_alarm[j] + c.k_early:
            out["early_alarm"][:, j] = np.maximum(out["early_alarm"][:, j], q)
    if in_post:
        out["peak_post"] = np.maximum(out["peak_post"], q)
        out["ppeak_post"] = np.maximum(out["ppeak_post"], pr)
        out["first_alarm_post"] = np.where(
            alarm & np.isinf(out["first_alarm_post"]), t, out["first_alarm_post"]
        )
        ev.tilt_post = max(ev.tilt_post, tilt)
        ev.sse_post += e * e
        ev.tpk_post = np.maximum(ev.tpk_post, np.abs(e))
        ev.n_post += 1


def _np_plant(c, x, u, mu, k):
    """RK4 of Eq. 3 (``plant="nonlinear"``) or of the design's LPV model, Eq. 4 (``"linear"``)."""
    if c.plant != "linear":
        gust = np.concatenate([np.zeros(6), c.g_seq[k], np.zeros(3)])
        wind = None if c.wind_seq is None else c.wind_seq[k]
        return np_rk4(
            x,
            u,
            c.dt,
            c.prm,
            c.Rphys * (c.dd * c.d_seq[k]) + gust,
            pv=np_kin.plant_at(c, k),
            wind=wind,
            rotor=c.rotor,
        )
    M, dt = c.model, c.dt
    xi = np_to_design(x, c.coords)
    dk = c.dd * c.d_seq[k]

    def flin(v):
        rr = np_scheduling(v[3], c.verts, c.sigma)
        return sum(rr[i] * (M.A[i] @ v + M.B[i] @ mu + M.R[i][:, 0] * dk) for i in range(len(rr)))

    k1 = flin(xi)
    k2 = flin(xi + 0.5 * dt * k1)
    k3 = flin(xi + 0.5 * dt * k2)
    k4 = flin(xi + dt * k3)
    return np_from_design(xi + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), c.coords)


def _np_observers(c, st, rho, mu, y):
    """Explicit Euler of the observers (Eq. 6, 34)."""
    dt, nv = c.dt, len(rho)
    st.z = st.z + dt * sum(rho[i] * (c.N0[i] @ st.z + c.G0[i] @ mu + c.L0[i] @ y) for i in range(nv))
    for j, mb in enumerate(c.members):
        yk = y[mb.selection]
        st.zb[j] = st.zb[j] + dt * sum(
            rho[i] * (mb.N[i] @ st.zb[j] + mb.G[i] @ mu + mb.L[i] @ yk) for i in range(nv)
        )


def _np_yaw(c, st, y, u, nominal):
    """Explicit Euler of the yaw-channel observer (its innovation off while the yaw sensor is not trusted)."""
    trust = nominal or (st.mode == SupervisorMode.MEMBER and st.iso != c.psi_i)
    innov = (y[c.psi_i] - st.yaw[0]) if trust else 0.0
    Y = c.yaw
    st.yaw = st.yaw + c.dt * (Y.A @ st.yaw + Y.B[:, 0] * u[3] + Y.L[:, 0] * innov)


def _np_predict(c, st, xhat, fb, rho, mu, y, nominal, decided):
    """The supervisor's model prediction (Eq. 4) from x_hat (nominal) or from itself, driven by fb; the observers'
    restart at the prediction (accommodation)."""
    if c.rc in (Reconfigure.OFF, Reconfigure.REPLACE):  # replacement never reads the model prediction
        return False
    M = c.model
    st.xdr = (xhat if nominal else st.xdr) + c.dt * sum(
        rho[i] * (M.A[i] @ fb + M.B[i] @ mu) for i in range(len(rho))
    )
    return (
        decided and c.rc == Reconfigure.ACCOMMODATE
    )  # the observers restart at x_dr (after their Euler step)


def _np_restart(c, st, y):
    """Every observer restarted at the prediction ``x_dr``, with the corrected sensors."""
    yc = y - st.corr
    st.z = st.xdr - c.T2 @ yc
    st.zb = [mb.Q.T @ st.xdr - mb.T2 @ yc[mb.selection] for mb in c.members]


def _np_replaced(c, st, y):
    """``y`` with the sensors the replacement does not trust (all while the alarm is held, the isolated one after
    the decision) replaced by their kinematic filters' predictions (before this sample's update)."""
    y = np.array(y, float)
    pred = c.kin.C @ st.kin_s if c.kin.suite is None else st.kin_now
    if st.mode == SupervisorMode.ALARMED:
        return pred
    if st.mode == SupervisorMode.ACCOMMODATED:
        y[st.iso] = pred[st.iso]
    return y


def _np_status(st) -> int:
    allv = np.concatenate([st.x, st.z, *st.zb, st.eps])
    if not np.all(np.isfinite(allv)):
        return 2
    if np.max(np.abs(st.x[:3])) > 1e3 or np.max(np.abs(st.x[4:6])) >= 0.5 * math.pi:
        return 1
    return 0


def _np_result(c, st, ev, tr) -> dict[str, Any]:
    nan = lambda v: np.where(np.isneginf(v), np.nan, v)  # noqa: E731
    res = {k: nan(v) if k.startswith(("peak", "ppeak", "early")) else v for k, v in ev.out.items()}
    res["status"] = STATUS[st.status]
    t_n = len(c.tidx)
    with np.errstate(invalid="ignore", divide="ignore"):
        res["track_rmse_pre"] = np.sqrt(ev.sse_pre / ev.n_pre) if ev.n_pre else np.full(t_n, np.nan)
        res["track_rmse_post"] = np.sqrt(ev.sse_post / ev.n_post) if ev.n_post else np.full(t_n, np.nan)
        res["moments"] = ev.mom / ev.n_pre if ev.n_pre else np.full((3, c.p), np.nan)
    res["tilt_peak_pre"], res["tilt_peak_post"] = (
        float(nan(np.array(v))) for v in (ev.tilt_pre, ev.tilt_post)
    )
    if c.rc != Reconfigure.OFF:
        res.update(
            {
                "online_alarm": st.t_alarm,
                "online_isolated": st.iso,
                "online_decided": st.t_dec,
                "online_decisions": st.n_dec,
                "online_correction": st.corr.copy(),
            }
        )
    res["plant"] = np.asarray(c.pv, float)  # the draw's columns (PLANT_FIELDS order)
    res["track_peak_pre"] = nan(ev.tpk_pre)
    res["track_peak_post"] = nan(ev.tpk_post)
    if tr is not None:
        res.update({k: np.array(v) for k, v in tr.items()})
    return res


def _kin_hold(c, st, decided):
    """The kinematic filters that skip their measurement update: all while the supervisor holds an alarm and
    at its decision, and the replaced sensor's."""
    held = np.full(c.p, c.rc != Reconfigure.OFF and (st.mode == SupervisorMode.ALARMED or decided))
    if c.rc == Reconfigure.REPLACE and st.mode == SupervisorMode.ACCOMMODATED:
        held[st.iso] = True
    return held


def _sensors(c, st, ev, s):
    s.y_raw = s.y = s.y_res = _np_sense(c, s.x, s.k, st.stuck)[0]  # Eq. 33


def _correct(c, st, ev, s):
    if c.rc == Reconfigure.REPLACE:  # the residuals read the sensors, the loop their replacements
        s.y = _np_replaced(c, st, s.y)  # the residuals read the sensors (y_res)
    else:
        s.y = s.y_res = s.y - st.corr


def _products(c, st, ev, s):
    s.xhat, s.r, s.innov = _np_residuals(c, st, s.y)  # Eq. 6-7, 34-35


def _kin_predicted(c, st, ev, s):
    if c.kin is not None and c.kin.suite is not None:  # the loop reads the multi-rate filters' estimate
        s.y = st.kin_now.copy()


def _kin_residuals(c, st, ev, s):
    s.r, s.nu = np_kin.residuals(c, st, s.y_res, getattr(s, "fresh", None))


def _decide(c, st, ev, s):
    s.nominal, s.decided = _np_supervise(c, st, ev.hist, s.r, s.y, s.k, s.t)


def _command(c, st, ev, s):
    s.fb = _np_feedback(c, st, s.xhat, s.y, s.nominal)
    s.u, s.mu, s.y_t = _np_control(c, st, s.fb, s.rho, s.xhat, s.y, s.nominal)  # Eq. 9


def _predict(c, st, ev, s):
    s.restart = _np_predict(c, st, s.xhat, s.fb, s.rho, s.mu, s.y, s.nominal, s.decided)


def _observers(c, st, ev, s):
    _np_observers(c, st, s.rho, s.mu, s.y)
    if s.restart:
        _np_restart(c, st, s.y)


def _integrator(c, st, ev, s):
    st.eps = st.eps + c.dt * (c.w_seq[s.k] - s.y_t)  # Eq. 8


def _plant(c, st, ev, s):
    s.x_next = st.x = _np_plant(c, s.x, s.u, s.mu, s.k)  # Eq. 3 (or Eq. 4), RK4


def _imu(c, st, ev, s):
    faults = (lambda meas: _np_imu_faults(c, st, s.k, meas)) if _imu_slots(c) else None
    s.u_m, s.dR, s.att_err = np_kin.imu(c, st, s.x, s.x_next, s.k, c.prm.g, s.y_raw[c.psi_i], faults)


def _imu_slots(c) -> list[int]:
    """The fault slots on the IMU's channels (targets ``p .. p+5``)."""
    return [i for i, s in enumerate(c.slots) if s["type"] != NONE and s["sensor"] >= c.p]


def _np_imu_faults(c, st, k, meas):
    """Eq. 33 on the IMU: its fault slots added to the fault-free measurement ``meas`` (6,) of sample ``k``; a
    stuck-at slot holds the last value before its onset (the first reading for an onset at sample 0)."""
    out = np.array(meas, float)
    if not hasattr(st, "imu_stuck"):
        st.imu_stuck = {}
    t = k * c.dt
    for i in _imu_slots(c):
        s, j = c.slots[i], c.slots[i]["sensor"] - c.p
        held = meas[j] if k == 0 else st.imu_stuck[i]
        f, st.imu_stuck[i] = np_fault(
            s["type"], k, t, s["k_on"], s["k_end"], s["onset"], s["a"], s["freq"], s["duty"], meas[j], held
        )
        out[j] += f
    return out


def _kin_update(c, st, ev, s):
    np_kin.update(c, st, np.where(_kin_hold(c, st, s.decided), 0.0, s.nu), s.k, s.u_m, s.dR)


def _record(c, st, ev, s):
    _np_evaluate(c, ev, s.stat, s.r, s.innov, s.x, s.k, s.t)


def _check(c, st, ev, s):
    if st.status == 0:
        st.status = _np_status(st)


def _nothing(c, st, ev, s):
    """A stage whose quantity the NumPy loop reads where it is used (the integrator, the buffer, the draws)."""


def _set(**f):
    """A stage that writes ``f[name](c, st, s)`` into the signals."""

    def stage(c, st, ev, s):
        for name, fn in f.items():
            setattr(s, name, fn(c, st, s))

    return stage


#: The NumPy reference of every stage of :data:`lpvjax.sim.blocks.LOOP`.
REFERENCE = {
    plant.READ: _set(x=lambda c, st, s: st.x),
    controller.READ: _nothing,
    evaluation.READ: _nothing,
    disturbance.STAGE: _nothing,  # d_k from c.d_seq
    walk.STAGE: _nothing,  # b_k from c.b_seq
    gust.STAGE: _nothing,  # a_k from c.g_seq
    wind.STAGE: _nothing,  # w_k from c.wind_seq
    sensors.STAGE: _sensors,
    kinematic.PREDICTED: _kin_predicted,
    supervisor.CORRECT: _correct,
    yaw_observer.READ: _set(psi_y=lambda c, st, s: st.yaw[0]),
    scheduling.STAGE: _set(
        rho=lambda c, st, s: np_scheduling(s.y[c.psi_i] if s.psi_y is None else s.psi_y, c.verts, c.sigma)
    ),  # Eq. 47
    observer.PRODUCTS: _products,
    kinematic.RESIDUALS: _kin_residuals,
    detector.STAGE: _set(stat=lambda c, st, s: _np_statistic(c, st, s.r, s.innov, s.k)),
    supervisor.DECIDE: _decide,
    controller.COMMAND: _command,
    supervisor.PREDICT: _predict,
    observer.STAGE: _observers,  # Eq. 6, 34
    controller.STAGE: _integrator,
    yaw_observer.STAGE: lambda c, st, ev, s: _np_yaw(c, st, s.y, s.u, s.nominal),
    plant.STAGE: _plant,
    imu.STAGE: _imu,
    kinematic.STAGE: _kin_update,
    evaluation.RECORD: _record,
    evaluation.CHECK: _check,
}


def reference_of(stage):
    """The NumPy reference of a stage: its own (a block's declared stage) or that of :data:`REFERENCE`."""
    fn = stage.reference or REFERENCE.get(stage)
    if fn is None:
        raise ValueError(f"stage {stage.block}.{stage.update.__name__} has no NumPy reference")
    return fn
