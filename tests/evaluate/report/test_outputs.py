"""The report's figure writers (lpvjax.evaluate.report.sweep_figures) and tables (lpvjax.evaluate.report.outputs)."""

import pandas as pd

import lpvjax.evaluate.report.outputs as outputs
import lpvjax.evaluate.report.sweep_figures as sweep_figures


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
        sweep_figures.plots, "plot_tracking_errors", lambda dv, s, **kw: drawn.append(set(dv["fault_type"]))
    )
    monkeypatch.setattr(sweep_figures.plots, "save_figure", lambda fig, stem: [])
    caps = sweep_figures.tracking_figure(
        pd.DataFrame(rows), ["x", "y"], ["x", "y"], {}, ["bias", "drift", "gain"], 10, "", tmp_path, []
    )
    assert drawn == [{"bias", "none"}] * 2
    assert "vs fault magnitude, bias faults (the other types, drift, gain:" in caps[0][0]


def test_roc_figure_draws_no_curve_for_a_cell_the_tables_call_na(tmp_path, monkeypatch):
    """A cell with fewer evaluable flights than the report needs reads n/a in the tables; four flights would
    draw a perfect-looking ROC curve, so it gets none and its magnitude is named on the panel instead."""
    import numpy as np

    from lpvjax.evaluate.decisions.roc import roc_tables

    keys = {
        "design": "A",
        "fault_type": "bias",
        "onset": 4.0,
        "persistence": 1,
        "disturbance": np.nan,
        "threshold_scale": 1.0,
        "variant": "default",
        "detector": "gos",
        "status": "ok",
    }
    rng = np.random.default_rng(3)
    rows = [keys | {"fault_sensor": -1, "magnitude": 0.0, "score_post": s} for s in rng.uniform(0, 1, 40)]
    for mag, n in ((0.1, 40), (0.5, 4)):
        rows += [
            keys | {"fault_sensor": 0, "magnitude": mag, "score_post": s} for s in rng.uniform(0.5, 3, n)
        ]
    decided = pd.DataFrame(rows)
    curves, aucs = roc_tables(decided)
    metrics = pd.DataFrame(
        [
            {k: keys[k] for k in keys if k != "status"}
            | {"fault_sensor": 0, "magnitude": mag, "metric": "detection_rate", "n": float(n)}
            for mag, n in ((0.1, 40), (0.5, 4))
        ]
    )
    figs = []
    monkeypatch.setattr(sweep_figures.plots, "save_figure", lambda fig, stem: figs.append(fig) or [])
    v0 = {k: keys[k] for k in sweep_figures.VARIANT}
    caps = sweep_figures.roc_figure(
        curves, aucs, decided, metrics, 10, "bias", ["x"], v0, [], 12.0, tmp_path, [], 1, 1
    )
    ax = figs[0].axes[0]
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert any(lab.startswith("m = 0.1") for lab in labels)
    assert not any(lab.startswith("m = 0.5") for lab in labels)
    assert any("< 10 evaluable flights: m = 0.5" in " ".join(t.get_text().split()) for t in ax.texts)
    assert "get no curve" in caps[0][0]


def test_mdf_table_leaves_out_faults_without_a_size():
    """A stuck sensor has no magnitude: no minimum detectable size, and no row that reads "no usable cells" with
    a wrong reason."""
    from types import SimpleNamespace

    keys = {
        "design": "A",
        "onset": 4.0,
        "persistence": 1,
        "disturbance": float("nan"),
        "threshold_scale": 1.0,
    }
    keys |= {"variant": "default", "detector": "gos", "metric": "detection_rate", "lo": 0.0, "hi": 1.0}
    rows = [
        keys
        | {"fault_type": "bias", "fault_sensor": 0, "magnitude": m, "value": v, "count": 96 * v, "n": 96.0}
        for m, v in ((0.05, 0.2), (0.1, 0.6), (0.25, 1.0), (0.5, 1.0))
    ]
    rows.append(
        keys | {"fault_type": "stuck", "fault_sensor": 0, "magnitude": 0.0, "value": 1.0, "count": 96.0}
    )
    rows[-1]["n"] = 96.0
    spec = SimpleNamespace(detection_target=0.95, level=0.95, seed=0)
    mdf = outputs._mdf_table(pd.DataFrame(rows), spec, ["x"], 10)
    assert list(mdf["fault_type"]) == ["bias"]
