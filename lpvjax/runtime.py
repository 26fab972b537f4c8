"""JAX runtime configuration, in one place: 64-bit floats, the number of host (CPU) devices and JAX's
persistent compilation cache.

JAX reads the host device count once, when its backend starts, so :func:`configure` must run before the
first JAX computation.  The CLI entry point and the test suite's conftest call it; **library users call
``lpvjax.runtime.configure()`` first thing** (before any JAX computation) to get float64 and one host device
per core, which the simulator then shards each chunk over (``SimOptions.devices``, default: all local
devices).  Nothing in the package changes JAX's configuration at import.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax

from .errors import ConfigError

__all__ = [
    "configure",
    "check_platforms",
    "host_device_flag",
    "cpu_cores",
    "resolve_devices",
    "default_compile_cache",
    "enable_compile_cache",
]

_FLAG = "--xla_force_host_platform_device_count"


def cpu_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not on Linux
        return max(1, os.cpu_count() or 1)


def host_device_flag(devices: int) -> None:
    """Ask XLA for ``devices`` host (CPU) devices: sets ``XLA_FLAGS`` (effective only before JAX starts)."""
    flags = [f for f in os.environ.get("XLA_FLAGS", "").split() if not f.startswith(_FLAG)]
    os.environ["XLA_FLAGS"] = " ".join(flags + [f"{_FLAG}={int(devices)}"])


def configure(x64: bool = True, host_devices: int | None = None) -> None:
    """Configure JAX for lpvjax: 64-bit floats (the reference precision) and the host device count.

    Parameters
    ----------
    x64 : bool
        Enable float64 (``jax_enable_x64``); float32 runs work either way.
    host_devices : int, optional
        Number of CPU devices to expose.  Default: one per core (:func:`cpu_cores`), unless ``XLA_FLAGS``
        already asks for a count, which is then kept.  Effective only before JAX's backend starts (the first
        computation); on a GPU the simulator uses the GPUs and this only shapes the unused CPU platform.
    """
    if host_devices is None:
        if _FLAG not in os.environ.get("XLA_FLAGS", ""):
            host_device_flag(cpu_cores())
    else:
        host_device_flag(
            host_devices
        )  # read by XLA when the backend starts (first computation), not at import
    jax.config.update("jax_enable_x64", bool(x64))
    check_platforms()


def check_platforms() -> None:
    """A ``JAX_PLATFORMS`` that names another platform than the CPU must start here (one-line ConfigError).

    Only then is JAX's backend started early (otherwise at the first computation, as before): JAX fails
    later with a bare ``AssertionError`` (``cuda`` without the CUDA plugin) or a ``RuntimeError``.
    """
    wanted = [p.strip() for p in os.environ.get("JAX_PLATFORMS", "").split(",") if p.strip()]
    if not wanted or wanted == ["cpu"]:
        return
    try:
        jax.devices()
    except (AssertionError, RuntimeError) as exc:
        why = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise ConfigError(
            f"JAX_PLATFORMS={','.join(wanted)}: JAX cannot start that platform here ({why}); on a GPU "
            "machine install the CUDA plugin (pip install '.[cuda]'), or unset JAX_PLATFORMS to run "
            "on the CPU"
        ) from None


def default_compile_cache() -> Path:
    """The user's cache folder for compiled simulators: ``$LPVJAX_CACHE_DIR``, else ``$XDG_CACHE_HOME/lpvjax``
    (``~/.cache/lpvjax``), with ``/jax-compile`` appended."""
    base = os.environ.get("LPVJAX_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "lpvjax"
    )
    return Path(base) / "jax-compile"


def enable_compile_cache(path: str | os.PathLike) -> Path:
    """Turn on JAX's persistent compilation cache in ``path`` for every compilation from now on.

    The thresholds are lowered to cache every entry (JAX's defaults skip compilations under 1 s and
    small entries).  The folder is made canonical (``resolve``): JAX's cache keys include the compile
    options, which name the folder (``jax_persistent_cache_enable_xla_caches``), so ``../x/cache`` and
    ``/abs/x/cache`` would not share entries.  Effective only before this process's first compilation (JAX initializes its cache
    once); the CLI and the workers call it before any.

    Returns
    -------
    Path
        The folder (created).
    """
    path = Path(path).expanduser().resolve()  # canonical: JAX's cache keys include the folder's name
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a file in the way (FileExistsError, NotADirectoryError), no permission
        raise ConfigError(
            f"compile cache {path}: cannot make the folder ({exc.strerror or exc}); give another "
            "folder (--compile-cache DIR, $LPVJAX_CACHE_DIR) or 'none'"
        ) from None
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)  # -1: no size floor
    return path


def resolve_devices(devices: int | None) -> int:
    """The number of JAX devices a run shards over: all local devices by default, else ``devices``.

    Raises
    ------
    ConfigError
        When ``devices`` exceeds ``jax.local_device_count()`` (the host device count is fixed when JAX starts:
        :func:`lpvjax.runtime.configure`).
    """
    have = jax.local_device_count()
    if devices is None:
        return have
    if devices > have:
        raise ConfigError(
            f"devices = {devices} but JAX has {have} local devices; use devices <= {have} (on CPU, "
            f"call lpvjax.runtime.configure(host_devices={devices}) before any JAX computation)"
        )
    return int(devices)
