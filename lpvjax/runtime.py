"""JAX runtime configuration, in one place: 64-bit floats and the number of host (CPU) devices.

JAX reads the host device count once, when its backend starts, so :func:`configure` must run before the
first JAX computation; the CLI entry point and the test suite's conftest call it.  Nothing in the package
changes JAX's configuration at import.
"""

from __future__ import annotations

import os

import jax

__all__ = ["configure", "host_device_flag"]

_FLAG = "--xla_force_host_platform_device_count"


def host_device_flag(devices: int) -> None:
    """Ask XLA for ``devices`` host (CPU) devices: sets ``XLA_FLAGS`` (effective only before JAX starts)."""
    if devices > 1:
        flags = [f for f in os.environ.get("XLA_FLAGS", "").split() if not f.startswith(_FLAG)]
        os.environ["XLA_FLAGS"] = " ".join(flags + [f"{_FLAG}={int(devices)}"])


def configure(x64: bool = True, host_devices: int | None = None) -> None:
    """Configure JAX for lpvjax: 64-bit floats (the reference precision) and, optionally, host devices.

    Parameters
    ----------
    x64 : bool
        Enable float64 (``jax_enable_x64``); float32 runs work either way.
    host_devices : int, optional
        Number of CPU devices to expose (must be called before JAX's backend starts).
    """
    if host_devices:
        host_device_flag(host_devices)  # read by XLA when the backend starts (first computation), not at import
    jax.config.update("jax_enable_x64", bool(x64))
