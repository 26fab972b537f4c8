"""``lpvjax tune``: thresholds to a per-flight false-alarm target, validated on fresh seeds."""

from __future__ import annotations

import argparse
import sys

from ..evaluate.thresholds import CORRECTIONS

#: Exit code of ``--strict`` when the held-out verdict is not "pass" (the thresholds are written anyway).
STRICT_EXIT = 2


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--design", required=True, help="design folder (lpvjax design --out DIR)")
    p.add_argument("--n", type=int, required=True, help="fault-free tuning flights")
    p.add_argument("--seed", type=int, default=0, help="seed of the tuning flights (default 0)")
    p.add_argument("--far", type=float, required=True, help="per-flight false-alarm target in (0, 1), e.g. 0.01")
    p.add_argument("--persistence", type=int, default=1, help="consecutive samples above threshold (default 1)")
    p.add_argument("--correction", choices=CORRECTIONS, default="joint",
                   help="correction for the number of residuals (default joint; see docs/sweeps.md)")
    p.add_argument("--confidence", type=float, default=None,
                   help="tune so that FAR <= target holds with this confidence, e.g. 0.95 (default: FAR on "
                        "target on average; needs more flights)")
    p.add_argument("--validate-n", type=int, default=None, help="held-out flights (default: --n; 0 skips)")
    p.add_argument("--validate-seed", type=int, default=None, help="held-out seed (default: --seed + 1)")
    p.add_argument("--horizon", type=float, default=None, help="flight length (s; default scenario's 60)")
    p.add_argument("--eval-start", type=float, default=None, help="start of the evaluation window (s)")
    p.add_argument("--level", type=float, default=0.95,
                   help="confidence level of the validation bounds (one-sided for the verdict; default 0.95)")
    p.add_argument("--strict", action="store_true",
                   help=f"exit {STRICT_EXIT} unless the held-out verdict is 'pass' (the file is written anyway)")
    p.add_argument("--out", required=True, help="thresholds JSON file to write")


_VERDICT_TEXT = {
    "pass": "PASS: FAR <= target with {lvl} confidence",
    "fail": "FAIL: FAR above the target with {lvl} confidence",
    "undersized": "UNDERSIZED: {n} held-out flights cannot confirm the target (need >= {n_min} even with 0 false "
                  "alarms)",
    "inconclusive": "INCONCLUSIVE: the held-out flights neither confirm nor refute FAR <= target",
}


def run(args: argparse.Namespace) -> int:
    from ..design.file import load_design
    from ..evaluate.tune import tune, write_thresholds

    design = load_design(args.design)
    scenario = {k: v for k, v in (("horizon", args.horizon), ("eval_start", args.eval_start)) if v is not None}
    payload = tune(design, args.n, args.seed, args.far, args.persistence, args.correction,
                   validate_n=args.validate_n, validate_seed=args.validate_seed, scenario=scenario,
                   level=args.level, confidence=args.confidence, log=lambda s: print(s, file=sys.stderr))
    thr = ", ".join(f"{t:.4g}" for t in payload["thresholds"])
    print(f"thresholds ({payload['correction']}, persistence {payload['persistence']}, "
          f"{payload['far_guarantee']}): [{thr}]")
    write_thresholds(args.out, payload)
    val = payload.get("validation")
    if val:
        lvl = f"{val['level']:.0%}"
        print(f"held-out: {val['false_alarms']}/{val['n']} flights with a false alarm = {val['far']:.4f} "
              f"[{val['lo']:.4f}, {val['hi']:.4f}] ({lvl} {val['method']}), target {val['target']:g} "
              + ("inside" if val["contains_target"] else "outside")
              + f" the interval; one-sided {lvl} upper bound {val['upper']:.4f}")
        print("verdict: " + _VERDICT_TEXT[val["verdict"]].format(lvl=lvl, n=val["n"], n_min=val["n_min"]))
    print(f"wrote {args.out}" + (f" (validation verdict: {val['verdict']})" if val else ""))
    if args.strict and (not val or val["verdict"] != "pass"):
        why = f"the held-out verdict is {val['verdict']!r}" if val else "--validate-n 0 skipped the validation"
        print(f"lpvjax: error: --strict: {why}, not 'pass'; {args.out} holds the thresholds and the verdict "
              "(more tuning runs, more held-out runs or --confidence)", file=sys.stderr)
        return STRICT_EXIT
    return 0
