"""The report's overview of every fault type (lpvjax.evaluate.report.fault_types) on constructed decisions."""

import pandas as pd

from lpvjax.evaluate.decisions.metrics import cell_metrics
from lpvjax.evaluate.decisions.points import CELL_KEYS
from lpvjax.evaluate.report.common import ReportContext, cell_lookup
from lpvjax.evaluate.report.fault_types import fault_type_overview

SENSORS = ["x", "y", "z", "psi"]
BASE = dict(
    design="d",
    onset=20.0,
    persistence=1,
    disturbance=float("nan"),
    threshold_scale=1.0,
    variant="default",
    pre_alarmed=False,
    false_alarm=False,
)


def _cell(ft, s, m, n_det, n_div=0, iso_ok=True, detector="gos", n=96):
    rows = []
    for i in range(n):
        div = i < n_div
        det = (not div) and i < n_div + n_det
        rows.append(
            BASE
            | dict(
                fault_type=ft,
                fault_sensor=s,
                magnitude=m,
                detector=detector,
                status="diverged" if div else "ok",
                detected=det,
                detection_delay=0.25 if det else float("nan"),
                isolated=(s if iso_ok else (s + 1) % 4) if det else -1,
            )
        )
    return rows


def _metrics(rows):
    return cell_metrics(pd.DataFrame(rows), by=CELL_KEYS, n_boot=100)


def test_overview_rows_per_type_and_magnitude_with_baselines_on_the_same_flights():
    gos = _metrics(
        _cell("bias", 1, 0.5, 96)
        + _cell("stuck", 0, 0.0, 66, n_div=30)
        + _cell("drift", 2, 0.05, 0)
        + _cell("gain", 1, -0.5, 96, iso_ok=False)
    )
    base = _metrics(
        _cell("bias", 1, 0.5, 48, detector="cusum") + _cell("drift", 2, 0.05, 0, detector="cusum")
    )
    md = "\n".join(fault_type_overview(ReportContext(None, SENSORS, gos, cell_lookup(gos), 52, []), base))
    assert "## Every fault type at a glance" in md
    lines = {
        ln.split("|")[1].strip() + " " + ln.split("|")[2].strip(): ln
        for ln in md.splitlines()
        if ln.startswith("| ") and not ln.startswith("| fault")
    }
    assert "det 96/96 · iso 100 % · 0.25 s" in lines["bias 0.5"]
    assert "cusum 50 %" in lines["bias 0.5"]
    assert "det 66/66 · iso 100 % · 0.25 s · div 30/96" in lines["stuck –"]  # stuck: no magnitude
    assert "det 0/96" in lines["drift 0.05"] and "iso" not in lines["drift 0.05"].split("|")[5]
    assert "iso 0 %" in lines["gain -0.5"]  # signed gains
    # types in the simulator's order: bias, drift, stuck, gain
    order = [k.split()[0] for k in lines]
    assert order == ["bias", "drift", "stuck", "gain"]


def test_overview_is_empty_for_one_fault_type_and_says_why_a_cell_has_no_rate():
    one = _metrics(_cell("bias", 1, 0.5, 96))
    assert fault_type_overview(ReportContext(None, SENSORS, one, cell_lookup(one), 52, [])) == []
    lost = _metrics(_cell("bias", 1, 0.5, 96) + _cell("stuck", 3, 0.0, 10, n_div=80))
    md = "\n".join(fault_type_overview(ReportContext(None, SENSORS, lost, cell_lookup(lost), 52, [])))
    assert "n/a (div 80/96)" in md


def test_baselines_not_flown_in_a_cell_are_a_dash():
    gos = _metrics(_cell("bias", 1, 0.5, 96) + _cell("stuck", 0, 0.0, 96))
    base = _metrics(_cell("bias", 1, 0.5, 96, detector="cusum"))
    md = "\n".join(fault_type_overview(ReportContext(None, SENSORS, gos, cell_lookup(gos), 52, []), base))
    stuck = [ln for ln in md.splitlines() if ln.startswith("| stuck")][0]
    assert stuck.rstrip(" |").endswith("–") and "cusum" not in stuck
