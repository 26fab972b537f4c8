"""Isolation decision rules: from the first post-onset alarm time of each residual to an isolated sensor.

Every rule reads the ``(N, p)`` first post-onset alarm times (``inf``: never) and the incidence matrix, and
returns a sensor index, :data:`NONE` (no residual alarmed) or :data:`UNKNOWN` (no unique match -- never a
guess).

``"window"``
    The signature is the set of residuals whose first alarm falls within ``window`` seconds of the
    earliest one; it must equal one incidence column exactly (the peak-signature rule of the GOS scheme,
    Eq. 35 and Table 2).
``"earliest"``
    The alarms are read in time order; the decision is taken at the first moment, within ``window``
    seconds of the first alarm, when the set of residuals alarmed so far equals exactly one incidence
    column.  With the GOS incidence ``1 - I`` this is the sensor whose residual is still silent when the
    (p-1)-th residual alarms.  The information of a bias is in the first second after onset (a constant
    position bias has zero steady-state effect on every residual, paper-notes §19), and residuals that react
    late to the controller's response (paper-notes §20) are not allowed to spoil the signature.

``"directional"``
    A generalized likelihood-ratio choice between fault directions with unknown amplitude (directional
    residuals; Gertler, *Fault Detection and Diagnosis in Engineering Systems*, 1998; Basseville &
    Nikiforov, *Detection of Abrupt Changes*, 1993).  A bias ``b`` on sensor ``j`` makes residual ``k``
    jump at onset by ``V[k, j] |b|`` with ``V[k, j] = ||W^k (I - C^k T2^k) S_k e_j||`` (0 for ``k = j``,
    :func:`fault_directions`); the rule normalizes each flight's onset response (the largest residual over
    the first ``early_window`` seconds from the first alarm, ``alarms.early`` -- causal, the default -- or from
    the true onset, ``peaks.early``, a reference that reads the onset (not a bound): :func:`lpvjax.evaluate.decisions.isolation.decide`,
    ``anchor``) by the fault-free mean and standard deviation of the statistic after a split, and picks the sensor whose direction explains it best
    (least squares with a non-negative amplitude).  It decides only for detected flights; it uses the
    sub-threshold residuals too, which is why it isolates small faults that trip a single threshold.

All rules read the same simulated flights, so they can be compared pairwise on them (McNemar).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ...choices import Rule, values
from ...design.directions import fault_directions
from ...errors import ConfigError

__all__ = [
    "NONE",
    "UNKNOWN",
    "RULES",
    "apply_rule",
    "window_rule",
    "earliest_rule",
    "directional_rule",
    "fault_directions",
    "match_columns",
]

NONE = -1
UNKNOWN = -2
RULES = values(Rule)


def _incidence(incidence, p: int) -> np.ndarray:
    inc = np.asarray(incidence)
    if inc.shape != (p, p):
        raise ConfigError(f"incidence: expected shape ({p}, {p}) for {p} residuals, got {inc.shape}")
    return inc.astype(bool)


def _check_window(window: float) -> float:
    if not (isinstance(window, (int, float)) and window >= 0 and math.isfinite(window)):
        raise ConfigError(f"window: decision window must be a finite number >= 0 s, got {window}")
    return float(window)


def match_columns(sig: np.ndarray, inc: np.ndarray) -> np.ndarray:
    """Sensor whose incidence column equals each signature ``(N, p)``; :data:`UNKNOWN` if none or several,
    :data:`NONE` for an empty signature."""
    sig = np.asarray(sig, bool)
    eq = np.all(sig[:, :, None] == inc[None, :, :], axis=1)  # (N, sensors)
    out = np.where(eq.sum(axis=1) == 1, np.argmax(eq, axis=1), UNKNOWN)
    return np.where(sig.any(axis=1), out, NONE).astype(int)


def window_rule(first_post: np.ndarray, incidence, window: float) -> tuple[np.ndarray, np.ndarray]:
    """The peak-signature rule: ``(isolated (N,), signature (N, p))``."""
    window = _check_window(window)
    fp = np.asarray(first_post, float)
    inc = _incidence(incidence, fp.shape[1])
    t1 = fp.min(axis=1, keepdims=True)
    sig = np.isfinite(fp) & (fp <= t1 + window)
    return match_columns(sig, inc), sig


def earliest_rule(first_post: np.ndarray, incidence, window: float) -> tuple[np.ndarray, np.ndarray]:
    """The earliest-alarms rule: ``(isolated (N,), signature at the decision (N, p))``.

    Residuals that alarm at the same sample enter the signature together.
    """
    window = _check_window(window)
    fp = np.asarray(first_post, float)
    N, p = fp.shape
    inc = _incidence(incidence, p)
    t1 = fp.min(axis=1, keepdims=True)
    iso = np.full(N, NONE, int)
    sig_out = np.zeros((N, p), bool)
    decided = ~np.isfinite(t1[:, 0])  # nothing alarmed: NONE
    order = np.sort(np.where(np.isfinite(fp), fp, np.inf), axis=1)
    for j in range(p):  # the j-th distinct alarm time (ties enter together)
        tj = order[:, j : j + 1]
        live = ~decided & np.isfinite(tj[:, 0]) & (tj[:, 0] <= t1[:, 0] + window)
        sig = np.isfinite(fp) & (fp <= tj)
        m = match_columns(sig, inc)
        hit = live & (m >= 0)
        iso[hit] = m[hit]
        sig_out[hit] = sig[hit]
        decided |= hit
    undecided = ~decided
    iso[undecided] = UNKNOWN
    sig_out[undecided] = (np.isfinite(fp) & (fp <= t1 + window))[undecided]
    return iso, sig_out


def directional_rule(
    early: np.ndarray,
    detected: ArrayLike,
    directions: np.ndarray,
    noise_mean: np.ndarray,
    noise_std: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The directional GLR rule: ``(isolated (N,), signature (N, p))`` (signature: the chosen column of
    ``directions`` that is non-zero)."""
    early = np.asarray(early, float)
    N, p = early.shape
    V = np.asarray(directions, float)
    mu, sd = np.asarray(noise_mean, float), np.asarray(noise_std, float)
    if V.shape != (p, p) or mu.shape != (p,) or sd.shape != (p,):
        raise ConfigError(
            f"directional rule: directions {V.shape}, noise {mu.shape}/{sd.shape} for {p} residuals"
        )
    if not (np.all(np.isfinite(sd)) and np.all(sd > 0) and np.all(np.isfinite(mu))):
        raise ConfigError(
            "directional rule: the fault-free onset statistics must be finite with std > 0; "
            "re-run the threshold tuning (it records them)"
        )
    z = (early - mu) / sd
    Vn = V / sd[:, None]
    err = np.empty((N, p))
    for j in range(p):
        v = Vn[:, j]
        a = np.maximum(np.nan_to_num(z) @ v, 0.0) / (v @ v)
        err[:, j] = np.sum((np.nan_to_num(z) - a[:, None] * v[None]) ** 2, axis=1)
    det = np.asarray(detected, bool) & np.all(np.isfinite(early), axis=1)
    iso = np.where(det, np.argmin(err, axis=1), NONE).astype(int)
    sig = np.where(det[:, None], (V[:, np.maximum(iso, 0)].T > 0), False)
    return iso, sig


def apply_rule(
    rule: str,
    first_post: np.ndarray,
    incidence,
    window: float,
    early: np.ndarray | None = None,
    directions: np.ndarray | None = None,
    noise: tuple | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Dispatch to a rule of :data:`RULES` (``early``, ``directions`` and ``noise = (mean, std)`` are needed by
    ``"directional"``)."""
    if rule == Rule.WINDOW:
        return window_rule(first_post, incidence, window)
    if rule == Rule.EARLIEST:
        return earliest_rule(first_post, incidence, window)
    if rule == Rule.DIRECTIONAL:
        if early is None or directions is None or noise is None:
            raise ConfigError(
                "rule 'directional' needs the onset response, the design's fault directions and "
                "the fault-free onset statistics (thresholds tuned by this lpvjax)"
            )
        detected = np.isfinite(np.asarray(first_post, float)).any(axis=1)
        return directional_rule(early, detected, directions, noise[0], noise[1])
    raise ConfigError(f"rule: unknown isolation rule {rule!r}; choose from {', '.join(RULES)}")
