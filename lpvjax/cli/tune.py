"""``lpvjax tune``: thresholds to a per-flight false-alarm target, validated on fresh seeds."""

from __future__ import annotations

import argparse
import sys

from ..choices import Correction, Detector, Dtype, values
from ..errors import ConfigError
from .common import (
    add_quiet,
    check_output,
    count_int,
    fraction,
    nonneg_count_int,
    nonneg_float,
    positive_float,
    positive_int,
    seed_int,
)

#: Exit code of ``--strict`` when the held-out verdict is not "pass" (the thresholds are written anyway).
STRICT_EXIT = 2


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--design", default=None, help="design folder (default: ./design, synthesized there once if absent)"
    )
    p.add_argument("--n", type=count_int, required=True, help="number of fault-free tuning flights")
    p.add_argument(
        "--seed", type=seed_int, default=0, help="seed of the tuning flights (default: %(default)s)"
    )
    p.add_argument(
        "--far",
        type=float,
        required=True,
        help="per-flight false-alarm target, a fraction in (0, 1), e.g. 0.01",
    )
    p.add_argument(
        "--persistence",
        type=positive_int,
        default=1,
        help="consecutive samples above threshold for an alarm (default: %(default)s)",
    )
    p.add_argument(
        "--correction",
        choices=values(Correction),
        default=Correction.JOINT,
        help="correction for the number of residuals (default: %(default)s; see docs/sweeps.md)",
    )
    p.add_argument(
        "--confidence",
        type=float,
        default=None,
        help="tune so that FAR <= target holds with this confidence, a fraction in (0, 1), e.g. 0.95 "
        "(default: FAR on target on average; needs more flights)",
    )
    p.add_argument(
        "--validate-n",
        type=nonneg_count_int,
        default=None,
        help="held-out validation flights; 0 skips validation (default: --n)",
    )
    p.add_argument(
        "--validate-seed",
        type=seed_int,
        default=None,
        help="seed of the held-out flights (default: --seed + 1)",
    )
    p.add_argument(
        "--scenario",
        default="fault-free",
        help="scenario whose flight conditions (initial estimate, set points, disturbance, plant) the "
        "fault-free tuning flights fly, its faults removed: a built-in name (fault-free, "
        "paper-fault-free, paper-faulty, ...) or a TOML file; tune on what you will fly "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--horizon",
        type=positive_float,
        default=None,
        help="flight length in seconds (default: the fault-free scenario's, 60)",
    )
    p.add_argument(
        "--eval-start",
        type=nonneg_float,
        default=None,
        help="start of the evaluation window in seconds (default: the scenario's, 10)",
    )
    p.add_argument(
        "--level",
        type=fraction,
        default=0.95,
        help="confidence level of the validation bounds, in (0, 1); one-sided for the verdict "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--detector",
        choices=values(Detector),
        default=Detector.GOS,
        help="detection statistic to tune (docs/simulator.md, 'Detectors'): the GOS residuals, or a "
        "baseline, which needs --calibration (default: %(default)s)",
    )
    p.add_argument(
        "--calibration",
        default=None,
        help="GOS thresholds file (from 'lpvjax tune' on the same loop) whose fault-free moments "
        "calibrate a baseline --detector (default: none; required for innovation and cusum)",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help=f"exit {STRICT_EXIT} unless the held-out verdict is 'pass' (the file is written anyway) "
        "(default: exit 0 whatever the verdict)",
    )
    p.add_argument(
        "--dtype",
        choices=values(Dtype),
        default=Dtype.FLOAT32,
        help="precision of the tuning and validation flights, recorded in the file (default: %(default)s, as "
        "the sweeps tune; thresholds tuned in one precision apply to flights of the other, docs/scaling.md)",
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing --out file (default: refuse)")
    add_quiet(p)
    p.add_argument(
        "--out", required=True, help="thresholds JSON file to write (refused if it exists, see --force)"
    )


_VERDICT_TEXT = {
    "pass": "PASS: FAR <= target with {lvl} confidence",
    "fail": "FAIL: FAR above the target with {lvl} confidence",
    "undersized": "UNDERSIZED: {n} held-out flights cannot confirm the target (need >= {n_min} even with 0 false "
    "alarms)",
    "inconclusive": "INCONCLUSIVE: the held-out flights neither confirm nor refute FAR <= target",
}


def run(args: argparse.Namespace) -> int:
    out = check_output(args.out, "file", force=args.force)  # first: a wrong --out fails before any work
    from ..design.resolve import resolve_design
    from ..evaluate.decisions import thresholds as th
    from ..evaluate.decisions.tune import TuneRequest, tune, write_thresholds
    from ..sim import load_scenario

    th.check_far(args.far)  # what can be checked without the design, before it is loaded or synthesized
    th.check_confidence(args.confidence)
    from ..evaluate.decisions.tuned_on import scenario_conditions

    window = {k: v for k, v in (("horizon", args.horizon), ("eval_start", args.eval_start)) if v is not None}
    load_scenario(args.scenario).replace(**window)  # an unknown scenario or a bad window fails here
    scenario = scenario_conditions(args.scenario) | window
    if args.detector == Detector.GOS and args.calibration:
        raise ConfigError(
            "--calibration calibrates a baseline --detector (innovation, cusum); the GOS needs none"
        )
    if args.detector != Detector.GOS and not args.calibration:
        raise ConfigError(
            f"--detector {args.detector} needs --calibration GOS_THR.json: the GOS thresholds of "
            "'lpvjax tune' on the same loop, whose fault-free moments calibrate the baseline"
        )
    design = resolve_design(args.design, out.parent / "design")
    cal = None
    if args.detector != Detector.GOS:
        from ..evaluate.decisions.tune import detector_calibration, load_thresholds

        cal = detector_calibration(
            load_thresholds(args.calibration, design), f"--calibration {args.calibration}"
        )
    request = TuneRequest(
        args.n,
        args.seed,
        args.far,
        args.persistence,
        args.correction,
        validate_n=args.validate_n,
        validate_seed=args.validate_seed,
        scenario=scenario,
        level=args.level,
        confidence=args.confidence,
        detector=args.detector,
        det_calibration=cal,
        scenario_name=args.scenario,
    )
    payload = tune(design, request, dtype=args.dtype)
    thr = ", ".join(f"{t:.4g}" for t in payload["thresholds"])
    print(
        f"thresholds ({'' if args.detector == Detector.GOS else args.detector + ', '}{payload['correction']}, "
        f"persistence {payload['persistence']}, "
        f"{payload['far_guarantee']}): [{thr}]"
    )
    write_thresholds(out, payload)
    val = payload.get("validation")
    if val:
        lvl = f"{val['level']:.0%}"
        print(
            f"held-out: {val['false_alarms']}/{val['n']} flights with a false alarm = {val['far']:.4f} "
            f"[{val['lo']:.4f}, {val['hi']:.4f}] ({lvl} {val['method']}), target {val['target']:g} "
            + ("inside" if val["contains_target"] else "outside")
            + f" the interval; one-sided {lvl} upper bound {val['upper']:.4f}"
        )
        print("verdict: " + _VERDICT_TEXT[val["verdict"]].format(lvl=lvl, n=val["n"], n_min=val["n_min"]))
    print(f"wrote {out}" + (f" (validation verdict: {val['verdict']})" if val else ""))
    if args.strict and (not val or val["verdict"] != "pass"):
        why = (
            f"the held-out verdict is {val['verdict']!r}" if val else "--validate-n 0 skipped the validation"
        )
        print(
            f"lpvjax: error: --strict: {why}, not 'pass'; {out} holds the thresholds and the verdict "
            "(more tuning runs, more held-out runs or --confidence)",
            file=sys.stderr,
        )
        return STRICT_EXIT
    return 0
