"""The common path in a few lines of Python, with the command line's defaults.

::

    from lpvjax.evaluate import api

    design = api.design("design")                      # made once (~10 s), then read
    thresholds = api.tune(design, far=0.01, n=1000, scenario="paper-faulty")  # + 1000 held out
    flights = api.simulate(design, "paper-faulty", n=200, thresholds=thresholds)
    print(api.rates(flights, design))                  # per fault: detection, isolation, ... with intervals

Each function is the command of the same name (``lpvjax design``, ``lpvjax tune``, ``lpvjax simulate
--thresholds``) with the same defaults: the IMU-driven default design, thresholds tuned in float32 on the
hover's fault-free flights, flights decided by the directional isolation rule over a 2 s window.  They report
to an enclosing :func:`lpvjax.progress.reporting` block and are silent outside one; the first one to run
configures JAX as the command line does (:func:`lpvjax.runtime.configure`: 64-bit floats, a device per core).
A whole grid with its report is :func:`lpvjax.evaluate.run_sweep` (``lpvjax sweep``).
"""

from __future__ import annotations

import functools
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from ..choices import DECISION_RULE, DECISION_WINDOW, Correction, Detector, Dtype, Rule
from ..design.file import Design, load_design
from ..design.resolve import DEFAULT_CONFIG
from ..errors import ConfigError
from ..sim import DEFAULT_PERSISTENCE, SimOptions, load_scenario
from ..sim import simulate as simulate_flights
from ..sim.scenarios import Scenario
from .decisions.isolation import decide, directional_inputs, flight_table
from .decisions.metrics import DEFAULT_BY, cell_metrics, wide
from .decisions.tune import Thresholds, TuneRequest, load_thresholds
from .decisions.tune import tune as tune_payload
from .decisions.tuned_on import scenario_conditions, scenario_mismatch

__all__ = ["design", "tune", "simulate", "rates"]

#: The rates :func:`rates` shows, in this order (each with ``_lo`` / ``_hi``).
RATES = (
    "detection_rate",
    "isolation_accuracy",
    "false_alarm_rate",
    "pre_alarm_rate",
    "lost_control_rate",
    "delay_median",
)


def design(folder: str | Path = "design") -> Design:
    """The design in ``folder``; when it holds none, the default design (the paper's LMI design with the
    IMU-driven residuals, as ``lpvjax design``) is synthesized and saved there first."""
    _configured()
    folder = Path(folder)
    if not (folder / "design.npz").exists():
        from ..design.synthesis import synthesize  # cvxpy: only when a design must be made

        synthesize(DEFAULT_CONFIG).save(folder)
    return load_design(folder)


def tune(
    design: Design,
    far: float = 0.01,
    n: int = 1000,
    *,
    seed: int = 0,
    scenario: str = "fault-free",
    validate_n: int | None = None,
    persistence: int = 1,
    correction: str = Correction.JOINT,
    dtype: str = Dtype.FLOAT32,
) -> Thresholds:
    """Thresholds for a per-flight false-alarm target ``far`` on ``n`` fault-free flights of ``scenario``,
    validated on ``validate_n`` (default ``n``) fresh ones (``lpvjax tune``); the payload, as the file holds it,
    is ``.payload`` (its ``validation`` block has the held-out rate, interval and verdict)."""
    _configured()
    load_scenario(scenario)  # an unknown scenario fails before any flight
    request = TuneRequest(
        n,
        seed,
        far,
        persistence,
        correction,
        validate_n=validate_n,
        scenario=scenario_conditions(scenario),
        scenario_name=scenario,
    )
    payload = tune_payload(design, request, dtype=dtype)
    return Thresholds.of(payload | {"thresholds": np.asarray(payload["thresholds"], float)})


def simulate(
    design: Design,
    scenario: str | Scenario = "paper-faulty",
    *,
    n: int = 1000,
    seed: int = 0,
    thresholds: Thresholds | str | Path | None = None,
    rule: str = DECISION_RULE,
    window: float = DECISION_WINDOW,
    dtype: str = Dtype.FLOAT64,
) -> pd.DataFrame:
    """``n`` closed-loop flights of ``scenario`` (``lpvjax simulate``), one row per flight (its faults, status,
    residual peaks and tracking errors); with ``thresholds``
    (from :func:`tune`, or a file of ``lpvjax tune``; tune them on the scenario flown: other conditions are a
    warning) each flight is decided at them: ``false_alarm``,
    ``pre_alarmed``, ``detected``, ``detection_delay`` (s after onset) and ``isolated`` (the sensor index, by
    ``rule``)."""
    _configured()
    if isinstance(thresholds, (str, Path)):
        thresholds = Thresholds.of(load_thresholds(thresholds, design))
    if thresholds is not None and thresholds.detector != Detector.GOS:
        raise ConfigError("api.simulate decides with the GOS thresholds; tune the GOS (the default detector)")
    opts = SimOptions(
        n=n,
        seed=seed,
        dtype=dtype,
        persistence=DEFAULT_PERSISTENCE if thresholds is None else thresholds.persistence,
    )
    if thresholds is None:
        return flight_table(simulate_flights(design, scenario, opts))
    noise = thresholds.onset_noise
    if rule == Rule.DIRECTIONAL:
        noise = thresholds.require_onset_noise(f"rule {rule!r}", "re-tune, or pass rule='earliest'")
    if isinstance(scenario, str):  # thresholds tuned on other conditions: said, as the command line says it
        mismatch = scenario_mismatch(thresholds.payload, scenario)
        if mismatch:
            warnings.warn(mismatch.removeprefix("warning: "), stacklevel=2)
    res = simulate_flights(design, scenario, opts, thresholds=thresholds.values, onset_noise=noise)
    kw = directional_inputs(design, noise) if rule == Rule.DIRECTIONAL else {}
    dec = decide(res, threshold_column=0, incidence=design.incidence, window=window, rule=rule, **kw)
    return flight_table(res, dec)


def rates(flights: pd.DataFrame, design: Design | None = None, level: float = 0.95) -> pd.DataFrame:
    """Per fault (type, sensor, magnitude; the fault-free flights as ``fault_sensor`` -1): the rates of
    :data:`RATES` with their ``level`` intervals (Wilson; bootstrap for the delay) and the flight counts, from
    decided ``flights`` (:func:`simulate` with thresholds); ``sensor`` names the sensor when ``design`` is
    given."""
    if "detected" not in flights.columns:
        raise ConfigError("rates need decided flights: simulate them with thresholds (api.tune)")
    tracked = list(design.tracked) if design is not None else []
    m = cell_metrics(flights, by=DEFAULT_BY, level=level, tracked=tracked)
    names = [*RATES, "n_total", "n_valid"]
    out = wide(m, DEFAULT_BY, names)
    cols = list(DEFAULT_BY) + ["n_total", "n_valid"]
    cols += [c for r in RATES for c in (r, f"{r}_lo", f"{r}_hi") if c in out.columns]
    out = out[[c for c in cols if c in out.columns]]
    if design is not None:
        names_of = list(design.sensors)
        out.insert(1, "sensor", [names_of[int(k)] if k >= 0 else "" for k in out["fault_sensor"]])
    return out


@functools.cache
def _configured() -> None:
    """JAX set up as the command line sets it, once (64-bit floats available, a device per core)."""
    from ..runtime import configure

    configure()
