"""The detection probability the bound allows, beside a measured detection rate (the report's efficiency column).

For a fault whose signal is known up to its size ``m`` -- a bias or a drift, on a sensor or on an IMU channel --
the matched-filter SNR of :mod:`lpvjax.design.detectability` over the detection window is ``|m| s``, ``s`` the
SNR of a unit fault.  A test at false-alarm probability ``alpha`` that knew the fault's onset and profile would
detect it with probability ``P_D = Phi(|m| s - z_(1-alpha))``; no test does better, and a test that does not know
the onset, repeated over a flight, does worse.  With ``alpha`` the per-flight false-alarm target, ``P_D`` is what
a measured detection rate at that target is read against: their ratio is the test's *efficiency*.

Where the bound is computed: the design's IMU-driven residuals (the bound is of their model), bias and drift
faults (other types depend on the flown state), the sensors and the IMU's ``ax, ay, az, gz`` channels (the x and
y gyros act only through the attitude estimate, not in the model).  An IMU fault's SNR depends on the yaw at hover
(body x and y turn between the world's axes): the largest over :data:`~.design_figure.IMU_YAWS` is taken, so the
probability stays an upper bound whatever the yaw flown.  A multi-rate design: the worst onset phase, readings
counted once they have arrived (as :func:`lpvjax.design.detectability.bias_snr`).
"""

from __future__ import annotations

import math
from statistics import NormalDist
from typing import Any

import numpy as np

from ...choices import FaultType
from ...design import kinematic as kin
from ...design.detectability import (
    IMU_CHANNELS,
    bias_snr,
    fault_snr,
    imu_bias_snr,
    imu_direction,
    imu_drift_snr,
)
from .design_figure import IMU_YAWS, bound_model

__all__ = ["DetectionBound"]


class DetectionBound:
    """The bound's detection probability per cell of one sweep (unit SNRs computed once per design, fault type,
    target and window).

    Parameters
    ----------
    designs : dict
        The sweep's designs by name.
    far : float
        The per-flight false-alarm probability the thresholds were tuned to.
    window : float
        The detection window (s after onset) the SNR is summed over.
    """

    def __init__(self, designs: dict[str, Any], far: float, window: float) -> None:
        self.designs, self.far, self.window = designs, float(far), float(window)
        self._unit: dict[tuple[str, str, int], float] = {}
        self._models: dict[str, tuple[dict, Any]] = {}

    def probability(self, design: str, fault_type: str, target: int, magnitude: float) -> float | None:
        """``P_D`` of the bound for the cell (``None`` where it is not computed: module docstring)."""
        if not (0.0 < self.far < 1.0 and self.window > 0 and math.isfinite(self.window)):
            return None
        s = self.unit_snr(design, fault_type, target)
        if s is None or not math.isfinite(s):
            return None
        return NormalDist().cdf(abs(float(magnitude)) * s - NormalDist().inv_cdf(1.0 - self.far))

    def unit_snr(self, design: str, fault_type: str, target: int) -> float | None:
        """The SNR of a unit fault (``None`` where not computed)."""
        key = (str(design), str(fault_type), int(target))
        if key not in self._unit:
            self._unit[key] = self._compute(*key)
        v = self._unit[key]
        return None if math.isnan(v) else v

    def _model(self, name: str) -> tuple[dict, Any] | None:
        d = self.designs.get(name)
        if d is None or getattr(d, "kinematic", None) is None:
            return None
        if name not in self._models:
            self._models[name] = bound_model(d)
        return self._models[name]

    def _compute(self, name: str, fault_type: str, target: int) -> float:
        mp = self._model(name)
        if mp is None or fault_type not in (FaultType.BIAS, FaultType.DRIFT) or target < 0:
            return math.nan
        m, pf = mp
        p = m["C"].shape[0]
        n = max(int(round(self.window / kin.DESIGN_DT)), 1)
        if target >= p:
            fn = imu_bias_snr if fault_type == FaultType.BIAS else imu_drift_snr
            c = target - p
            if c >= len(IMU_CHANNELS) or imu_direction(c, 0.0) is None:  # the x and y gyros: not in the model
                return math.nan
            return float(max(fn(m, n, yaw, pf)[c] for yaw in IMU_YAWS))
        if fault_type == FaultType.BIAS:
            return float(bias_snr(m, n, periodic=pf)[target])
        return _drift_snr(m, pf, target, n)


def _drift_snr(model: dict, pf: Any, j: int, n: int) -> float:
    """The SNR of a unit drift on sensor ``j`` over ``n`` samples (multi-rate: worst phase, arrived readings)."""
    p = model["C"].shape[0]
    m = n - (int(pf.lag[j]) if pf is not None else 0)
    if m <= 0:
        return 0.0
    f = np.zeros((m, p))
    f[:, j] = np.arange(m) * kin.DESIGN_DT
    if pf is None:
        return float(fault_snr(model, f)[-1])
    return min(float(fault_snr(model, f, periodic=pf, phase=h)[-1]) for h in range(len(pf.K)))
