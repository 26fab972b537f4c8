"""``lpvjax paper --out DIR``: the paper's Figures 4-8 (fig4.png ... fig8.png), the signature example and
``run.json`` (seed, horizon, thresholds, design path and hash, versions)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--design", default="design", help="design folder (default ./design)")
    p.add_argument("--thresholds", default=None, help="thresholds JSON for the normalization (default: tune)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--horizon", type=float, default=60.0,
                   help="flight length in s (default 60; must exceed 45, the y-bias onset)")
    p.add_argument("--tune-n", type=int, default=400,
                   help="fault-free flights that tune the normalization thresholds (default 400, >= 100)")


def run(args: argparse.Namespace) -> int:
    from ..design.file import load_design
    from ..evaluate.paper import reproduce
    from ..evaluate.tune import load_thresholds

    design = load_design(args.design)
    thr = load_thresholds(args.thresholds, design)["thresholds"] if args.thresholds else None
    sig = reproduce(design, args.out, thr, args.seed, log=lambda s: print(s, file=sys.stderr),
                    horizon=args.horizon, tune_n=args.tune_n, design_path=str(Path(args.design).resolve()),
                    thresholds_file=args.thresholds)
    print(f"signature {sig['signature']} -> {sig['isolated']} (paper 1101 -> z); figures in {args.out}")
    return 0
