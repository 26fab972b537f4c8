"""Statistics for Monte Carlo rates, delays and paired comparisons.

Everything here is plain NumPy/SciPy and independent of the simulator, so it
can be checked against closed forms.  Conventions:

* ``level`` is the two-sided confidence level (default 0.95), except for
  one-sided claims (:func:`one_sided_bounds`, :func:`assess_claim`,
  :func:`n_for_zero_events`), where each bound holds at ``level``.
* Proportion intervals take counts ``k`` successes of ``n`` trials and are
  vectorised over arrays of counts (``k`` may be fractional when planning at
  an anticipated rate; NaN or infinite counts raise).  With ``n == 0`` the
  interval is the uninformative ``[0, 1]`` and the point estimate is NaN.
* Event counts (Poisson, McNemar) must be whole numbers >= 0; invalid input
  raises :class:`~lpvjax.errors.ConfigError`.
* Bootstrap routines are seeded (``seed``) so that every reported interval is
  reproducible, take at least :data:`MIN_BOOT` resamples and resample in
  blocks of bounded memory; a sample without spread (fewer than 2 values,
  or all equal) gets NaN bounds.

The functions live in :mod:`.intervals`, :mod:`.resampling`, :mod:`.comparisons` and :mod:`.planning`; this
package gathers them (``from .. import stats`` then ``stats.mcnemar(...)``, as the evaluation layer uses them).
It imports nothing else of :mod:`lpvjax.evaluate`.
"""

from __future__ import annotations

from .comparisons import (
    McNemarResult,
    mann_whitney,
    mcnemar,
    mcnemar_counts,
    paired_bootstrap,
    sign_flip_test,
)
from .intervals import (
    clopper_pearson_interval,
    poisson_rate_interval,
    proportion_interval,
    wilson_interval,
)
from .planning import ClaimCheck, assess_claim, n_for_width, n_for_zero_events, one_sided_bounds
from .resampling import MIN_BOOT, bootstrap_ci, jackknife

__all__ = [
    "wilson_interval",
    "clopper_pearson_interval",
    "proportion_interval",
    "poisson_rate_interval",
    "bootstrap_ci",
    "McNemarResult",
    "mcnemar",
    "mcnemar_counts",
    "mann_whitney",
    "sign_flip_test",
    "paired_bootstrap",
    "jackknife",
    "MIN_BOOT",
    "one_sided_bounds",
    "n_for_width",
    "n_for_zero_events",
    "ClaimCheck",
    "assess_claim",
]
