"""Choice names that the CLI offers and the evaluation layer implements (light: no NumPy or SciPy).

The command modules import these for argparse's ``choices``, so ``--help`` and argument errors never wait
for the numerical stack; the implementing modules import them from here.
"""

from __future__ import annotations

from ...choices import Correction, values

__all__ = ["CORRECTIONS"]

#: Corrections for the number of residuals in threshold tuning (:mod:`lpvjax.evaluate.decisions.thresholds`).
CORRECTIONS = values(Correction)
