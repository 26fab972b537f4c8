"""The plan of a run: everything any chunk needs, built once by :func:`lpvjax.sim.driver.make_plan`.

A module of its own so that the driver and the assembly of results (:mod:`lpvjax.sim.assemble`) both import
it without importing each other.  :meth:`Plan.params` arranges the traced parameters per block of the loop
(:class:`lpvjax.sim.step.Params`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from .blocks import detector, disturbance, evaluation, gust, imu, sensors, supervisor, walk
from .cache import CompileCache
from .detectors import DETECTORS
from .events import event_params
from .imu import imu_params
from .options import SimOptions
from .prepare import SimDesign, StepConfig
from .scenario_parts import parse_imu_table
from .scenarios import Scenario
from .step import Init, Params
from .uncertainty import gust_coefficients, sensor_levels

__all__ = ["Plan", "ROW_BLOCK", "CHUNK_LAYOUT"]

#: Realizations per device of a compiled batch are a multiple of this: XLA:CPU's matrix products round the last
#: rows of a batch that is not differently (3 rows vs 16: 3e-14 apart), so padding makes the bits independent of
#: the chunk size and the device count (tests/sim/test_speed.py).
ROW_BLOCK = 8
#: Bump when the chunk-file layout or the hashed configuration changes (part of the hashed configuration, so
#: chunks of another layout are not reused; ``lpvjax simulate`` refuses a folder of another layout in one
#: line).
CHUNK_LAYOUT = 8


@dataclasses.dataclass
class Plan:
    """Everything needed to run any chunk of a simulation (built once by :func:`~lpvjax.sim.driver.make_plan`)."""

    scenario: Scenario
    options: SimOptions
    cfg: StepConfig
    D: SimDesign
    init: Init
    info: dict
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
    #: Detector calibration (mu, scale) (:func:`lpvjax.sim.detectors.check_calibration`); (D, p) each with
    #: ``cfg.detectors`` (:mod:`lpvjax.sim.multi`), as ``thresholds`` is then (D, p, J).
    detector_cal: tuple[np.ndarray, np.ndarray] | None = None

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
        }

    def imu_params(self) -> imu.Params:
        """The IMU block's traced levels: the scenario's ``[imu]`` table, or the ``px4_sitl`` preset."""
        cfg, sc = self.cfg, self.scenario
        table = dict(sc.imu if sc.imu is not None else parse_imu_table({}))
        dt_ = np.dtype(cfg.dtype)
        phi, q, s0 = gust_coefficients((table["tilt_std"],) * 3, table["tilt_tau"], cfg.dt)
        return imu.Params(
            imu=imu_params(table, cfg.dt, dt_),
            phi=dt_.type(phi),
            q=np.asarray(q, dt_),
            s0=np.asarray(s0, dt_),
        )

    def params(self) -> Params:
        """The traced parameters of every block of the loop (``()`` for a block the configuration does not use)."""
        cfg, sc, sensor_names = self.cfg, self.scenario, self.info["sensors"]
        dt_ = np.dtype(cfg.dtype)
        arr = lambda v: np.asarray(v, dt_)  # noqa: E731

        def levels(key: str) -> np.ndarray:
            return arr(sensor_levels(getattr(sc, key), sensor_names, f"scenario.disturbance.{key}"))

        mu, scale = self.detector_cal if self.detector_cal is not None else (np.zeros(cfg.p), np.ones(cfg.p))
        if cfg.gust:
            phi, q, s0 = gust_coefficients(sc.gust_std, sc.gust_tau, cfg.dt)
            gust_p: gust.Params | tuple = gust.Params(phi=dt_.type(phi), q=arr(q), s0=arr(s0))
        else:
            gust_p = ()
        sup_p: supervisor.Params | tuple = ()
        if cfg.reconfigure != "off":
            V, smu, ssd = self.supervisor
            sup_p = supervisor.Params(
                c=arr(self.thresholds[:, 0]), directions=arr(V), mu=arr(smu), sd=arr(ssd)
            )
        return Params(
            disturbance=disturbance.Params(
                amplitude=dt_.type(sc.amplitude),
                on_sensors=dt_.type(sc.disturbance_on in ("both", "sensors")),
                on_dynamics=dt_.type(sc.disturbance_on in ("both", "dynamics")),
            ),
            sensors=sensors.Params(noise_std=levels("noise_std")),
            walk=walk.Params(std=levels("walk_std")) if cfg.walk else (),
            gust=gust_p,
            detector=detector.Params(
                code=(
                    np.asarray(cfg.detectors, np.int32)
                    if cfg.detectors
                    else np.int32(DETECTORS.index(self.options.detector))
                ),
                mu=arr(mu),
                scale=arr(scale),
                drift=dt_.type(self.options.cusum_drift),
            ),
            supervisor=sup_p,
            plant=event_params(cfg.dt, sc.thrust_decay, sc.mass_step, dt_) if cfg.events else (),
            imu=self.imu_params() if cfg.residuals == "imu" else (),
            evaluation=evaluation.Params(
                thresholds=self.thresholds.astype(dt_),
                k_start=np.int32(self.k_start),
                k_early=np.int32(round(self.options.early_window / cfg.dt)),
            ),
        )
