"""The threshold grid on which the simulator records alarms: ``(p, J)``, column 0 the operating point.

Alarm bookkeeping in the scan is done for every column at once, so one simulation answers "what if the
thresholds were scaled by s" for every recorded scale (ROC curves) without re-running.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import ConfigError

__all__ = ["DEFAULT_J", "DEFAULT_SCALES", "default_threshold_grid", "threshold_grid"]

#: Columns of the default log-spaced grid (used when no thresholds are given).
DEFAULT_J = 32
#: Multipliers of the operating thresholds recorded as extra threshold columns by the evaluation layer
#: (column 0 is always the operating point, scale 1); ROC curves use them.
DEFAULT_SCALES: tuple[float, ...] = (1.0, 0.5, 0.7, 0.85, 1.2, 1.5, 2.0, 3.0)


def default_threshold_grid(p: int, J: int = DEFAULT_J) -> np.ndarray:
    """Log-spaced candidate thresholds ``1e-3 .. 10`` (sensor units), the same for every residual: ``(p, J)``."""
    return np.tile(np.logspace(-3, 1, J), (p, 1))


def threshold_grid(
    p: int,
    thresholds: Any = None,
    *,
    scales: Sequence[float] | None = None,
    threshold_scale: float = 1.0,
    J: int = DEFAULT_J,
) -> np.ndarray:
    """The ``(p, J)`` threshold grid.

    Parameters
    ----------
    p : int
        Number of residuals.
    thresholds : array_like, optional
        ``None``: the default log-spaced grid; ``(p,)``: the operating vector (column 0), followed by
        ``scales`` times it when ``scales`` is given, else by columns 1..J-1 of the default grid;
        ``(p, J)``: used as is.
    scales : sequence of float, optional
        Multipliers of the operating vector for columns 1.. (a scale of 1 is not repeated).
    threshold_scale : float
        Multiplies the operating vector first (a sweep's ``threshold_scale`` axis).
    J : int
        Columns of the default grid.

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
        thr = thr * float(threshold_scale)
        if scales is not None:
            sc = [1.0] + [float(s) for s in scales if float(s) != 1.0]
            thr = thr[:, None] * np.asarray(sc)[None, :]
        else:
            thr = np.concatenate([thr[:, None], default_threshold_grid(p, J)[:, 1:]], axis=1)
    if thr.ndim != 2 or thr.shape[0] != p or thr.shape[1] < 1:
        raise ConfigError(f"thresholds: expected shape ({p},) or ({p}, J), got {thr.shape}")
    if not np.all(np.isfinite(thr)) or np.any(thr < 0):
        raise ConfigError("thresholds must be finite and >= 0")
    return thr
