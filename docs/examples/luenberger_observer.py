"""A plain Luenberger observer and GOS bank designed with python-control, for ``lpvjax import-control``.

    lpvjax import-control docs/examples/luenberger_observer.py --base design --out design-luenberger
    lpvjax sweep --design design-luenberger --out results-luenberger

The contract (docs/interop.md): ``systems(base)`` gets the base design's exported systems by name
(``plant_v0``, ``bank0_model_v0``, ..., and ``"design"``, the base Design) and returns the systems to import.
Here every observer is ``x_hat' = A x_hat + B mu~ + L (y - C x_hat)`` with ``L`` from ``control.place`` on
vertex 0's model (the heading-frame vertices coincide); the controller is the base's.
"""

import warnings

import control
import numpy as np

#: Observer poles (1/s): a textbook choice, faster than the LMI design's (slowest -0.38), well damped.
MAIN_POLES = -np.linspace(1.0, 2.1, 12)


def luenberger(model, poles, Q, name, inputs, outputs):
    """``z' = (A - L C) z + B mu~ + L y``, estimate ``Q z``; ``model`` has inputs ``[mu~; d]``."""
    A, C = model.A, model.C
    m = model.ninputs - 1  # the last input is the disturbance d
    with (
        warnings.catch_warnings()
    ):  # scipy's place_poles: its robustness iteration, not the placement, stops early
        warnings.filterwarnings("ignore", message="Convergence was not reached")
        L = control.place(A.T, C.T, poles).T
    B = np.hstack([model.B[:, :m], L])
    D = np.zeros((Q.shape[0], B.shape[1]))
    return control.ss(A - L @ C, B, Q, D, inputs=inputs, outputs=outputs, name=name)


def systems(base):
    design = base["design"]
    plant = base["plant_v0"]
    mu = plant.input_labels[:-1]  # mu_u1, mu_vx, mu_vy, mu_u4
    n = plant.nstates
    observer = luenberger(
        plant,
        MAIN_POLES,
        np.eye(n),
        "luenberger",
        mu + plant.output_labels,
        [f"xhat_{s}" for s in plant.state_labels],
    )
    bank = {}
    for k, sensor in enumerate(design.sensors):
        model = base[f"bank{k}_model_v0"]  # the quotient that the sensors other than k can see
        Q = design.bank[k].Q  # zeta = Q^T xi
        poles = -np.linspace(1.0, 2.1, model.nstates)
        bank[sensor] = luenberger(
            model,
            poles,
            Q,
            f"luenberger_without_{sensor}",
            mu + model.output_labels,
            [f"xhat{k}_{s}" for s in plant.state_labels],
        )
    return {"observer": observer, "bank": bank}
