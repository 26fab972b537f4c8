"""Plots draw what they are given (checked on the returned artists)."""

import numpy as np
import pandas as pd
import pytest

from lpvjax.evaluate.decisions.isolation import NONE
from lpvjax.evaluate.report import plots


def _metrics():
    rows = []
    for s in (0, 1):
        for m, k in zip((0.1, 0.2, 0.4), (10, 60, 100)):
            lo, hi = k / 100 - 0.05, min(k / 100 + 0.05, 1)
            rows.append(
                dict(
                    fault_sensor=s,
                    fault_type="bias",
                    magnitude=-m if s else m,
                    metric="detection_rate",
                    value=k / 100 - 0.01 * s,
                    lo=lo,
                    hi=hi,
                    count=k,
                    n=100,
                )
            )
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
    det = (fs >= 0) & (np.arange(n) % 10 != 0)  # 2 of 20 missed per faulty sensor
    return pd.DataFrame(
        {
            "fault_sensor": fs,
            "status": "ok",
            "detected": det,
            "magnitude": np.where(fs >= 0, np.tile([0.5, 1.0], 30), 0.0),
            "detection_delay": np.where(det, rng.exponential(1, n), np.nan),
            "isolated": np.where(fs >= 0, fs, NONE),
            "track_x_rmse_pre": rng.uniform(0.1, 0.2, n),
            "track_x_rmse_post": np.where(fs >= 0, 1 + fs, 0.15),
        }
    )


@pytest.mark.slow
def test_delay_and_tracking(tmp_path):
    import matplotlib.pyplot as plt

    d = _decided()
    fig, (a1, a2, a3) = plt.subplots(1, 3)
    b = plots.plot_delay_distributions(d, ax=a1)
    assert b["groups"] == [0, 1] and b["counts"] == [(18, 20), (18, 20)]  # detected / evaluable per box
    med = b["medians"][0].get_ydata()[0]
    assert med == pytest.approx(np.nanmedian(d.loc[d.fault_sensor == 0, "detection_delay"]))
    texts = [t.get_text() for t in a1.texts]
    assert texts.count("18/20") == 2
    m = plots.plot_delay_distributions(
        d[d.fault_sensor == 0], ax=a2, group="magnitude", censor=20.0, unit="m"
    )
    assert m["groups"] == [0.5, 1.0] and "censored" in a2.get_xlabel()
    assert "(m)" in a2.get_xlabel()
    t = plots.plot_tracking_errors(d, "x", ax=a3, unit="m")
    assert t["free"][0] == pytest.approx(0.15)  # fault-free twins over the same post-onset window
    assert set(t["lines"]) == {"fault on sensor 0", "fault on sensor 1"}
    assert np.allclose(t["lines"]["fault on sensor 1"].get_ydata(), [2.0, 2.0])
    assert "[onset, T]" in a3.get_ylabel() and "(m)" in a3.get_ylabel()
    with plots.figure_formats(["pdf"]):
        paths = plots.save_figure(fig, tmp_path / "f")
    assert [p.suffix for p in paths] == [".png", ".pdf"] and all(p.stat().st_size > 1000 for p in paths)
    assert paths[0].read_bytes()[:4] == b"\x89PNG" and paths[1].read_bytes()[:4] == b"%PDF"


def test_figures_are_png_only_unless_more_formats_are_asked(tmp_path):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    assert [p.suffix for p in plots.save_figure(fig, tmp_path / "a")] == [".png"]
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    with plots.figure_formats(["svg", "png"]):
        paths = plots.save_figure(fig, tmp_path / "b")
    assert [p.suffix for p in paths] == [".png", ".svg"] and b"<svg" in paths[1].read_bytes()[:400]
    with pytest.raises(ValueError):
        with plots.figure_formats(["jpeg"]):
            pass


def test_confusion_roc_calibration():
    import matplotlib.pyplot as plt

    conf = pd.DataFrame([[8, 2, 0], [1, 9, 0]], index=["x", "y"], columns=["x", "y", "none"])
    fig, axs = plt.subplots(1, 3)
    im = plots.plot_confusion(conf, ax=axs[0])
    assert np.allclose(im.get_array(), [[0.8, 0.2, 0], [0.1, 0.9, 0]])
    assert len(fig.axes) == 4  # the colorbar
    curve = pd.DataFrame({"fpr": [0, 0.1, 1], "tpr": [0, 0.8, 1]})
    lines = plots.plot_roc(
        {"x bias": curve}, ax=axs[1], aucs={"x bias": 0.85}, op_points={"x bias": (0.0, 0.6)}
    )
    assert "0.850" in lines[0].get_label() and np.allclose(lines[0].get_xdata(), [0, 0.1, 1])
    assert "per flight" not in axs[1].get_xlabel() and "[onset, T]" in axs[1].get_xlabel()
    op = [ln for ln in axs[1].get_lines() if ln.get_label() == "tuned thresholds (scale 1)"]
    assert len(op) == 1 and np.allclose(op[0].get_xydata(), [[0.0, 0.6]])
    cal = pd.DataFrame(
        {"target": [0.01, 0.05], "far": [0.012, 0.04], "lo": [0.008, 0.03], "hi": [0.02, 0.055]}
    )
    h = plots.plot_far_calibration(cal, ax=axs[2])
    assert len(h) == 2
    plt.close(fig)


def test_far_calibration_never_draws_zero_at_a_made_up_value():
    import matplotlib.pyplot as plt

    cal = pd.DataFrame(
        {
            "label": ["held-out"] * 3 + ["sweep"],
            "target": [0.005, 0.01, 0.05, 0.01],
            "far": [0.0, 0.006, 0.04, 0.0],
            "lo": [0.0, 0.003, 0.03, 0.0],
            "hi": [0.004, 0.012, 0.055, 0.038],
        }
    )
    fig, ax = plt.subplots()
    plots.plot_far_calibration(cal, ax=ax)
    ys = np.concatenate([ln.get_ydata() for ln in ax.get_lines() if len(ln.get_ydata())])
    assert ys.min() > 1e-3  # nothing at 1e-5: a zero count sits at its upper bound (an upper limit arrow)
    pts = {tuple(np.round(ln.get_xydata()[0], 6)) for ln in ax.get_lines() if len(ln.get_xdata()) == 1}
    assert (0.005, 0.004) in pts and (0.01, 0.038) in pts
    plt.close(fig)


def test_detection_curve_never_draws_too_few_flights_as_a_rate():
    import matplotlib.pyplot as plt

    m = _metrics()
    m = m[m.fault_sensor == 0].copy()
    m.loc[m.magnitude == 0.4, ["n", "value", "lo", "hi"]] = [2, 1.0, 0.34, 1.0]  # 2 valid flights: not a rate
    div = m.assign(metric="diverged_rate", value=np.where(m.magnitude == 0.4, 0.98, 0.0), lo=0.0, hi=0.1)
    fig, (ax, dax) = plt.subplots(2, 1)
    ((line, band),) = plots.plot_detection_vs_magnitude(
        pd.concat([m, div]), ax=ax, min_n=10, unit="m", diverged_ax=dax
    )
    y = np.asarray(line.get_ydata(), float)
    assert np.allclose(y[:2], [0.10, 0.60]) and np.isnan(y[2])  # the line breaks at the cell
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert any(lab.startswith("rate not shown: < 10 evaluable flights") for lab in labels)
    assert "n/a" in [t.get_text() for t in ax.texts]
    assert np.allclose(dax.get_lines()[0].get_ydata(), [0.0, 0.0, 0.98])  # the divergence is shown instead
    assert dax.get_xlabel() == "fault magnitude |m| (m)"
    plt.close(fig)


def test_units_and_residual_names():
    assert plots.magnitude_unit("x") == "m" and plots.magnitude_unit("psi") == "rad"
    assert plots.magnitude_unit("z", "drift") == "m/s" and plots.magnitude_unit("x", "gain") == "relative"
    assert plots.residual_label(1, ["x", "y", "z", "psi"]) == "r¬y"
    assert plots.fmt_magnitude(-0.5, "m") == "-0.5 m"


def test_plot_tolerance_one_line_per_variant_and_diverged_cells_marked():
    import numpy as np
    import pandas as pd

    from lpvjax.evaluate.report.tolerance_plot import plot_tolerance

    rows = []
    for v in ("default", "accommodate"):
        for m in (0.5, 1.0):
            lost = v == "default" and m == 1.0
            rows.append(
                {
                    "variant": v,
                    "sensor": "x",
                    "magnitude": m,
                    "diverged": 1.0 if lost else 0.0,
                    "rmse": np.nan if lost else m / (10 if v == "accommodate" else 1),
                    "tilt": 0.1 * m,
                }
            )
    fig = plot_tolerance(pd.DataFrame(rows), ["x", "y"])
    top, bottom = fig.axes[0], fig.axes[1]
    assert len(fig.axes) == 2 and top.get_yscale() == "log"
    assert [ln.get_label() for ln in top.get_legend().get_lines()] == ["default", "accommodate"]
    # the default line has one point (its 1.0 m cell diverged) and an x marker for the lost cell
    xs = [ln.get_xdata() for ln in top.get_lines()]
    assert list(xs[0]) == [0.5] and list(xs[1]) == [1.0] and list(xs[2]) == [0.5, 1.0]
    assert "rad" in bottom.get_ylabel()


def test_roc_chance_line_is_the_diagonal_on_a_symlog_axis():
    # the chance line is drawn densely: a two-point segment on the report's symlog x axis is not y = x
    import matplotlib.pyplot as plt

    curve = pd.DataFrame({"fpr": [0, 0.1, 1], "tpr": [0, 0.8, 1]})
    fig, ax = plt.subplots()
    diag = plots.plot_roc({"x bias": curve}, ax=ax)[-1]
    ax.set_xscale("symlog", linthresh=0.01)
    ax.set_xlim(0.0, 1.0)
    fig.canvas.draw()
    # between its vertices a line is straight in display space: the points it draws at x = 0.03, 0.1, 0.3
    # must lie at y = x, so its vertices must be dense where the axis bends
    x, y = diag.get_xdata(), diag.get_ydata()
    assert np.allclose(x, y) and len(x) > 100
    disp = ax.transData.transform(np.column_stack([x, y]))
    for q in (0.03, 0.1, 0.3):
        px = ax.transData.transform([[q, q]])[0]
        yi = np.interp(px[0], disp[:, 0], disp[:, 1])
        assert abs(yi - px[1]) < 1.0  # within a pixel of y = x
    plt.close(fig)


def test_delay_panel_says_what_it_does_not_draw_and_draws_few_flights_as_points():
    """A magnitude where every flight diverged keeps its place, labelled "all diverged" (not dropped
    silently); a group of fewer than BOX_MIN detected flights is drawn as points."""
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(1)
    mags = np.repeat([0.5, 1.0, 1.5, 2.0, 2.5], 30)
    status = np.where(mags == 1.5, "diverged", "ok")
    det = (mags == 0.5) | ((mags == 1.0) & (np.arange(mags.size) % 30 < 5))
    status[(mags == 2.5) & (np.arange(mags.size) % 30 >= 3)] = "diverged"  # 3 valid flights, all detected
    det |= (mags == 2.5) & (status == "ok")
    d = pd.DataFrame(
        {
            "fault_sensor": 3,
            "status": status,
            "magnitude": mags,
            "detected": det,
            "detection_delay": np.where(det, rng.exponential(1, mags.size), np.nan),
        }
    )
    fig, ax = plt.subplots()
    b = plots.plot_delay_distributions(d, ax=ax, group="magnitude", censor=20.0, min_n=10)
    assert b["groups"] == [0.5, 1.0] and b["counts"] == [(30, 30), (5, 30)]
    assert len(b["boxes"]) == 1 and b["points"] == [1.0]  # 5 detected flights: points, not a box
    assert b["notes"] == {1.5: "all diverged", 2.0: "none detected", 2.5: "n/a: 3 evaluable, 27 diverged"}
    texts = [t.get_text() for t in ax.texts]
    assert "all diverged" in texts and "30/30" in texts and "5/30" in texts
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0.5", "1", "1.5", "2", "2.5"]
    plt.close(fig)


def test_detection_curves_with_nothing_to_draw_are_named_once_not_drawn():
    """A curve whose every cell has too few evaluable flights (all pre-alarmed) draws no line and has no legend
    entry; a note above the rates names it."""
    import matplotlib.pyplot as plt

    from lpvjax.evaluate.report.plots import plot_detection_vs_magnitude

    rows = []
    for c in range(8):
        for m in (0.1, 0.5):
            rows.append(
                {
                    "curve": f"c{c}",
                    "magnitude": m,
                    "metric": "detection_rate",
                    "value": 0.5,
                    "lo": 0.4,
                    "hi": 0.6,
                    "n": 0 if c == 7 else 96,
                }
            )
    fig, ax = plt.subplots()
    plot_detection_vs_magnitude(pd.DataFrame(rows), ax=ax, group="curve", min_n=16)
    assert "c7" not in [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(t.get_text().startswith("not drawn") and "c7" in t.get_text() for t in ax.texts)
    assert len([ln for ln in ax.get_lines() if ln.get_label().startswith("c")]) == 7
    plt.close(fig)


def test_delay_panel_says_when_every_detection_is_at_the_onset_sample():
    """Delays of 0 s everywhere (the IMU-driven residuals catch a bias at its first sample): the panel says so
    instead of showing boxes flat on the axis; any later detection removes the note."""
    import matplotlib.pyplot as plt

    for delays, noted in ((np.zeros(40), True), (np.r_[np.zeros(39), 0.3], False)):
        d = pd.DataFrame(
            {
                "fault_sensor": 0,
                "status": "ok",
                "magnitude": np.repeat([0.5, 1.0], 20),
                "detected": True,
                "detection_delay": delays,
            }
        )
        fig, ax = plt.subplots()
        plots.plot_delay_distributions(d, ax=ax, group="magnitude", censor=20.0, min_n=10)
        note = "every detection at the onset sample" in ax.get_xlabel()
        assert note == noted and (ax.get_ylim()[0] < 0) == noted
        plt.close(fig)


def test_a_curve_whose_flights_all_diverged_keeps_its_diverged_rate():
    """Every flight of every cell diverged: no detection rate is drawn, but the diverged panel shows the cells'
    rate (an empty panel would read as "nothing diverged")."""
    import matplotlib.pyplot as plt

    from lpvjax.evaluate.report.plots import plot_detection_vs_magnitude

    rows = []
    for m, div in ((0.05, 0.625), (0.2, 1.0)):
        rows.append(
            {
                "fault_sensor": 3,
                "magnitude": m,
                "metric": "detection_rate",
                "value": 0.0,
                "lo": 0.0,
                "hi": 1.0,
                "n": 0,
            }
        )
        rows.append(
            {
                "fault_sensor": 3,
                "magnitude": m,
                "metric": "diverged_rate",
                "value": div,
                "lo": div - 0.1,
                "hi": div,
                "n": 96,
            }
        )
    fig, (ax, dax) = plt.subplots(2)
    plot_detection_vs_magnitude(
        pd.DataFrame(rows), ax=ax, min_n=52, diverged_ax=dax, names=["x", "y", "z", "psi"]
    )
    assert not [ln for ln in ax.get_lines() if ln.get_label() == "psi"]
    (line,) = dax.get_lines()
    np.testing.assert_allclose(line.get_ydata(), [0.625, 1.0])
    assert line.get_label() == "psi" and any(t.get_text().startswith("no rate drawn") for t in ax.texts)
    plt.close(fig)


def test_axes_without_a_positive_value_stay_linear_without_a_warning():
    # stuck faults have magnitude 0 and a still output has zero errors: log scales would warn "cannot be
    # log-scaled" (printed as lpvjax: warning); the axes stay linear instead
    import warnings

    import matplotlib.pyplot as plt

    d = _decided()
    d["magnitude"] = 0.0
    d["track_x_rmse_post"] = 0.0
    fig, ax = plt.subplots()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plots.plot_tracking_errors(d, "x", ax=ax, unit="m")
    assert ax.get_xscale() == "linear" and ax.get_yscale() == "linear"
    d["track_x_rmse_post"] = np.where(d["fault_sensor"] >= 0, 0.5, 0.2)
    fig2, ax2 = plt.subplots()
    plots.plot_tracking_errors(d, "x", ax=ax2, unit="m")
    assert ax2.get_xscale() == "linear" and ax2.get_yscale() == "log"  # positive errors: log, as ever
    plt.close(fig)
    plt.close(fig2)


def test_the_front_curve_is_drawn_above_the_baselines():
    """One magnitude, the same rate for every detector: the scheme's point stays visible on top."""
    import pandas as pd

    from lpvjax.evaluate.report import plots

    rows = [
        {
            "curve": c,
            "magnitude": 0.0,
            "metric": "detection_rate",
            "value": 1.0,
            "lo": 0.9,
            "hi": 1.0,
            "n": 96,
        }
        for c in ("cusum (baseline)", "gos", "innovation (baseline)")
    ]
    fig, ax = plots.plt.subplots()
    plots.plot_detection_vs_magnitude(pd.DataFrame(rows), ax=ax, group="curve", front="gos")
    z = {ln.get_label(): ln.get_zorder() for ln in ax.get_lines()}
    assert z["gos"] > max(z["cusum (baseline)"], z["innovation (baseline)"])
    plots.plt.close(fig)
