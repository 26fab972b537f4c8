"""``lpvjax simulate``: Monte Carlo closed-loop simulation of a scenario.

Writes ``OUT/realizations.parquet`` (or ``.csv``), ``OUT/alarms.npz``,
``OUT/run.json`` and, with ``--traces K``, ``OUT/traces.npz``.  Finished
chunks are kept in ``OUT/chunks/`` (written atomically); re-running the same
command resumes, and a different configuration in the same ``OUT`` is
refused.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from ..errors import ConfigError, DesignFileError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--design", required=True, help="design folder (written by 'lpvjax design')")
    p.add_argument("--scenario", default="paper-faulty",
                   help="built-in name (fault-free, paper-fault-free, paper-faulty, paper-bias, paper-sinusoid, "
                        "random) or a TOML scenario file (default paper-faulty)")
    p.add_argument("--n", type=int, default=1000, help="number of realizations (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    p.add_argument("--chunk", type=int, default=1024, help="realizations per compiled call (default 1024)")
    p.add_argument("--horizon", type=float, default=None, help="override the scenario horizon (s)")
    p.add_argument("--dt", type=float, default=None, help="override the scenario step (s)")
    p.add_argument("--eval-start", type=float, default=None, help="override the evaluation start (s)")
    p.add_argument("--thresholds", default=None,
                   help="JSON file {\"thresholds\": [...], \"persistence\": P} (from 'lpvjax tune'): column 0 of "
                        "the threshold grid, and decisions at it")
    p.add_argument("--persistence", type=int, default=None,
                   help="consecutive samples above threshold for an alarm (default: the threshold file's, else 1)")
    p.add_argument("--window", type=float, default=2.0, help="isolation decision window (s), with --thresholds")
    p.add_argument("--dtype", choices=("float64", "float32"), default="float64")
    p.add_argument("--layout", choices=("fused", "blocks"), default="fused", help=argparse.SUPPRESS)
    p.add_argument("--devices", type=int, default=1,
                   help="split each chunk over this many host devices (pmap; sets XLA_FLAGS before JAX starts)")
    p.add_argument("--traces", type=int, default=0, help="also save full traces of the first K realizations")
    p.add_argument("--format", choices=("parquet", "csv"), default="parquet")
    p.add_argument("--no-verify", action="store_true", help="skip the design certificates")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--out", required=True, help="output folder")


def verify(design) -> None:
    """Refuse a design that fails its certificates (DesignFileError naming the checks)."""
    from ..design.certificates import verify_arrays

    rep = verify_arrays(design.arrays)
    if not rep.ok:
        raise DesignFileError(f"design fails its certificates ({', '.join(rep.failed)}); run 'lpvjax verify' for "
                              "details or pass --no-verify")


def run(args: argparse.Namespace) -> int:
    from ..design.file import load_design
    from ..sim import SimOptions, simulate

    design = load_design(args.design)
    if not args.no_verify:
        try:
            verify(design)
        except KeyError as exc:
            raise DesignFileError(f"design lacks {exc} needed by the certificates; re-run 'lpvjax design' "
                                  "or pass --no-verify") from None
    from ..evaluate.tune import load_thresholds  # the one reader of threshold files (also used by sweep, paper)

    thr_file = load_thresholds(args.thresholds, design) if args.thresholds else None
    persistence = args.persistence
    if thr_file is not None and thr_file.get("persistence") is not None:
        if persistence is not None and persistence != thr_file["persistence"]:
            raise ConfigError(f"--persistence {persistence} differs from the threshold file's persistence "
                              f"{thr_file['persistence']} (the thresholds were tuned for it)")
        persistence = thr_file["persistence"]
    from ..sim import DEFAULT_PERSISTENCE

    out = Path(args.out)
    t0 = time.perf_counter()
    options = SimOptions(n=args.n, seed=args.seed, chunk=args.chunk, persistence=persistence or DEFAULT_PERSISTENCE,
                         dtype=args.dtype, traces=args.traces, horizon=args.horizon, dt=args.dt,
                         eval_start=args.eval_start, layout=args.layout, devices=args.devices)
    res = simulate(design, args.scenario, options, thresholds=None if thr_file is None else thr_file["thresholds"],
                   chunk_dir=out / "chunks", progress=not args.no_progress)
    if thr_file is not None:
        res.meta["threshold_file"] = {"path": str(args.thresholds), **thr_file}
        from ..evaluate.isolation import decide

        res.table = decide(res, threshold_column=0, incidence=design.arrays["incidence"], window=args.window)
        res.meta["decision_window"] = args.window
    res.meta["command"] = {k: v for k, v in vars(args).items() if not k.startswith("_")}
    res.meta["wall_s"] = time.perf_counter() - t0
    res.save(out, args.format)
    m = res.meta
    print(json.dumps({"out": str(out), "n": m["n"], "status_counts": m["status_counts"],
                      "realizations_per_s": m["realizations_per_s"], "compile_s": m["compile_s"],
                      "chunks_resumed": m["chunks_resumed"], "wall_s": m["wall_s"]}))
    return 0
