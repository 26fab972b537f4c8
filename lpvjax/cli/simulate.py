"""``lpvjax simulate``: Monte Carlo closed-loop simulation of a scenario.

Writes ``OUT/realizations.parquet`` (or ``.csv``), ``OUT/alarms.npz``, ``OUT/run.json`` (written last: the
mark of a complete result) and, with ``--traces K``, ``OUT/traces.npz``.  Finished chunks are kept in
``OUT/chunks/`` (written atomically) while the run lasts, so that re-running the same command resumes;
they are removed once the result is saved (``--keep-chunks`` keeps them).  A result or chunks of a
different configuration in the same ``OUT`` are refused unless ``--force``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from ..choices import DECISION_RULE, DECISION_WINDOW, Detector, Reconfigure, Residuals, Rule, values
from ..errors import ConfigError, DesignFileError
from .common import (
    add_compute_options,
    add_quiet,
    check_output,
    count_int,
    nonneg_float,
    nonneg_int,
    positive_float,
    positive_int,
    seed_int,
)

if TYPE_CHECKING:
    from collections.abc import Callable

    import pandas as pd

    from ..evaluate.decisions.tune import Thresholds
    from ..sim.results import SimResult


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--design",
        default=None,
        help="design folder written by 'lpvjax design' (default: ./design, else OUT/design, synthesized "
        "there once if absent)",
    )
    p.add_argument(
        "--scenario",
        default="paper-faulty",
        help="built-in name (fault-free, paper-fault-free, paper-faulty, paper-bias, paper-sinusoid, "
        "random) or a TOML scenario file (default: %(default)s)",
    )
    p.add_argument("--n", type=count_int, default=1000, help="number of realizations (default: %(default)s)")
    p.add_argument("--seed", type=seed_int, default=0, help="base seed (default: %(default)s)")
    p.add_argument(
        "--chunk",
        type=positive_int,
        default=1024,
        help="realizations per compiled call; bounds memory, not the results (default: %(default)s)",
    )
    p.add_argument(
        "--horizon",
        type=positive_float,
        default=None,
        help="flight length in seconds (default: the scenario's, 60 for the built-ins)",
    )
    p.add_argument(
        "--dt",
        type=positive_float,
        default=None,
        help="integration step in seconds, at most 0.04 (default: the scenario's, 0.01)",
    )
    p.add_argument(
        "--eval-start",
        type=nonneg_float,
        default=None,
        help="start of the evaluation window in seconds (default: the scenario's, 10)",
    )
    p.add_argument(
        "--thresholds",
        default=None,
        help="JSON file from 'lpvjax tune': column 0 of the threshold grid, and decisions at it "
        "(default: none, a log-spaced grid only)",
    )
    p.add_argument(
        "--persistence",
        type=positive_int,
        default=None,
        help="consecutive samples above threshold for an alarm (default: the threshold file's, else 1)",
    )
    p.add_argument(
        "--window",
        type=nonneg_float,
        default=DECISION_WINDOW,
        help="isolation decision window in seconds, used with --thresholds (default: %(default)s)",
    )
    p.add_argument(
        "--rule",
        choices=values(Rule),
        default=DECISION_RULE,
        help="isolation rule of the decisions made with --thresholds (docs/attribution.md; "
        "default: %(default)s)",
    )
    p.add_argument(
        "--detector",
        choices=values(Detector),
        default=None,
        help="detection statistic (docs/simulator.md, 'Detectors'); a baseline needs --thresholds from "
        "'lpvjax tune --detector' (its calibration travels in the file); a baseline detects on any of its "
        "statistics and isolates by its textbook reading, not by --rule (docs/sweeps.md, 'Detectors'; "
        "default: the threshold file's, else gos)",
    )
    p.add_argument(
        "--reconfigure",
        choices=values(Reconfigure),
        default=None,
        help="on-line supervisor: at the first alarm hold the model prediction, isolate, then feed back "
        "the bank member without the isolated sensor (bank), estimate and subtract its bias "
        "(accommodate), or replace it by its IMU-driven estimate (replace, a design with "
        "--residuals imu); needs --thresholds (default: the scenario's, off)",
    )
    add_compute_options(p, show_layout=False)
    p.add_argument(
        "--traces",
        type=nonneg_int,
        default=0,
        help="also save the full time series of the first K realizations (default: %(default)s)",
    )
    p.add_argument(
        "--format",
        choices=("parquet", "csv"),
        default="parquet",
        help="format of the realizations table (default: %(default)s)",
    )
    p.add_argument(
        "--no-verify",
        action="store_true",
        help="skip the design certificates (default: verify before simulating)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace a result (or chunks) of another configuration in OUT (default: refuse)",
    )
    p.add_argument(
        "--keep-chunks",
        action="store_true",
        help="keep OUT/chunks/ after the result is saved (default: remove it)",
    )
    add_quiet(p)
    p.add_argument(
        "--out", required=True, help="output folder (new, or one of the same configuration to resume)"
    )


def _onset_noise(thr: Thresholds, args: argparse.Namespace) -> tuple | None:
    """``(mean, std)`` of the threshold file's fault-free onset statistics (``None`` when it has none and neither
    the rule nor the supervisor needs them; a one-line error naming what to change when they do)."""
    if (args.reconfigure or Reconfigure.OFF) != Reconfigure.OFF:
        return thr.require_onset_noise(
            f"--thresholds {args.thresholds} (--reconfigure {args.reconfigure})", "re-tune with 'lpvjax tune'"
        )
    if args.rule == Rule.DIRECTIONAL:
        return thr.require_onset_noise(
            f"--thresholds {args.thresholds} (--rule {args.rule})",
            "re-tune with 'lpvjax tune', or pass --rule earliest",
        )
    return thr.onset_noise


def verify(design) -> None:
    """Refuse a design that fails its certificates (DesignFileError naming the checks)."""
    from ..design.certificates import verify_design

    rep = verify_design(design)
    if not rep.ok:
        details = "; ".join(f"{c.name}: {c.detail}" for c in rep.checks if not c.ok)
        raise DesignFileError(
            f"design fails its certificates ({details}); run 'lpvjax verify' for details or pass --no-verify"
        )


def _differences(old: dict, new: dict) -> str:
    """What differs between a stored configuration and this run's: ``chunk 512 -> 1024, scenario`` (short values
    shown, long ones named); empty when nothing comparable differs."""
    out = []
    for k in new:
        if k in old and old[k] != new[k]:
            short = all(v is None or isinstance(v, (int, float, str)) for v in (old[k], new[k]))
            out.append(f"{k} {old[k]!r} -> {new[k]!r}" if short else k)
    return ", ".join(out)


def _guard_existing(out: Path, chash: str, force: bool, conf: dict | None = None) -> None:
    """Refuse (unless ``force``) to replace a result or chunks of another configuration in ``out``; the message
    names what differs from ``conf`` (this run's configuration), or says that an older lpvjax made them."""
    from ..sim.plan import CHUNK_LAYOUT

    found = []
    for f, what in ((out / "run.json", "a result"), (out / "chunks" / "config.json", "unfinished chunks")):
        if f.exists():
            try:
                old = json.loads(f.read_text())
            except (OSError, ValueError):
                old = {}
            if old.get("config_hash") != chash:
                found.append((f, what, old))
    if not found:
        return
    if not force:
        f, what, old = found[0]
        m = old.get("config", old)
        if isinstance(m, dict) and m.get("chunk_layout") != CHUNK_LAYOUT:
            raise ConfigError(f"--out {out} was made by an older version of lpvjax; re-run with --force")
        diff = _differences(m, conf or {})
        desc = (
            f"differs in {diff}"
            if diff
            else ", ".join(f"{k}={m[k]}" for k in ("n", "seed", "scenario_name", "horizon") if k in m)
        )
        raise ConfigError(
            f"--out {out} holds {what} of another configuration ({desc or f.name}); give another "
            "--out, or pass --force to replace it"
        )
    shutil.rmtree(out / "chunks", ignore_errors=True)


def run(args: argparse.Namespace) -> int:
    out = check_output(args.out, "dir", subdirs=("chunks",))  # first: a wrong --out fails before any work
    import pandas as pd

    from ..design.resolve import resolve_design

    # the one reader of threshold files (also used by sweep, paper)
    from ..evaluate.decisions.tune import Thresholds, load_thresholds
    from ..io import config_hash
    from ..sim import DEFAULT_PERSISTENCE, SimOptions, load_scenario
    from ..sim.driver import make_plan
    from ..sim.stream import simulate_to

    # everything that can be checked without the design, before the design is loaded or synthesized
    scenario = load_scenario(args.scenario).replace(
        horizon=args.horizon, dt=args.dt, eval_start=args.eval_start, reconfigure=args.reconfigure
    )
    if scenario.reconfigure != Reconfigure.OFF and not args.thresholds:
        raise ConfigError(
            f"--reconfigure {scenario.reconfigure} needs --thresholds THR.json (from 'lpvjax tune'): the "
            "supervisor alarms at them and normalizes its isolation by their onset statistics"
        )
    persistence = DEFAULT_PERSISTENCE if args.persistence is None else args.persistence
    options = SimOptions(
        n=args.n,
        seed=args.seed,
        chunk=args.chunk,
        persistence=persistence,
        dtype=args.dtype,
        traces=args.traces,
        horizon=args.horizon,
        dt=args.dt,
        eval_start=args.eval_start,
        layout=args.layout,
        devices=args.devices,
    )
    design = resolve_design(args.design, out / "design")
    if scenario.imu is not None and design.residuals != Residuals.IMU:  # a warning: shown with --quiet too
        warnings.warn(
            f"the scenario's [imu] table models the IMU that IMU-driven residuals read; the design "
            f"{design.path or ''} has the paper's residuals, so the table is not used",
            stacklevel=2,
        )
    thr = Thresholds.of(load_thresholds(args.thresholds, design)) if args.thresholds else None
    thr_file = None if thr is None else thr.payload
    if thr is not None:
        if args.persistence is not None and args.persistence != thr.persistence:
            raise ConfigError(
                f"--persistence {args.persistence} differs from the threshold file's persistence "
                f"{thr.persistence} (the thresholds were tuned for it)"
            )
        options = options.replace(persistence=thr.persistence)
    if thr_file is not None:  # tuned at another step: its alarms would be counted in other samples
        from ..evaluate.decisions.tune import check_fixed_thresholds

        check_fixed_thresholds(thr_file, f"--thresholds {args.thresholds}", dt=scenario.dt)
    thresholds = None if thr is None else thr.values
    file_det = Detector.GOS if thr is None else thr.detector
    detector = args.detector or file_det
    if thr_file is not None and detector != file_det:
        raise ConfigError(
            f"--detector {detector} differs from the threshold file's detector {file_det!r} (its "
            "thresholds are of that statistic)"
        )
    calibration = None
    if detector != Detector.GOS:
        if thr_file is None:
            raise ConfigError(
                f"--detector {detector} needs --thresholds THR.json from 'lpvjax tune --detector "
                f"{detector}' (its thresholds and calibration)"
            )
        calibration = thr_file.get("detector_calibration")
    options = options.replace(detector=detector)
    noise = _onset_noise(thr, args) if thr is not None and detector == Detector.GOS else None
    # also checks faults/references vs the design
    conf = make_plan(
        design, scenario, options, thresholds, onset_noise=noise, calibration=calibration
    ).config()
    chash = config_hash(conf)  # as sim.driver.run_config_hash
    _guard_existing(out, chash, args.force, conf)
    if thr_file is not None:
        from ..evaluate.decisions.tuned_on import scenario_mismatch

        mismatch = scenario_mismatch(thr_file, args.scenario)
        if mismatch:
            print(mismatch, file=sys.stderr)
    if not args.no_verify:
        verify(design)
    extra: dict = {"command": {k: v for k, v in vars(args).items() if not k.startswith("_")}}
    decide_rows: Callable[[SimResult], pd.DataFrame] | None = None
    if thr_file is not None:
        from ..evaluate.decisions.baselines import baseline_decisions
        from ..evaluate.decisions.isolation import decide, directional_inputs

        gos = detector == Detector.GOS
        kw = directional_inputs(design, noise) if args.rule == Rule.DIRECTIONAL else {}
        inc = design.incidence

        def decide_chunk(r: SimResult) -> pd.DataFrame:  # row-wise: decided chunk by chunk as it is written
            if not gos:  # detection on any statistic, isolation by the baseline's textbook reading
                return baseline_decisions(r, detector, inc, args.window)
            return decide(r, threshold_column=0, incidence=inc, window=args.window, rule=args.rule, **kw)

        decide_rows = decide_chunk

        extra.update(
            {
                "threshold_file": {"path": str(args.thresholds), **thr_file},
                "decision_window": args.window,
                "decision_rule": args.rule
                if gos
                else "earliest, the baseline's own incidence (lpvjax.evaluate.baselines)",
                "detector": detector,
            }
        )
    # straight to disk, chunk by chunk: memory is bounded by --chunk, not by --n
    m = simulate_to(
        design,
        scenario,
        options,
        out,
        thresholds=thresholds,
        onset_noise=noise,
        calibration=calibration,
        fmt=args.format,
        decide=decide_rows,
        extra_meta=extra,
    )
    if not args.keep_chunks:
        shutil.rmtree(out / "chunks", ignore_errors=True)  # the assembled result holds everything they did
    bad = m["n"] - m["status_counts"].get("ok", 0)
    if bad:
        kinds = ", ".join(f"{k} {v}" for k, v in m["status_counts"].items() if k != "ok" and v)
        print(
            f"warning: {bad}/{m['n']} realizations diverged ({kinds}; column 'status' of the table): their "
            "metrics are not valid",
            file=sys.stderr,
        )
    summary = {"out": str(out), "n": m["n"], "status_counts": m["status_counts"]}
    path = out / f"realizations.{args.format}"
    table = pd.read_parquet(path) if args.format == "parquet" else pd.read_csv(path)
    summary["lost_control"] = _report_lost_control(table, list(design.tracked))
    if thr_file is not None:
        summary["decisions"] = _report_decisions(table)
    print(
        json.dumps(
            summary
            | {
                "realizations_per_s": m["realizations_per_s"],
                "compile_s": m["compile_s"],
                "chunks_resumed": m["chunks_resumed"],
                "wall_s": m["wall_s"],
            }
        )
    )
    return 0


def _report_lost_control(table: pd.DataFrame, tracked: list[str]) -> int:
    """Warn (one line) when flights lost control, diverged or not: a flight far from the reference flies on as
    "ok" in the table; return how many did."""
    from ..evaluate.decisions.metrics import LOSS_OF_CONTROL, lost_control

    lost = lost_control(table, tracked)
    far = int((lost & (table["status"].to_numpy() == "ok")).sum())
    if far:
        print(
            f"warning: {far}/{len(table)} realizations lost control without diverging: their true position ended "
            f"more than {LOSS_OF_CONTROL:g} m from the reference (columns track_*_peak_* of the table); their "
            "detections are counted, the vehicle was lost",
            file=sys.stderr,
        )
    return int(lost.sum())


def _report_decisions(table: pd.DataFrame) -> dict:
    """Print the decisions made at the thresholds (detected, pre-alarmed, isolated) and a one-line warning when
    too many faulty flights are pre-alarmed; return the counts."""
    from ..evaluate.decisions.tuned_on import decision_counts, decision_lines

    counts = decision_counts(table)
    line, warn = decision_lines(counts)
    print(line)
    if warn:
        print(warn, file=sys.stderr)
    return counts
