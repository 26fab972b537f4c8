"""Online layer: the jitted, vmapped JAX closed loop (plant, observer bank, controller, faults, evaluation).

=====================  ==========================================================================
module                 what it holds
=====================  ==========================================================================
``rng``                per-realization random streams (independent of chunking)
``faults``             sensor faults of Eq. 33 (traced parameters)
``scenarios``          built-in and TOML scenarios (what to simulate)
``options``            :class:`SimOptions` (how to run it)
``grid``               the ``(p, J)`` threshold grid alarms are recorded on
``prepare``            a design arranged into the step's dense matrices; :class:`StepConfig`
``residuals``          Eq. 35 norms and the streaming peaks / alarms / tracking accumulators
``blocks``             the blocks of the closed loop (sensors, estimators, detector, supervisor, ...)
``step``               the pure one-realization step composing them, its scan, and the only jitted functions
``cache``              :class:`CompileCache` (compiled functions by static config and shape)
``plan``               :class:`Plan`: everything any chunk of a run needs
``driver``             :func:`simulate`: plan, chunks, resume
``multi``              :func:`simulate_detectors`: several detectors scored on one set of flights
``assemble``           the per-realization table from the chunk outputs
``results``            :class:`SimResult` (named arrays) and its on-disk layout
``reference``          a plain NumPy loop of the same equations (the tests' reference; ``reference_eqs``)
``bench``              JAX batch against vectorized NumPy
=====================  ==========================================================================
"""

from .blocks.evaluation import Alarms, Peaks
from .cache import COMPILE_CACHE, CompileCache
from .driver import make_plan, simulate
from .faults import FAULT_TYPES
from .grid import DEFAULT_SCALES, threshold_grid
from .multi import simulate_detectors
from .options import DEFAULT_PERSISTENCE, SimOptions
from .plan import Plan
from .prepare import StepConfig, prepare_design
from .results import SimResult, TrackingErrors, load_result
from .rng import disturbance_sequence, noise_sequence, realization_keys
from .scenarios import BUILTIN, Scenario, builtin_names, load_scenario
from .step import STATUS, step

__all__ = [
    "COMPILE_CACHE",
    "CompileCache",
    "Plan",
    "make_plan",
    "simulate",
    "simulate_detectors",
    "FAULT_TYPES",
    "DEFAULT_SCALES",
    "threshold_grid",
    "DEFAULT_PERSISTENCE",
    "SimOptions",
    "StepConfig",
    "prepare_design",
    "Alarms",
    "Peaks",
    "SimResult",
    "TrackingErrors",
    "load_result",
    "disturbance_sequence",
    "noise_sequence",
    "realization_keys",
    "BUILTIN",
    "Scenario",
    "builtin_names",
    "load_scenario",
    "STATUS",
    "step",
]
