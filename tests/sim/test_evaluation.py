"""Streaming alarm/peak accumulators against a brute-force NumPy evaluation of whole sequences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from lpvjax.sim.blocks.base import residual_norms
from lpvjax.sim.blocks.evaluation import alarm_times, init_accumulators, update_accumulators

DT = 0.01


def _stream(r, e, k_start, k_onset, thr, P, k_early=None):
    K, p = r.shape
    acc = init_accumulators(P, p, thr.shape[1], e.shape[1], jnp.float64)

    def body(acc, k):
        t = k * DT
        in_pre = (k >= k_start) & (k < k_onset)
        in_post = k >= max(k_onset, k_start)
        return update_accumulators(
            acc,
            jnp.asarray(r)[k],
            jnp.asarray(e)[k],
            k,
            t,
            in_pre,
            in_post,
            jnp.asarray(thr),
            DT,
            k_early=k_early,
        ), None

    acc, _ = jax.lax.scan(body, acc, jnp.arange(K))
    acc = acc._replace(alarms=alarm_times(acc.alarms, DT, jnp.float64))  # carried as sample indices
    return jax.tree_util.tree_map(np.asarray, acc)


def _brute(r, e, k_start, k_onset, thr, P):
    """Alarm = P consecutive samples strictly above the threshold (counted from the start of the run)."""
    K, p = r.shape
    J = thr.shape[1]
    t = np.arange(K) * DT
    pre = (np.arange(K) >= k_start) & (np.arange(K) < k_onset)
    post = np.arange(K) >= max(k_onset, k_start)
    first_pre = np.full((p, J), np.inf)
    first_post = np.full((p, J), np.inf)
    time_pre = np.zeros((p, J))
    for i in range(p):
        for j in range(J):
            run = 0
            for k in range(K):
                run = run + 1 if r[k, i] > thr[i, j] else 0
                if run >= P:
                    if pre[k]:
                        time_pre[i, j] += DT
                        first_pre[i, j] = min(first_pre[i, j], t[k])
                    if post[k]:
                        first_post[i, j] = min(first_post[i, j], t[k])
    # persistent value: min over the last P samples (zeros before the first P)
    rp = np.vstack([np.zeros((P - 1, p)), r])
    pr = np.stack([rp[k : k + P].min(axis=0) for k in range(K)])
    mx = lambda v, m: v[m].max(axis=0) if m.any() else np.full(v.shape[1], -np.inf)  # noqa: E731
    return {
        "first_pre": first_pre,
        "first_post": first_post,
        "time_pre": time_pre,
        "peak_pre": mx(r, pre),
        "peak_post": mx(r, post),
        "ppeak_pre": mx(pr, pre),
        "ppeak_post": mx(pr, post),
        "sse_pre": (e[pre] ** 2).sum(axis=0),
        "sse_post": (e[post] ** 2).sum(axis=0),
        "tpk_pre": mx(np.abs(e), pre),
        "tpk_post": mx(np.abs(e), post),
    }


@pytest.mark.parametrize("P, k_onset", [(1, 120), (4, 120), (7, 60), (3, 10_000)])
def test_accumulators_match_brute_force(P, k_onset):
    rng = np.random.default_rng(P)
    K, p = 200, 3
    r = np.abs(rng.normal(0.5, 0.3, (K, p)))
    r[130:150, 1] += 2.0  # a burst after onset
    e = rng.normal(0, 1, (K, 2))
    thr = np.stack([np.linspace(0.2, 2.5, 9)] * p)
    k_start = 20
    acc = _stream(r, e, k_start, k_onset, thr, P)
    ref = _brute(r, e, k_start, k_onset, thr, P)
    np.testing.assert_allclose(acc.alarms.first_pre, ref["first_pre"], atol=1e-12)
    np.testing.assert_allclose(acc.alarms.first_post, ref["first_post"], atol=1e-12)
    np.testing.assert_allclose(acc.alarms.time_pre, ref["time_pre"], atol=1e-9)
    for i, key in enumerate(["peak_pre", "peak_post", "ppeak_pre", "ppeak_post"]):
        np.testing.assert_allclose(acc.peaks[i], ref[key], atol=1e-12)
    np.testing.assert_allclose(acc.tracking.sse_pre, ref["sse_pre"], rtol=1e-12)
    np.testing.assert_allclose(acc.tracking.sse_post, ref["sse_post"], rtol=1e-12)
    np.testing.assert_allclose(acc.tracking.peak_pre, ref["tpk_pre"], atol=1e-12)
    np.testing.assert_allclose(acc.tracking.peak_post, ref["tpk_post"], atol=1e-12)


def test_ppeak_is_the_largest_alarming_threshold():
    # alarm in a window at threshold c  <=>  ppeak > c  (the property the evaluation layer relies on)
    rng = np.random.default_rng(0)
    K, p, P = 300, 2, 5
    r = np.abs(rng.normal(0.4, 0.4, (K, p)))
    thr = np.stack([np.linspace(0.0, 2.0, 41)] * p)
    acc = _stream(r, np.zeros((K, 1)), 50, 150, thr, P)
    for w, first in ((2, acc.alarms.first_pre), (3, acc.alarms.first_post)):
        alarmed = np.isfinite(first)
        np.testing.assert_array_equal(alarmed, acc.peaks[w][:, None] > thr)


def test_residual_norms():
    v = np.array([[3.0, 4.0], [0.0, 0.0], [1.0, -1.0]])
    np.testing.assert_allclose(np.asarray(residual_norms(jnp.asarray(v))), [5.0, 0.0, np.sqrt(2)], rtol=1e-15)


@pytest.mark.parametrize("P, k_onset", [(1, 120), (4, 120), (3, 10_000)])
def test_alarm_anchored_onset_response_matches_brute_force(P, k_onset):
    """``alarms.early[:, j]``: the largest residuals over the k_early samples from column j's first alarm (any
    residual, from k_start, before or after onset), NaN for a column that never alarmed."""
    rng = np.random.default_rng(10 + P)
    K, p, k_start, k_early = 200, 3, 20, 10
    r = np.abs(rng.normal(0.5, 0.3, (K, p)))
    r[130:150, 1] += 2.0  # a burst after onset
    r[135:140, 2] += 5.0  # a late jump of another residual: inside some windows, not others
    thr = np.stack([np.r_[np.linspace(0.2, 2.5, 9), 50.0]] * p)  # the last column never alarms
    acc = _stream(r, np.zeros((K, 1)), k_start, k_onset, thr, P, k_early=jnp.int32(k_early))
    ref = _brute(r, np.zeros((K, 1)), k_start, k_onset, thr, P)
    first = np.fmin(ref["first_pre"], ref["first_post"]).min(axis=0)  # (J,) the column's first alarm (s)
    want = np.full((p, thr.shape[1]), np.nan)
    for j, t1 in enumerate(first):
        if np.isfinite(t1):
            k1 = int(round(t1 / DT))
            want[:, j] = r[k1 : k1 + k_early].max(axis=0)
    np.testing.assert_allclose(acc.alarms.early, want, rtol=0, atol=0)
    # not vacuous: some columns never alarm, and the anchored windows differ between columns
    assert (
        np.isnan(want).any() and np.isfinite(want).sum() > p and np.unique(want[np.isfinite(want)]).size > p
    )
