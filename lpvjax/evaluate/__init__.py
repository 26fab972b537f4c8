"""Evaluation layer: decisions, thresholds, statistics, sweeps and reports over simulated flights.

Four subpackages and the sweep on top; each imports only the ones listed below it (``tests/core/test_layers.py``):

===========================  ======================================================================================
module                       what it holds
===========================  ======================================================================================
``run``                      resumable sweeps (:func:`run_sweep`): tune, run the points, write the report
``report``                   what is written: ``outputs`` (tables, figures, report.md) and its sections ``text``,
                             ``studies``, ``variants``, ``baselines``, ``designs`` (shared: ``common``); ``plots``;
                             ``paper`` (the paper's Figures 4-8 and signature example); ``compare`` (two runs on
                             the same seeds)
``sweep``                    the grid and how points run: ``spec`` (TOML specifications and their grid),
                             ``designs`` (``[designs.<name>]`` overrides and their cache key), ``design_cache``
                             (each named design synthesized once), ``engines`` (serial, process, dask)
``decisions``                ``isolation`` (alarms -> signature -> isolated sensor, Eq. 35, Table 2), ``rules``,
                             ``thresholds`` (conformal tuning to a per-flight false-alarm target), ``tune`` (the
                             procedure and the thresholds file), ``roc``, ``mdf``, ``metrics`` (per-cell rates
                             with intervals; claims), ``baselines``, ``pairs``, ``tolerance``, ``attribution``,
                             ``points`` (one grid point, the single call into the simulator), ``names`` (the
                             CLI's choice names, light)
``stats``                    intervals, tests, sample sizes (Wilson, Clopper-Pearson, Poisson, McNemar...):
                             ``intervals``, ``resampling``, ``comparisons``, ``planning``
===========================  ======================================================================================
"""

from __future__ import annotations

from ..lazy import lazy_attributes

#: Every public name -> the module that defines it, imported on first use (PEP 562), so that the CLI
#: can import a light module of this package (:mod:`.decisions.names`) without loading SciPy, pandas or JAX.
_LAZY = {
    "NONE": "decisions.isolation",
    "UNKNOWN": "decisions.isolation",
    "PRE_ALARMED": "decisions.isolation",
    "decision_label": "decisions.isolation",
    "decide": "decisions.isolation",
    "isolate": "decisions.isolation",
    "match_signature": "decisions.isolation",
    "minimum_detectable": "decisions.mdf",
    "CELL_KEYS": "decisions.points",
    "Point": "decisions.points",
    "simulate_point": "decisions.points",
    "auc_trapezoid": "decisions.roc",
    "roc_from_alarms": "decisions.roc",
    "roc_from_scores": "decisions.roc",
    "roc_tables": "decisions.roc",
    "scores": "decisions.roc",
    "SweepSpec": "sweep.spec",
    "default_spec": "sweep.spec",
    "expand": "sweep.spec",
    "load_spec": "sweep.spec",
    "parse_spec": "sweep.spec",
    "SweepRun": "run",
    "run_sweep": "run",
    "CORRECTIONS": "decisions.names",
    "TuneResult": "decisions.thresholds",
    "false_alarms": "decisions.thresholds",
    "flight_ppeak": "decisions.thresholds",
    "required_runs": "decisions.thresholds",
    "tune_thresholds": "decisions.thresholds",
    "validate_far": "decisions.thresholds",
    "VERDICTS": "decisions.thresholds",
    "per_residual_alpha": "decisions.thresholds",
    "thresholds_from_peaks": "decisions.thresholds",
    "load_thresholds": "decisions.tune",
    "tune": "decisions.tune",
    "TuneRequest": "decisions.tune",
    "compare_tables": "report.compare",
    "load_run": "report.compare",
}

__all__ = list(_LAZY)  # pyright: ignore[reportUnsupportedDunderAll]  # the names are listed once, in _LAZY


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY)  # PEP 562: every name on first use
