"""``lpvjax verify``: re-check a saved design with the independent certificates."""

from __future__ import annotations

import argparse

from ..design.certificates import verify_arrays
from ..design.file import load_design


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("design", nargs="?", default=None, help="design folder (or use --design)")
    p.add_argument("--design", dest="design_opt", default=None, help="design folder (default: ./design)")


def run(args) -> int:
    path = args.design_opt or args.design or "design"
    design = load_design(path)
    rep = verify_arrays(design.arrays)
    print(rep.table())
    rep.raise_if_failed()  # CertificateError -> one line, exit 2
    print(f"all {len(rep.checks)} certificates passed for {path}")
    return 0
