"""lpvjax: LPV fault diagnosis of a quadrotor as a statistical instrument.

Offline (NumPy + cvxpy): :mod:`lpvjax.lpv`, :mod:`lpvjax.observer`,
:mod:`lpvjax.bank`, :mod:`lpvjax.controller`, :mod:`lpvjax.certificates`,
:mod:`lpvjax.design`.  Online (JAX, never imports cvxpy): the simulator.
"""

from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("lpvjax")
except PackageNotFoundError:  # running from a source tree
    __version__ = "0.1.0"

from .errors import (  # noqa: E402
    CertificateError,
    ConfigError,
    DesignFileError,
    LpvjaxError,
    SimulationError,
    SynthesisError,
)

__all__ = [
    "__version__", "LpvjaxError", "ConfigError", "SynthesisError",
    "CertificateError", "DesignFileError", "SimulationError",
]
