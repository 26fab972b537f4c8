"""``lpvjax compare A B``: paired comparison of two runs on the same seeds (:mod:`lpvjax.evaluate.report.compare`)."""

from __future__ import annotations

import argparse

from .common import add_quiet, check_output, fraction, nonneg_float, nonneg_int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("a", help="first run: a sweep or simulate output folder")
    p.add_argument("b", help="second run, on the same seeds")
    p.add_argument(
        "--window",
        type=nonneg_float,
        default=2.0,
        help="isolation decision window in seconds, for simulate folders (default: %(default)s)",
    )
    p.add_argument(
        "--level",
        type=fraction,
        default=0.95,
        help="confidence level of the bootstrap intervals, in (0, 1) (default: %(default)s)",
    )
    p.add_argument("--seed", type=nonneg_int, default=0, help="bootstrap seed (default: %(default)s)")
    p.add_argument("--csv", default=None, help="also write the table to this CSV file (default: none)")
    p.add_argument("--force", action="store_true", help="overwrite an existing --csv file (default: refuse)")
    p.add_argument(
        "--agreement",
        action="store_true",
        help="instead: flight-by-flight agreement of two sweep folders of the same spec and seeds "
        "(detected, isolated, pre-alarmed) and every rate's change over A's interval width, e.g. "
        "a --dtype float32 sweep against float64 (docs/scaling.md) (default: off)",
    )
    add_quiet(p)


def run(args: argparse.Namespace) -> int:
    import pandas as pd

    from ..errors import ConfigError
    from ..evaluate.report.compare import check_pair, compare_tables, load_run
    from ..io import atomic_write_table

    csv = check_output(args.csv, "file", force=args.force, option="--csv") if args.csv else None
    check_pair(args.a, args.b)
    if args.agreement:
        return _agreement(args, csv)
    t = compare_tables(load_run(args.a, args.window), load_run(args.b, args.window), args.level, args.seed)
    if t.empty:
        raise ConfigError(
            "compare: no matching faulty cells (same fault type, sensor, magnitude, onset) in A and B"
        )
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(t.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    if csv is not None:
        atomic_write_table(csv, t, "csv")
    return 0


def _agreement(args: argparse.Namespace, csv) -> int:
    """``--agreement``: the overall figures on stdout, the per-cell rate shifts to ``--csv``."""
    from ..evaluate.report.agreement import agreement
    from ..io import atomic_write_table

    res = agreement(args.a, args.b)
    n, dis = res["flights"], res["disagree"]
    print(
        f"{n} paired flights in {len(res['cells'])} cells; differing decisions: "
        + ", ".join(f"{k} {v} ({100 * v / n:.3f} %)" for k, v in dis.items())
    )
    print(
        "largest change over A's interval width: "
        + ", ".join(f"{k} {v:.3f}" for k, v in res["max_shift"].items())
    )
    w = res["worst_rate"]
    if w is not None:
        print(
            f"worst rate: {w['metric']} {w['value_a']:.4g} -> {w['value_b']:.4g} (width {w['width']:.3g}) in cell "
            f"{w['fault_type']} sensor {w['fault_sensor']} magnitude {w['magnitude']:g} detector {w['detector']}"
        )
    print(
        f"criterion (<= 0.1 % of flights disagree, every rate within 0.1 of its interval width): "
        f"{'met' if res['criterion_met'] else 'not met'}"
    )
    if csv is not None:
        atomic_write_table(csv, res["rates"], "csv")
    return 0
