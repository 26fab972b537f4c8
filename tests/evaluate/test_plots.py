"""Plots draw what they are given (checked on the returned artists)."""

import numpy as np
import pandas as pd
import pytest

from lpvjax.evaluate import plots
from lpvjax.evaluate.isolation import NONE


def _metrics():
    rows = []
    for s in (0, 1):
        for m, k in zip((0.1, 0.2, 0.4), (10, 60, 100)):
            lo, hi = k / 100 - 0.05, min(k / 100 + 0.05, 1)
            rows.append(dict(fault_sensor=s, fault_type="bias", magnitude=-m if s else m,
                             metric="detection_rate", value=k / 100 - 0.01 * s, lo=lo, hi=hi, count=k, n=100))
    return pd.DataFrame(rows)


def test_detection_curve_values_and_bands():
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots()
    h = plots.plot_detection_vs_magnitude(_metrics(), ax=ax, names=["x", "y"], target=0.95)
    assert len(h) == 3
    line, band = h[1]
    assert np.allclose(line.get_xdata(), [0.1, 0.2, 0.4])  # |magnitude|, sorted
    assert np.allclose(line.get_ydata(), [0.09, 0.59, 0.99])
    assert line.get_label() == "y"
    plt.close(fig)


def _decided():
    rng = np.random.default_rng(0)
    n = 60
    fs = np.repeat([-1, 0, 1], 20)
    return pd.DataFrame({"fault_sensor": fs, "status": "ok", "detected": fs >= 0,
                         "detection_delay": np.where(fs >= 0, rng.exponential(1, n), np.nan),
                         "isolated": np.where(fs >= 0, fs, NONE),
                         "track_x_rmse_pre": rng.uniform(0.1, 0.2, n),
                         "track_x_rmse_post": np.where(fs >= 0, 1 + fs, np.nan)})


def test_delay_and_tracking_boxes(tmp_path):
    import matplotlib.pyplot as plt
    d = _decided()
    fig, (a1, a2) = plt.subplots(1, 2)
    b = plots.plot_delay_distributions(d, ax=a1)
    assert b["groups"] == [0, 1]
    med = b["medians"][0].get_ydata()[0]
    assert med == pytest.approx(np.median(d.loc[d.fault_sensor == 0, "detection_delay"]))
    t = plots.plot_tracking_errors(d, "x", ax=a2)
    assert t["groups"] == [-1, 0, 1] and t["medians"][2].get_ydata()[0] == pytest.approx(2.0)
    paths = plots.save_figure(fig, tmp_path / "f")
    assert [p.suffix for p in paths] == [".png", ".pdf"] and all(p.stat().st_size > 1000 for p in paths)
    assert paths[0].read_bytes()[:4] == b"\x89PNG" and paths[1].read_bytes()[:4] == b"%PDF"


def test_confusion_roc_calibration():
    import matplotlib.pyplot as plt
    conf = pd.DataFrame([[8, 2, 0], [1, 9, 0]], index=["x", "y"], columns=["x", "y", "none"])
    fig, axs = plt.subplots(1, 3)
    im = plots.plot_confusion(conf, ax=axs[0])
    assert np.allclose(im.get_array(), [[0.8, 0.2, 0], [0.1, 0.9, 0]])
    curve = pd.DataFrame({"fpr": [0, 0.1, 1], "tpr": [0, 0.8, 1]})
    lines = plots.plot_roc({"x bias": curve}, ax=axs[1], aucs={"x bias": 0.85})
    assert "0.850" in lines[0].get_label() and np.allclose(lines[0].get_xdata(), [0, 0.1, 1])
    cal = pd.DataFrame({"target": [0.01, 0.05], "far": [0.012, 0.04], "lo": [0.008, 0.03], "hi": [0.02, 0.055]})
    h = plots.plot_far_calibration(cal, ax=axs[2])
    assert len(h) == 2
    plt.close(fig)


def test_detection_curve_marks_cells_without_valid_realizations():
    import matplotlib.pyplot as plt
    m = _metrics()
    m = m[m.fault_sensor == 0].copy()
    m.loc[m.magnitude == 0.4, ["n", "value", "lo", "hi"]] = [0, np.nan, 0.0, 1.0]  # every flight diverged
    m.loc[m.magnitude == 0.2, "n"] = 5
    fig, ax = plt.subplots()
    (line, band), = plots.plot_detection_vs_magnitude(m, ax=ax, min_n=10)
    y = np.asarray(line.get_ydata(), float)
    assert np.allclose(y[:2], [0.10, 0.60]) and np.isnan(y[2])  # the line breaks at the empty cell
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert "no valid realization (diverged)" in labels and "< 10 valid realizations" in labels
    x_marks = [ln for ln in ax.get_lines() if ln.get_label().startswith("no valid")][0]
    assert np.allclose(x_marks.get_xdata(), [0.4])
    plt.close(fig)
