"""Faults of the IMU in the report: their names, the panels of the per-sensor figures, the overview's columns and
the bound's ratio text (constructed decisions)."""

import pandas as pd
from evaluate.report.test_fault_types import SENSORS, _cell, _metrics

from lpvjax.evaluate.decisions.isolation import decision_label
from lpvjax.evaluate.report.common import ReportContext, cell_lookup, fault_rows
from lpvjax.evaluate.report.design_figure import _ratio_text
from lpvjax.evaluate.report.fault_types import fault_type_overview
from lpvjax.evaluate.report.sweep_figures import _unit_text, figure_panels

IMU_AX, IMU_GZ = len(SENSORS), len(SENSORS) + 5


def test_imu_codes_are_named_by_their_channel():
    assert [decision_label(k, SENSORS) for k in (1, IMU_AX, IMU_GZ)] == ["y", "imu.ax", "imu.gz"]


def test_figures_draw_a_panel_per_faulted_imu_channel_and_none_for_unfaulted_sensors():
    imu_only = pd.DataFrame({"fault_sensor": [IMU_GZ, IMU_AX, -1]})
    assert figure_panels(SENSORS, imu_only) == [(IMU_AX, "imu.ax"), (IMU_GZ, "imu.gz")]
    sensors_only = pd.DataFrame({"fault_sensor": [1, -1]})
    assert figure_panels(SENSORS, sensors_only) == list(enumerate(SENSORS))
    both = pd.DataFrame({"fault_sensor": [1, IMU_GZ]})
    assert [k for k, _ in fault_rows(SENSORS, both)] == [0, 1, 2, 3, IMU_GZ]
    assert _unit_text(["imu.ax", "imu.gz"], "bias") == "m/s² for accelerometer; rad/s for gyro"
    assert _unit_text(["imu.ax", "imu.gz"], "drift") == "m/s²/s for accelerometer; rad/s/s for gyro"


def test_the_overview_has_a_column_for_each_faulted_imu_channel():
    gos = _metrics(_cell("bias", IMU_AX, 0.1, 60, iso_ok=False) + _cell("drift", 1, 0.05, 96))
    md = "\n".join(fault_type_overview(ReportContext(None, SENSORS, gos, cell_lookup(gos), 52, [])))
    header = next(line for line in md.splitlines() if line.startswith("| fault"))
    assert header.split("|")[3:-1] == [" x ", " y ", " z ", " psi ", " imu.ax "]
    row = next(line for line in md.splitlines() if line.startswith("| bias"))
    assert "det 60/96" in row.split("|")[-2]


def test_the_ratio_to_a_bound_range_is_a_range_unless_the_bound_is_one_number():
    assert _ratio_text(0.2, 0.1, 0.16) == "1.25–2.00"
    assert _ratio_text(0.2, 0.1, 0.1) == "2.00"
