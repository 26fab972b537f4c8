"""The one threshold grid: default log grid, operating vector + default columns, operating vector x scales."""

import numpy as np
import pytest

from lpvjax.errors import ConfigError
from lpvjax.sim.grid import DEFAULT_J, default_threshold_grid, threshold_grid


def test_forms():
    d = threshold_grid(3)
    np.testing.assert_array_equal(d, default_threshold_grid(3))
    assert d.shape == (3, DEFAULT_J) and d[0, 0] == pytest.approx(1e-3) and d[2, -1] == pytest.approx(10.0)
    op = np.array([0.5, 1.0, 2.0])
    g = threshold_grid(3, op)
    np.testing.assert_array_equal(g[:, 0], op)
    np.testing.assert_array_equal(g[:, 1:], d[:, 1:])
    s = threshold_grid(3, op, scales=(1.0, 0.5, 2.0), threshold_scale=2.0)
    np.testing.assert_allclose(
        s, 2.0 * op[:, None] * np.array([1.0, 0.5, 2.0]), rtol=0
    )  # scale 1 not repeated
    full = np.ones((3, 5))
    assert threshold_grid(3, full) is not None and threshold_grid(3, full).shape == (3, 5)


@pytest.mark.parametrize(
    "bad, match",
    [
        ([1.0, 2.0], "expected 3 values"),
        (np.ones((2, 4)), r"shape \(3,\)"),
        ([1.0, -1.0, 1.0], ">= 0"),
        ([1.0, np.nan, 1.0], "finite"),
    ],
)
def test_errors(bad, match):
    with pytest.raises(ConfigError, match=match):
        threshold_grid(3, bad)
