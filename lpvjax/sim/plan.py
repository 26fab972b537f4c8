"""The plan of a run: everything any chunk needs, built once by :func:`lpvjax.sim.driver.make_plan`.

A module of its own so that the driver and the assembly of results (:mod:`lpvjax.sim.assemble`) both import
it without importing each other.  :meth:`Plan.params` arranges the traced parameters per block of the loop
(:class:`lpvjax.sim.step.Params`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..choices import Detector, Residuals
from .blocks import cfar, glr, select
from .blocks.detector import DETECTORS
from .cache import CompileCache
from .faults import fault_targets
from .options import SimOptions
from .prepare import DesignInfo, SimDesign, StepConfig
from .scenarios import Scenario
from .step import Init, Params

__all__ = ["Plan", "ROW_BLOCK", "CHUNK_LAYOUT", "cfar_steps", "glr_steps"]

#: Realizations per device of a compiled batch are a multiple of this: XLA:CPU's matrix products round the last
#: rows of a batch that is not differently (3 rows vs 16: 3e-14 apart), so padding makes the bits independent of
#: the chunk size and the device count (tests/sim/test_speed.py).
ROW_BLOCK = 8
#: Bump when the chunk-file layout or the hashed configuration changes (part of the hashed configuration, so
#: chunks of another layout are not reused; ``lpvjax simulate`` refuses a folder of another layout in one
#: line).
CHUNK_LAYOUT = 8


def cfar_steps(options: SimOptions, dt: float, detectors) -> tuple[int, ...]:
    """``StepConfig.cfar`` of a run of ``detectors``: ``(W, G)`` samples when one of them is a CFAR, else ``()``."""
    if not any(d in cfar.WINDOWED for d in detectors):
        return ()
    return cfar.window_steps(options.cfar_window, options.cfar_guard, dt)


def glr_steps(options: SimOptions, dt: float, detectors) -> tuple[int, ...]:
    """``StepConfig.glr`` of a run of ``detectors``: ``(N, d)`` samples when one of them is the GLR, else ``()``."""
    if Detector.GLR not in detectors:
        return ()
    return glr.window_steps(options.glr_window, options.glr_onsets, dt)


@dataclasses.dataclass
class Plan:
    """Everything needed to run any chunk of a simulation (built once by :func:`~lpvjax.sim.driver.make_plan`)."""

    scenario: Scenario
    options: SimOptions
    cfg: StepConfig
    D: SimDesign
    init: Init
    info: DesignInfo
    thresholds: np.ndarray
    ks: np.ndarray
    ws: np.ndarray
    k_start: int
    chunk: int
    design_hash: str
    cache: CompileCache
    devices: int = 1  # JAX devices a chunk is sharded over
    padded: int = 0  # compiled batch size: chunk rounded up to a multiple of ROW_BLOCK * devices
    #: Supervisor inputs (reconfigure != "off"): fault directions (p, p), onset mean and std (p,).
    supervisor: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    #: Detector calibration (mu, scale) (:func:`lpvjax.sim.blocks.detector.check_calibration`); (D, p) each with
    #: ``cfg.detectors`` (:mod:`lpvjax.sim.multi`), as ``thresholds`` is then (D, p, J).
    detector_cal: tuple[np.ndarray, np.ndarray] | None = None
    #: The GLR's traced tables (:func:`lpvjax.sim.blocks.glr.tables`; ``cfg.glr`` only).
    glr: Any = None

    @property
    def seed(self) -> int:
        return self.options.seed

    @property
    def n(self) -> int:
        return self.options.n

    def config(self) -> dict[str, Any]:
        """JSON-able configuration (hashed to guard resumed runs)."""
        c = self.cfg
        return {
            "scenario": self.scenario.to_dict(),
            "seed": self.seed,
            "n": self.n,
            "chunk": self.chunk,
            "persistence": c.persistence,
            "dtype": c.dtype,
            "layout": c.layout,
            "design_hash": self.design_hash,
            "thresholds": self.thresholds.tolist(),
            "n_steps": c.n_steps,
            "dt": c.dt,
            "chunk_layout": CHUNK_LAYOUT,
            "early_window": self.options.early_window,
            "vertices": c.h,
            "supervisor": [np.asarray(a).tolist() for a in self.supervisor] if self.supervisor else None,
            "detector": self.options.detector,
            "cusum_drift": self.options.cusum_drift,
            "detector_cal": None
            if self.detector_cal is None
            else [np.asarray(a).tolist() for a in self.detector_cal],
            # several detectors in one flight (lpvjax.sim.multi): thresholds and calibration are (D, ...)
            "detectors": [DETECTORS[i] for i in c.detectors],
            "residuals": c.residuals,
            # the CFAR detectors' windows (s) and censoring level: only in the configuration of a run of them
            **(
                {"cfar": [self.options.cfar_window, self.options.cfar_guard, self.options.cfar_clip]}
                if c.cfar
                else {}
            ),
            # the GLR's window (s), onsets and signature: only in the configuration of a run of it
            **(
                {"glr": [self.options.glr_window, self.options.glr_onsets, str(self.options.glr_signature)]}
                if c.glr
                else {}
            ),
        }

    @property
    def sensors(self) -> list[str]:
        """The design's sensor names."""
        return list(self.info.sensors)

    @property
    def fault_targets(self) -> list[str]:
        """What a fault slot can target: the design's sensors, then its IMU's channels (residuals ``"imu"``)."""
        return fault_targets(self.info.sensors, self.cfg.residuals == Residuals.IMU)

    def params(self) -> Params:
        """The traced parameters of every block of the loop, each built by its block (``()`` for a block without
        parameters or one the configuration does not use)."""
        blocks, _ = select(self.cfg)
        return Params(**{b.NAME: b.params(self) for b in blocks if hasattr(b, "params")})
