"""Fault signals of Eq. 33 against closed forms, and their validation."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lpvjax.errors import ConfigError
from lpvjax.sim.faults import (
    FAULT_CODE,
    apply_faults,
    check_fault_arrays,
    fault_values,
    onset_step,
    to_params,
)

DT, K = 0.01, 1000


def _slot(type_, sensor=1, onset=2.0, end=math.inf, magnitude=0.7, frequency=1.5, duty=0.3):
    f = {
        "type": np.array([[FAULT_CODE[type_]]]),
        "sensor": np.array([[sensor]]),
        "onset": np.array([[onset]]),
        "end": np.array([[end]]),
        "magnitude": np.array([[magnitude]]),
        "frequency": np.array([[frequency]]),
        "duty": np.array([[duty]]),
    }
    fp = to_params(f, DT, K, np.float64)
    return jax.tree_util.tree_map(lambda a: jnp.asarray(a[0]), fp)


def _run(fp, y_clean):
    """Scan fault_values over K samples with a given fault-free sensor signal (K,)."""

    def body(stuck, k):
        t = k * DT
        f, stuck = fault_values(fp, k, t, jnp.asarray(y_clean)[k][None], stuck)
        return stuck, f[0]

    _, f = jax.lax.scan(body, jnp.full((1,), y_clean[0]), jnp.arange(K))
    return np.asarray(f)


T = np.arange(K) * DT
Y = np.sin(0.7 * T) + 0.1 * T  # a fault-free sensor signal


def test_onset_step_rounding():
    # 45.0 / 0.01 is 4500 whatever the float rounding; inf never
    assert onset_step(45.0, 0.01, 6000) == 4500
    assert onset_step(0.0, 0.01, 6000) == 0
    assert onset_step(0.015, 0.01, 6000) == 2
    assert onset_step(np.inf, 0.01, 6000) == 6001


@pytest.mark.parametrize("type_", ["bias", "drift", "sinusoid", "gain", "intermittent", "stuck"])
def test_signal_closed_form(type_):
    onset, end = 2.0, 7.5
    f = _run(_slot(type_, onset=onset, end=end), Y)
    act = (T >= onset - 1e-9) & (T < end - 1e-9)
    tau = T - onset
    a, fr, duty = 0.7, 1.5, 0.3
    k_on = int(round(onset / DT))
    expected = {
        "bias": np.full(K, a),
        "drift": a * tau,
        "sinusoid": a * np.sin(2 * np.pi * fr * tau),
        "gain": a * Y,
        "intermittent": np.where(np.mod(fr * tau, 1.0) < duty, a, 0.0),
        "stuck": Y[k_on - 1] - Y,
    }[type_]
    np.testing.assert_allclose(f[act], expected[act], rtol=0, atol=1e-12)
    assert np.all(f[~act] == 0.0)


def test_stuck_holds_last_value_and_apply_adds_on_the_right_sensor():
    f = {
        "type": np.array([[FAULT_CODE["stuck"], FAULT_CODE["bias"], FAULT_CODE["none"]]]),
        "sensor": np.array([[2, 2, 0]]),
        "onset": np.array([[1.0, 3.0, np.inf]]),
        "end": np.array([[np.inf, 4.0, np.inf]]),
        "magnitude": np.array([[0.0, 0.25, 9.0]]),
        "frequency": np.zeros((1, 3)),
        "duty": np.full((1, 3), 0.5),
    }
    fp = jax.tree_util.tree_map(lambda a: jnp.asarray(a[0]), to_params(f, DT, K, np.float64))
    ys = np.stack([np.cos(T), np.sin(T), 1.0 + T, -T], axis=1)

    def body(stuck, k):
        y, _, stuck = apply_faults(fp, k, k * DT, jnp.asarray(ys)[k], stuck)
        return stuck, y

    _, y = jax.lax.scan(body, jnp.asarray(ys[0][[2, 2, 0]]), jnp.arange(K))
    y = np.asarray(y)
    np.testing.assert_array_equal(y[:, [0, 1, 3]], ys[:, [0, 1, 3]])  # other sensors untouched
    held = ys[99, 2]  # last pre-onset value (t = 0.99)
    stuck_part = np.where(T >= 1.0 - 1e-9, held, ys[:, 2])
    bias_part = np.where((T >= 3.0 - 1e-9) & (T < 4.0 - 1e-9), 0.25, 0.0)
    np.testing.assert_allclose(y[:, 2], stuck_part + bias_part, atol=1e-12)


def _one(type="none", sensor=-1, onset=math.inf, end=math.inf, magnitude=0.0, frequency=0.0, duty=0.5):
    """One fault slot in the array layout of ``check_fault_arrays``."""
    return {
        "type": np.asarray([[FAULT_CODE.get(type, -1)]]),
        "sensor": np.asarray([[sensor]]),
        "onset": np.asarray([[onset]]),
        "end": np.asarray([[end]]),
        "magnitude": np.asarray([[magnitude]]),
        "frequency": np.asarray([[frequency]]),
        "duty": np.asarray([[duty]]),
    }


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"sensor": 4}, "sensor"),
        ({"sensor": -1}, "sensor"),
        ({"onset": 60.0}, "onset"),
        ({"onset": 5.0}, "onset"),  # before eval_start
        ({"end": 20.0, "onset": 30.0}, "end"),
        ({"type": "sinusoid", "magnitude": -1.0}, "magnitude"),
        ({"type": "sinusoid", "frequency": 0.0}, "frequency"),
        ({"type": "gain", "magnitude": -2.0}, "magnitude"),
        ({"type": "intermittent", "frequency": 1.0, "duty": 0.0}, "duty"),
        ({"type": "bogus"}, "type"),
    ],
)
def test_validation_names_the_field(kw, field):
    args = {"type": "bias", "sensor": 1, "onset": 20.0, "magnitude": 0.5} | kw
    with pytest.raises(ConfigError, match=rf"fault\[0\]\.{field}"):
        check_fault_arrays(_one(**args), 4, 60.0, 10.0, field="fault")


def test_valid_faults_pass_and_negative_bias_is_allowed():
    for f in (
        _one("bias", 0, 12.0, magnitude=-0.5),
        _one("drift", 3, 12.0, 30.0, magnitude=-0.01),
        _one("none"),
    ):
        check_fault_arrays(f, 4, 60.0, 10.0)
    # the validated negative bias is applied as a negative offset from its onset on
    fp = to_params(_one("bias", 0, 12.0, magnitude=-0.5), 0.01, 6000, np.float64)
    y = np.zeros(4)
    for k, want in ((1199, 0.0), (1200, -0.5), (5999, -0.5)):
        yk, _, _ = apply_faults(
            jax.tree_util.tree_map(lambda a: jnp.asarray(a[0]), fp),
            jnp.asarray(k),
            jnp.asarray(k * 0.01),
            jnp.asarray(y),
            jnp.zeros(1),
        )
        np.testing.assert_allclose(np.asarray(yk), [want, 0.0, 0.0, 0.0], atol=1e-15)
    check_fault_arrays({"type": np.zeros((3, 0), int)}, 4, 60.0, 10.0)
