"""Detection delays are never negative: a float32 flight's detection at an onset float32 cannot represent is at
the onset (delay 0), as the float64 flight's is; every other delay is the plain difference."""

from __future__ import annotations

import numpy as np

from lpvjax.evaluate.decisions.isolation import detection_delays


def test_a_detection_at_a_float32_rounded_onset_has_delay_zero():
    onset = np.array([4.01, 4.01, 1234.56, 0.3])
    f32 = np.float32(onset)
    at = np.asarray(np.nextafter(f32, np.float32(0)), float)  # the float32 sample times just below the onset
    at[1] = float(f32[1])  # and the nearest float32, above it
    assert ((at - onset)[[0, 2, 3]] < 0).all()  # about -2e-07 s without the rounding rule
    np.testing.assert_array_equal(detection_delays(at, onset), [0.0, at[1] - 4.01, 0.0, 0.0])
    assert (detection_delays(at, onset) >= 0).all()


def test_other_delays_are_the_plain_difference():
    onset = np.array([4.01, 4.01, 4.01, 4.01, 10.0])
    t = np.array([4.51, np.nan, np.inf, 4.0, 10.0 + 1e-9])
    got = detection_delays(t, onset)
    np.testing.assert_array_equal(
        got[[0, 3, 4]], (t - onset)[[0, 3, 4]]
    )  # bit for bit, a true early one kept
    assert np.isnan(got[1]) and got[2] == np.inf and got[3] < -1e-3
