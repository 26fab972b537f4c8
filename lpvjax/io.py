"""Atomic file writes, consistent sets of files, and run metadata shared by every command.

A result already on disk is never left half-written: each writer writes a
temporary file ``.<name>.<random>.tmp`` in the same folder, fsyncs it and
renames it into place (``os.replace`` is atomic on POSIX).  A process killed
mid-write leaves such a temporary file behind; the next command that takes the folder's lock
(:func:`folder_lock`, which names each of them) removes it.  Files that only make sense
together (a sweep's tables, figures and report) are written as one set by
:func:`output_set`: into a staging folder first, then renamed into place,
with a ``manifest.json`` naming the hash of every file written last.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import io
import json
import os
import platform
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from .errors import ConfigError

#: Largest spec, scenario or thresholds file read (they are a few kB): ``/dev/zero`` or a wrong large file
#: is refused instead of read until memory runs out.
MAX_CONFIG_BYTES = 16 * 2**20


#: The temporary names of :func:`atomic_path` (``tempfile.mkstemp``'s 8 random characters).
TEMP_NAME = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp$")
_STAGING = ".staging-"
LOCK_NAME = ".lpvjax.lock"


@dataclasses.dataclass
class _Held:
    """A folder lock this process holds: its open lock file, the names it registered, the recovery notes."""

    folder: Path
    file: Any
    depth: int = 1
    registered: list[str] = dataclasses.field(default_factory=list)
    notes: list[str] = dataclasses.field(default_factory=list)


#: The folders this process holds locked (real path -> record): a nested lock of the same folder is free, and
#: the temporary files and staging folders written below one are registered in its lock file.
_HELD: dict[str, _Held] = {}


@contextlib.contextmanager
def folder_lock(folder: str | os.PathLike, option: str = "--out") -> Iterator[None]:
    """Hold ``folder``'s lock while a command works in it: a second command into the same folder is refused
    with the first one's PID (one-line :class:`ConfigError`) instead of touching the first one's files.

    An advisory ``flock`` on ``folder/.lpvjax.lock``: released by the system when the holder exits, however it
    exits, so a killed run never leaves the folder locked.  The lock file names, after the holder's PID, every
    temporary file and staging folder the holder writes below ``folder`` (:func:`atomic_path`,
    :func:`output_set`); the next holder, and only it, completes or removes those it finds (nothing else is
    touched: no folder is scanned).  The holder removes the lock file when it ends with nothing of its own
    left behind (and ``folder`` too, when the lock made it and it stayed empty).  Taking the lock again in the
    process that holds it is free.  (No lock where ``fcntl`` is missing.)
    """
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    folder = Path(folder)
    key = os.path.realpath(folder)
    held = _HELD.get(key)
    if held is not None:  # this process holds it already (the command, then the sweep it runs)
        held.depth += 1
        try:
            yield
        finally:
            held.depth -= 1
        return
    made = not folder.exists()
    f = _take_lock(folder, option, fcntl)
    try:
        f.seek(0)
        notes = _finish_registered(folder, f.read().splitlines()[1:])  # what a killed holder left
        f.seek(0)
        f.truncate()
        f.write(f"{os.getpid()}\n")
        f.flush()
        held = _HELD[key] = _Held(folder, f, notes=notes)
        try:
            yield
        finally:
            del _HELD[key]
            if not any(os.path.lexists(folder / r) for r in held.registered):  # nothing of ours left behind
                (folder / LOCK_NAME).unlink(missing_ok=True)
                if made and not any(folder.iterdir()):  # an error before any work: no trace
                    folder.rmdir()
    finally:
        f.close()  # releases the lock


def _take_lock(folder: Path, option: str, fcntl: Any) -> Any:
    """``folder/.lpvjax.lock``, open and ``flock``-ed; a lock file its holder removed meanwhile is retried."""
    while True:
        folder.mkdir(parents=True, exist_ok=True)
        try:
            f = open(folder / LOCK_NAME, "a+")
        except FileNotFoundError:  # the folder was removed by a holder that made it: make it again
            continue
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.seek(0)
            pid = (f.read().splitlines() or ["?"])[0].strip() or "?"
            f.close()
            raise ConfigError(
                f"{option} {folder} is in use by PID {pid} (another lpvjax command working there); "
                "wait for it to finish, or give another folder"
            ) from None
        try:  # the file locked is still the folder's lock file (not one its last holder removed)
            if os.path.samestat(os.fstat(f.fileno()), os.stat(folder / LOCK_NAME)):
                return f
        except FileNotFoundError:
            pass
        f.close()


def _finish_registered(folder: Path, names: list[str]) -> list[str]:
    """Complete or remove what a previous holder of ``folder``'s lock registered and left behind.

    Only a registered name of the writers' own patterns, inside ``folder``, is touched: a temporary file
    ``.<name>.<random>.tmp`` (removed) or a staging folder ``.staging-*`` directly in ``folder`` (its set
    published when its manifest was written, else removed).

    Returns
    -------
    list of str
        ``"completed <name>"`` / ``"discarded <name>"`` for each staging folder.
    """
    notes: list[str] = []
    for rel in dict.fromkeys(names):
        parts = Path(rel).parts
        if not parts or Path(rel).is_absolute() or ".." in parts:
            continue
        path = folder / rel
        if TEMP_NAME.match(parts[-1]) and path.is_file() and not path.is_symlink():
            path.unlink(missing_ok=True)
        elif len(parts) == 1 and rel.startswith(_STAGING) and path.is_dir() and not path.is_symlink():
            notes.append(_recover_one(path, folder))
    return notes


def take_recovery_notes(folder: str | os.PathLike) -> list[str]:
    """The staging folders the lock this process holds on ``folder`` completed or discarded when it was taken
    (``"completed <name>"``, ``"discarded <name>"``), each said once (none when ``folder`` is not held)."""
    held = _HELD.get(os.path.realpath(folder))
    if held is None:
        return []
    notes, held.notes = held.notes, []
    return notes


def _register(path: Path) -> None:
    """Name ``path`` (a temporary file or a staging folder being written) in the lock file of the held folder
    that contains it, so that the next holder removes it if this process is killed before it is done."""
    if not _HELD:
        return
    real = os.path.realpath(path)
    best = max((k for k in _HELD if real.startswith(k.rstrip(os.sep) + os.sep)), key=len, default=None)
    if best is None:
        return
    held = _HELD[best]
    rel = Path(os.path.relpath(real, best)).as_posix()
    if "\n" in rel:
        return
    held.registered.append(rel)
    held.file.write(rel + "\n")
    held.file.flush()


def read_config_text(
    path: str | os.PathLike, what: str, limit: int = MAX_CONFIG_BYTES, *, stream: BinaryIO | None = None
) -> str:
    """The text of a small configuration file (spec, scenario, thresholds), read at most ``limit`` bytes.

    Newlines are normalized as :meth:`pathlib.Path.read_text` does.  ``FileNotFoundError`` and other
    ``OSError`` pass through (each caller words them).  ``stream`` (standard input): read from it instead,
    ``path`` naming it in the messages.

    Raises
    ------
    ConfigError
        A file larger than ``limit`` (``/dev/zero``, a wrong file) or not UTF-8 text, naming ``what`` and the file.
    """
    if stream is not None:
        data = stream.read(limit + 1)
    else:
        with open(path, "rb") as f:
            data = f.read(limit + 1)
    if len(data) > limit:
        raise ConfigError(
            f"{what} {path}: larger than {limit // 2**20} MiB, which no {what} is (a few kB): "
            "give the right file"
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{what} {path}: not UTF-8 text (byte {exc.start} is {data[exc.start : exc.start + 1]!r}); "
            "save the file as UTF-8"
        ) from None
    return text.replace("\r\n", "\n").replace("\r", "\n")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside ``path`` to write into; renamed onto ``path`` when the block ends without error
    (fsynced first), removed otherwise, so ``path`` is never seen half-written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    # mkstemp creates 0600 files; give results the ordinary permissions (0666 & ~umask)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    tmp_path = Path(tmp)
    _register(tmp_path)
    try:
        yield tmp_path
        with open(tmp_path, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


_atomic_path = atomic_path


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with _atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def _json_default(o: Any):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def to_json(obj: Any) -> str:
    return json.dumps(obj, indent=2, sort_keys=True, default=_json_default, allow_nan=True) + "\n"


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented JSON atomically (NumPy values converted)."""
    atomic_write_text(path, to_json(obj))


def atomic_savez(path: str | os.PathLike, **arrays: np.ndarray) -> None:
    """``np.savez`` to ``path`` atomically."""
    buf = io.BytesIO()
    np.savez(buf, allow_pickle=True, **arrays)  # NumPy's default, named so no array binds to it
    atomic_write_bytes(path, buf.getvalue())


def atomic_write_table(path: str | os.PathLike, df, fmt: str | None = None) -> None:
    """Write a pandas DataFrame as parquet (default, by suffix) or CSV atomically."""
    path = Path(path)
    fmt = fmt or ("csv" if path.suffix == ".csv" else "parquet")
    with _atomic_path(path) as tmp:
        if fmt == "csv":
            df.to_csv(tmp, index=False)
        else:
            df.to_parquet(tmp, index=False)


MANIFEST = "manifest.json"


def _publish(staging: Path, out: Path) -> None:
    """Move every file of a complete staging folder into ``out`` (manifest last), then remove the folder."""
    man = json.loads((staging / MANIFEST).read_text())
    for rel in man["files"]:
        src, dst = staging / rel, out / rel
        if src.exists():  # absent: already moved by an interrupted publish
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dst)
    os.replace(staging / MANIFEST, out / MANIFEST)
    shutil.rmtree(staging, ignore_errors=True)


def _recover_one(st: Path, out: Path) -> str:
    """Finish (manifest written: a complete set) or discard (no manifest) one staging folder of ``out``."""
    if (st / MANIFEST).exists():
        _publish(st, out)
        return f"completed {st.name}"
    shutil.rmtree(st, ignore_errors=True)
    return f"discarded {st.name}"


def recover_output_sets(out: str | os.PathLike) -> list[str]:
    """Finish or discard every staging folder an interrupted :func:`output_set` left in ``out``.

    A staging folder whose manifest was written holds a complete set: its publication is completed.
    Without a manifest the set was incomplete: the folder is removed (the previous set, untouched,
    stays in place).  An explicit repair for a folder no command works in: the commands themselves
    recover only the staging folders their folder's lock names (:func:`folder_lock`).

    Returns
    -------
    list of str
        ``"completed <name>"`` / ``"discarded <name>"`` for each staging folder found.
    """
    out = Path(out)
    if not out.is_dir():
        return []
    return [_recover_one(st, out) for st in sorted(out.glob(f"{_STAGING}*")) if st.is_dir()]


@contextlib.contextmanager
def output_set(out: str | os.PathLike, meta: dict | None = None) -> Iterator[Path]:
    """Write a set of files that must stay consistent with each other.

    Yields a staging folder ``out/.staging-<id>/``; the caller writes every file of the set there (in
    subfolders as needed).  When the block ends without an error, ``manifest.json`` (the SHA-256 of
    every file, and ``meta``) is written into the staging folder, each file is renamed into ``out``
    with ``os.replace`` and the manifest is renamed last.  An error or an interruption before the
    manifest leaves the previous set in ``out`` untouched (the staging folder is removed); one during
    the renames is completed by the next holder of ``out``'s lock.  ``out/manifest.json`` therefore always
    describes a complete set (:func:`check_manifest`).  ``out`` is locked meanwhile (:func:`folder_lock`).
    """
    out = Path(out)
    with folder_lock(out):
        yield from _output_set(out, meta)


def _output_set(out: Path, meta: dict | None) -> Iterator[Path]:
    old = _manifest_files(out)
    staging = Path(tempfile.mkdtemp(prefix=_STAGING, dir=out))
    _register(staging)
    try:
        yield staging
        files = sorted(p.relative_to(staging).as_posix() for p in staging.rglob("*") if p.is_file())
        man = {"files": {f: file_sha256(staging / f) for f in files}, **(meta or {})}
        atomic_write_json(staging / MANIFEST, man)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    _publish(staging, out)
    for rel in sorted(
        set(old) - set(man["files"])
    ):  # the previous set's files this set has not (old figures)
        (out / rel).unlink(missing_ok=True)


def _manifest_files(out: Path) -> list[str]:
    """The files of the set ``out/manifest.json`` describes (none when it is absent or unreadable)."""
    try:
        files = json.loads((out / MANIFEST).read_text()).get("files", {})
    except (OSError, ValueError, AttributeError):
        return []
    return [
        f for f in files if isinstance(f, str) and ".." not in Path(f).parts and not Path(f).is_absolute()
    ]


def check_manifest(out: str | os.PathLike) -> list[str]:
    """Files of ``out/manifest.json`` that are missing or differ from their recorded hash (empty: consistent)."""
    out = Path(out)
    man = json.loads((out / MANIFEST).read_text())
    return [f for f, h in man["files"].items() if not (out / f).is_file() or file_sha256(out / f) != h]


def file_sha256(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def config_hash(obj: Any) -> str:
    """Stable short hash of a JSON-able configuration."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=_json_default).encode()).hexdigest()[:16]


def versions() -> dict[str, str]:
    """Versions of the package and of the libraries that shape its numbers."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for name in ("lpvjax", "jax", "jaxlib", "numpy", "scipy", "cvxpy", "clarabel", "scs", "pandas"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            pass
    return out


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """SHA-256 of this lpvjax package's Python sources (each file's path and bytes, in path order).

    An output that records it is known to be of this code: the package version alone does not change with
    every edit of a checkout.
    """
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        h.update(f.relative_to(root).as_posix().encode() + b"\0")
        h.update(f.read_bytes())
    return h.hexdigest()


# ------------------------------------------------------------------ files that say what they are
#: The key of a checked file's record: in a parquet file's schema metadata, in a JSON file's object.
INTEGRITY = "lpvjax_integrity"
#: :func:`read_checked_table`'s reason for a file without a readable record.
NO_RECORD = "damaged (no readable record of what it is)"


def table_checksum(df) -> str:
    """SHA-256 of a DataFrame's content: its column names and dtypes, and every value (bytes of numeric
    columns, ``repr`` of the others), so that any changed value, row or column changes it."""
    h = hashlib.sha256()
    h.update(json.dumps([[str(c), str(t)] for c, t in df.dtypes.items()]).encode())
    h.update(str(len(df)).encode())
    for c in df.columns:
        v = df[c].to_numpy()
        if v.dtype.kind in "biufcmM":
            h.update(np.ascontiguousarray(v).tobytes())
        else:
            h.update("\x1f".join(map(repr, v.tolist())).encode())
    return h.hexdigest()


def json_checksum(obj: dict) -> str:
    """SHA-256 of a JSON object's canonical text (sorted keys), its integrity record left out."""
    body = {k: v for k, v in obj.items() if k != INTEGRITY}
    return hashlib.sha256(to_json(json.loads(to_json(body))).encode()).hexdigest()


def atomic_write_checked_table(path: str | os.PathLike, df, record: dict) -> None:
    """Write ``df`` as parquet atomically, with ``record`` (what the table is: its key, ``n``, seed, dtype,
    design hash) and the table's checksum in the file's metadata (:func:`read_checked_table`).  The table
    itself is stored as :func:`atomic_write_table` stores it."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[INTEGRITY.encode()] = json.dumps({**record, "sha256": table_checksum(df)}, sort_keys=True).encode()
    with _atomic_path(path) as tmp:
        pq.write_table(table.replace_schema_metadata(meta), tmp)


def read_checked_table(path: str | os.PathLike, record: dict):
    """A table written by :func:`atomic_write_checked_table`: ``(table, None)`` when the file reads, is of
    ``record`` and its content matches its checksum, else ``(None, reason)`` (one phrase)."""
    import pandas as pd
    import pyarrow.parquet as pq

    try:
        meta = pq.read_schema(path).metadata or {}
        df = pd.read_parquet(path)
    except Exception as exc:  # noqa: BLE001 -- pyarrow raises ArrowInvalid, OSError, ValueError, ... on damage
        return None, f"damaged ({type(exc).__name__}: {' '.join(str(exc).split())[:80]})"
    raw = meta.get(INTEGRITY.encode())
    try:
        got = json.loads(raw) if raw is not None else None
    except ValueError:
        got = None
    if not isinstance(got, dict):
        return None, NO_RECORD
    problem = _record_problem(got, record)
    if problem:
        return None, problem
    if got.get("sha256") != table_checksum(df):
        return None, "damaged (its content does not match its checksum)"
    return df, None


def with_integrity(obj: dict, record: dict) -> dict:
    """``obj`` with its integrity record: ``record`` (what it is) and the checksum of its content."""
    body = {k: v for k, v in obj.items() if k != INTEGRITY}
    return {**body, INTEGRITY: {**record, "sha256": json_checksum(body)}}


def json_integrity_problem(path: str | os.PathLike, record: dict) -> str | None:
    """Why the JSON file ``path`` (written with :func:`with_integrity`) is not a sound copy of ``record``'s
    object (one phrase), or ``None``."""
    try:
        obj = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        return f"damaged ({type(exc).__name__}: {' '.join(str(exc).split())[:80]})"
    got = obj.get(INTEGRITY) if isinstance(obj, dict) else None
    if not isinstance(got, dict):
        return "damaged (no readable record of what it is)"
    problem = _record_problem(got, record)
    if problem:
        return problem
    if got.get("sha256") != json_checksum(obj):
        return "damaged (its content does not match its checksum)"
    return None


def _record_problem(got: dict, want: dict) -> str | None:
    """The first field of ``want`` that ``got`` records otherwise, as a phrase (``None``: all agree)."""
    for k, v in want.items():
        if got.get(k) != json.loads(to_json(v)):
            return f"of another {k} ({got.get(k)!r}, this run's {v!r})"
    return None
