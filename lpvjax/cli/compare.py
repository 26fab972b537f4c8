"""``lpvjax compare A B``: paired comparison of two runs on the same seeds (:mod:`lpvjax.evaluate.report.compare`)."""

from __future__ import annotations

import argparse

from .common import add_quiet, check_output, fraction, nonneg_float, nonneg_int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("a", help="first run: a sweep or simulate output folder")
    p.add_argument("b", help="second run, on the same seeds")
    p.add_argument("--window", type=nonneg_float, default=2.0,
                   help="isolation decision window in seconds, for simulate folders (default: %(default)s)")
    p.add_argument("--level", type=fraction, default=0.95,
                   help="confidence level of the bootstrap intervals, in (0, 1) (default: %(default)s)")
    p.add_argument("--seed", type=nonneg_int, default=0, help="bootstrap seed (default: %(default)s)")
    p.add_argument("--csv", default=None, help="also write the table to this CSV file (default: none)")
    p.add_argument("--force", action="store_true", help="overwrite an existing --csv file (default: refuse)")
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    import pandas as pd

    from ..errors import ConfigError
    from ..evaluate.report.compare import compare_tables, load_run
    from ..io import atomic_write_table

    csv = check_output(args.csv, "file", force=args.force, option="--csv") if args.csv else None
    t = compare_tables(load_run(args.a, args.window), load_run(args.b, args.window), args.level, args.seed)
    if t.empty:
        raise ConfigError("compare: no matching faulty cells (same fault type, sensor, magnitude, onset) in A and B")
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(t.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    if csv is not None:
        atomic_write_table(csv, t, "csv")
    return 0
