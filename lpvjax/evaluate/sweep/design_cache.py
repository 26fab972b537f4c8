"""The design cache of a sweep: each named design synthesized once, keyed by the hash of its full config.

``CACHE/<key>/`` holds ``design.npz`` and ``design.json`` (the design file, :mod:`lpvjax.design.file`) or, for a
design whose LMIs are infeasible or whose certificates fail, ``failure.json`` (the one-line reason, the error's
type, the config and the package versions), so that a resumed sweep neither synthesizes a feasible design again
nor retries an infeasible one.  Every entry is written into ``CACHE/.partial-<key>-<random>/`` first and renamed
into place as a whole (``os.rename`` of a folder is atomic on POSIX): a killed synthesis leaves no entry, only a
partial folder, removed by a later run once it is an hour old (a sweep beside it may still be writing it).  An
entry that cannot be read, or whose recorded config differs from its key's, is said and made again.

:func:`resolve_named` returns the feasible designs and one record per name (config, key, path, design hash,
status, reason): the sweep's ``manifest.json`` and report show them.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ...design.file import Design, DesignConfig, load_design
from ...errors import CertificateError, ConfigError, DesignFileError, SynthesisError
from ...io import atomic_write_json, versions
from ...progress import ambient, reporting
from .designs import NamedDesign, canonical_config, design_key

__all__ = ["resolve_named", "cache_entry", "FAILURE", "PARTIAL_MAX_AGE_S"]

#: The file of a cached failure (infeasible LMIs or failed certificates).
FAILURE = "failure.json"
#: Partial entries older than this (s) are left over by a killed run and removed.
PARTIAL_MAX_AGE_S = 3600.0
_PARTIAL = ".partial-"


def cache_entry(cache: str | Path, config: DesignConfig) -> Path:
    """The cache folder of a config: ``cache/<design_key(config)>``."""
    return Path(cache) / design_key(config)


def _clean_partials(cache: Path, now: float | None = None) -> list[Path]:
    """Remove partial entries (``.partial-*``) older than :data:`PARTIAL_MAX_AGE_S`."""
    now = time.time() if now is None else now
    gone = []
    if cache.is_dir():
        for p in cache.glob(f"{_PARTIAL}*"):
            try:
                old = now - p.stat().st_mtime > PARTIAL_MAX_AGE_S
            except OSError:
                continue
            if p.is_dir() and old:
                shutil.rmtree(p, ignore_errors=True)
                gone.append(p)
    return gone


def _publish(partial: Path, entry: Path) -> None:
    """Rename a complete partial folder onto its entry; a concurrent run that got there first wins."""
    try:
        os.rename(partial, entry)
    except OSError:
        if not entry.is_dir():
            raise
        shutil.rmtree(partial, ignore_errors=True)


def _reason(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _read_entry(entry: Path, config: DesignConfig) -> Design | dict | None:
    """A cached design, a cached failure (its JSON), or ``None`` (absent, or unusable: said and removed)."""
    if not entry.is_dir():
        return None
    want = canonical_config(config)
    try:
        if (entry / FAILURE).exists():
            fail = json.loads((entry / FAILURE).read_text())
            if fail.get("config") == want:
                return fail
            bad = "its recorded config differs from its key's"
        else:
            design = load_design(entry)
            if canonical_config(DesignConfig.from_dict(design.meta["config"])) == want:
                return design
            bad = "its design was made from another config"
    except (OSError, ValueError, KeyError, TypeError, DesignFileError, ConfigError) as exc:
        bad = f"it cannot be read ({_reason(exc)[:120]})"
    ambient().say(f"warning: design cache entry {entry} is unusable: {bad}; making it again")
    shutil.rmtree(entry, ignore_errors=True)
    return None


def _make(
    nd: NamedDesign,
    config: DesignConfig,
    entry: Path,
    synth: Callable,
) -> Design | dict:
    """Synthesize into a partial folder and publish it: the design, or the failure's record (the synthesis'
    lines indented)."""
    rep = ambient()
    entry.parent.mkdir(parents=True, exist_ok=True)
    partial = Path(tempfile.mkdtemp(prefix=f"{_PARTIAL}{entry.name}-", dir=entry.parent))
    try:
        rep.say(f"design {nd.name}: synthesizing (config key {entry.name}) into {entry}")
        try:
            with reporting(rep.prefixed("  ")):
                design = synth(config)
        except (SynthesisError, CertificateError) as exc:
            fail = {
                "name": nd.name,
                "error": type(exc).__name__,
                "reason": _reason(exc),
                "config": canonical_config(config),
                "key": entry.name,
                "versions": versions(),
                "when": time.strftime("%Y-%m-%d %H:%M:%S"),
            }
            atomic_write_json(partial / FAILURE, fail)
            _publish(partial, entry)
            return fail
        except ConfigError as exc:  # e.g. sensors that leave the model unobservable: the spec is wrong
            raise ConfigError(f"[designs.{nd.name}]: {_reason(exc)}") from None
        design.save(partial)
        _publish(partial, entry)
    finally:
        if partial.exists():
            shutil.rmtree(partial, ignore_errors=True)
    return load_design(entry)


def resolve_named(
    entries: Sequence[NamedDesign],
    cache: str | Path,
    synth: Callable | None = None,
) -> tuple[dict[str, Design], dict[str, dict]]:
    """The designs of ``[designs]``: loaded from the cache, or synthesized into it once.

    Says what is loaded or made (and the synthesis' stage lines, with its progress bar) to the enclosing
    :func:`lpvjax.progress.reporting` block.

    Parameters
    ----------
    entries : sequence of NamedDesign
        In the spec's order.
    cache : path
        The cache folder (the sweep's ``OUT/designs`` unless ``--design-cache`` / ``[sweep] design_cache``).
    synth : callable, optional
        Replaces :func:`lpvjax.design.synthesis.synthesize` (tests).

    Returns
    -------
    designs : dict
        Name -> Design, the feasible designs in the spec's order.
    records : dict
        Name -> ``{name, description, source ("config" | "folder"), overrides, config, key, path, design_hash,
        status ("ok" | "infeasible"), error, reason, synthesized}`` for every name, infeasible ones included.

    Raises
    ------
    ConfigError
        A synthesis rejected a config (e.g. unobservable sensors), naming the design.
    DesignFileError
        A ``path`` design folder is missing or damaged.
    """
    say = ambient().say
    if synth is None:
        from ...design.synthesis import synthesize as synth  # cvxpy: only when a design must be made
    cache = Path(cache)
    _clean_partials(cache)
    designs: dict[str, Design] = {}
    records: dict[str, dict] = {}
    for nd in entries:
        rec: dict[str, Any] = {
            "name": nd.name,
            "description": nd.description,
            "overrides": dict(nd.overrides),
            "synthesized": False,
            "status": "ok",
            "error": "",
            "reason": "",
        }
        if nd.path is not None:
            d = load_design(nd.path)
            rec.update(
                source="folder",
                config=d.meta.get("config"),
                key=None,
                path=str(Path(nd.path).resolve()),
                design_hash=d.hash,
            )
            designs[nd.name] = d
            records[nd.name] = rec
            say(f"design {nd.name}: {nd.path}")
            continue
        cfg = nd.config()
        entry = cache_entry(cache, cfg)
        rec.update(source="config", config=canonical_config(cfg), key=entry.name, path=str(entry.resolve()))
        got = _read_entry(entry, cfg)
        if got is None:
            got = _make(nd, cfg, entry, synth)
            rec["synthesized"] = True
        else:
            say(f"design {nd.name}: cached in {entry}")
        if isinstance(got, dict):
            rec.update(
                status="infeasible",
                error=got.get("error", ""),
                reason=got.get("reason", ""),
                design_hash=None,
            )
            say(
                f"design {nd.name}: infeasible"
                + ("" if rec["synthesized"] else f" (cached in {entry}; delete it to try again)")
            )
        else:
            got.origin = str(entry.resolve()) + (
                " (synthesized by this run)" if rec["synthesized"] else " (cached)"
            )
            rec["design_hash"] = got.hash
            designs[nd.name] = got
        records[nd.name] = rec
    return designs, records
