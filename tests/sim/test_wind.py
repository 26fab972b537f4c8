"""Dryden turbulence and the wind table (closed forms, fixed seeds, x64 by conftest)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.linalg import expm

from lpvjax.errors import ConfigError
from lpvjax.sim.blocks import wind as dryden
from lpvjax.sim.blocks.wind import (
    DrydenParams,
    autocorrelation,
    draw_wind,
    dryden_params,
    effective_speed,
    filter_matrices,
    low_altitude,
    parse_wind,
    turbulence_normals,
    wind_params,
)

KT = 1852.0 / 3600.0


def _one(p: DrydenParams, i: int = 0) -> DrydenParams:
    return DrydenParams(*(np.asarray(a)[i] for a in p))


def test_mil_f_8785c_low_altitude_numbers():
    # light turbulence (W20 = 15 kt) at 10 m = 32.81 ft: sigma_w = 0.1 W20, L_w = h,
    # sigma_u / sigma_w = (0.177 + 0.000823 h)^-0.4 = 1.889, L_u = h (0.177 + 0.000823 h)^-1.2 = 221.0 ft
    sigma, length = low_altitude(15.0, 10.0)
    assert sigma[2] == pytest.approx(1.5 * KT, rel=1e-12) == pytest.approx(0.7717, abs=1e-4)
    assert sigma[0] == sigma[1] == pytest.approx(1.4574, abs=1e-4)  # the 1.46 m/s
    assert length[0] == length[1] == pytest.approx(67.366, abs=1e-3)  # the 67 m
    assert length[2] == pytest.approx(10.0, rel=1e-12)
    for w20 in dryden.PRESETS.values():  # intensities scale with W20
        s, L = low_altitude(w20, 10.0)
        np.testing.assert_allclose(s, sigma * w20 / 15.0, rtol=1e-12)
        np.testing.assert_allclose(L, length, rtol=1e-12)
    assert dryden.PRESETS == {"light": 15.0, "moderate": 30.0, "severe": 45.0}


@pytest.mark.parametrize("speed, dt", [(1.0, 0.01), (5.0, 0.01), (0.05, 0.001), (30.0, 0.5)])
def test_filters_are_stationary_with_the_dryden_variance_and_autocorrelation(speed, dt):
    sigma, length = low_altitude(30.0, 20.0)
    Phi, Gam, C = (a[0] for a in filter_matrices(sigma[None], length[None], np.array([speed]), dt))
    # P = I solves P = Phi P Phi^T + Gamma Gamma^T and Phi is stable, so P = I is THE stationary covariance
    np.testing.assert_allclose(Phi @ Phi.T + Gam @ Gam.T, np.eye(5), rtol=0, atol=2e-15)
    assert np.max(np.abs(np.linalg.eigvals(Phi))) < 1.0
    np.testing.assert_allclose(np.diag(C @ C.T), sigma**2, rtol=1e-14)  # stationary variance sigma^2
    # exact discretization: the output's autocovariance at the lags k dt is Dryden's (u, v, w)
    lags = np.array([0, 1, 7, 50, 400])
    cov = np.stack([np.diag(C @ np.linalg.matrix_power(Phi, int(k)) @ C.T) for k in lags])
    np.testing.assert_allclose(
        cov / sigma**2, autocorrelation(sigma, length, speed, lags * dt) / sigma**2, rtol=0, atol=1e-12
    )


def test_discrete_noise_equals_van_loan():
    # v-axis filter in controllable canonical form, x1' = x2, x2' = -a^2 x1 - 2a x2 + w (w of intensity pi),
    # y = K (a^2 x1 + sqrt(3) a x2): Van Loan's expm gives Phi and Q, which the closed forms equal in the
    # scaled coordinates x = D x~, D = sqrt(pi / (4a)) diag(1/a, 1)
    sigma, length, V, dt = 1.3, 40.0, 3.0, 0.02
    a, q = V / length, math.pi
    A = np.array([[0.0, 1.0], [-a * a, -2 * a]])
    M = expm(np.block([[-A, q * np.array([[0.0, 0.0], [0.0, 1.0]])], [np.zeros((2, 2)), A.T]]) * dt)
    Phi_vl = M[2:, 2:].T
    Q_vl = Phi_vl @ M[:2, 2:]
    D = math.sqrt(q / (4 * a)) * np.diag([1 / a, 1.0])
    Phi, Gam, C = (
        x[0] for x in filter_matrices(np.full((1, 3), sigma), np.full((1, 3), length), np.array([V]), dt)
    )
    Di = np.linalg.inv(D)
    np.testing.assert_allclose(Di @ Phi_vl @ D, Phi[1:3, 1:3], rtol=0, atol=1e-14)
    Qs = Di @ Q_vl @ Di.T
    np.testing.assert_allclose(Gam[1:3, 1:3] @ Gam[1:3, 1:3].T, Qs, rtol=1e-9, atol=0)
    K = sigma * math.sqrt(length / (math.pi * V))
    np.testing.assert_allclose(K * np.array([a * a, math.sqrt(3) * a]) @ D, C[1, 1:3], rtol=1e-13)


def test_sample_std_and_autocorrelation_match_dryden():
    # 4096 flights of 20 s at dt = 0.1, V = 5 m/s, stationary start; direction 0, no mean wind: world x, y, z are
    # u, v, w.  Autocovariances pooled over time and flights; the estimator's std error is about
    # sigma^2 / sqrt(4096 * 20 s / (2 L / V)) <= 0.02 sigma^2 for u (L/V = 13.5 s), tolerance 0.07 sigma^2
    sigma, length = low_altitude(15.0, 10.0)
    n, K, dt, V = 4096, 200, 0.1, 5.0
    prm = dryden_params(
        np.broadcast_to(sigma, (n, 3)),
        np.broadcast_to(length, (n, 3)),
        np.full(n, V),
        np.zeros(n),
        np.zeros(n),
        dt,
    )
    normals = np.random.default_rng(7).standard_normal((n, K, 5))
    w = np.asarray(jax.jit(jax.vmap(dryden.turbulence_sequence))(prm, jnp.asarray(normals)))
    np.testing.assert_allclose(w.std(axis=(0, 1)), sigma, rtol=0.05)
    for lag_s in (1.0, 2.0, 5.0, 10.0):
        k = int(round(lag_s / dt))
        c = np.mean(w[:, :-k] * w[:, k:], axis=(0, 1))
        np.testing.assert_allclose(
            c / sigma**2, autocorrelation(sigma, length, V, lag_s) / sigma**2, atol=0.07
        )


def test_jax_sequence_matches_the_numpy_reference():
    spec = parse_wind({"preset": "moderate", "altitude": 15.0, "mean_speed": 3.0, "direction": 30.0})
    prm, _ = wind_params(spec, seed=0, start=0, n=1, dt=0.01)
    p = _one(prm)
    normals = turbulence_normals(seed=4, index=2, n_steps=300)
    assert normals.shape == (300, 5) and not np.array_equal(
        normals, turbulence_normals(seed=4, index=3, n_steps=300)
    )
    got = np.asarray(jax.jit(dryden.turbulence_sequence)(p, jnp.asarray(normals)))
    np.testing.assert_allclose(got, dryden.reference_sequence(p, normals), rtol=0, atol=1e-12)
    # the one-step functions the loop uses give the same
    x = dryden.turbulence_start(p, normals[0])
    x, w1 = dryden.turbulence_step(p, x, normals[1])
    np.testing.assert_allclose(np.asarray(w1), got[1], rtol=0, atol=1e-14)


def test_mean_wind_rotation_and_speed_floor():
    spec = parse_wind(
        {"preset": "light", "mean_speed": {"uniform": [0.0, 0.5]}, "direction": 90.0, "min_speed": 2.0}
    )
    prm, _ = wind_params(spec, seed=1, start=0, n=3, dt=0.01)
    d = draw_wind(spec, seed=1, start=0, n=3)
    assert np.all(effective_speed(d["mean_speed"], 2.0) == 2.0)  # every U below the floor
    np.testing.assert_allclose(
        np.asarray(prm.Phi)[:, 0, 0], math.exp(-2.0 * 0.01 / spec.length[0]), rtol=1e-14
    )
    p = _one(prm, 1)
    # no turbulence: the wind is the mean wind, blowing toward +y (chi = 90 deg)
    w = np.asarray(dryden.turbulence_output(p, jnp.zeros(5)))
    np.testing.assert_allclose(w, [0.0, d["mean_speed"][1], 0.0], atol=1e-15)
    # along-wind turbulence u = +1 sigma at chi = 90 deg is +y, cross-wind v is -x
    np.testing.assert_allclose(
        np.asarray(dryden.turbulence_output(p, jnp.array([1.0, 0, 0, 0, 0]))),
        [0.0, d["mean_speed"][1] + spec.sigma[0], 0.0],
        atol=1e-14,
    )
    vx = np.asarray(dryden.turbulence_output(p, jnp.array([0.0, 2.0, 0, 0, 0])))
    np.testing.assert_allclose(vx, [-spec.sigma[1], d["mean_speed"][1], 0.0], atol=1e-14)


def test_per_flight_draws_do_not_depend_on_chunking():
    spec = parse_wind(
        {
            "w20": 20.0,
            "mean_speed": {"uniform": [0.0, 5.0]},
            "direction": {"uniform": [0, 360]},
            "drag_xy": {"uniform": [0.2, 0.45]},
        }
    )
    whole = draw_wind(spec, seed=3, start=0, n=12)
    part = draw_wind(spec, seed=3, start=5, n=7)
    for f in whole:
        np.testing.assert_array_equal(whole[f][5:], part[f])
    assert np.all((whole["mean_speed"] >= 0) & (whole["mean_speed"] <= 5))
    assert np.all((whole["drag_xy"] >= 0.2) & (whole["drag_xy"] <= 0.45)) and np.all(whole["drag_z"] == 0.15)
    assert spec.sigma[2] == pytest.approx(2.0 * KT)


@pytest.mark.parametrize(
    "obj",
    [
        {"preset": "light", "mean_speed": {"uniform": [0.0, 5.0]}, "direction": 45.0, "drag_quad": 0.01},
        {"w20": 20.0, "altitude": 30.0, "length": [50.0, 40.0, 30.0], "min_speed": 2.0},
        {"sigma": [1.0, 0.5, 0.25], "length": 30.0},
        {"sigma": 1.0, "altitude": 20.0, "drag_xy": {"uniform": [0.2, 0.45]}},
    ],
)
def test_wind_table_round_trip(obj):
    spec = parse_wind(obj)
    assert parse_wind(spec.to_obj()) == spec and hash(spec) == hash(parse_wind(spec.to_obj()))


def test_overrides_replace_the_standard_values():
    spec = parse_wind(
        {"sigma": [1.0, 0.5, 0.25], "length": 30.0, "altitude": 500.0}
    )  # altitude unused: no error
    assert spec.sigma == (1.0, 0.5, 0.25) and spec.length == (30.0, 30.0, 30.0)
    spec = parse_wind({"preset": "severe", "length": [100.0, 90.0, 5.0]})
    assert spec.length == (100.0, 90.0, 5.0) and spec.sigma[2] == pytest.approx(4.5 * KT)


F = "scenario.disturbance.wind"


@pytest.mark.parametrize(
    "obj, msg",
    [
        ("light", f"{F} must be a table"),
        ({"preset": "light", "gusts": 1}, f"{F}: unknown keys ['gusts']"),
        ({"preset": "storm"}, f"{F}.preset: unknown preset 'storm'"),
        ({"preset": "light", "w20": 15.0}, f"{F}: give preset or w20"),
        ({"altitude": 10.0}, f"{F} needs an intensity"),
        ({"w20": -1.0}, f"{F}.w20 must be >= 0"),
        ({"w20": "15"}, f"{F}.w20 must be a finite number"),
        ({"preset": "light", "altitude": 2.0}, f"{F}.altitude must be in [3.048, 304.8] m"),
        ({"preset": "light", "altitude": -5.0}, f"{F}.altitude must be > 0"),
        ({"sigma": [1.0, 1.0], "length": 5.0}, f"{F}.sigma must be one number or [u, v, w]"),
        ({"sigma": -1.0, "length": 5.0}, f"{F}.sigma must be >= 0"),
        ({"preset": "light", "length": [10.0, 0.0, 5.0]}, f"{F}.length must be > 0"),
        ({"preset": "light", "mean_speed": -1.0}, f"{F}.mean_speed must be >= 0"),
        (
            {"preset": "light", "mean_speed": {"uniform": [5.0, 1.0]}},
            f"{F}.mean_speed.uniform needs lo <= hi",
        ),
        ({"preset": "light", "mean_speed": {"normal": [5.0, 1.0]}}, f"{F}.mean_speed: expected a number or"),
        ({"preset": "light", "direction": "north"}, f"{F}.direction must be a finite number"),
        ({"preset": "light", "min_speed": 0.0}, f"{F}.min_speed must be > 0"),
        ({"preset": "light", "drag_xy": -0.1}, f"{F}.drag_xy must be >= 0"),
        (
            {"preset": "light", "drag_z": {"uniform": [0.1]}},
            f"{F}.drag_z.uniform must be a list of two numbers",
        ),
        ({"preset": "light", "drag_quad": {"uniform": [-0.1, 0.1]}}, f"{F}.drag_quad must be >= 0"),
    ],
)
def test_wind_table_errors_name_the_field(obj, msg):
    with pytest.raises(ConfigError) as exc:
        parse_wind(obj)
    assert msg in str(exc.value) and "\n" not in str(exc.value)
