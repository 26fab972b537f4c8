"""The streaming evaluation carried through the time scan, and the realization's status.

At ``t_k``: the detector's statistic, the tracking error ``x[tracked] - w``, the tilt and the calibration
moments (residual norms, Eq. 35, and innovations) are folded into the accumulators over the pre, post and
early windows and, per threshold column, over the ``k_early`` samples from the column's first alarm; after the
step the status becomes "diverged" (a position beyond :data:`DIVERGE_POSITION` or a tilt of pi/2) or
"nonfinite", and stays so.

Nothing of size ``N x steps`` is stored: per realization the scan carries

* ``rbuf`` (P, p): the last ``P`` residual norms (circular buffer, zeros before
  the first P samples), so the *P-persistent value* ``pr_k = min(r_{k-P+1..k})``
  is available at each sample; a P-persistent alarm at threshold ``c`` is
  raised at sample ``k`` iff ``pr_k > c`` (i.e. P consecutive samples above ``c``);
* :class:`Peaks` (each (p,)): ``max r`` and ``max pr`` over the "pre" window
  ``[eval_start, k_split)`` and the "post" window ``[k_split, T]`` (``-inf`` if empty);
  so residual k alarms in a window at threshold c iff ``ppeak > c``; and ``max r`` over the first
  ``early_window`` seconds of the post window (the onset response used by the directional rule);
* :class:`Alarms` (each (p, J)): first alarm time in "pre", first alarm time in "post"
  (``inf`` if never), seconds in alarm in "pre", and the *alarm-anchored onset response* ``early``: each
  residual's largest value over the ``k_early`` samples from the first alarm of the column (any residual,
  from ``eval_start``; the alarm's sample included) -- what a deployed monitor, which does not know the
  onset, can read (the causal counterpart of ``peaks.early``; the on-line supervisor's window) -- for each
  column of the ``(p, J)`` threshold grid; during the scan the first alarms are int32 sample indices
  (:data:`NEVER` if none: half the carry of float64 times), turned into times ``k dt`` by
  :func:`alarm_times` after it (bit-identical to carrying the times);
* :class:`Tracking` (each (t,)): sums of squared tracking errors and peak absolute
  tracking errors, pre and post;
* ``tilt`` (2,): the largest tilt ``max(|theta|, |phi|)`` (rad) over the pre and the post window (the
  excursion a fault kicks the vehicle into, paper-notes §20);
* ``mom`` (3, p): over the pre window, the sums of the GOS residual norms, of their squares and of the
  squared innovations of the main observer (the calibration of the baseline detectors,
  :mod:`lpvjax.sim.blocks.detector`).

The statistic the alarms, peaks and persistence are computed on is the detector's (the residual norms
for the GOS).

The split sample ``k_split`` is the earliest fault onset, or the scenario's ``split_at`` time for a
fault-free flight that is to be scored over the same windows as a faulty one.

With ``cfg.detectors`` (several detectors in one flight, :mod:`lpvjax.sim.multi`) the detector's accumulators
(``rbuf``, ``peaks``, ``alarms``) carry a leading detector axis ``D`` (the thresholds are ``(D, p, J)``, the
statistic ``(D, p)``) and their update is vmapped over it: each detector's are folded by the same arithmetic as in
a run of that detector alone.  The tracking, tilt and moments, the same for every detector, are folded once.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..prepare import StepConfig
from .base import Ctx, Signals, Stage

__all__ = [
    "NAME",
    "STATUS",
    "DIVERGE_POSITION",
    "State",
    "Params",
    "used",
    "params",
    "init",
    "read",
    "record",
    "check",
    "READ",
    "RECORD",
    "CHECK",
    "Peaks",
    "Alarms",
    "Tracking",
    "Accumulators",
    "NEVER",
    "init_accumulators",
    "persistent_values",
    "anchored_early",
    "update_accumulators",
    "update_detection",
    "update_flight",
    "alarm_times",
]

NAME = "evaluation"

STATUS = ("ok", "diverged", "nonfinite")
#: A realization is "diverged" when a position exceeds this (m) or a tilt angle reaches pi/2.
DIVERGE_POSITION = 1e3


class Peaks(NamedTuple):
    """Largest residual norm (``peak_*``) and largest persistent value (``ppeak_*``) per window."""

    peak_pre: Any
    peak_post: Any
    ppeak_pre: Any
    ppeak_post: Any
    early: Any  # largest residual norm over [t_split, t_split + early_window): the onset response
    tpeak_pre: Any  # time (s) of the largest residual norm of the pre window (start-up transient check)


class Alarms(NamedTuple):
    """Per threshold column: first alarm time in each window, seconds in alarm before the split, and the
    largest residual norms over the ``k_early`` samples from the column's first alarm (``early``)."""

    first_pre: Any
    first_post: Any
    time_pre: Any
    early: Any = None  # (p, J) alarm-anchored onset response (-inf during the scan / NaN after: no alarm)


class Tracking(NamedTuple):
    """Tracking error ``x[tracked] - w``: sums of squares and peak magnitudes per window."""

    sse_pre: Any
    sse_post: Any
    peak_pre: Any
    peak_post: Any


class Accumulators(NamedTuple):
    """Streaming evaluation state of one realization (see the module docstring)."""

    rbuf: Any
    peaks: Peaks
    alarms: Alarms
    tracking: Tracking
    tilt: Any  # (2,) largest tilt (rad) over the pre and the post window
    mom: Any = None  # (3, p) pre-window sums of r, r^2 and innovation^2 (detector calibration)


def init_accumulators(P: int, p: int, J: int, t: int, dtype) -> Accumulators:
    """Empty accumulators (peaks ``-inf``, first alarms ``inf``, sums 0)."""
    ninf = lambda n: jnp.full((n,), -jnp.inf, dtype)  # noqa: E731
    return Accumulators(
        rbuf=jnp.zeros((P, p), dtype),
        peaks=Peaks(ninf(p), ninf(p), ninf(p), ninf(p), ninf(p), ninf(p)),
        alarms=Alarms(
            jnp.full((p, J), NEVER, jnp.int32),
            jnp.full((p, J), NEVER, jnp.int32),
            jnp.zeros((p, J), dtype),
            jnp.full((p, J), -jnp.inf, dtype),
        ),
        tracking=Tracking(jnp.zeros((t,), dtype), jnp.zeros((t,), dtype), ninf(t), ninf(t)),
        tilt=ninf(2),
        mom=jnp.zeros((3, p), dtype),
    )


#: First-alarm sample of a threshold column that never alarmed (carried as int32 during the scan).
NEVER = 2**31 - 1


def alarm_times(alarms: Alarms, dt: float, dtype) -> Alarms:
    """First-alarm sample indices -> times ``k dt`` (``inf``: never), as the step computes ``t``; the
    alarm-anchored onset response of a column that never alarmed ``-inf`` -> NaN (as the empty peaks)."""
    to_t = lambda i: jnp.where(i == NEVER, jnp.inf, i.astype(dtype) * dt).astype(dtype)  # noqa: E731
    out = alarms._replace(first_pre=to_t(alarms.first_pre), first_post=to_t(alarms.first_post))
    if alarms.early is not None:
        out = out._replace(early=jnp.where(jnp.isneginf(alarms.early), jnp.nan, alarms.early))
    return out


def persistent_values(rbuf, r, k):
    """``(rbuf with r at slot k mod P, pr_k = min(r_{k-P+1..k}))``."""
    rbuf = rbuf.at[k % rbuf.shape[0]].set(r)
    return rbuf, jnp.min(rbuf, axis=0)


def anchored_early(alarms: Alarms, early, r, k, k_early):
    """``early`` (p, J) with sample ``k`` folded in: the residuals ``r`` count in column ``j`` while ``k`` is
    within the ``k_early`` samples from that column's first alarm (the earliest of ``first_pre`` and
    ``first_post`` over the residuals, already updated with sample ``k``: the alarm's sample counts)."""
    k1 = jnp.minimum(jnp.min(alarms.first_pre, axis=0), jnp.min(alarms.first_post, axis=0))  # (J,)
    live = (k >= k1) & (k - k1 < k_early)  # k - NEVER does not overflow (k >= 0)
    return jnp.maximum(early, jnp.where(live[None, :], r[:, None], jnp.asarray(-jnp.inf, r.dtype)))


def update_accumulators(
    acc: Accumulators,
    r,
    e,
    k,
    t,
    in_pre,
    in_post,
    thresholds,
    dt: float,
    in_early=False,
    tilt=None,
    moments=None,
    k_early=None,
) -> Accumulators:
    """Fold sample ``k`` (time ``t``) into the accumulators.

    Parameters
    ----------
    acc : Accumulators
    r : array (p,)
        Residual norms at ``t``.
    e : array (t,)
        Tracking errors ``x[tracked] - w`` at ``t``.
    k : int array
        Sample index (selects the circular-buffer slot ``k mod P``).
    in_pre, in_post : bool arrays
        Whether ``t`` is in the pre / post window.
    in_early : bool array
        Whether ``t`` is in the first ``early_window`` seconds of the post window.
    tilt : scalar array, optional
        ``max(|theta|, |phi|)`` at ``t`` (rad).
    moments : (array (p,), array (p,)), optional
        GOS residual norms and innovations at ``t``, summed into ``mom`` over the pre window.
    thresholds : array (p, J)
    dt : float
        Sample time (adds to the time in alarm).
    k_early : int array, optional
        Samples of the alarm-anchored window (``Alarms.early``; ``None``: that field is left as it is).
    """
    rbuf, peaks, alarms = update_detection(
        acc.rbuf, acc.peaks, acc.alarms, r, k, t, in_pre, in_post, thresholds, dt, in_early, k_early
    )
    tracking, tl, mom = update_flight(acc, e, in_pre, in_post, tilt, moments)
    return Accumulators(rbuf=rbuf, peaks=peaks, alarms=alarms, tracking=tracking, tilt=tl, mom=mom)


def update_detection(
    rbuf, pk: Peaks, a: Alarms, r, k, t, in_pre, in_post, thresholds, dt: float, in_early=False, k_early=None
) -> tuple[Any, Peaks, Alarms]:
    """The detector's part of :func:`update_accumulators`: ``(rbuf, peaks, alarms)`` with the statistic ``r`` of
    sample ``k`` folded in (vmapped over the detectors of a one-pass run, :mod:`lpvjax.sim.multi`)."""
    dtp = r.dtype
    rbuf, pr = persistent_values(rbuf, r, k)
    ninf = jnp.asarray(-jnp.inf, dtp)
    peaks = Peaks(
        peak_pre=jnp.maximum(pk.peak_pre, jnp.where(in_pre, r, ninf)),
        tpeak_pre=jnp.where(in_pre & (r > pk.peak_pre), t, pk.tpeak_pre),
        peak_post=jnp.maximum(pk.peak_post, jnp.where(in_post, r, ninf)),
        ppeak_pre=jnp.maximum(pk.ppeak_pre, jnp.where(in_pre, pr, ninf)),
        ppeak_post=jnp.maximum(pk.ppeak_post, jnp.where(in_post, pr, ninf)),
        early=jnp.maximum(pk.early, jnp.where(in_early, r, ninf)),
    )
    al = pr[:, None] > thresholds
    # first alarms as sample indices (int32: half the carry of float64 times); samples only grow, so the minimum
    # keeps the first one
    kk = jnp.asarray(k, jnp.int32)
    alarms = Alarms(
        first_pre=jnp.minimum(a.first_pre, jnp.where(al & in_pre, kk, NEVER)),
        first_post=jnp.minimum(a.first_post, jnp.where(al & in_post, kk, NEVER)),
        time_pre=a.time_pre + jnp.where(al & in_pre, jnp.asarray(dt, dtp), jnp.zeros((), dtp)),
        early=a.early,
    )
    if k_early is not None and a.early is not None:
        alarms = alarms._replace(early=anchored_early(alarms, a.early, r, kk, k_early))
    return rbuf, peaks, alarms


def update_flight(
    acc: Accumulators, e, in_pre, in_post, tilt=None, moments=None
) -> tuple[Tracking, Any, Any]:
    """The flight's part of :func:`update_accumulators` (the same for every detector): ``(tracking, tilt, mom)``."""
    e2, ea = e * e, jnp.abs(e)
    zero = jnp.zeros_like(e)
    ninf = jnp.asarray(-jnp.inf, e.dtype)
    tr = acc.tracking
    tracking = Tracking(
        sse_pre=tr.sse_pre + jnp.where(in_pre, e2, zero),
        sse_post=tr.sse_post + jnp.where(in_post, e2, zero),
        peak_pre=jnp.maximum(tr.peak_pre, jnp.where(in_pre, ea, ninf)),
        peak_post=jnp.maximum(tr.peak_post, jnp.where(in_post, ea, ninf)),
    )
    tl = acc.tilt
    if tilt is not None:
        tl = jnp.maximum(tl, jnp.where(jnp.stack([in_pre, in_post]), tilt, ninf))
    mom = acc.mom
    if moments is not None and mom is not None:
        rr, ii = moments
        mom = mom + jnp.where(in_pre, jnp.stack([rr, rr * rr, ii * ii]), jnp.zeros_like(mom))
    return tracking, tl, mom


class State(NamedTuple):
    acc: Accumulators  # streaming evaluation (peaks, alarms, tracking, tilt, moments)
    status: Any  # () int32: 0 ok, 1 diverged, 2 nonfinite


class Params(NamedTuple):
    thresholds: Any  # (p, J) threshold grid; (D, p, J) with cfg.detectors
    k_start: Any  # () int32 first evaluated sample
    k_early: Any  # () int32 samples of the early window after the split (and after the first alarm)


def used(cfg: StepConfig) -> bool:
    return True


def params(plan) -> Params:
    """The threshold grid, the first evaluated sample and the early window's length in samples."""
    cfg = plan.cfg
    return Params(
        thresholds=plan.thresholds.astype(np.dtype(cfg.dtype)),
        k_start=np.int32(plan.k_start),
        k_early=np.int32(round(plan.options.early_window / cfg.dt)),
    )


def init(ctx: Ctx, sig: Signals) -> tuple[State, Signals]:
    cfg = ctx.cfg
    acc = init_accumulators(cfg.persistence, cfg.p, cfg.J, cfg.t, sig.x.dtype)
    if cfg.detectors:  # the detector's accumulators once per detector
        per = lambda a: jnp.broadcast_to(a, (len(cfg.detectors),) + a.shape)  # noqa: E731
        acc = acc._replace(
            rbuf=per(acc.rbuf),
            peaks=jax.tree_util.tree_map(per, acc.peaks),
            alarms=jax.tree_util.tree_map(per, acc.alarms),
        )
    return State(acc=acc, status=jnp.asarray(0, jnp.int32)), sig


def read(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """The persistence buffer at sample ``k`` (the supervisor's P-persistent values)."""
    return st, sig._replace(rbuf=st.acc.rbuf)


def record(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """Fold sample ``k`` (statistic, plant state ``x_k``, reference ``w``) into the accumulators."""
    return _record(ctx.cfg, st, ctx.P.evaluation, ctx.k, ctx.t, ctx.real.k_split, ctx.w, sig), sig


def _record(cfg: StepConfig, st: State, P: Params, k, t, k_split, w, sig: Signals) -> State:
    x, stat, r, innov = sig.x, sig.stat, sig.r, sig.innov
    in_pre = (k >= P.k_start) & (k < k_split)
    in_post = k >= jnp.maximum(k_split, P.k_start)
    e = x[jnp.asarray(cfg.tracked_idx)] - w
    in_early = in_post & (k < k_split + P.k_early)
    tilt = jnp.maximum(jnp.abs(x[4]), jnp.abs(x[5]))
    if not cfg.detectors:
        acc = update_accumulators(
            st.acc,
            stat,
            e,
            k,
            t,
            in_pre,
            in_post,
            P.thresholds,
            cfg.dt,
            in_early,
            tilt,
            moments=(r, innov),
            k_early=P.k_early,
        )
        return st._replace(acc=acc)
    a = st.acc
    rbuf, peaks, alarms = (
        jax.vmap(  # over the detector axis of the detector's accumulators, stat and thresholds
            lambda rb, pk, al, s_, c: update_detection(
                rb, pk, al, s_, k, t, in_pre, in_post, c, cfg.dt, in_early, P.k_early
            )
        )(a.rbuf, a.peaks, a.alarms, stat, P.thresholds)
    )
    tracking, tl, mom = update_flight(a, e, in_pre, in_post, tilt, moments=(r, innov))
    return st._replace(
        acc=a._replace(rbuf=rbuf, peaks=peaks, alarms=alarms, tracking=tracking, tilt=tl, mom=mom)
    )


def check(ctx: Ctx, st: State, sig: Signals) -> tuple[State, Signals]:
    """The status after the step from the new plant, observer and integrator states."""
    return status(st, sig.x_next, sig.s_next, sig.eps_next), sig


def status(st: State, x, *states) -> State:
    """The status after the step from the new plant state ``x`` and the other new states (all finite?)."""
    finite = jnp.all(jnp.isfinite(x))
    for v in states:
        finite = finite & jnp.all(jnp.isfinite(v))
    diverged = (jnp.max(jnp.abs(x[:3])) > DIVERGE_POSITION) | (jnp.max(jnp.abs(x[4:6])) >= 0.5 * math.pi)
    code = jnp.where(~finite, 2, jnp.where(diverged, 1, 0)).astype(jnp.int32)
    return st._replace(status=jnp.where(st.status == 0, code, st.status))


READ = Stage(NAME, read)
RECORD = Stage(NAME, record)
CHECK = Stage(NAME, check)
