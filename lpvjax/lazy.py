"""Lazy package attributes (PEP 562), shared by :mod:`lpvjax.design` and :mod:`lpvjax.evaluate`.

A package lists ``name -> module`` and exports each name on first use, so that importing one light
module of the package (the CLI's defaults and choices) does not import the whole layer (JAX, SciPy,
cvxpy).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any

__all__ = ["lazy_attributes"]


def lazy_attributes(
    package: str, names: dict[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``: ``names[name]`` is the submodule that defines ``name``."""

    def __getattr__(name: str) -> Any:
        if name in names:
            return getattr(importlib.import_module(f".{names[name]}", package), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(names))

    return __getattr__, __dir__
