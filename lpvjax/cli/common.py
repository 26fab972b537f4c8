"""What every command shares: checking its output location up front, option types, ``--quiet``.

Kept light (standard library and :mod:`lpvjax.errors` only) so that ``--help`` and argument errors never
wait for NumPy, JAX or cvxpy.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from ..choices import Dtype, Layout, values
from ..errors import ConfigError
from ..limits import MAX_REALIZATIONS, MAX_SEED, N_REASON, SEED_REASON

if TYPE_CHECKING:
    from ..progress import Reporter

__all__ = [
    "check_output",
    "check_writable",
    "release_outputs",
    "add_quiet",
    "add_compute_options",
    "say_for",
    "reporter_for",
    "positive_int",
    "nonneg_int",
    "positive_float",
    "nonneg_float",
    "fraction",
    "count_int",
    "nonneg_count_int",
    "seed_int",
]


def _nearest_existing(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_output(
    path: str | os.PathLike,
    kind: str = "dir",
    force: bool = False,
    option: str = "--out",
    subdirs: tuple[str, ...] = (),
) -> Path:
    """Check, before any computation, that a command can write its output; a folder is locked for the command.

    Nothing in the location is changed.  An output folder is then locked (:func:`lpvjax.io.folder_lock`) until
    the command ends (:func:`release_outputs`): a second command into a folder in use is refused in one line,
    and only the lock's holder completes or removes what an interrupted command there left behind.

    Parameters
    ----------
    path : path
        The output folder (``kind="dir"``) or file (``kind="file"``).
    kind : {"dir", "file"}
    force : bool
        For a file: overwrite an existing one (``--force``).  Folders are resumed, never refused for
        existing.
    option : str
        The option named in the messages.
    subdirs : tuple of str
        Sub-folders of the output folder the command writes into (``points``, ``chunks``): each existing one
        must be a folder that can be written.

    Returns
    -------
    Path

    Raises
    ------
    ConfigError
        An empty name, a name component longer than the file system allows, a symbolic link that leads
        nowhere (missing target, loop), the file-system root as a folder, an existing file where a folder is
        wanted (or the reverse), an existing output file without ``force``, a location (or one of
        ``subdirs``) where nothing can be written (read-only, no permission), or a folder another command
        works in; nothing is created.
    """
    path = check_writable(path, kind, force, option, subdirs)
    if kind == "dir":
        from ..io import folder_lock  # NumPy: only once the command runs

        _COMMAND_LOCKS.enter_context(folder_lock(path, option))
    return path


#: The output folders the running command holds locked (:func:`check_output`), released when it ends.
_COMMAND_LOCKS = contextlib.ExitStack()


def release_outputs() -> None:
    """Release the locks of the output folders the command took (:func:`check_output`), when it ends."""
    _COMMAND_LOCKS.close()


def check_writable(
    path: str | os.PathLike,
    kind: str = "dir",
    force: bool = False,
    option: str = "--out",
    subdirs: tuple[str, ...] = (),
) -> Path:
    """The checks of :func:`check_output` without locking the location: for folders other commands share,
    such as a compile or design cache."""
    if kind not in ("dir", "file"):
        raise ValueError(f"kind must be 'dir' or 'file', got {kind!r}")
    if os.fspath(path) == "":
        raise ConfigError(f"{option} '': give a {'folder' if kind == 'dir' else 'file'} name")
    path = Path(path)
    shown = _shown(path)
    for part in path.parts:
        size = len(os.fsencode(part))
        if size > _NAME_MAX:
            raise ConfigError(
                f"{option} {shown}: the name {_shown(Path(part), 24)} is {size} bytes, longer than the "
                f"{_NAME_MAX} a file system allows; give a shorter one"
            )
    try:
        _check_location(path, kind, force, option, subdirs)
    except OSError as exc:  # a path component the system refuses (too long a path, no permission to look)
        raise ConfigError(f"{option} {shown}: {exc.strerror or exc}; choose another location") from None
    return path


#: The longest name of one path component (POSIX NAME_MAX of the usual file systems).
_NAME_MAX = 255


def _shown(path: Path, limit: int = 120) -> str:
    """A path for a one-line message: its start and end when it is long."""
    s = str(path)
    return s if len(s) <= limit else f"{s[: limit // 2]}...{s[-limit // 2 :]}"


def _check_location(path: Path, kind: str, force: bool, option: str, subdirs: tuple[str, ...]) -> None:
    """The checks of :func:`check_writable` once the name itself is valid."""
    for p in (path, *path.parents):
        if p.is_symlink() and not p.exists():  # exists() follows it: a missing target, or a loop
            raise ConfigError(
                f"{option} {_shown(path)}: {p} is a symbolic link to {os.readlink(p)}, which leads nowhere (a "
                "missing target or a loop of links); remove the link or give another location"
            )
    if kind == "dir" and path.resolve() == Path(path.resolve().anchor):
        raise ConfigError(
            f"{option} {path}: is the root of the file system; give a folder of its own for the outputs"
        )
    if kind == "dir" and path.exists() and not path.is_dir():
        raise ConfigError(
            f"{option} {path}: is an existing file, not a folder; give a folder (new or existing)"
        )
    if kind == "file":
        if path.is_dir():
            raise ConfigError(f"{option} {path}: is a folder; give a file name")
        if path.exists() and not force:
            raise ConfigError(
                f"{option} {path}: the file exists; pass --force to overwrite it, or give another name"
            )
    base = (
        path if kind == "dir" and path.is_dir() else _nearest_existing(path if kind == "dir" else path.parent)
    )
    if not base.is_dir():
        raise ConfigError(f"{option} {path}: {base} is a file, so no folder can be made below it")
    _probe(base, option, path)
    for sub in subdirs if kind == "dir" else ():  # the sub-folders the command writes, where they exist
        d = path / sub
        if d.exists() and not d.is_dir():
            raise ConfigError(
                f"{option} {path}: {d} is a file, where the command writes its folder {sub}/; move it away"
            )
        if d.is_dir():
            _probe(d, option, path)


def _probe(folder: Path, option: str, path: Path) -> None:
    """A file can be made in ``folder``: the honest test (os.access says yes to root on a read-only mount)
    writes a file and removes it."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".lpvjax-probe.", suffix=".tmp", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(
            f"{option} {path}: cannot write in {folder} ({exc.strerror or exc}); choose another location"
        ) from None


def add_quiet(p: argparse.ArgumentParser) -> None:
    """``-q/--quiet`` (alias ``--no-progress``): no progress bars and no informational lines on stderr."""
    p.add_argument(
        "-q",
        "--quiet",
        "--no-progress",
        dest="quiet",
        action="store_true",
        help="no progress bars and no informational lines on stderr; results and warnings still print "
        "(default: show them)",
    )


def add_compute_options(p: argparse.ArgumentParser, show_layout: bool = True) -> None:
    """``--dtype``, ``--layout`` (hidden unless ``show_layout``) and ``--devices``: how the JAX batch runs."""
    p.add_argument(
        "--dtype",
        choices=values(Dtype),
        default=Dtype.FLOAT64,
        help="floating-point precision (default: %(default)s)",
    )
    p.add_argument(
        "--layout",
        choices=values(Layout),
        default=Layout.FUSED,
        help="observer update as one fused product or one per observer (default: %(default)s)"
        if show_layout
        else argparse.SUPPRESS,
    )
    p.add_argument(
        "--devices",
        type=positive_int,
        default=None,
        help="shard each chunk over this many JAX devices (default: all; on CPU one host device per "
        "core, more than the cores are exposed if asked)",
    )


def say_for(args: argparse.Namespace) -> Callable[[str], None]:
    """The informational-line printer of a command: stderr, silent with ``--quiet``."""
    if getattr(args, "quiet", False):
        return lambda s: None
    return lambda s: print(s, file=sys.stderr, flush=True)


def reporter_for(args: argparse.Namespace) -> Reporter:
    """The :class:`lpvjax.progress.Reporter` of a command (:func:`lpvjax.cli.main.main` runs the command in its
    :func:`lpvjax.progress.reporting` block): informational lines on stderr (:func:`say_for`) and progress bars,
    neither with ``--quiet``."""
    from ..progress import Reporter  # tqdm: once the arguments are parsed

    quiet = bool(getattr(args, "quiet", False))
    return Reporter(log=None if quiet else say_for(args), progress=not quiet)


def _typed(convert, test, what: str):
    def parse(text: str):
        try:
            v = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        if not test(v):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return v

    parse.__name__ = what  # argparse names the type in some messages
    return parse


positive_int = _typed(int, lambda v: v >= 1, "an integer >= 1")
nonneg_int = _typed(int, lambda v: v >= 0, "an integer >= 0")
positive_float = _typed(float, lambda v: math.isfinite(v) and v > 0, "a finite number > 0")
nonneg_float = _typed(float, lambda v: math.isfinite(v) and v >= 0, "a finite number >= 0")
fraction = _typed(float, lambda v: 0 < v < 1, "a number in (0, 1)")
#: Realization counts (``--n``): at most 2**32 (:data:`lpvjax.limits.MAX_REALIZATIONS`).
count_int = _typed(int, lambda v: 1 <= v <= MAX_REALIZATIONS, f"an integer in 1 .. 2**32 ({N_REASON})")
nonneg_count_int = _typed(int, lambda v: 0 <= v <= MAX_REALIZATIONS, f"an integer in 0 .. 2**32 ({N_REASON})")
#: Seeds (``--seed``): 0 .. 2**62 - 1 (:data:`lpvjax.limits.MAX_SEED`).
seed_int = _typed(int, lambda v: 0 <= v <= MAX_SEED, f"an integer in 0 .. 2**62 - 1 ({SEED_REASON})")
