"""Offline layer: the quadrotor model, its LPV coordinates, and the LMI synthesis of observers and controller.

=====================  ==========================================================================
module                 what it holds (paper equations)
=====================  ==========================================================================
``model``              Table 1 quadrotor, Eq. 1-3 (shared with the simulator)
``lpv``                Eq. 4-5 vertex models, Eq. 47 scheduling, design coordinates (shared)
``lmi``                cvxpy/Clarabel solve with SCS fallback, margins, identical-vertex grouping
``observer``           Eq. 6-21, Theorem 1 and Corollary 1 (H-infinity observer, disk poles)
``bank``               Eq. 33-35, Table 2 (GOS bank on observable quotients, incidence matrix)
``controller``         Eq. 8-9, 36-46, Theorem 2, Corollary 2 (comparator-integrator controller)
``certificates``       independent checks of a finished design (eigenvalues, H-infinity, Lyapunov)
``file``               :class:`DesignConfig`, :class:`Design`, ``load_design`` (the design file)
``synthesis``          ``synthesize``: the pipeline from config to certified design
=====================  ==========================================================================

``model``, ``lpv`` and ``file`` need only NumPy/JAX; the simulator imports them.  The names that need
cvxpy (``synthesize`` and the LMI modules) are loaded on first use, so importing :mod:`lpvjax.sim`
never imports cvxpy.
"""

from __future__ import annotations

import importlib
from typing import Any

from .file import LAYOUT_VERSION, Design, DesignConfig, load_design, parse_floats
from .lpv import LPVModel, build_lpv, from_design_state, scheduling, to_design_input, to_design_state, \
    to_physical_input
from .model import N_INPUTS, N_STATES, STATE_NAMES, QuadrotorParams, dynamics, rk4_step

_LAZY = {
    "synthesize": "synthesis", "synthesize_observer": "observer", "ObserverGains": "observer",
    "synthesize_bank": "bank", "BankMember": "bank", "incidence_matrix": "bank", "isolability": "bank",
    "synthesize_controller": "controller", "ControllerGains": "controller",
    "verify_arrays": "certificates", "Report": "certificates",
}

__all__ = ["LAYOUT_VERSION", "Design", "DesignConfig", "load_design", "parse_floats", "LPVModel", "build_lpv",
           "from_design_state", "scheduling", "to_design_input", "to_design_state", "to_physical_input",
           "N_INPUTS", "N_STATES", "STATE_NAMES", "QuadrotorParams", "dynamics", "rk4_step", *_LAZY]


def __getattr__(name: str) -> Any:  # PEP 562: cvxpy-backed names on first use
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
