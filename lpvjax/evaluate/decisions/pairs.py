"""Common random numbers: the flights of two values of one cell column (two designs, two detectors) paired on the
rest of the cell and the realization index (same disturbance, faults and plant draws)."""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from .points import CELL_KEYS

__all__ = ["pair_flights"]


def pair_flights(decided: pd.DataFrame, column: str, a, b, cols: Sequence[str]) -> pd.DataFrame:
    """Rows of ``column == a`` and ``column == b`` matched on every other cell key and ``realization``.

    Returns the matched keys and ``<c>_a`` / ``<c>_b`` for every column ``c`` of ``cols`` (pandas matches NaN keys,
    e.g. the default disturbance, to each other).
    """
    on = [k for k in CELL_KEYS if k != column and k in decided] + ["realization"]
    fa = decided.loc[decided[column] == a, on + list(cols)]
    fb = decided.loc[decided[column] == b, on + list(cols)]
    return fa.merge(fb, on=on, suffixes=("_a", "_b"))
