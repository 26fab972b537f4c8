"""The IMU measurement model of lpvjax.sim.blocks.imu (closed forms, fixed seeds, x64 by conftest)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lpvjax.design.model import QuadrotorParams, dynamics
from lpvjax.errors import ConfigError
from lpvjax.sim.blocks import imu

NOM = QuadrotorParams()


def test_specific_force_at_hover_and_in_any_attitude():
    # z down, gravity +g e3: f_b = R^T (a - g e3).  Hover (a = 0, level): [0, 0, -g] (thrust up = -z_b)
    x = np.zeros(12)
    xdot = np.asarray(dynamics(x, NOM.hover_input(), NOM))
    np.testing.assert_allclose(xdot[6:9], 0.0, atol=1e-15)
    np.testing.assert_allclose(
        np.asarray(imu.specific_force(jnp.asarray(xdot[6:9]), x[3:6], NOM.g)),
        [0.0, 0.0, -NOM.g],
        rtol=0,
        atol=1e-15,
    )
    # Eq. 3 in any attitude: a = -R e3 u1 / m + g e3, so f_b = [0, 0, -u1 / m] exactly
    rng = np.random.default_rng(1)
    for _ in range(4):
        x = np.concatenate([rng.normal(size=3), rng.uniform(-0.8, 0.8, 3), rng.normal(size=6)])
        u1 = 6.0 + rng.uniform()
        xdot = np.asarray(dynamics(x, np.array([u1, 0.1, -0.1, 0.0]), NOM))
        f = np.asarray(imu.specific_force(jnp.asarray(xdot[6:9]), jnp.asarray(x[3:6]), NOM.g))
        np.testing.assert_allclose(f, [0.0, 0.0, -u1 / NOM.mass], rtol=0, atol=1e-13)
        np.testing.assert_allclose(imu.specific_force_np(xdot[6:9], x[3:6], NOM.g), f, rtol=0, atol=1e-13)


def test_measure_without_errors_reads_the_truth():
    prm = imu.imu_params(imu.parse_imu({"preset": "ideal"}), dt=0.01)
    x = np.concatenate([np.zeros(3), [0.2, 0.1, -0.1], [1.0, 0.0, 0.0], [0.01, -0.02, 0.03]])
    xdot = np.asarray(dynamics(x, NOM.hover_input(), NOM))
    b, y = imu.measure_state(
        prm, imu.turn_on(prm, jnp.ones(6)), jnp.asarray(x), jnp.asarray(xdot), NOM.g, jnp.ones(12)
    )
    np.testing.assert_array_equal(np.asarray(b), 0.0)
    np.testing.assert_allclose(np.asarray(y[3:]), x[9:12], rtol=0, atol=1e-15)  # gyro: p, q, r
    np.testing.assert_allclose(np.asarray(y[:3]), [0, 0, -NOM.g], rtol=0, atol=1e-14)  # thrust m g


def _run(prm, f_b, omega, n0, normals):
    def one(n0_, nk):
        def body(b, xs):
            return imu.measurement(prm, b, *xs)

        return jax.lax.scan(body, imu.turn_on(prm, n0_), (f_b, omega, nk))[1]

    return jax.jit(jax.vmap(one))(n0, normals)


def test_random_walk_bias_variance_and_white_noise_std():
    # B = 6e-3 m/s^3/sqrt(Hz) (px4_sitl accelerometer), dt = 0.01, K = 100 samples: b_K - b_0 has variance
    # B^2 K dt = 3.6e-7; the white noise std is N / sqrt(dt).  2000 flights: the variance's relative std error
    # is sqrt(2 / 2000) = 3 %, tolerance 12 %
    spec = imu.parse_imu({"accel_bias0": 0.0, "gyro_bias0": 0.0})
    dt, K, n = 0.01, 100, 2000
    prm = imu.imu_params(spec, dt)
    rng = np.random.default_rng(3)
    normals = rng.standard_normal((n, K + 1, 12))
    zero = jnp.zeros((K + 1, 3))
    y = np.asarray(_run(prm, zero, zero, jnp.zeros((n, 6)), jnp.asarray(normals)))
    bias_K = np.cumsum(normals[:, :K, 6:] * np.asarray(prm.walk), axis=1)[:, -1]  # b_K (b_0 = 0)
    # the measurement at K minus its white noise is b_K
    np.testing.assert_allclose(
        y[:, K] - np.asarray(prm.white) * normals[:, K, :6], bias_K, rtol=0, atol=1e-14
    )
    B = np.array(spec["accel_bias_walk"] + spec["gyro_bias_walk"])
    np.testing.assert_allclose(bias_K.var(axis=0), B**2 * K * dt, rtol=0.12)
    np.testing.assert_allclose(y[:, 0].std(axis=0), np.asarray(prm.white), rtol=0.06)  # b_0 = 0
    np.testing.assert_allclose(np.asarray(prm.white)[:3], 4e-3 / math.sqrt(dt), rtol=1e-12)


def test_jax_matches_the_numpy_reference_and_the_stream():
    spec = imu.parse_imu({"preset": "px4_sitl", "gyro_noise": [1e-3, 2e-3, 3e-3]})
    prm = imu.imu_params(spec, 0.005)
    K = 50
    n0, nk = imu.imu_normals(seed=2, index=5, n_steps=K)
    assert n0.shape == (6,) and nk.shape == (K, 12)
    n0b, nkb = imu.imu_normals(seed=2, index=6, n_steps=K)
    assert not np.array_equal(nk, nkb) and not np.array_equal(n0, n0b)
    rng = np.random.default_rng(4)
    f_b, omega = rng.normal(size=(K, 3)), rng.normal(size=(K, 3))
    got = np.asarray(
        _run(prm, jnp.asarray(f_b), jnp.asarray(omega), jnp.asarray(n0[None]), jnp.asarray(nk[None]))
    )[0]
    np.testing.assert_allclose(got, imu.reference_sequence(prm, f_b, omega, n0, nk), rtol=0, atol=1e-12)


def test_presets_and_overrides():
    spec = imu.parse_imu({})
    assert spec["gyro_noise"] == pytest.approx((2 * 35 / 3600 * math.pi / 180,) * 3)  # 3.39e-4 rad/s/sqrt(Hz)
    assert spec["accel_bias0"] == pytest.approx((0.196,) * 3)
    spec = imu.parse_imu({"accel_noise": [1e-3, 2e-3, 3e-3]})
    assert spec["accel_noise"] == (1e-3, 2e-3, 3e-3) and spec["gyro_noise"][0] == pytest.approx(
        3.3937e-4, rel=1e-4
    )


F = "scenario.sensors.imu"


@pytest.mark.parametrize(
    "obj, msg",
    [
        ("px4", f"{F} must be a table"),
        ({"accel_nosie": 1e-3}, f"{F}: unknown keys ['accel_nosie']"),
        ({"preset": "mems"}, f"{F}.preset: unknown preset 'mems'"),
        ({"accel_noise": -1e-3}, f"{F}.accel_noise must be a finite number >= 0"),
        ({"gyro_bias_walk": [1e-5, 1e-5]}, f"{F}.gyro_bias_walk must be one number or [x, y, z]"),
        ({"gyro_bias0": [0.0, "a", 0.0]}, f"{F}.gyro_bias0[1] must be a finite number >= 0"),
        ({"accel_bias_walk": float("nan")}, f"{F}.accel_bias_walk must be a finite number >= 0"),
    ],
)
def test_imu_table_errors_name_the_field(obj, msg):
    with pytest.raises(ConfigError) as exc:
        imu.parse_imu(obj)
    assert msg in str(exc.value)
