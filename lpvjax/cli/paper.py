"""``lpvjax paper --out DIR``: the paper's Figures 4-8 (fig4.png ... fig8.png), the signature example and
``run.json`` (seed, horizon, thresholds, design path and hash, versions)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import add_quiet, check_output, nonneg_count_int, positive_float, positive_int, seed_int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument(
        "--design",
        default=None,
        help="design folder (default: ./design, else OUT/design, synthesized there once if absent)",
    )
    p.add_argument(
        "--thresholds",
        default=None,
        help="thresholds JSON for the normalization (default: tune them on --tune-n flights)",
    )
    p.add_argument("--seed", type=seed_int, default=0, help="seed of the two flights (default: %(default)s)")
    p.add_argument(
        "--horizon",
        type=positive_float,
        default=60.0,
        help="flight length in seconds; must exceed 45, the y-bias onset (default: %(default)s)",
    )
    p.add_argument(
        "--tune-n",
        type=positive_int,
        default=400,
        help="fault-free flights that tune the normalization thresholds, at least 100 (default: %(default)s)",
    )
    p.add_argument(
        "--signature-n",
        type=nonneg_count_int,
        default=200,
        help="flights over which the signature example's isolation outcomes are counted, with intervals "
        "(0: the figures' one flight only; default: %(default)s)",
    )
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    out = check_output(args.out, "dir")  # first: a wrong --out fails before any work
    from ..design.resolve import resolve_design
    from ..evaluate.decisions.tune import load_thresholds
    from ..evaluate.report.paper import check_horizon, reproduce

    check_horizon(args.horizon)
    from ..design.file import DesignConfig

    # the paper's figures are of the paper's residuals: a found design with the IMU-driven ones is passed over
    design = resolve_design(args.design, out / "design", config=DesignConfig())
    payload = load_thresholds(args.thresholds, design) if args.thresholds else None
    thr = payload["thresholds"] if payload else None
    noise = (payload.get("onset_noise") or {}) if payload else {}
    sig = reproduce(
        design,
        out,
        thr,
        args.seed,
        horizon=args.horizon,
        tune_n=args.tune_n,
        design_path=str(Path(design.path).resolve()) if design.path else None,
        thresholds_file=args.thresholds,
        onset_noise=(noise["mean"], noise["std"]) if noise.get("mean") and noise.get("std") else None,
        signature_n=args.signature_n,
    )
    print(f"signature {sig['signature']} -> {sig['isolated']} (paper 1101 -> z); figures in {out}")
    for r in sig.get("outcomes", []):
        if r["paper"]:  # the paper's answer, as often as the flights give it
            print(
                f"  {r['fault']}, {r['rule']}: isolated as the paper's {r['outcome']} in {r['count']}/{r['n']} "
                f"flights ({100 * r['share']:.1f} % [{100 * r['lo']:.1f}, {100 * r['hi']:.1f}]); {out}/signature.md"
            )
    return 0
