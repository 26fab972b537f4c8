"""``lpvjax sweep [SPEC.toml] --out DIR``: grid of scenarios with a report (resumable)."""

from __future__ import annotations

import argparse

from .common import add_quiet, check_output, positive_int, say_for


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", nargs="?", default=None,
                   help="sweep spec, a TOML file (docs/sweeps.md) (default: the built-in default sweep)")
    p.add_argument("--out", default=None,
                   help="output folder; re-running into it resumes (default: sweep-<spec name>)")
    p.add_argument("--design", default=None,
                   help="design folder, overrides the spec's [design] (default: the spec's, else ./design, else "
                        "OUT/design synthesized there once)")
    p.add_argument("--thresholds", default=None,
                   help="thresholds JSON from 'lpvjax tune', overrides [thresholds] (default: tune as the spec says)")
    p.add_argument("--n", type=positive_int, default=None,
                   help="realizations per grid point, overrides [sweep] n (default: the spec's)")
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    from ..evaluate.spec import default_spec, load_spec
    from ..evaluate.sweep import run_sweep

    spec = load_spec(args.spec) if args.spec else default_spec()
    spec = spec.with_overrides(design=args.design, thresholds=args.thresholds, n=args.n)
    out = check_output(args.out or f"sweep-{spec.name}", "dir")
    res = run_sweep(spec, out, progress=not args.quiet, log=say_for(args))
    print(f"{res.ran} points simulated, {res.skipped} reused; wall time {res.wall_seconds:.0f} s (tuning, simulation, "
          f"aggregation; as in the report); report: {out}/report.md")
    return 0
