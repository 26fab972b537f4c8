"""The bound's detection probability beside a measured rate (lpvjax.evaluate.report.bound), on the kinematic model
of a constructed design: against the matched-filter SNRs of lpvjax.design.detectability and the normal law."""

import math
from statistics import NormalDist
from types import SimpleNamespace

import numpy as np

from lpvjax.design import kinematic as kin
from lpvjax.design.detectability import bias_snr, fault_snr, imu_bias_snr
from lpvjax.evaluate.report.bound import DetectionBound

DD = np.array([0.2, 0.4, 0.5, 0.3])
R_PHYS = np.eye(12)[0]


def _design():
    figures = kin.parse_figures(None)
    kf = SimpleNamespace(suite=None, r_phys=R_PHYS, figure_dict=lambda: figures)
    return SimpleNamespace(kinematic=kf, model=SimpleNamespace(sensor_idx=[0, 1, 2, 3], Dd=DD[:, None]))


def _model():
    return kin.discrete_model([0, 1, 2, 3], DD, R_PHYS, kin.parse_figures(None), kin.DESIGN_DT)


def test_a_bias_probability_is_the_normal_law_at_the_scaled_unit_snr():
    far, window = 0.01, 2.0
    b = DetectionBound({"d": _design()}, far, window)
    s = bias_snr(_model(), 200)[1]
    want = NormalDist().cdf(0.03 * s - NormalDist().inv_cdf(1 - far))
    assert math.isclose(b.probability("d", "bias", 1, -0.03), want, rel_tol=1e-12)
    assert 0.0 < want < 1.0  # not a saturated probability: the comparison can fail


def test_a_drift_uses_the_ramp_and_an_imu_fault_the_largest_snr_over_the_yaws():
    b = DetectionBound({"d": _design()}, 0.01, 1.0)
    f = np.zeros((100, 4))
    f[:, 2] = np.arange(100) * kin.DESIGN_DT
    assert math.isclose(b.unit_snr("d", "drift", 2), fault_snr(_model(), f)[-1], rel_tol=1e-12)
    yaws = [imu_bias_snr(_model(), 100, y)[0] for y in (0.0, math.pi / 4, math.pi / 2)]
    assert math.isclose(b.unit_snr("d", "bias", 4), max(yaws), rel_tol=1e-12)
    assert max(yaws) > min(yaws) * 1.1  # the yaw matters for imu.ax: taking the largest is a choice


def test_no_probability_where_the_bound_is_not_computed():
    b = DetectionBound({"d": _design(), "paper": SimpleNamespace(kinematic=None)}, 0.01, 2.0)
    assert b.probability("d", "stuck", 0, 0.0) is None  # the state decides a stuck sensor's fault
    assert b.probability("d", "bias", 4 + 3, 0.1) is None  # imu.gx: only through the attitude estimate
    assert b.probability("paper", "bias", 0, 0.1) is None
    assert DetectionBound({"d": _design()}, math.nan, 2.0).probability("d", "bias", 0, 0.1) is None


def test_the_baselines_table_reads_the_bound_of_each_cell_by_its_sensor_name():
    import pandas as pd

    from lpvjax.evaluate.report.baselines import _bound_column

    decided = pd.DataFrame({"onset": [20.0], "horizon": [30.0], "fault_sensor": [1]})  # a 10 s window
    run = SimpleNamespace(designs={"d": _design()}, decided=decided)
    spec = SimpleNamespace(far=0.01, threshold_file=None, after_end=0.0)
    t = pd.DataFrame(
        {
            "design": ["d", "d"],
            "sensor": ["y", "imu.gx"],
            "fault_type": ["drift", "bias"],
            "magnitude": [0.02, 0.1],
        }
    )
    col = _bound_column(run, ["x", "y", "z", "psi"], spec, t)
    want = DetectionBound({"d": _design()}, 0.01, 10.0).probability("d", "drift", 1, 0.02)
    assert want is not None and 0.001 < want < 0.999  # a probability the rounding does not hide
    assert col == [f"{want:.3f}", "–"]  # the x gyro: not in the bound's model
