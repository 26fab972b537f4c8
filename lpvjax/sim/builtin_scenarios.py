"""The built-in scenarios and the paper's Section 4 values they are made of (the TOML dictionary layout of
:meth:`lpvjax.sim.scenarios.Scenario.from_dict`)."""

from __future__ import annotations

from typing import Any

__all__ = [
    "PAPER_X0",
    "PAPER_XHAT0",
    "PAPER_REFERENCE",
    "PAPER_BIAS",
    "PAPER_SINUSOID",
    "RANDOM_MAGNITUDE",
    "BUILTIN",
]

#: Section 4: x(0) and x_hat(0).
PAPER_X0 = (0.2, 0.5, 0.0, 1.2217) + (0.0,) * 8
PAPER_XHAT0 = (0.2, 0.3) + (0.0,) * 10

#: Paper-like set-point changes (Fig. 6 is not reproducible from the text; project choice):
#: piecewise-constant ``[[time, value], ...]`` per tracked output.
PAPER_REFERENCE = {
    "x": [[0.0, 0.2], [15.0, 1.0], [35.0, 0.0]],
    "y": [[0.0, 0.5], [20.0, -0.5], [40.0, 0.5]],
    "z": [[0.0, 0.0], [5.0, -1.0], [30.0, -2.0]],
    "psi": [[0.0, 1.2217], [25.0, 0.5], [50.0, 1.0]],
}
#: The paper's faults (Section 4): bias on sensor 2 (y) from 45 s, sinusoid on sensor 3 (z)
#: from 12 s to 26 s.  Magnitudes are not printed (Fig. 7e); project choice.
PAPER_BIAS = {"type": "bias", "sensor": "y", "onset": 45.0, "magnitude": 0.5}
PAPER_SINUSOID = {
    "type": "sinusoid",
    "sensor": "z",
    "onset": 12.0,
    "end": 26.0,
    "magnitude": 0.5,
    "frequency": 0.5,
}
#: Magnitude ranges of the ``random`` scenario, by fault type.
RANDOM_MAGNITUDE = {
    "bias": {"uniform": [0.2, 2.0]},
    "drift": {"uniform": [0.02, 0.2]},
    "sinusoid": {"uniform": [0.2, 2.0]},
    "stuck": 0.0,
    "gain": {"uniform": [0.1, 1.0]},
    "intermittent": {"uniform": [0.2, 2.0]},
}

BUILTIN: dict[str, dict[str, Any]] = {
    "fault-free": {
        "description": "no fault; hover at the initial position and yaw (reference = x(0)); Section 4 "
        "initial state and disturbance. The baseline for threshold tuning.",
        "faults": [],
    },
    "paper-fault-free": {
        "description": "no fault; paper-like set-point changes of x, y, z, psi (Fig. 6 conditions)",
        "estimate_init": "fixed",  # the paper's x_hat(0) (paper-notes §21)
        "reference": PAPER_REFERENCE,
        "faults": [],
    },
    "paper-faulty": {
        "description": "Section 4 faults: bias 0.5 on y (sensor 2) from 45 s and sinusoid 0.5 sin(2 pi 0.5 t) on "
        "z (sensor 3) from 12 s to 26 s, paper-like set points. Primary fault (table columns): "
        "the earliest, the z sinusoid.",
        "estimate_init": "fixed",  # the paper's x_hat(0) (paper-notes §21)
        "reference": PAPER_REFERENCE,
        "faults": [PAPER_BIAS, PAPER_SINUSOID],
    },
    "paper-bias": {
        "description": "only the paper's bias fault on y (sensor 2) from 45 s, paper-like set points",
        "estimate_init": "fixed",  # the paper's x_hat(0) (paper-notes §21)
        "reference": PAPER_REFERENCE,
        "faults": [PAPER_BIAS],
    },
    "paper-sinusoid": {
        "description": "only the paper's sinusoid fault on z (sensor 3) from 12 s to 26 s, paper-like set points",
        "estimate_init": "fixed",  # the paper's x_hat(0) (paper-notes §21)
        "reference": PAPER_REFERENCE,
        "faults": [PAPER_SINUSOID],
    },
    "random": {
        "description": "one fault per realization: random sensor, type (bias, drift, sinusoid, stuck, gain, "
        "intermittent), magnitude (type-dependent range) and onset uniform in [20, 50] s; "
        "never ends; hover reference as in fault-free",
        "faults": [
            {
                "type": {"choice": ["bias", "drift", "sinusoid", "stuck", "gain", "intermittent"]},
                "sensor": "any",
                "onset": {"uniform": [20.0, 50.0]},
                "magnitude": RANDOM_MAGNITUDE,
                "frequency": {"uniform": [0.1, 1.0]},
                "duty": 0.5,
            }
        ],
    },
}
