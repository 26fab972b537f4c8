"""GOS bank (Section 3.2): observable quotients, incidence matrix (Table 2), isolability."""

import numpy as np
import pytest

from lpvjax.design.bank import isolability, unobservable_subspace
from lpvjax.design.lpv import build_lpv


def obsv_rank(A, C):
    n = A.shape[0]
    return np.linalg.matrix_rank(np.vstack([C @ np.linalg.matrix_power(A, k) for k in range(n)]), tol=1e-8)


@pytest.mark.parametrize("drop, dim", [(0, 8), (1, 8), (2, 10), (3, 10)])
def test_quotient_dimensions_paper_notes_16(drop, dim):
    m = build_lpv()
    keep = [j for j in range(4) if j != drop]
    V = unobservable_subspace(m.A, m.C[keep])
    assert 12 - V.shape[1] == dim
    # independent: for an LTI pair the unobservable subspace is ker of the Kalman matrix
    assert obsv_rank(m.A[0], m.C[keep]) == dim
    # invariant under A and invisible to C
    for A in m.A:
        AV = A @ V
        np.testing.assert_allclose(AV - V @ (V.T @ AV), 0, atol=1e-10)
    np.testing.assert_allclose(m.C[keep] @ V, 0, atol=1e-12)


def test_unobservable_subspace_of_varying_vertices_is_common():
    # two vertices whose individual unobservable subspaces differ: the common one is smaller
    A1 = np.diag([0.0, -1.0, -2.0])
    A2 = np.array([[0.0, 0, 0], [1.0, -1, 0], [0, 0, -2]])
    C = np.array([[0.0, 0, 1.0]])
    V1 = unobservable_subspace(A1[None], C)
    V12 = unobservable_subspace(np.stack([A1, A2]), C)
    assert V1.shape[1] == 2 and V12.shape[1] == 2
    A3 = np.array([[0.0, 0, 0], [0, -1, 0], [1.0, 0, -2]])
    assert unobservable_subspace(np.stack([A1, A3]), C).shape[1] == 1


def test_incidence_matches_table2_structure(default_design):
    inc = default_design.arrays["incidence"]
    p = inc.shape[0]
    np.testing.assert_array_equal(inc, 1 - np.eye(p))
    assert default_design.meta["isolability"] == {"undetectable": [], "not_isolable": []}
    dims = [m["dim"] for m in default_design.meta["bank"]]
    assert dims == [8, 8, 10, 10]


def test_isolability_flags():
    inc = np.array([[0, 1, 1, 0], [1, 0, 1, 0], [1, 1, 0, 0], [1, 1, 0, 0.0]])
    iso = isolability(inc)
    assert iso["undetectable"] == [3]
    inc2 = np.array([[0, 1, 1], [0, 1, 1], [1, 0, 0.0]])
    assert isolability(inc2)["not_isolable"] == [1, 2]
