"""State and input names and the physical parameters of Table 1 (light: no JAX, so the CLI can show defaults).

:mod:`lpvjax.design.model` re-exports every name here.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ConfigError

__all__ = ["STATE_NAMES", "INPUT_NAMES", "N_STATES", "N_INPUTS", "QuadrotorParams"]

STATE_NAMES: tuple[str, ...] = (
    "x",
    "y",
    "z",
    "psi",
    "theta",
    "phi",
    "u",
    "v",
    "w",
    "p",
    "q",
    "r",
)
INPUT_NAMES: tuple[str, ...] = ("u1", "u2", "u3", "u4")
N_STATES = 12
N_INPUTS = 4


@dataclasses.dataclass(frozen=True)
class QuadrotorParams:
    """Physical parameters of Table 1.

    Attributes
    ----------
    mass : float
        Mass ``m`` in kg (0.7).
    Ix, Iy, Iz : float
        Moments of inertia in kg m^2 (1.241 each).
    g : float
        Gravity in m/s^2 (9.81).
    arm : float
        Distance ``d`` from the motors to the centre of gravity in m (0.3).
    """

    mass: float = 0.7
    Ix: float = 1.241
    Iy: float = 1.241
    Iz: float = 1.241
    g: float = 9.81
    arm: float = 0.3

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and v > 0):
                raise ConfigError(f"params.{f.name} must be a positive number, got {v!r}")

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    def hover_input(self):
        """Input that holds hover: ``[m g, 0, 0, 0]``."""
        return np.array([self.mass * self.g, 0.0, 0.0, 0.0])
