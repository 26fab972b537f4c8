"""``lpvjax verify``: re-check a saved design with the independent certificates."""

from __future__ import annotations

import argparse

from .common import add_quiet


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("design", nargs="?", default=None, help="design folder (default: ./design)")
    p.add_argument(
        "--design",
        dest="design_opt",
        default=None,
        help="design folder, as the positional (default: ./design)",
    )
    add_quiet(p)


def run(args) -> int:
    from ..design.certificates import verify_design
    from ..design.file import load_design

    path = args.design_opt or args.design or "design"
    design = load_design(path)  # damaged files and missing arrays: DesignFileError naming them, exit 2
    rep = verify_design(design)
    print(rep.table())
    rep.raise_if_failed()  # CertificateError -> one line, exit 2
    na = rep.not_applicable
    if na:
        print(
            f"{len(rep.checks) - len(na)} checks passed, {len(na)} not applicable (imported parts: "
            f"{', '.join(na)}) for {path}"
        )
    else:
        print(f"all {len(rep.checks)} certificates passed for {path}")
    return 0
