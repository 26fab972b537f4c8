"""Offline layer: the quadrotor model, its LPV coordinates, and the LMI synthesis of observers and controller.

=====================  ==========================================================================
module                 what it holds (paper equations)
=====================  ==========================================================================
``params``             state and input names, Table 1 parameters (light: no JAX)
``model``              Table 1 quadrotor, Eq. 1-3 (shared with the simulator)
``lpv``                Eq. 4-5 vertex models, Eq. 47 scheduling, design coordinates (shared)
``lmi``                cvxpy/Clarabel solve with SCS fallback, margins, identical-vertex grouping
``observer``           Eq. 6-21, Theorem 1 and Corollary 1 (H-infinity observer, disk poles)
``bank``               Eq. 33-35, Table 2 (GOS bank on observable quotients, incidence matrix)
``controller``         Eq. 8-9, 36-46, Theorem 2, Corollary 2 (comparator-integrator controller)
``certificates``       independent checks of a finished design (eigenvalues, H-infinity, Lyapunov)
``directions``         fault directions of the bank: the residual jump per unit sensor bias (Eq. 34-35)
``parts``              the typed parts a :class:`Design` holds (model, observer, bank members, controller,
                       yaw observer, kinematic filter; NumPy only)
``file``               :class:`DesignConfig`, :class:`Design`, ``load_design``: the design file, the one mapping
                       of the parts to and from the ``design.npz`` keys
``resolve``            ``resolve_design``: how a command finds its design, or makes the default one once
``synthesis``          ``synthesize``: the pipeline from config to certified design
``loop``               the linear closed loop at frozen scheduling, observer condition, error systems (NumPy)
``control_export``     the design as named python-control systems (``to_control``, ``save_systems``)
``control_import``     a design from python-control systems (``from_control``, ``import_file``)
=====================  ==========================================================================

``params``, ``model``, ``lpv``, ``parts``, ``directions`` and ``file`` need only NumPy/JAX; the simulator imports them.  Every name
is loaded on first use, so importing :mod:`lpvjax.sim` never imports cvxpy and the CLI's defaults
(``params``, ``file``) never import JAX.
"""

from __future__ import annotations

from ..lazy import lazy_attributes

#: Every public name -> the module that defines it, imported on first use (PEP 562): importing
#: ``lpvjax.design.file`` (the CLI's defaults) then loads neither JAX nor cvxpy.
_LAZY = {
    "LAYOUT_VERSION": "file",
    "Design": "file",
    "DesignConfig": "file",
    "load_design": "file",
    "parse_floats": "file",
    "missing_arrays": "file",
    "as_design": "file",
    "LPVDesign": "parts",
    "ObserverDesign": "parts",
    "MemberDesign": "parts",
    "ControllerDesign": "parts",
    "YawDesign": "parts",
    "KinematicFilterDesign": "parts",
    "LPVModel": "lpv",
    "build_lpv": "lpv",
    "from_design_state": "lpv",
    "scheduling": "lpv",
    "to_design_input": "lpv",
    "to_design_state": "lpv",
    "to_physical_input": "lpv",
    "N_INPUTS": "params",
    "N_STATES": "params",
    "STATE_NAMES": "params",
    "QuadrotorParams": "params",
    "dynamics": "model",
    "rk4_step": "model",
    "synthesize": "synthesis",
    "resolve_design": "resolve",
    "DEFAULT_DESIGN_DIR": "file",
    "synthesize_observer": "observer",
    "ObserverGains": "observer",
    "synthesize_bank": "bank",
    "BankMember": "bank",
    "incidence_matrix": "bank",
    "isolability": "bank",
    "synthesize_controller": "controller",
    "ControllerGains": "controller",
    "verify_arrays": "certificates",
    "verify_design": "certificates",
    "certify": "certificates",
    "Report": "certificates",
    "fault_directions": "directions",
    "to_control": "control_export",
    "save_systems": "control_export",
    "load_systems": "control_export",
    "from_control": "control_import",
    "import_file": "control_import",
}

__all__ = list(_LAZY)  # pyright: ignore[reportUnsupportedDunderAll]  # the names are listed once, in _LAZY


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY)  # PEP 562: every name on first use
