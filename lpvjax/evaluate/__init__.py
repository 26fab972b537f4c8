"""Evaluation layer: decisions, thresholds, statistics, sweeps and reports over simulated flights.

=====================  ==========================================================================
module                 what it holds
=====================  ==========================================================================
``stats``              intervals, tests, sample sizes (Wilson, Clopper-Pearson, Poisson, McNemar...)
``isolation``          alarms -> signature -> isolated sensor (Eq. 35, Table 2); detection decisions
``thresholds``         conformal threshold tuning to a per-flight false-alarm target; validation
``tune``               the tuning procedure (simulate, tune, validate) and the thresholds file
``roc``                detection scores, ROC curves and AUC
``mdf``                minimum detectable fault
``metrics``            per-cell rates, delays, tracking errors with intervals; claims
``points``             one grid point and the single call into the simulator
``spec``               sweep specifications (TOML) and their grid
``sweep``              resumable sweeps
``plots``              figures
``report``             sweep outputs: tables, figures, report.md
``paper``              the paper's Figures 4-8 and signature example
=====================  ==========================================================================
"""

from .isolation import NONE, PRE_ALARMED, UNKNOWN, decide, decision_label, isolate, match_signature
from .mdf import minimum_detectable
from .points import CELL_KEYS, Point, simulate_point
from .roc import auc_trapezoid, roc_from_alarms, roc_from_scores, roc_tables, scores
from .spec import SweepSpec, default_spec, expand, load_spec, parse_spec
from .sweep import SweepRun, run_sweep
from .thresholds import CORRECTIONS, VERDICTS, TuneResult, false_alarms, flight_ppeak, per_residual_alpha, \
    required_runs, thresholds_from_peaks, tune_thresholds, validate_far
from .tune import load_thresholds, tune

__all__ = ["NONE", "UNKNOWN", "PRE_ALARMED", "decision_label", "decide", "isolate", "match_signature", "minimum_detectable", "CELL_KEYS", "Point",
           "simulate_point", "auc_trapezoid", "roc_tables", "false_alarms", "flight_ppeak", "roc_from_alarms", "roc_from_scores", "scores", "SweepSpec", "default_spec",
           "load_spec", "parse_spec", "expand", "SweepRun", "run_sweep", "CORRECTIONS", "VERDICTS", "TuneResult",
           "required_runs", "tune_thresholds", "thresholds_from_peaks", "per_residual_alpha", "validate_far",
           "load_thresholds", "tune"]
