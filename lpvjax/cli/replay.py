"""``lpvjax replay``: recorded flights through a design's monitor (residuals, alarms, the noise model's verdict)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ConfigError, LpvjaxError
from .common import add_quiet


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "logs", nargs="+", metavar="LOG", help="ArduPilot DataFlash (.bin) or PX4 ULog (.ulg) files"
    )
    p.add_argument(
        "--design",
        required=True,
        help="design folder with IMU-driven residuals and a sensor suite (lpvjax design --gnss P --compass P)",
    )
    p.add_argument(
        "--thresholds",
        default=None,
        help="thresholds JSON (lpvjax tune, or a sweep's thresholds/) (default: none, residuals and statistics only)",
    )
    p.add_argument("--out", default="replay", help="output folder (default: replay)")
    p.add_argument("--imu", type=int, default=0, help="which of the log's IMUs feeds the filters (default 0)")
    p.add_argument(
        "--margin",
        type=float,
        default=2.0,
        help="seconds left out at each end of the in-air window (default 2)",
    )
    p.add_argument(
        "--settle",
        type=float,
        default=10.0,
        help="seconds of the replayed window before statistics and alarms count (default 10)",
    )
    p.add_argument(
        "--no-fit-lag", action="store_true", help="do not fit the GNSS lag to each log (default: fit it)"
    )
    p.add_argument(
        "--no-figures",
        action="store_true",
        help="write the tables and report.md only (default: a figure per log)",
    )
    p.add_argument(
        "--inject",
        action="append",
        default=[],
        metavar="TYPE:SENSOR:M1,M2,...",
        help="faults added to each log's readings, e.g. bias:x:0.1,0.2,0.3 (repeatable; types bias, drift, stuck; "
        "needs --thresholds) (default: none)",
    )
    p.add_argument(
        "--n",
        type=int,
        default=1000,
        help="injected realizations per log and cell, onsets uniform (default 1000)",
    )
    p.add_argument(
        "--window", type=float, default=2.0, help="detection window after the onset, seconds (default 2)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the injected onsets (default 0)")
    p.add_argument(
        "--predicted",
        default=None,
        metavar="SWEEP",
        help="a sweep's output folder that simulates these cells (the fitted suite, this design and thresholds, "
        "[fault] duration = --window): its rates beside the real ones (default: none)",
    )
    add_quiet(p)


def parse_inject(specs: list[str], sensors) -> list[tuple[str, str, float]]:
    """``TYPE:SENSOR:M1,M2`` strings -> ``(type, sensor, magnitude)`` cells (one-line errors)."""
    from ..replay.inject import FAULTS

    cells = []
    for spec in specs:
        parts = spec.split(":")
        if len(parts) != 3:
            raise ConfigError(f"--inject {spec!r}: write TYPE:SENSOR:M1,M2,... (e.g. bias:x:0.1,0.2)")
        kind, sensor, mags = parts
        if kind not in FAULTS:
            raise ConfigError(f"--inject {spec!r}: type {kind!r}; use one of {list(FAULTS)}")
        if sensor not in sensors:
            raise ConfigError(f"--inject {spec!r}: sensor {sensor!r}; the design reads {list(sensors)}")
        try:
            values = [float(m) for m in mags.split(",") if m.strip()]
        except ValueError:
            raise ConfigError(f"--inject {spec!r}: magnitudes must be numbers, e.g. 0.1,0.2") from None
        if not values:
            raise ConfigError(f"--inject {spec!r}: give at least one magnitude")
        cells += [(kind, sensor, m) for m in values]
    return cells


def run(args) -> int:
    from ..design.file import load_design
    from ..evaluate.decisions.tune import load_thresholds
    from ..evaluate.report.replay_report import write_replay_report
    from ..logs.loader import load
    from ..progress import ambient
    from ..replay.monitor import replay_flight

    for name in ("margin", "settle"):
        v = getattr(args, name)
        if not v >= 0:
            raise ConfigError(f"--{name} must be >= 0 seconds, got {v}")
    design = load_design(args.design)
    cells = parse_inject(args.inject, design.sensors)
    if cells and not args.thresholds:
        raise ConfigError("--inject needs --thresholds (detection is decided against them)")
    if args.n < 1 or not args.window > 0:
        raise ConfigError(f"--n must be >= 1 and --window > 0, got {args.n} and {args.window}")
    thr, persistence, text, detector, calibration = None, 1, "", "gos", None
    if args.thresholds:
        d = load_thresholds(args.thresholds, design)
        thr, persistence = d["thresholds"], d["persistence"]
        detector, calibration = str(d.get("detector") or "gos"), d.get("detector_calibration")
        text = f"`{args.thresholds}` (detector {detector}, persistence {persistence} samples)"
    from ..replay.inject import detection_table, inject

    predicted = None
    if args.predicted:  # read before any replay: a wrong folder is an error now, not after the logs
        from ..evaluate.report.sim_to_real import load_predicted

        predicted = (str(args.predicted), load_predicted(args.predicted))

    done, failed, injected = [], 0, []
    for path in args.logs:
        try:
            flight = load(path)
            rp = replay_flight(
                flight,
                design,
                thr,
                persistence,
                detector=detector,
                calibration=calibration,
                imu=args.imu,
                margin=args.margin,
                settle=args.settle,
                fit_lag=not args.no_fit_lag,
            )
        except LpvjaxError as exc:  # one bad log is one line; the others are still replayed
            failed += 1
            print(f"lpvjax: error: {path}: {' '.join(str(exc).split())}", file=sys.stderr)
            continue
        done.append((str(path), rp))
        for kind, sensor, m in cells:
            res = inject(rp, sensor, kind, m, args.n, seed=args.seed, window_s=args.window)
            injected += detection_table([res], str(path))
        alarm = "no alarm" if not rp.alarmed else "ALARM"
        ambient().say(
            f"{Path(path).name}: {alarm}; noise model {'consistent' if rp.consistent else 'not consistent'}"
        )
    if done:
        meta = {
            "command": "replay",
            "design": str(args.design),
            "design_hash": getattr(design, "hash", ""),
            "thresholds": args.thresholds,
            "thresholds_text": text,
            "detector": detector,
            "margin": args.margin,
            "settle": args.settle,
            "imu": args.imu,
            "fit_lag": not args.no_fit_lag,
            "logs": [p for p, _ in done],
            "inject": args.inject,
            "n": args.n,
            "window": args.window,
            "seed": args.seed,
            "predicted": args.predicted,
        }
        report = write_replay_report(
            done, args.out, meta, figures=not args.no_figures, injected=injected, predicted=predicted
        )
        ambient().say(f"wrote {report}")
    return 2 if failed else 0
