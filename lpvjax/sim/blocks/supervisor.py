"""On-line fault-tolerant supervision: alarm hold, on-line isolation, reconfiguration to a GOS bank member.

The paper leaves fault-tolerant control as future work (Section 5).  With ``reconfigure = "bank"`` in the
scenario, a supervisor runs inside the loop of each realization (equations in ``docs/simulator.md``,
"Reconfiguration"):

* **mode 0, nominal.**  The controller reads the main observer's estimate ``x_hat = z + T2 y``.  The
  supervisor keeps a one-step model prediction of it, ``x_dr(k+1) = x_hat + dt (A_rho x_hat + B_rho mu~)``
  (the design's LPV model, Eq. 4), so that at any sample it holds an estimate that has not yet seen
  that sample's measurement.
* **mode 1, alarmed** (from the first P-persistent alarm of any residual at the operating thresholds,
  armed from ``eval_start``).  The controller reads ``x_dr``, propagated on the model from the last
  pre-alarm estimate, for ``early_window`` seconds: the fault's jump in ``x_hat`` (``T2`` mixes every
  sensor, paper-notes §20) never reaches the controller -- this is the *kick* the loop no longer takes.
  The integrator reads ``x_dr`` too, and the yaw observer stops reading the yaw sensor.
* **decision** at the end of that window: the directional GLR rule of :mod:`lpvjax.evaluate.rules` on the
  largest residuals since the alarm, normalized by the tuned fault-free onset statistics.
* **mode 2, reconfigured to member j** (the sensor decided faulty).  The controller reads
  ``x_fb = Q_j zeta_hat_j + (I - Q_j Q_j^T) x_dr``: the bank member that does not read sensor j for the
  part of the state it observes, and for the part it cannot observe (the invisible channel of the
  isolated sensor, paper-notes §16) the model prediction, now driven by ``x_fb``:
  ``x_dr' = A_rho x_fb + B_rho mu~`` (because ``A V ⊂ V``, that part depends on the observed part through
  ``A`` only).  The integrator reads ``x_fb``; the yaw observer reads the yaw sensor again unless it was
  the one isolated.  The mode is kept to the end of the flight.  With positions and yaw as the only
  sensors, the part member j cannot observe is the whole channel of sensor j (position, velocity, tilt
  and tilt rate for x or y): the model prediction of that chain of integrators drifts without bound, and
  so does the vehicle (measured in docs/attribution.md).
* **mode 3, accommodated** (``reconfigure = "accommodate"``): the fault of the isolated sensor is taken to
  be a bias, estimated as the mean of ``y_j - x_dr[j]`` over the decision window, and subtracted from that
  sensor from then on; the observers restart from the prediction (``z = x_dr - T2 y``,
  ``zeta_k = Q_k^T x_dr - T2^k y^k``, with the corrected ``y``), and the loop is the nominal one again.
  The information of a bias is in the first second after onset (paper-notes §19): this uses it.
  One decision per flight: a false alarm before a fault spends it (measured: listening again after an
  accommodation, at once or after 1 s without alarms, tracked worse -- at once the corrections cascade --
  docs/attribution.md).
* **replacement** (``reconfigure = "replace"``, a design with IMU-driven residuals, :mod:`lpvjax.design.kinematic`):
  the hold does not use the thrust model.  While the alarm is held (mode 1) the loop reads every sensor's
  kinematic prediction (the IMU's dead reckoning from the filters' state before the alarm) instead of the
  sensors, and the controller keeps the main observer; at the decision (mode 3) the other sensors are read again
  and the isolated one stays replaced to the end of the flight, whatever its fault (bias, drift, stuck, gain).
  The residuals and the decision read the sensors themselves; the isolated sensor's filter no longer updates.
  No observer restarts.  (The model prediction ``x_dr`` of the hold is the thrust model's: with a mass or
  thrust-coefficient error its 0.1 s of prediction and the observers' restart from it flip most flights within
  0.15 s of the decision, measured in ``docs/faults.md``; the replacement avoids both.)
  With any supervisor on, the kinematic filters do not update while the alarm is held and at the decision's
  sample, so the state a replacement starts from has not absorbed more than the fault's first samples.

Until the first alarm the loop is bit-identical to ``reconfigure = "off"`` (the nominal products are
selected, not recomputed), so the false-alarm statistics of tuned thresholds hold for it unchanged.

The block (``reconfigure`` not ``"off"``; the configuration runs none otherwise) has three stages: before the
scheduling it rewrites the sensors the loop reads (:func:`correct`); after the detector it takes its mode
transitions and publishes the loop's :class:`Feedback` (:func:`decide`); after the controller it advances its
model prediction ``x_dr`` (Eq. 4) and asks the observers to restart when it accommodates (:func:`predict`).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from ...choices import Reconfigure, SupervisorMode
from ..prepare import StepConfig
from .base import Ctx, Signals, Stage, vertex_weights
from .evaluation import persistent_values

__all__ = [
    "NAME",
    "Supervisor",
    "State",
    "Params",
    "Feedback",
    "used",
    "params",
    "init",
    "init_supervisor",
    "supervise",
    "directional_choice",
    "nominal_loop",
    "feedback_estimate",
    "advance_prediction",
    "correct",
    "decide",
    "predict",
    "CORRECT",
    "DECIDE",
    "PREDICT",
]

NAME = "supervisor"


class Supervisor(NamedTuple):
    """On-line supervision state of one realization."""

    mode: Any  # () int32: 0 nominal, 1 alarmed (holding the prediction), 2 bank member, 3 accommodated
    k_alarm: Any  # () int32 sample of the first alarm (n_steps + 1 before it)
    early: Any  # (p,) largest residual norms since the alarm (the on-line onset response)
    iso: Any  # () int32 sensor decided faulty (-1: none yet)
    xdr: Any  # (n,) model prediction of the design state (see the module docstring)
    t_alarm: Any  # () time (s) of the first alarm (inf: none)
    t_decide: Any  # () time (s) of the decision (inf: none)
    binn: Any  # (p,) sum of the output errors y - C x_dr since the alarm (the bias estimate)
    corr: Any  # (p,) correction subtracted from the sensors (accommodation; zeros otherwise)
    n_dec: Any  # () int32 decisions taken (0 or 1)


def init_supervisor(p: int, n: int, n_steps: int, xhat0, dtype) -> Supervisor:
    """Nominal mode, no alarm, ``x_dr(0) = x_hat(0)``."""
    inf = jnp.asarray(jnp.inf, dtype)
    return Supervisor(
        mode=jnp.asarray(0, jnp.int32),
        k_alarm=jnp.asarray(n_steps + 1, jnp.int32),
        early=jnp.full((p,), -jnp.inf, dtype),
        iso=jnp.asarray(-1, jnp.int32),
        xdr=jnp.asarray(xhat0, dtype),
        t_alarm=inf,
        t_decide=inf,
        binn=jnp.zeros((p,), dtype),
        corr=jnp.zeros((p,), dtype),
        n_dec=jnp.asarray(0, jnp.int32),
    )


def directional_choice(early, directions, noise_mean, noise_std):
    """The directional GLR choice (:func:`lpvjax.evaluate.rules.directional_rule`) for one flight.

    ``z = (early - mean) / std``; for each sensor ``j`` with normalized direction ``v_j = V[:, j] / std``
    the non-negative least-squares amplitude ``a_j = max(z . v_j, 0) / |v_j|^2``; the choice minimizes
    ``|z - a_j v_j|^2``.
    """
    z = (early - noise_mean) / noise_std
    Vn = directions / noise_std[:, None]
    vv = jnp.sum(Vn * Vn, axis=0)
    zv = z @ Vn
    a = jnp.maximum(zv, 0.0) / vv
    err = jnp.sum(z * z) - 2.0 * a * zv + a * a * vv
    return jnp.argmin(err).astype(jnp.int32)


def supervise(
    sup: Supervisor,
    pr,
    r,
    k,
    t,
    armed,
    thresholds,
    k_early,
    directions,
    noise_mean,
    noise_std,
    out_err,
    accommodate: bool,
    replace: bool = False,
):
    """Mode transitions at sample ``k`` from the persistent residuals ``pr`` and the residuals ``r``.

    Parameters
    ----------
    sup : Supervisor
    pr, r : arrays (p,)
        P-persistent values and residual norms at sample ``k``.
    k, t : sample index and time
    armed : bool array
        Whether the supervisor is armed (``k >= k_start``).
    thresholds : array (p,)
        Operating thresholds (``inf``: never alarms).
    k_early : int array
        Samples of the decision window (the alarm's sample included).
    directions, noise_mean, noise_std : arrays
        Fault directions ``(p, p)`` and the fault-free onset statistics ``(p,)``.
    out_err : array (p,)
        ``y - C x_dr``: the sensors against the model prediction (averaged into the bias estimate).
    accommodate : bool
        Decide into mode 3 (accommodation) instead of mode 2 (bank member).
    replace : bool
        Decide into mode 3 without a bias estimate: the isolated sensor is replaced by the IMU-driven estimate
        (``reconfigure = "replace"``, :mod:`lpvjax.sim.blocks.supervisor`).

    Returns
    -------
    sup : Supervisor
    decided : bool array
        Whether the decision was taken at this sample.
    """
    alarm = armed & (sup.mode == SupervisorMode.NOMINAL) & jnp.any(pr > thresholds)  # one decision per flight
    mode = jnp.where(alarm, SupervisorMode.ALARMED, sup.mode)
    k_alarm = jnp.where(alarm, k, sup.k_alarm)
    early = jnp.where(mode == SupervisorMode.ALARMED, jnp.maximum(sup.early, r), sup.early)
    binn = jnp.where(mode == SupervisorMode.ALARMED, sup.binn + out_err, sup.binn)
    decide = (mode == SupervisorMode.ALARMED) & (k >= k_alarm + k_early - 1)
    iso = jnp.where(decide, directional_choice(early, directions, noise_mean, noise_std), sup.iso)
    corr = sup.corr
    if accommodate:  # the isolated sensor's bias: its mean error against the prediction over the window
        onehot = (jnp.arange(r.shape[0]) == iso).astype(r.dtype)
        corr = jnp.where(decide, corr + onehot * binn / jnp.maximum(k - k_alarm + 1, 1).astype(r.dtype), corr)
    new = sup._replace(
        mode=jnp.where(
            decide, SupervisorMode.ACCOMMODATED if (accommodate or replace) else SupervisorMode.MEMBER, mode
        ).astype(jnp.int32),
        k_alarm=k_alarm,
        early=early,
        iso=iso.astype(jnp.int32),
        t_alarm=jnp.where(alarm, t, sup.t_alarm),
        t_decide=jnp.where(decide, t, sup.t_decide),
        binn=binn,
        corr=corr,
        n_dec=sup.n_dec + decide.astype(jnp.int32),
    )
    return new, decide


def nominal_loop(sup: Supervisor, decided):
    """Whether the controller reads the main observer at this sample: mode 0, or mode 3 after the sample of
    the decision (at that sample the observers have not been restarted yet)."""
    return (sup.mode == SupervisorMode.NOMINAL) | ((sup.mode == SupervisorMode.ACCOMMODATED) & ~decided)


def feedback_estimate(sup: Supervisor, xhat, xbank, Pv, nominal):
    """The estimate the controller reads: ``x_hat`` (``nominal``), ``x_dr`` (mode 1, and mode 3 at the sample
    of the decision) or ``x_bank_j + Pv_j x_dr`` (mode 2, member ``j = iso``); ``xbank (p, n)`` (``None``
    when the loop never switches to a member), ``Pv (p, n, n)``."""
    if xbank is None:  # no bank member to switch to (accommodation): modes 0, 1 and 3 only
        return jnp.where(nominal, xhat, sup.xdr)
    j = jnp.maximum(sup.iso, 0)
    recon = xbank[j] + Pv[j] @ sup.xdr
    return jnp.where(nominal, xhat, jnp.where(sup.mode == SupervisorMode.MEMBER, recon, sup.xdr))


def advance_prediction(
    sup: Supervisor, xhat, xfb, mu, rho, Mdr, dt: float, h: int, n: int, nominal
) -> Supervisor:
    """Advance the model prediction: from ``x_hat`` when ``nominal``, from ``x_dr`` otherwise, driven by ``x_fb``
    (``[x; mu] @ Mdr`` gives every vertex's ``A_i x + B_i mu``, blended by ``rho``, Eq. 4)."""
    f = jnp.sum(rho[:, None] * (jnp.concatenate([xfb, mu]) @ Mdr).reshape(h, n), axis=0)
    base = jnp.where(nominal, xhat, sup.xdr)
    return sup._replace(xdr=base + dt * f)


#: The supervisor's state.
State = Supervisor


class Params(NamedTuple):
    """Traced parameters of the supervisor."""

    c: Any  # (p,) operating thresholds
    directions: Any  # (p, p) fault directions V (lpvjax.design.directions)
    mu: Any  # (p,) fault-free onset mean (normalizes the on-line directional choice)
    sd: Any  # (p,) fault-free onset standard deviation
    k_early: Any  # () int32 samples of the decision window


class Feedback(NamedTuple):
    """What the loop reads at this sample."""

    nominal: Any  # () bool: the main observer (else x_fb)
    decided: Any  # () bool: the decision was taken at this sample
    xhat: Any  # (n,) main observer's estimate x_hat = z + T2 y
    xfb: Any  # (n,) the estimate the controller reads


def used(cfg: StepConfig) -> bool:
    return cfg.reconfigure != Reconfigure.OFF


def params(plan) -> Params:
    """Operating thresholds (column 0 of the grid), fault directions and onset statistics of the plan."""
    dt_ = np.dtype(plan.cfg.dtype)
    V, smu, ssd = plan.supervisor
    return Params(
        c=np.asarray(plan.thresholds[:, 0], dt_),
        directions=np.asarray(V, dt_),
        mu=np.asarray(smu, dt_),
        sd=np.asarray(ssd, dt_),
        k_early=np.int32(round(plan.options.early_window / plan.cfg.dt)),
    )


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    """Nominal mode, ``x_dr(0) = x_hat(0)``."""
    cfg = ctx.cfg
    xhat0 = sig.s[: cfg.n] + ctx.start.T2 @ sig.y
    return init_supervisor(cfg.p, cfg.n, cfg.n_steps, xhat0, sig.x.dtype), sig


def _replaced(st: State):
    """``(p,)`` bool: the sensors the replacement reads from the kinematic filters (alarmed: all; accommodated:
    the isolated one)."""
    one = jnp.arange(st.early.shape[0]) == st.iso
    return (st.mode == SupervisorMode.ALARMED) | ((st.mode == SupervisorMode.ACCOMMODATED) & one)


def correct(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """What the loop reads.  Accommodation: the sensors less the isolated sensor's estimated bias (the residuals
    read them too).  Replacement: while an alarm is held every sensor, after the decision the isolated one,
    replaced by its kinematic filter's predicted measurement (the IMU's dead reckoning); the residuals read the
    sensors."""
    if ctx.cfg.reconfigure == Reconfigure.REPLACE:
        return st, sig._replace(y=jnp.where(_replaced(st), sig.pred, sig.y))
    y = sig.y - st.corr
    return st, sig._replace(y=y, y_res=y)


def decide(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """Mode transitions at sample ``k`` and what the loop reads: the :class:`Feedback` of the controller and
    the integrator, whether the yaw observer reads the yaw sensor, which kinematic filters hold."""
    cfg, D, P, y = ctx.cfg, ctx.D, ctx.P.supervisor, sig.y
    mode = cfg.reconfigure
    # every member's full-state estimate: needed only to switch to one (bank), not to accommodate
    xbank = sig.xbank if mode == Reconfigure.BANK else None
    _, pr = persistent_values(sig.rbuf, sig.r, ctx.k)
    st, decided = supervise(
        st,
        pr,
        sig.r,
        ctx.k,
        ctx.t,
        ctx.active,
        P.c,
        P.k_early,
        P.directions,
        P.mu,
        P.sd,
        y - st.xdr[jnp.asarray(cfg.sensor_idx)],
        mode == Reconfigure.ACCOMMODATE,
        mode == Reconfigure.REPLACE,
    )
    # replacement keeps the nominal loop: the sensors it cannot trust are replaced, not the estimate
    nominal = jnp.asarray(True) if mode == Reconfigure.REPLACE else nominal_loop(st, decided)
    fb = Feedback(
        nominal=nominal,
        decided=decided,
        xhat=sig.xhat,
        xfb=feedback_estimate(st, sig.xhat, xbank, D.Pv, nominal),
    )
    # the kinematic filters skip their update while the alarm is held, at the decision's sample, and with
    # replacement the isolated sensor's from then on
    hold = (st.mode == SupervisorMode.ALARMED) | fb.decided
    if mode == Reconfigure.REPLACE:
        hold = hold | _replaced(st)
    # an auxiliary estimator reads the yaw sensor unless alarmed or after it was isolated
    reads = fb.nominal | ((st.mode == SupervisorMode.MEMBER) & (st.iso != cfg.psi_sensor))
    return st, sig._replace(fb=fb, mode=st.mode, hold=hold, reads_psi=reads)


def predict(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """Advance the model prediction ``x_dr`` (Eq. 4) with the applied ``mu~``; when accommodating, restart the
    observers from it at the sample of the decision, with the corrected sensors (replacement never reads the
    model prediction)."""
    cfg, fb = ctx.cfg, sig.fb
    if cfg.reconfigure == Reconfigure.REPLACE:
        return st, sig
    w = vertex_weights(cfg, sig.rho)
    st = advance_prediction(st, fb.xhat, fb.xfb, sig.mu, w, ctx.D.Mdr, cfg.dt, cfg.h, cfg.n, fb.nominal)
    if cfg.reconfigure == Reconfigure.ACCOMMODATE:
        sig = sig._replace(restart=(fb.decided, st.xdr, sig.y - st.corr))
    return st, sig._replace(mode=st.mode)


CORRECT = Stage(NAME, correct)
DECIDE = Stage(NAME, decide)
PREDICT = Stage(NAME, predict)
