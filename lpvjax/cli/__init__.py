"""Command-line layer: ``lpvjax <command>``; one module per command (``add_arguments``, ``run``)."""

from .main import build_parser, main

__all__ = ["main", "build_parser"]
