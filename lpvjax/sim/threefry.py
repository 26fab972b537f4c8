"""The simulator's random numbers for a whole batch at once, with the realizations as the minor axis.

The values are exactly those of :mod:`lpvjax.sim.rng` (``draw_noise`` and ``draw_uniform``, i.e.
``jax.random.normal(fold_in(key, k), (size,), float32)`` and ``jax.random.uniform(fold_in(key, k // hold), (),
float32)`` with JAX's default partitionable Threefry-2x32): the same 20-round hash, the same counters and the same
bits-to-float maps, written out as plain elementwise integer and float operations (the tests compare them bit for
bit).  Only the layout differs, and it is why this module exists: vmapped over realizations, a per-realization
draw of ``size`` numbers is a ``(N, B, size)`` array whose minor axis is ``size``; XLA:CPU vectorizes along the
minor axis, and with 3 or 12 there it ran JAX's rolled hash and ``erf_inv`` 4-8 times slower per number than with
the batch ``N`` there (measured in docs/simulator.md).  Here every array is ``(B, size, N)`` or ``(B, N)``.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jax import lax

__all__ = ["hash2x32", "fold_in", "normals", "uniforms"]

_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))
_PARITY = np.uint32(0x1BD11BDA)
#: ``jax.random.normal``'s open interval: uniforms in ``[nextafter(-1, 0), 1)`` before ``sqrt(2) erf_inv``.
_LO = np.nextafter(np.float32(-1.0), np.float32(0.0))


def _rotl(v, d: int):
    return (v << np.uint32(d)) | (v >> np.uint32(32 - d))


def hash2x32(k1, k2, x1, x2):
    """The Threefry-2x32 hash (20 rounds, JAX's ``threefry2x32_p``) of the counters ``(x1, x2)`` under the key
    ``(k1, k2)``, elementwise over broadcast ``uint32`` arrays: ``(y1, y2)``."""
    ks = (k1, k2, k1 ^ k2 ^ _PARITY)
    x1, x2 = x1 + ks[0], x2 + ks[1]
    for i in range(5):
        for r in _ROTATIONS[i % 2]:
            x1 = x1 + x2
            x2 = x1 ^ _rotl(x2, r)
        x1 = x1 + ks[(i + 1) % 3]
        x2 = x2 + ks[(i + 2) % 3] + np.uint32(i + 1)
    return x1, x2


def fold_in(keys, data):
    """``jax.random.fold_in(key, d)`` for every key and datum: ``keys (N, 2)`` uint32, ``data (B,)`` integers
    -> the two key words, each ``(B, N)``."""
    d = jnp.asarray(data).astype(jnp.uint32)[:, None]
    return hash2x32(keys[None, :, 0], keys[None, :, 1], jnp.zeros_like(d), d)


def _bits(f1, f2, shape_counter):
    """``jax.random.bits(key, shape)`` (32-bit, partitionable): ``y1 ^ y2`` of the counters ``(0, j)``."""
    y1, y2 = hash2x32(f1, f2, jnp.zeros_like(shape_counter), shape_counter)
    return y1 ^ y2


def _unit(bits):
    """JAX's bits-to-uniform map: 23 random mantissa bits in ``[1, 2)``, less one: ``[0, 1)`` float32."""
    fb = lax.shift_right_logical(bits, np.uint32(9)) | np.uint32(0x3F800000)
    return lax.bitcast_convert_type(fb, jnp.float32) - np.float32(1.0)


def normals(keys, ks, size: int):
    """``draw_noise(key_r, k, size)`` of every realization ``r`` and sample ``k``: ``(B, size, N)`` float32.

    Parameters
    ----------
    keys : array (N, 2) uint32
        One stream key per realization (:func:`lpvjax.sim.rng.realization_keys`).
    ks : array (B,) int
        Sample indices.
    size : int
        Normals per sample.
    """
    f1, f2 = fold_in(keys, ks)
    j = jnp.arange(size, dtype=jnp.uint32)[None, :, None]
    u = _unit(_bits(f1[:, None, :], f2[:, None, :], j))
    u = lax.max(_LO, u * (np.float32(1.0) - _LO) + _LO)
    return np.float32(np.sqrt(2.0)) * lax.erf_inv(u)


def uniforms(keys, ks, hold: int):
    """``draw_uniform(key_r, k, hold)`` (the uniform of sample ``k // hold``) of every realization and sample:
    ``(B, N)`` float32."""
    f1, f2 = fold_in(keys, jnp.asarray(ks) // hold)
    return _unit(_bits(f1, f2, jnp.zeros((1, 1), jnp.uint32)))
