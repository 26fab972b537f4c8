"""Decisions on simulated flights: thresholds and their tuning, isolation rules, detection and isolation
decisions, ROC, minimum detectable fault, per-cell metrics, baseline detectors, fault tolerance, attribution.

Also one grid point and the single call into the simulator (:mod:`.points`) and the CLI's light choice names
(:mod:`.names`).  Imports :mod:`lpvjax.evaluate.stats` and nothing else of the evaluation layer.  This
``__init__`` imports nothing, so that the CLI can import :mod:`.names` without SciPy, pandas or JAX.
"""
