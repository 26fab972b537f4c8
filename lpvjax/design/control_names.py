"""Signal names of the python-control interop, and the lazy import of python-control.

Every exported system names its inputs, outputs and states (``docs/interop.md``, "Signal names"); the import
matches a user's system by these names when it has any (else by position).  Light: no JAX, no cvxpy.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from ..choices import Coordinates
from ..errors import ConfigError

__all__ = [
    "INSTALL_HINT",
    "require_control",
    "state_names",
    "input_names",
    "sensor_inputs",
    "estimate_outputs",
    "residual_outputs",
    "is_default_label",
    "DESIGN_INPUT_NAMES",
]

INSTALL_HINT = "pip install 'lpvjax[control]'"

#: Design-input names per coordinates (docs/design.md, "Coordinates"): what the vertex models' B columns are.
DESIGN_INPUT_NAMES: dict[str, tuple[str, ...]] = {
    Coordinates.HEADING: ("u1", "vx", "vy", "u4"),
    Coordinates.PAPER: ("u1", "u2", "u3", "u4"),
}
#: Design-state names per coordinates (the same as lpvjax.design.lpv.DESIGN_STATE_NAMES, without importing JAX).
DESIGN_STATE_NAMES: dict[str, tuple[str, ...]] = {
    Coordinates.PAPER: ("x", "y", "z", "psi", "theta", "phi", "u", "v", "w", "p", "q", "r"),
    Coordinates.HEADING: ("x", "y", "z", "psi", "tau_x", "tau_y", "u", "v", "w", "nu_x", "nu_y", "r"),
}

_DEFAULT = re.compile(r"^[uyx]\[\d+\]$")


def require_control():
    """Import python-control, or raise a one-line :class:`ConfigError` saying how to install it."""
    try:
        import control
    except ImportError:
        raise ConfigError(
            f"python-control is not installed; the python-control interop needs it: {INSTALL_HINT}"
        ) from None
    return control


def state_names(coordinates: str) -> tuple[str, ...]:
    """Design-state names (``x, y, z, psi, tau_x, ...`` in heading coordinates)."""
    return DESIGN_STATE_NAMES[coordinates]


def input_names(coordinates: str) -> list[str]:
    """The design-input deviation ``mu~ = mu - u_eq``: ``mu_u1, mu_vx, mu_vy, mu_u4`` (heading)."""
    return [f"mu_{s}" for s in DESIGN_INPUT_NAMES[coordinates]]


def sensor_inputs(sensors: Sequence[str]) -> list[str]:
    """Measured sensors as inputs: ``y_x, y_y, y_z, y_psi``."""
    return [f"y_{s}" for s in sensors]


def estimate_outputs(coordinates: str, prefix: str = "xhat") -> list[str]:
    """State estimates ``xhat_x, ..., xhat_r`` (bank member k: ``xhat{k}_...``)."""
    return [f"{prefix}_{s}" for s in state_names(coordinates)]


def residual_outputs(k: int, sensors: Sequence[str]) -> list[str]:
    """Residual vector of bank member ``k``: one entry per sensor it reads, ``r{k}_<sensor>``."""
    return [f"r{k}_{s}" for s in sensors]


def is_default_label(label: str) -> bool:
    """python-control's generated names (``u[0]``, ``y[3]``, ``x[1]``): the system named nothing."""
    return bool(_DEFAULT.match(str(label)))
