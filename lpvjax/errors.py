"""Domain exceptions of lpvjax.

Every error the package raises on purpose derives from :class:`LpvjaxError`;
its message is one line that names the offending field, matrix or
constraint and says what to change.  The CLI prints it and exits with code 2.
"""

from __future__ import annotations


class LpvjaxError(Exception):
    """Base class of all deliberate lpvjax errors (CLI exit code 2)."""


class ConfigError(LpvjaxError, ValueError):
    """An invalid configuration value (names the field)."""


class SynthesisError(LpvjaxError):
    """An LMI problem is infeasible or the solvers failed (names the LMI)."""


class CertificateError(LpvjaxError):
    """A design failed one of the independent certificates (names the check)."""


class DesignFileError(LpvjaxError):
    """A design file is missing, unreadable or of an incompatible layout."""


class SimulationError(LpvjaxError):
    """A simulation could not run or produced unusable results."""
