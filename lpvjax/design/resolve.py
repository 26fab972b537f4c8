"""How every command that takes ``--design`` finds its design, or makes the default one once.

Above both :mod:`lpvjax.design.file` (the file) and :mod:`lpvjax.design.synthesis` (which writes one), so that
neither imports the other back.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from .file import DEFAULT_DESIGN_DIR, Design, DesignConfig, load_design

__all__ = ["resolve_design"]


def resolve_design(path: str | Path | None, fallback_dir: str | Path, log: Callable[[str], None] | None = None,
                   progress: bool = False) -> Design:
    """The design a command uses: found, or made once.

    ``path`` when given (it must hold a design); else ``./design`` if it holds one, else ``fallback_dir`` if
    it holds one; else the default design (:class:`DesignConfig`) is synthesized into ``fallback_dir``, so
    that the next run finds it.

    Parameters
    ----------
    path : path or None
        The ``--design`` option.
    fallback_dir : path
        Where the default design is looked for and, if absent, written.
    log : callable, optional
        Called with a line saying which design is used (and the synthesis' stage lines).
    progress : bool
        Progress bar over the LMI stages when synthesizing.

    Raises
    ------
    DesignFileError
        ``path`` (or a found folder) is missing or damaged.
    """
    from .synthesis import synthesize  # cvxpy: only when a design must be made

    say = log or (lambda s: None)
    if path is not None:
        return load_design(path)
    fallback_dir = Path(fallback_dir)
    for cand in dict.fromkeys((DEFAULT_DESIGN_DIR, fallback_dir)):
        if (cand / "design.npz").exists():
            say(f"design: using {cand}")
            return load_design(cand)
    say(f"design: none given and none in ./{DEFAULT_DESIGN_DIR}; synthesizing the default design into "
        f"{fallback_dir} (once)")
    synthesize(DesignConfig(), log=lambda s: say("  " + s), progress=progress).save(fallback_dir)
    design = load_design(fallback_dir)
    design.origin += " (synthesized by this run)"
    return design
