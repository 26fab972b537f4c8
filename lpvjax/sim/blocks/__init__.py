"""The blocks of the closed loop: small pure modules that :func:`lpvjax.sim.step.step` composes, in order.

Each block is a module with its own state ``State`` (a NamedTuple; ``()`` when the configuration does not use
the block), an ``init`` and an ``update`` (or a few named functions where the loop reads a block twice), and,
where it has traced parameters, a ``Params`` NamedTuple that lives in its field of
:class:`lpvjax.sim.step.Params`.  A block that draws random numbers has a ``draw(cfg, real, ks)`` that
:func:`lpvjax.sim.step.run_batch` calls once per block of samples, for the whole batch (the realizations as the
minor axis, :mod:`lpvjax.sim.threefry`).  Static choices are read from
:class:`~lpvjax.sim.prepare.StepConfig`; nothing here is jitted or vmapped.

=================  ==================================================================================
block              what it holds
=================  ==================================================================================
``disturbance``    the paper's held uniform ``d_k`` (Eq. 33 on the sensors, Eq. 3 on the dynamics)
``sensors``        Eq. 33: ``C x + D_d d + noise + b + D_f f``; state: stuck-at values
``walk``           random-walk sensor error ``b_k``
``gust``           Gauss-Markov gust acceleration ``a_k``
``wind``           Dryden turbulence + mean wind (world velocity ``w_k``), read by the plant's rotor drag
``scheduling``     Eq. 47 weights and the blend of per-vertex products (stateless)
``observer``       LPV observer and GOS bank (Eq. 6-7, 34-35); state ``s``
``yaw_observer``   the yaw-channel observer (paper-notes §24); state ``[psi_hat, r_hat]``
``detector``       detector statistic (GOS / innovation / CUSUM); state: CUSUM
``supervisor``     on-line supervisor (off / bank / accommodate); state: :class:`~lpvjax.sim.supervisor.Supervisor`
``controller``     Eq. 9, input rotation, saturation; state: the integrator of Eq. 8
``plant``          RK4 of the realization's Eq. 3; state ``x``
``evaluation``     streaming accumulators (:mod:`lpvjax.sim.residuals`) and the status
=================  ==================================================================================
"""

from . import (
    controller,
    detector,
    disturbance,
    evaluation,
    gust,
    observer,
    plant,
    scheduling,
    sensors,
    supervisor,
    walk,
    wind,
    yaw_observer,
)

__all__ = [
    "controller",
    "detector",
    "disturbance",
    "evaluation",
    "gust",
    "observer",
    "plant",
    "scheduling",
    "sensors",
    "supervisor",
    "walk",
    "wind",
    "yaw_observer",
]
