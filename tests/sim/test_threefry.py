"""The batch-minor draws of lpvjax.sim.threefry against JAX's own per-realization draws (lpvjax.sim.rng), bit for bit."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lpvjax.sim import threefry
from lpvjax.sim.rng import IMU, NOISE, draw_noise, draw_uniform, realization_keys


@pytest.mark.parametrize("size", [1, 3, 12])
def test_normals_are_jax_normals_of_the_folded_keys(size):
    keys = realization_keys(11, np.arange(3, 10), NOISE)
    ks = jnp.asarray(np.r_[0, 1, 2, 99, 100, 5999, 123456, 2**31 - 1], jnp.int32)
    ref = jax.vmap(lambda key: jax.vmap(lambda k: draw_noise(key, k, size))(ks))(keys)  # (N, B, size)
    got = jax.jit(threefry.normals, static_argnums=2)(keys, ks, size)  # (B, size, N)
    assert got.shape == (ks.size, size, keys.shape[0]) and got.dtype == jnp.float32
    np.testing.assert_array_equal(np.transpose(np.asarray(got), (2, 0, 1)), np.asarray(ref))


@pytest.mark.parametrize("hold", [1, 7])
def test_uniforms_are_jax_uniforms_of_the_held_samples(hold):
    keys = realization_keys(2, np.arange(6), IMU)
    ks = jnp.arange(0, 300, 13, dtype=jnp.int32)
    ref = jax.vmap(lambda key: jax.vmap(lambda k: draw_uniform(key, k, hold))(ks))(keys)  # (N, B)
    got = np.asarray(jax.jit(threefry.uniforms, static_argnums=2)(keys, ks, hold))
    np.testing.assert_array_equal(got.T, np.asarray(ref))
    assert np.all((got >= 0) & (got < 1)) and np.unique(got).size > got.size // (2 * hold)


def test_hash_is_the_threefry_known_answer():
    """Threefry-2x32, 20 rounds: the Random123 known-answer vector (key and counter all ones)."""
    ones = np.uint32(0xFFFFFFFF)
    y = threefry.hash2x32(*(jnp.asarray(ones) for _ in range(4)))
    assert [int(v) for v in y] == [0x1CB996FC, 0xBB002BE7]
