"""``lpvjax sweep [SPEC.toml] --out DIR``: grid of scenarios with a report (resumable)."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", nargs="?", default=None, help="sweep spec (TOML, docs/sweeps.md); default: built-in")
    p.add_argument("--out", default=None, help="output folder (default sweep-<name>)")
    p.add_argument("--design", default=None, help="design folder (overrides the spec's [design])")
    p.add_argument("--thresholds", default=None, help="thresholds JSON (lpvjax tune), overrides [thresholds]")
    p.add_argument("--n", type=int, default=None, help="realizations per point (overrides [sweep] n)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..evaluate.spec import default_spec, load_spec
    from ..evaluate.sweep import run_sweep

    spec = load_spec(args.spec) if args.spec else default_spec()
    spec = spec.with_overrides(design=args.design, thresholds=args.thresholds, n=args.n)
    out = args.out or f"sweep-{spec.name}"
    res = run_sweep(spec, out, progress=not args.no_progress)
    print(f"{res.ran} points simulated, {res.skipped} reused; wall time {res.wall_seconds:.0f} s (tuning, simulation, "
          f"aggregation; as in the report); report: {out}/report.md")
    return 0
