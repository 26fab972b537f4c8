"""Compare two folders of ``benchmarks/identity/run.sh``: every result table with pandas ``equals`` (hash columns
left out: they name the code's layout, not its numbers) and every threshold file's thresholds.

Usage: ``python benchmarks/identity/compare.py A B``; prints each table or file that differs, then the counts.
"""

from __future__ import annotations

import json
import pathlib
import sys

import pandas as pd


def _table(path: pathlib.Path) -> pd.DataFrame:
    return pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)


def main(a: pathlib.Path, b: pathlib.Path) -> int:
    ok = bad = 0
    for fa in sorted(a.rglob("*")):
        if fa.suffix not in (".parquet", ".csv"):
            continue
        rel = fa.relative_to(a)
        fb = b / rel
        if not fb.exists():
            print("MISSING", rel)
            bad += 1
            continue
        ra, rb = _table(fa), _table(fb)
        cols = [c for c in ra.columns if c in rb.columns and "hash" not in c]
        only = sorted(c for c in set(ra.columns) ^ set(rb.columns) if "hash" not in c)
        if ra[cols].equals(rb[cols]) and not only:
            ok += 1
        else:
            bad += 1
            print(
                "DIFF",
                rel,
                "columns:",
                [c for c in cols if not ra[c].equals(rb[c])][:8],
                "only in one:",
                only[:8],
            )
    for fa in sorted(a.glob("thr*.json")):
        fb = b / fa.name
        if not fb.exists():
            print("MISSING", fa.name)
            bad += 1
        elif json.loads(fa.read_text()).get("thresholds") == json.loads(fb.read_text()).get("thresholds"):
            ok += 1
        else:
            bad += 1
            print("DIFF thresholds", fa.name)
    print(f"{ok} equal, {bad} different")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])))
