"""Bounds on counts and seeds that every entry point (options, specs, the command line) enforces.

Standard library only, so that the command line's option types can use them without loading NumPy.
"""

from __future__ import annotations

__all__ = ["MAX_REALIZATIONS", "MAX_SEED", "MAX_KEY_SEED", "N_REASON", "SEED_REASON", "SEED_OFFSET"]

#: Most realizations of one run (``n``).  Realization ``r``'s key is ``fold_in(PRNGKey(seed), r)`` and
#: ``fold_in`` takes ``r`` as a 32-bit word (:mod:`lpvjax.sim.rng`): up to this bound every flight has its own
#: key, and every allowed run keeps the keys it always had.  (It is also ~70 days of flights at 700/s.)
MAX_REALIZATIONS = 2**32

#: Why ``n`` is bounded (the end of the message).
N_REASON = (
    "realization r's random key folds r in as a 32-bit word, so beyond 2**32 flights the keys, and the "
    "flights, would repeat"
)

#: What a sweep adds to its seed for the tuning flights (the tuning validates on that + 1).
SEED_OFFSET = 1_000_003

#: Largest seed.  JAX's ``PRNGKey`` takes a signed 64-bit seed, and the seeds derived from one must fit too
#: (``seed + 1`` for held-out validation, ``seed + SEED_OFFSET`` and ``+ 1`` for a sweep's tuning).
MAX_SEED = 2**62 - 1

#: Largest seed the simulator takes (:class:`lpvjax.sim.SimOptions`): JAX's signed 64-bit key seed.
MAX_KEY_SEED = 2**63 - 1

#: Why seeds are bounded (the end of the message).
SEED_REASON = (
    "JAX's random key takes a signed 64-bit seed, and the seeds derived from it (+1 for validation, "
    f"+{SEED_OFFSET} for a sweep's tuning) must fit too"
)
