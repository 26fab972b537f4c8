"""The chunk store of a run: finished chunks as files, guarded by the run's configuration hash (resume).

Each chunk file is what :func:`lpvjax.sim.driver.run_chunk` returns, written atomically; ``config.json`` holds the
configuration hash, so chunks of another configuration are never reused.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..io import atomic_write_json

__all__ = ["open_store", "read_chunk"]


def open_store(chunk_dir: str | Path, conf: dict, chash: str) -> Path:
    """The chunk folder of a run (created); refuses one that holds chunks of another configuration."""
    store = Path(chunk_dir)
    store.mkdir(parents=True, exist_ok=True)
    cfile = store / "config.json"
    if cfile.exists():
        old = json.loads(cfile.read_text()).get("config_hash")
        if old != chash:
            raise ConfigError(
                f"{store} holds chunks of another configuration (hash {old}, now {chash}); "
                "use a fresh --out folder or delete its chunks/"
            )
    else:
        atomic_write_json(cfile, {"config_hash": chash, "config": conf})
    return store


def read_chunk(path: Path, say: Callable[[str], None]) -> dict[str, np.ndarray] | None:
    """A stored chunk, or ``None`` (after saying so) when the file is damaged: it is then recomputed."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        say(f"warning: {path} is damaged ({type(exc).__name__}); recomputing it")
        path.unlink(missing_ok=True)
        return None
