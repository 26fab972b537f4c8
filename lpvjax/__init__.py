"""lpvjax: LPV fault diagnosis of a quadrotor as a statistical instrument.

Three layers, each a package: :mod:`lpvjax.design` (offline: model, LPV coordinates, LMI synthesis,
certificates, the design file), :mod:`lpvjax.sim` (online: the jitted, vmapped JAX closed loop; never
imports cvxpy) and :mod:`lpvjax.evaluate` (decisions, thresholds, statistics, sweeps, reports), driven by
:mod:`lpvjax.cli`.  Shared below them: :mod:`lpvjax.errors`, :mod:`lpvjax.io`, :mod:`lpvjax.checks`,
:mod:`lpvjax.progress`, :mod:`lpvjax.runtime` (JAX configuration, called by the entry points).
"""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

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
    "__version__",
    "LpvjaxError",
    "ConfigError",
    "SynthesisError",
    "CertificateError",
    "DesignFileError",
    "SimulationError",
]
