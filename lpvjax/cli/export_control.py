"""``lpvjax export-control --design DIR --out FILE.npz``: a design as named python-control systems."""

from __future__ import annotations

import argparse

from .common import add_quiet, check_output


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--design", default=None, help="design folder (default: ./design)")
    p.add_argument(
        "--out",
        default="systems.npz",
        help="output file (.npz of matrices and signal names; read it with "
        "lpvjax.design.control_export.load_systems or the snippet in docs/interop.md) "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--no-bank",
        action="store_true",
        help="leave out the bank members (and their states in the closed loops) (default: include them)",
    )
    p.add_argument("--force", action="store_true", help="overwrite --out (default: refuse)")
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    from ..design.control_names import require_control
    from ..design.file import load_design
    from ..errors import ConfigError

    if not str(args.out).endswith(".npz"):
        raise ConfigError(f"--out {args.out}: must end in .npz (python-control systems cannot be pickled)")
    out = check_output(args.out, "file", force=args.force)
    require_control()
    design = load_design(args.design or "design")
    from ..design.control_export import save_systems, to_control

    systems = to_control(design, bank=not args.no_bank)
    save_systems(systems, out)
    print(f"wrote {len(systems)} systems to {out}: {', '.join(systems)}")
    return 0
