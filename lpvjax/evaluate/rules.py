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

Both rules use the same alarm arrays, so they can be compared pairwise on the same flights (McNemar).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError

__all__ = ["NONE", "UNKNOWN", "RULES", "apply_rule", "window_rule", "earliest_rule", "match_columns"]

NONE = -1
UNKNOWN = -2
RULES = ("window", "earliest")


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
    decided = ~np.isfinite(t1[:, 0])          # nothing alarmed: NONE
    order = np.sort(np.where(np.isfinite(fp), fp, np.inf), axis=1)
    for j in range(p):                         # the j-th distinct alarm time (ties enter together)
        tj = order[:, j:j + 1]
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


def apply_rule(rule: str, first_post: np.ndarray, incidence, window: float) -> tuple[np.ndarray, np.ndarray]:
    """Dispatch to a rule of :data:`RULES`."""
    if rule == "window":
        return window_rule(first_post, incidence, window)
    if rule == "earliest":
        return earliest_rule(first_post, incidence, window)
    raise ConfigError(f"rule: unknown isolation rule {rule!r}; choose from {', '.join(RULES)}")
