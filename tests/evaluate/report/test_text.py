"""Sections of report.md on constructed tables."""

from types import SimpleNamespace

import pandas as pd
import pytest

from lpvjax.evaluate.report import text
from lpvjax.evaluate.report.common import ReportContext


def test_claims_table_says_its_bounds_are_one_sided():
    # the claims table's one-sided bounds say so, beside the detection table's two-sided interval
    claims = pd.DataFrame(
        [
            dict(
                fault_sensor=1,
                fault_type="bias",
                magnitude=0.5,
                claim="detection_rate >= 0.95",
                verdict="too few realizations",
                estimate=0.979,
                lo=0.938,
                hi=0.993,
                n=95,
                n_needed=154,
                n_diverged=0,
                n_total=96,
            )
        ]
    )
    spec = SimpleNamespace(detection_target=0.95, level=0.95)
    md = "".join(text.claims_section(spec, ["x", "y", "z", "psi"], claims, 52))
    assert "one-sided 95% lower" in md and "one-sided 95% upper" in md
    assert "two-sided 90% interval" in md


def _key_results_inputs(n_fa: int):
    """A fault-free cell with ``n_fa`` of 96 flights in false alarm and a y-bias cell, decided and measured."""
    from lpvjax.evaluate.decisions.metrics import cell_metrics
    from lpvjax.evaluate.decisions.points import CELL_KEYS
    from lpvjax.evaluate.report.common import cell_lookup

    base = dict(
        design="d",
        onset=20.0,
        persistence=1,
        disturbance=float("nan"),
        threshold_scale=1.0,
        variant="default",
        detector="gos",
        status="ok",
        pre_alarmed=False,
    )
    rows = [
        base
        | dict(
            fault_type="none",
            fault_sensor=-1,
            magnitude=0.0,
            false_alarm=i < n_fa,
            detected=False,
            detection_delay=float("nan"),
            isolated=-1,
        )
        for i in range(96)
    ]
    rows += [
        base
        | dict(
            fault_type="bias",
            fault_sensor=1,
            magnitude=0.5,
            false_alarm=False,
            detected=True,
            detection_delay=0.0,
            isolated=1,
        )
        for i in range(96)
    ]
    decided = pd.DataFrame(rows)
    m = cell_metrics(decided, by=CELL_KEYS, n_boot=100)
    mdf = pd.DataFrame(
        [
            dict(
                design="d",
                fault_type="bias",
                fault_sensor=1,
                sign=1,
                onset=20.0,
                persistence=1,
                disturbance=float("nan"),
                threshold_scale=1.0,
                variant="default",
                detector="gos",
                target=0.95,
                mdf=0.497,
                mdf_lo=0.419,
                mdf_hi=0.561,
                status="fitted",
                fit_p=0.0271,
                cells_used=7,
                excluded="",
                grid_mdf=0.5,
            )
        ]
    )
    spec = SimpleNamespace(detection_target=0.95, level=0.95, far=0.01, threshold_file=None)
    run = SimpleNamespace(spec=spec, decided=decided, thresholds={})
    return run, m, mdf, cell_lookup(m)


def test_key_results_flag_a_false_alarm_rate_above_target_and_a_poor_fit():
    # 3/96 = 3.1 % [1.1, 8.8] against a 1 % target, and an MDF fit with p = 0.027: both flagged
    run, m, mdf, look = _key_results_inputs(3)
    md = "\n".join(text.key_results(ReportContext(run, ["x", "y", "z", "psi"], m, look, 52, []), mdf))
    assert "3/96 = 3.1 % [1.1, 8.8] per flight — **above the 1 % target**" in md
    assert "**poor fit** (goodness-of-fit p = 0.027" in md
    run, m, mdf, look = _key_results_inputs(1)  # 1/96: the interval holds the target, no flag
    mdf["fit_p"] = 0.3
    md = "\n".join(text.key_results(ReportContext(run, ["x", "y", "z", "psi"], m, look, 52, []), mdf))
    assert "target**" not in md and "poor fit" not in md


def test_tidy_tables_and_point_labels_name_sensors():
    # the sensor is named (x, y, z, psi, none) beside `fault_sensor` 0/1/2/-1, and in the point labels
    from lpvjax.evaluate.decisions.points import Point, fault_free
    from lpvjax.evaluate.report.outputs import with_sensor_names
    from lpvjax.evaluate.run import point_label

    names = ["x", "y", "z", "psi"]
    t = with_sensor_names(pd.DataFrame({"fault_sensor": [0, 3, -1], "value": [1.0, 2.0, 3.0]}), names)
    assert list(t.columns) == ["fault_sensor", "sensor", "value"] and list(t["sensor"]) == [
        "x",
        "psi",
        "none",
    ]
    pt = Point(fault_sensor=1, magnitude=0.5)
    assert point_label(pt, names) == "bias y m=0.5" and point_label(fault_free(pt), names) == "fault-free"


@pytest.mark.slow
def test_detection_figure_overlays_the_baselines(tmp_path):
    # the detection figure draws every detector flown on the same flights, the GOS and the baselines
    import matplotlib.pyplot as plt

    from lpvjax.evaluate.report import sweep_figures

    run, m, mdf, look = _key_results_inputs(1)
    base = m[m.detector == "gos"].assign(detector="innovation")
    spec = SimpleNamespace(detection_target=0.95, level=0.95, method="wilson")
    v = {
        "design": "d",
        "onset": 20.0,
        "persistence": 1,
        "disturbance": float("nan"),
        "threshold_scale": 1.0,
        "variant": "default",
    }
    files = []
    seen = {}
    real_save = sweep_figures.plots.save_figure

    def save(fig, stem, *a, **k):
        seen["labels"] = [ln.get_label() for ax in fig.axes for ln in ax.get_lines()]
        return real_save(fig, stem, *a, **k)

    sweep_figures.plots.save_figure = save
    try:
        caps = sweep_figures.detection_figure(
            m, "bias", ["x", "y", "z", "psi"], [v], [], spec, 52, tmp_path, files, 2, 2, base
        )
    finally:
        sweep_figures.plots.save_figure = real_save
        plt.close("all")
    assert "innovation (baseline, same flights)" in seen["labels"]
    assert any(lab.startswith("gos") for lab in seen["labels"]) and "overlaid" in caps[0][0]


def test_key_results_name_the_cells_that_lost_control():
    """A stuck z sensor that sinks 86 of 96 flights without any diverging is named among the lost, the cell with
    the most first; a sweep with none says so."""
    from lpvjax.evaluate.report import text

    def rows(ft, k, mag, lost, div, n=96):
        key = {"fault_type": ft, "fault_sensor": k, "magnitude": mag}
        return [
            key | {"metric": "lost_control_rate", "value": lost / n, "count": lost, "n": n},
            key | {"metric": "n_diverged", "value": div, "count": float("nan"), "n": n},
        ]

    m = pd.DataFrame(
        rows("stuck", 2, 0.0, 86, 0) + rows("stuck", 0, 0.0, 95, 31) + rows("bias", 1, 0.5, 0, 0)
    )
    line = text._lost_control_line(m, ["x", "y", "z", "psi"])
    assert "Loss of control: 181 of 288 flights** (31 diverged, 150 more that did not diverge" in line
    assert line.index("stuck x 95/96") < line.index("stuck z 86/96") and "bias" not in line
    none = text._lost_control_line(pd.DataFrame(rows("bias", 1, 0.5, 0, 0)), ["x", "y", "z", "psi"])
    assert none.startswith("- **Loss of control**: none of the 96 flights")


def test_a_stuck_sensors_cell_has_no_magnitude_in_the_tables():
    from lpvjax.evaluate.report.text import cell_magnitude

    assert cell_magnitude("stuck", 0.0, "z") == "–"
    assert (cell_magnitude("bias", 0.5, "z"), cell_magnitude("drift", 0.05, "psi")) == ("0.5 m", "0.05 rad/s")
