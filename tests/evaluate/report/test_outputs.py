"""The report's figure writers (lpvjax.evaluate.report.outputs)."""

import pandas as pd

import lpvjax.evaluate.report.outputs as outputs


def test_tracking_figure_draws_one_fault_type(tmp_path, monkeypatch):
    """Bias (m), drift (m/s) and gain (relative) magnitudes on one axis would read as one curve: the figure draws
    the bias faults and the fault-free twins, and its caption names the types left to the tolerance figures."""
    rows = [
        {
            "fault_type": ft,
            "fault_sensor": s,
            "magnitude": m,
            "onset": 20.0,
            "point_hash": f"{ft}{m}{s}",
            "realization": 0,
        }
        for ft, m in (("bias", 0.2), ("drift", 0.2), ("gain", 0.5))
        for s in (0, 1)
    ]
    rows.append(
        {
            "fault_type": "none",
            "fault_sensor": -1,
            "magnitude": 0.0,
            "onset": 20.0,
            "point_hash": "free",
            "realization": 0,
        }
    )
    drawn = []
    monkeypatch.setattr(
        outputs.plots, "plot_tracking_errors", lambda dv, s, **kw: drawn.append(set(dv["fault_type"]))
    )
    monkeypatch.setattr(outputs.plots, "save_figure", lambda fig, stem: [])
    caps = outputs._tracking_figure(
        pd.DataFrame(rows), ["x", "y"], ["x", "y"], {}, ["bias", "drift", "gain"], 10, "", tmp_path, []
    )
    assert drawn == [{"bias", "none"}] * 2
    assert "vs fault magnitude, bias faults (the other types, drift, gain:" in caps[0][0]
