"""``lpvjax import-control USER.py --base DIR --out DIR``: a design from python-control systems (docs/interop.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import ConfigError
from .common import add_quiet, check_output


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "user_file",
        metavar="USER.py",
        help="Python file defining systems(base) -> {'observer': ..., 'bank': ..., 'controller': ...} "
        "(or those names at module level); contract in docs/interop.md",
    )
    p.add_argument(
        "--base",
        default=None,
        help="design that supplies everything not imported (default: ./design, else OUT/base, "
        "synthesized there once)",
    )
    p.add_argument("--out", required=True, help="output design folder (design.npz, design.json)")
    p.add_argument(
        "--pole-disk",
        default=None,
        metavar="CENTRE,RADIUS",
        help="a pole region (1/s) the imported observers must meet, checked like the LMI designs' disk "
        "(default: none; their disk check is then recorded as not applicable)",
    )
    p.add_argument("--force", action="store_true", help="replace a design already in --out (default: refuse)")
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    from ..design.file import parse_floats
    from ..design.resolve import resolve_design

    out = check_output(args.out, "dir")
    if (out / "design.npz").exists() and not args.force:
        raise ConfigError(
            f"--out {out}: already holds a design; pass --force to replace it, or give another folder"
        )
    disk = parse_floats(args.pole_disk, "--pole-disk") if args.pole_disk else None
    if disk is not None and len(disk) != 2:
        raise ConfigError(f"--pole-disk: expected CENTRE,RADIUS, got {args.pole_disk!r}")
    from ..design.control_names import require_control

    require_control()  # before any synthesis: one line saying how to install it
    base = resolve_design(args.base, Path(out) / "base")
    from ..design.control_import import import_file

    design = import_file(args.user_file, base, pole_disk=disk)
    design.save(out)
    m = design.meta
    ok = sum(c["ok"] is True for c in m["certificates"])
    na = sum(c["ok"] is None for c in m["certificates"])
    prov = m["provenance"]
    print(
        f"imported {', '.join(prov['imported'])} from {args.user_file}; from the base: "
        f"{', '.join(prov['from_base']) or 'nothing'}"
    )
    print(f"checks: {ok} passed, {na} not applicable to imported parts (LMI certificates); none failed")
    iso = m["isolability"]
    if iso["undetectable"] or iso["not_isolable"]:
        print(
            f"warning: sensor faults undetectable {iso['undetectable']}, detectable but not isolable "
            f"{iso['not_isolable']} (incidence matrix in design.json)"
        )
    print(f"wrote {out / 'design.npz'} and {out / 'design.json'}")
    return 0
