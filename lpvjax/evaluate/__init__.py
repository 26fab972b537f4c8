"""Evaluation layer: decisions, thresholds, statistics, sweeps and reports over simulated flights.

=====================  ==========================================================================
module                 what it holds
=====================  ==========================================================================
``stats``              intervals, tests, sample sizes (Wilson, Clopper-Pearson, Poisson, McNemar...)
``isolation``          alarms -> signature -> isolated sensor (Eq. 35, Table 2); detection decisions
``names``              choice names the CLI offers (light)
``thresholds``         conformal threshold tuning to a per-flight false-alarm target; validation
``tune``               the tuning procedure (simulate, tune, validate) and the thresholds file
``roc``                detection scores, ROC curves and AUC
``mdf``                minimum detectable fault
``metrics``            per-cell rates, delays, tracking errors with intervals; claims
``points``             one grid point and the single call into the simulator
``spec``               sweep specifications (TOML) and their grid
``designs``            ``[designs.<name>]`` tables of design overrides (the design axis) and their cache key
``design_cache``       each named design synthesized once into a cache; infeasible designs recorded
``sweep``              resumable sweeps
``plots``              figures
``report``             sweep outputs: tables, figures, report.md
``report_designs``     the report section "which design isolates best" (several designs, same flights)
``paper``              the paper's Figures 4-8 and signature example
``compare``            paired comparison of two runs on the same seeds
=====================  ==========================================================================
"""

from __future__ import annotations

from ..lazy import lazy_attributes

#: Every public name -> the module that defines it, imported on first use (PEP 562), so that the CLI
#: can import a light module of this package (:mod:`.names`) without loading SciPy, pandas or JAX.
_LAZY = {
    "NONE": "isolation", "UNKNOWN": "isolation", "PRE_ALARMED": "isolation", "decision_label": "isolation",
    "decide": "isolation", "isolate": "isolation",
    "match_signature": "isolation", "minimum_detectable": "mdf", "CELL_KEYS": "points", "Point": "points",
    "simulate_point": "points", "auc_trapezoid": "roc", "roc_from_alarms": "roc", "roc_from_scores": "roc",
    "roc_tables": "roc", "scores": "roc", "SweepSpec": "spec", "default_spec": "spec", "expand": "spec",
    "load_spec": "spec", "parse_spec": "spec", "SweepRun": "sweep", "run_sweep": "sweep", "CORRECTIONS": "names",
    "TuneResult": "thresholds", "false_alarms": "thresholds", "flight_ppeak": "thresholds",
    "required_runs": "thresholds", "tune_thresholds": "thresholds", "validate_far": "thresholds",
    "VERDICTS": "thresholds", "per_residual_alpha": "thresholds", "thresholds_from_peaks": "thresholds",
    "load_thresholds": "tune", "tune": "tune", "compare_tables": "compare", "load_run": "compare",
}

__all__ = list(_LAZY)


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY)  # PEP 562: every name on first use
