"""Random streams of the simulator: one key per realization and stream, independent of chunking.

Realization ``r`` of a run with seed ``seed`` uses ``key_r = fold_in(PRNGKey(seed), r)``; stream 0 is
the disturbance (``d_k = a (2 U(fold_in(key_r0, k // hold)) - 1)``, ``U`` a float32 uniform, so float32
and float64 runs see the same disturbance), stream 1 the sensor noise, stream 2 the scenario's random
draws (initial states, fault parameters), stream 3 the plant parameters, stream 4 the random-walk sensor
error, stream 5 the wind gust (:mod:`lpvjax.sim.uncertainty`), stream 6 the Dryden turbulence's normals (five per
sample, :mod:`lpvjax.sim.blocks.wind`), stream 7 the per-flight wind draws on the host (mean speed, direction, drag
coefficients: :mod:`lpvjax.sim.blocks.wind`), stream 8 the IMU's white noise and bias increments (:mod:`lpvjax.sim.blocks.imu`), stream 9 the attitude
estimate's error (:mod:`lpvjax.sim.blocks.imu`); a block outside the core loop declares its own (``STREAM``,
checked unique by :func:`lpvjax.sim.blocks.check_streams`).
Because every value depends only on ``(seed, r, stream, k)``, results do not depend on the chunk size or on how many realizations run at once.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "DISTURBANCE",
    "NOISE",
    "SCENARIO",
    "PLANT",
    "WALK",
    "GUST",
    "realization_keys",
    "draw_uniform",
    "draw_noise",
    "disturbance_sequence",
    "noise_sequence",
    "walk_sequence",
    "gust_sequence",
    "scenario_uniforms",
    "TURBULENCE",
    "WIND_DRAW",
    "IMU",
    "TILT",
    "CORE_STREAMS",
]

#: Stream numbers.
DISTURBANCE, NOISE, SCENARIO, PLANT, WALK, GUST = 0, 1, 2, 3, 4, 5
#: Streams of the wind, rotor-drag and IMU models (appended: the streams above do not move).
TURBULENCE, WIND_DRAW, IMU = 6, 7, 8
#: Stream of the attitude-estimate error the IMU-driven residual generator rotates by (lpvjax.sim.blocks.imu).
TILT = 9
#: The streams above; a block that declares its own (``STREAM``, :mod:`lpvjax.sim.blocks.base`) takes another.
CORE_STREAMS = (DISTURBANCE, NOISE, SCENARIO, PLANT, WALK, GUST, TURBULENCE, WIND_DRAW, IMU, TILT)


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


def _normals(seed: int, index: int, stream: int, n_steps: int, size: int) -> np.ndarray:
    key = realization_keys(seed, np.array([index]), stream)[0]
    return np.asarray(jax.vmap(lambda k: draw_noise(key, k, size))(jnp.arange(n_steps)), dtype=np.float64)


def noise_sequence(seed: int, index: int, n_steps: int, p: int, std) -> np.ndarray:
    """The extra sensor noise ``(n_steps, p)`` of realization ``index`` (``std``: scalar or ``(p,)``; zeros
    when every level is 0)."""
    std = np.broadcast_to(np.asarray(std, float), (p,))
    if not np.any(std > 0):
        return np.zeros((n_steps, p))
    return std * _normals(seed, index, NOISE, n_steps, p)


def walk_sequence(seed: int, index: int, n_steps: int, p: int, std, dt: float) -> np.ndarray:
    """The random-walk sensor error ``b_k`` ``(n_steps, p)``: ``b_0 = 0``, ``b_{k+1} = b_k + std sqrt(dt) n_k``."""
    std = np.broadcast_to(np.asarray(std, float), (p,))
    if not np.any(std > 0):
        return np.zeros((n_steps, p))
    inc = std * np.sqrt(dt) * _normals(seed, index, WALK, n_steps, p)
    return np.concatenate([np.zeros((1, p)), np.cumsum(inc[:-1], axis=0)])


def gust_sequence(seed: int, index: int, n_steps: int, phi: float, q, s0) -> np.ndarray:
    """The gust acceleration ``a_k`` ``(n_steps, 3)``: ``a_0 = s0 n_0``, ``a_{k+1} = phi a_k + q n_{k+1}``."""
    n = _normals(seed, index, GUST, n_steps, 3)
    a = np.zeros((n_steps, 3))
    a[0] = np.asarray(s0) * n[0]
    for k in range(1, n_steps):
        a[k] = phi * a[k - 1] + np.asarray(q) * n[k]
    return a


def scenario_uniforms(seed: int, start: int, n: int, m: int, stream: int = SCENARIO) -> np.ndarray:
    """``(n, m)`` float64 uniforms in [0, 1) for realizations ``start..start+n-1`` (host draws: stream 2 of each
    realization, the scenario's fault parameters and initial states; :data:`PLANT` for the plant parameters)."""
    if m == 0 or n == 0:
        return np.zeros((n, m))
    keys = realization_keys(seed, np.arange(start, start + n), stream=stream)
    return np.asarray(jax.vmap(lambda k: jax.random.uniform(k, (m,), dtype=np.float64))(keys))
