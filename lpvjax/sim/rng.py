"""Random streams of the simulator: one key per realization and stream, independent of chunking.

Realization ``r`` of a run with seed ``seed`` uses ``key_r = fold_in(PRNGKey(seed), r)``; stream 0 is
the disturbance (``d_k = a (2 U(fold_in(key_r0, k // hold)) - 1)``, ``U`` a float32 uniform, so float32
and float64 runs see the same disturbance), stream 1 the sensor noise, stream 2 the scenario's random
draws (initial states, fault parameters).  Because every value depends only on ``(seed, r, stream, k)``,
results do not depend on the chunk size or on how many realizations run at once.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["DISTURBANCE", "NOISE", "SCENARIO", "realization_keys", "draw_uniform", "draw_noise",
           "disturbance_sequence", "noise_sequence", "scenario_uniforms"]

#: Stream numbers.
DISTURBANCE, NOISE, SCENARIO = 0, 1, 2


def realization_keys(seed: int, index: np.ndarray, stream: int):
    """Keys ``fold_in(fold_in(PRNGKey(seed), r), stream)`` for every realization index ``r``: ``(N, 2)`` uint32."""
    base = jax.random.PRNGKey(int(seed))
    idx = jnp.asarray(np.asarray(index, dtype=np.int64))
    return jax.vmap(lambda r: jax.random.fold_in(jax.random.fold_in(base, r), stream))(idx)


def draw_uniform(key_d, k, hold: int):
    """Disturbance uniform ``U(fold_in(key_d, k // hold))`` of sample ``k`` (float32)."""
    return jax.random.uniform(jax.random.fold_in(key_d, k // hold), (), dtype=jnp.float32)


def draw_noise(key_n, k, p: int):
    """Standard normal sensor noise ``N(fold_in(key_n, k))`` of sample ``k``: ``(p,)`` float32."""
    return jax.random.normal(jax.random.fold_in(key_n, k), (p,), dtype=jnp.float32)


def disturbance_sequence(seed: int, index: int, n_steps: int, hold: int, amplitude: float) -> np.ndarray:
    """The disturbance ``d_k`` (k = 0..n_steps-1) of realization ``index``, as the simulator draws it (float64)."""
    key = realization_keys(seed, np.array([index]), DISTURBANCE)[0]
    u = jax.vmap(lambda k: draw_uniform(key, k, hold))(jnp.arange(n_steps))
    return amplitude * (2.0 * np.asarray(u, dtype=np.float64) - 1.0)


def noise_sequence(seed: int, index: int, n_steps: int, p: int, std: float) -> np.ndarray:
    """The extra sensor noise ``(n_steps, p)`` of realization ``index`` (zeros when ``std == 0``)."""
    if std == 0:
        return np.zeros((n_steps, p))
    key = realization_keys(seed, np.array([index]), NOISE)[0]
    v = jax.vmap(lambda k: draw_noise(key, k, p))(jnp.arange(n_steps))
    return std * np.asarray(v, dtype=np.float64)


def scenario_uniforms(seed: int, start: int, n: int, m: int) -> np.ndarray:
    """``(n, m)`` uniforms in [0, 1) for realizations ``start..start+n-1`` (stream 2 of each realization)."""
    if m == 0 or n == 0:
        return np.zeros((n, m))
    keys = realization_keys(seed, np.arange(start, start + n), stream=SCENARIO)
    return np.asarray(jax.vmap(lambda k: jax.random.uniform(k, (m,), dtype=np.float64))(keys))
