"""``lpvjax tune``: thresholds to a per-flight false-alarm target, validated on fresh seeds."""

from __future__ import annotations

import argparse
import sys

from ..evaluate.thresholds import CORRECTIONS


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--design", required=True, help="design folder (lpvjax design --out DIR)")
    p.add_argument("--n", type=int, required=True, help="fault-free tuning flights")
    p.add_argument("--seed", type=int, default=0, help="seed of the tuning flights (default 0)")
    p.add_argument("--far", type=float, required=True, help="per-flight false-alarm target in (0, 1), e.g. 0.01")
    p.add_argument("--persistence", type=int, default=1, help="consecutive samples above threshold (default 1)")
    p.add_argument("--correction", choices=CORRECTIONS, default="joint",
                   help="correction for the number of residuals (default joint; see docs/sweeps.md)")
    p.add_argument("--validate-n", type=int, default=None, help="held-out flights (default: --n; 0 skips)")
    p.add_argument("--validate-seed", type=int, default=None, help="held-out seed (default: --seed + 1)")
    p.add_argument("--horizon", type=float, default=None, help="flight length (s; default scenario's 60)")
    p.add_argument("--eval-start", type=float, default=None, help="start of the evaluation window (s)")
    p.add_argument("--level", type=float, default=0.95, help="confidence level of the validation interval")
    p.add_argument("--out", required=True, help="thresholds JSON file to write")


def run(args: argparse.Namespace) -> int:
    from ..design.file import load_design
    from ..evaluate.tune import tune, write_thresholds

    design = load_design(args.design)
    scenario = {k: v for k, v in (("horizon", args.horizon), ("eval_start", args.eval_start)) if v is not None}
    payload = tune(design, args.n, args.seed, args.far, args.persistence, args.correction,
                   validate_n=args.validate_n, validate_seed=args.validate_seed, scenario=scenario,
                   level=args.level, log=lambda s: print(s, file=sys.stderr))
    thr = ", ".join(f"{t:.4g}" for t in payload["thresholds"])
    print(f"thresholds ({payload['correction']}, persistence {payload['persistence']}): [{thr}]")
    val = payload.get("validation")
    if val:
        print(f"held-out: {val['false_alarms']}/{val['n']} flights with a false alarm = {val['far']:.4f} "
              f"[{val['lo']:.4f}, {val['hi']:.4f}] ({val['level']:.0%} {val['method']}), target {val['target']:g}: "
              + ("inside" if val["contains_target"] else "OUTSIDE"))
        if not val["contains_target"]:
            print(f"lpvjax: validation failed: the held-out interval does not contain the target; {args.out} "
                  "not written (more tuning runs or another correction)", file=sys.stderr)
            return 1
    write_thresholds(args.out, payload)
    print(f"wrote {args.out}")
    return 0
