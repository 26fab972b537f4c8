"""Residual norms (Eq. 35) and the streaming evaluation carried through the time scan.

Nothing of size ``N x steps`` is stored: per realization the scan carries

* ``rbuf`` (P, p): the last ``P`` residual norms (circular buffer, zeros before
  the first P samples), so the *P-persistent value* ``pr_k = min(r_{k-P+1..k})``
  is available at each sample; a P-persistent alarm at threshold ``c`` is
  raised at sample ``k`` iff ``pr_k > c`` (i.e. P consecutive samples above ``c``);
* ``pk`` (4, p): ``max r`` and ``max pr`` over the "pre" window
  ``[eval_start, onset)`` and the "post" window ``[onset, T]`` (``-inf`` if empty);
  so residual k alarms in a window at threshold c iff ``ppeak > c``;
* ``alarm`` (3, p, J): first alarm time in "pre", first alarm time in "post"
  (``inf`` if never) and seconds in alarm in "pre", for each column of the
  ``(p, J)`` threshold grid;
* ``trk`` (4, t): sums of squared tracking errors and peak absolute tracking
  errors, pre and post.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

jax.config.update("jax_enable_x64", True)


def residual_norms(rvec):
    """``||r^k||`` (Eq. 35) of residual vectors ``(p, p-1)`` -> ``(p,)``."""
    return jnp.sqrt(jnp.sum(rvec * rvec, axis=-1))


class Accumulators(NamedTuple):
    """Streaming evaluation state of one realization (see the module docstring)."""

    rbuf: object
    pk: object
    alarm: object
    trk: object


def init_accumulators(P: int, p: int, J: int, t: int, dtype) -> Accumulators:
    """Empty accumulators (peaks ``-inf``, first alarms ``inf``, sums 0)."""
    inf = jnp.inf
    return Accumulators(
        rbuf=jnp.zeros((P, p), dtype),
        pk=jnp.full((4, p), -inf, dtype),
        alarm=jnp.stack([jnp.full((p, J), inf, dtype), jnp.full((p, J), inf, dtype), jnp.zeros((p, J), dtype)]),
        trk=jnp.stack([jnp.zeros((t,), dtype), jnp.zeros((t,), dtype), jnp.full((t,), -inf, dtype),
                       jnp.full((t,), -inf, dtype)]),
    )


def update_accumulators(acc: Accumulators, r, e, k, t, in_pre, in_post, thresholds, dt: float) -> Accumulators:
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
    thresholds : array (p, J)
    dt : float
        Sample time (adds to the time in alarm).
    """
    dtp = r.dtype
    P = acc.rbuf.shape[0]
    rbuf = acc.rbuf.at[k % P].set(r)
    pr = jnp.min(rbuf, axis=0)
    ninf = jnp.asarray(-jnp.inf, dtp)
    upd = jnp.stack([jnp.where(in_pre, r, ninf), jnp.where(in_post, r, ninf),
                     jnp.where(in_pre, pr, ninf), jnp.where(in_post, pr, ninf)])
    pk = jnp.maximum(acc.pk, upd)
    al = pr[:, None] > thresholds
    fpre, fpost, tpre = acc.alarm[0], acc.alarm[1], acc.alarm[2]
    fpre = jnp.where(al & in_pre & (fpre == jnp.inf), t, fpre)
    fpost = jnp.where(al & in_post & (fpost == jnp.inf), t, fpost)
    tpre = tpre + jnp.where(al & in_pre, dt, 0.0).astype(dtp)
    e2, ea = e * e, jnp.abs(e)
    zero = jnp.zeros_like(e)
    trk = jnp.stack([acc.trk[0] + jnp.where(in_pre, e2, zero), acc.trk[1] + jnp.where(in_post, e2, zero),
                     jnp.maximum(acc.trk[2], jnp.where(in_pre, ea, ninf)),
                     jnp.maximum(acc.trk[3], jnp.where(in_post, ea, ninf))])
    # ``alarm`` may be carried as a tuple of three (p, J) arrays (the simulator does: a stacked
    # (3, p, J) carry costs a concatenation and a copy of the whole block per step)
    alarm = (fpre, fpost, tpre) if isinstance(acc.alarm, tuple) else jnp.stack([fpre, fpost, tpre])
    return Accumulators(rbuf=rbuf, pk=pk, alarm=alarm, trk=trk)
