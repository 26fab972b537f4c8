"""What the report's figures show, checked on their artists after a draw (display coordinates): no legend over a
curve, coinciding points set apart, one style per curve label, no label over another, the minimum detectable
fault on its panel, the median delay against the magnitude.  Each figure pickles (a render worker draws it)."""

import math
import pickle

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from matplotlib.collections import LineCollection, PolyCollection

import lpvjax.evaluate.report.sweep_figures as sweep_figures
from lpvjax.evaluate.report import plots

V = {
    "design": "A",
    "onset": 20.0,
    "persistence": 1,
    "disturbance": float("nan"),
    "threshold_scale": 1.0,
    "variant": "default",
}
SPEC = type("Spec", (), {"detection_target": 0.95, "level": 0.95, "method": "wilson"})()
#: Rate per detector at the magnitudes of the shapes below: a rising, a flat and a late curve that fill a panel.
SHAPES = {
    "gos": lambda i, n: min(1.0, 0.2 + 0.8 * i / (n - 1) * 2),
    "cusum": lambda i, n: 0.5 + 0.4 * math.sin(i),
    "innovation": lambda i, n: (i / (n - 1)) ** 2,
}


def _cells(ft, sensors, mags, rate=None, n=96, diverged=0.0):
    """Tidy detection-rate and diverged-rate cells (one row per detector, sensor, magnitude)."""
    rows = []
    for det, shape in SHAPES.items():
        for k in sensors:
            for i, m in enumerate(mags):
                r = shape(i, len(mags)) if rate is None else rate(det, k, m)
                nn = n(det, k, m) if callable(n) else n
                key = V | {"fault_type": ft, "fault_sensor": k, "magnitude": m, "detector": det}
                rows.append(
                    key
                    | {
                        "metric": "detection_rate",
                        "value": r,
                        "lo": max(0.0, r - 0.05),
                        "hi": min(1.0, r + 0.05),
                        "n": nn,
                        "count": round(r * nn),
                    }
                )
                if det == "gos":
                    rows.append(
                        key
                        | {
                            "metric": "diverged_rate",
                            "value": diverged,
                            "lo": 0.0,
                            "hi": 0.05,
                            "n": 96,
                            "count": 0,
                        }
                    )
    m = pd.DataFrame(rows)
    return m[m.detector == "gos"], m[m.detector != "gos"]


def _detection_figure(monkeypatch, tmp_path, gos, others, ft, sensors, **kw):
    """The detection figure's Figure (save_figure captured), drawn."""
    figs = []
    monkeypatch.setattr(sweep_figures.plots, "save_figure", lambda fig, stem, *a, **k: figs.append(fig) or [])
    caps = sweep_figures.detection_figure(
        gos, ft, sensors, [V], [], SPEC, 10, tmp_path, [], 2, 1, others, **kw
    )
    (fig,) = figs
    fig.canvas.draw()
    return fig, caps


def _curve_points(ax, per_segment=12, data_only=False):
    """Display coordinates of each line's data points and of points along its drawn segments (``data_only``: the
    lines in data coordinates, moved sideways or not; not the reference lines across the axes)."""
    out = []
    for ln in ax.get_lines():
        xy = np.asarray(ln.get_xydata(), float)
        if not len(xy) or (data_only and not ln.get_transform().contains_branch(ax.transData)):
            continue
        d = ln.get_transform().transform(xy)
        ok = np.isfinite(d).all(axis=1)
        out.append(d[ok])
        if ln.get_linestyle() not in ("None", "none", "", " ") and len(d) > 1:
            both = ok[:-1] & ok[1:]
            t = np.linspace(0.0, 1.0, per_segment)[:, None, None]
            out.append((d[:-1][both][None] * (1 - t) + d[1:][both][None] * t).reshape(-1, 2))
    return np.concatenate(out) if out else np.zeros((0, 2))


def _legends(fig):
    return list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]


def _covered(fig):
    """(legend, axes) pairs where a legend covers a data point or a point of a curve."""
    bad = []
    for leg in _legends(fig):
        box = leg.get_window_extent()
        for ax in fig.axes:
            p = _curve_points(ax)
            inside = (p[:, 0] > box.x0) & (p[:, 0] < box.x1) & (p[:, 1] > box.y0) & (p[:, 1] < box.y1)
            if inside.any():
                bad.append((leg, ax.get_title()))
    return bad


def _rate_axes(fig):
    return [ax for ax in fig.axes if ax.get_ylabel() == "detection rate"]


def test_the_legend_covers_no_data_point_of_the_detection_figure(monkeypatch, tmp_path):
    """Three detectors whose curves fill the panel: one legend for the figure, below every panel."""
    gos, others = _cells("bias", [0, 1], [0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0])
    fig, _ = _detection_figure(monkeypatch, tmp_path, gos, others, "bias", ["x", "y"])
    assert _legends(fig) and not _covered(fig)
    pickle.dumps(fig)
    for leg in _legends(fig):  # below the panels: it overlaps no axes
        assert not any(leg.get_window_extent().overlaps(ax.get_window_extent()) for ax in fig.axes)
    plt.close(fig)


def test_the_roc_legend_covers_no_curve():
    """Curves above, on and below the diagonal leave no free corner: the legend goes beside the axes."""
    fpr = np.linspace(0.0, 1.0, 21)
    curves = {
        f"m = {m:g}": pd.DataFrame({"fpr": fpr, "tpr": fpr**m}) for m in (0.05, 0.2, 0.5, 1.5, 3.0, 8.0)
    }
    fig, ax = plt.subplots(figsize=(6, 4))
    plots.plot_roc(
        curves, ax=ax, aucs={k: 0.5 for k in curves}, op_points={k: (0.5, 0.5**1.5) for k in curves}
    )
    fig.canvas.draw()
    assert _legends(fig) and not _covered(fig)
    plt.close(fig)


def test_the_tracking_legend_covers_no_curve(monkeypatch, tmp_path):
    """Tracking errors of four faulty sensors, both signs, spread over two decades: no free corner in the panel
    for the legend of nine curves; it goes below the panels."""
    rng = np.random.default_rng(3)
    rows = []
    for k in range(4):
        for neg in (False, True):
            j = 2 * k + neg  # eight curves evenly spaced in log y, slightly rising
            for m in (0.025, 0.05, 0.1, 0.25, 0.5, 1.0):
                for _r in range(12):
                    e = (
                        10 ** (-2 + 2 * j / 7)
                        * (1 + 0.2 * math.log10(m / 0.025))
                        * (1 + 0.02 * rng.standard_normal())
                    )
                    rows.append(
                        {
                            "fault_sensor": k,
                            "magnitude": -m if neg else m,
                            "status": "ok",
                            "track_x_rmse_post": e,
                        }
                    )
    rows += [{"fault_sensor": -1, "magnitude": 0.0, "status": "ok", "track_x_rmse_post": 0.3}] * 12
    d = pd.DataFrame(rows).assign(fault_type="bias", onset=20.0, point_hash=lambda t: t.index.astype(str))
    d["realization"] = 0
    figs = []
    monkeypatch.setattr(sweep_figures.plots, "save_figure", lambda fig, stem, *a, **k: figs.append(fig) or [])
    sweep_figures.tracking_figure(d, ["x"], ["x", "y", "z", "psi"], {}, ["bias"], 5, "", tmp_path, [])
    (fig,) = figs
    fig.canvas.draw()
    assert _legends(fig) and not _covered(fig)
    pickle.dumps(fig)
    plt.close(fig)


def test_gain_signs_are_drawn_apart_in_one_style_per_label_with_the_baselines(monkeypatch, tmp_path):
    """Gain faults of -0.5 and +0.5 share |m| = 0.5: every detector's point of both signs is visible beside the
    others, the baselines are drawn as for bias, and a label keeps its colour and marker in every panel even where
    a curve is missing (psi: every m < 0 flight diverged)."""
    gos, others = _cells(
        "gain",
        [0, 1],
        [-0.5, 0.5],
        rate=lambda det, k, m: 1.0,
        n=lambda det, k, m: 0 if k == 1 and m < 0 else 96,
    )
    fig, caps = _detection_figure(monkeypatch, tmp_path, gos, others, "gain", ["x", "psi"])
    ax_x, ax_psi = _rate_axes(fig)
    style = {}
    for ax, n_points in ((ax_x, 6), (ax_psi, 3)):
        pts = {
            ln.get_label(): ln.get_transform().transform(ln.get_xydata())[0]
            for ln in ax.get_lines()
            if len(ln.get_xdata()) == 1
            and np.isfinite(ln.get_ydata()).all()
            and "target" not in ln.get_label()
        }
        assert len(pts) == n_points
        xs = np.sort([p[0] for p in pts.values()])
        assert np.diff(xs).min() >= 4.0  # points apart (display points at 72 dpi: pixels)
        for ln in ax.get_lines():
            if ln.get_label() in pts:
                st = (ln.get_color(), ln.get_marker(), ln.get_markerfacecolor(), ln.get_linestyle())
                assert style.setdefault(ln.get_label(), st) == st  # one style per label, every panel
    labels = set(style)
    assert {lab.split(" (")[0].split(",")[0] for lab in labels} == {"gos", "cusum", "innovation"}
    neg = [s for lab, s in style.items() if lab.endswith("m < 0")]
    pos = [s for lab, s in style.items() if lab.endswith("m > 0")]
    assert neg and pos and {s[2:] for s in neg}.isdisjoint({s[2:] for s in pos})  # the signs look apart
    assert "baseline detectors" in caps[0][0]
    plt.close(fig)


def test_a_single_magnitude_panel_shows_every_detectors_point(monkeypatch, tmp_path):
    """A stuck sensor (no magnitude) detected in every flight by every detector: three points side by side."""
    gos, others = _cells("stuck", [0], [0.0], rate=lambda det, k, m: 1.0)
    fig, _ = _detection_figure(monkeypatch, tmp_path, gos, others, "stuck", ["x"])
    (ax,) = _rate_axes(fig)
    xs = [
        ln.get_transform().transform(ln.get_xydata())[0, 0]
        for ln in ax.get_lines()
        if len(ln.get_xdata()) == 1 and ln.get_label() != "target 0.95"
    ]
    assert len(xs) == 3 and np.diff(np.sort(xs)).min() >= 4.0
    plt.close(fig)


def _texts(ax):
    """The visible, non-empty labels of ``ax``: its texts and annotations, title, axis labels, tick labels."""
    ts = list(ax.texts) + [ax.title, ax.xaxis.label, ax.yaxis.label]
    ts += list(ax.get_xticklabels()) + list(ax.get_yticklabels())
    return [t for t in ts if t.get_visible() and t.get_text().strip()]


def _overlapping(ax):
    r = ax.figure.canvas.get_renderer()
    boxes = [(t.get_text(), t.get_window_extent(r).expanded(1.0, 1.0).padded(-0.5)) for t in _texts(ax)]
    return [(a, b) for i, (a, ba) in enumerate(boxes) for b, bb in boxes[i + 1 :] if ba.overlaps(bb)]


def _delays(spec):
    """Delay rows: per magnitude, ``(status, detected flights, delays)``."""
    rows = []
    for m, (status, det, delays) in spec.items():
        for i in range(96):
            rows.append(
                {
                    "fault_sensor": 0,
                    "magnitude": m,
                    "status": status[i] if isinstance(status, list) else status,
                    "detected": i < det,
                    "detection_delay": delays[i % len(delays)] if i < det else np.nan,
                }
            )
    return pd.DataFrame(rows)


@pytest.mark.parametrize("step", [None, 0.01])
def test_no_two_labels_of_a_delay_panel_overlap(step):
    """An all-diverged magnitude next to fast detections (the censoring stated off scale), and an n/a magnitude
    next to an all-diverged one with the window-end line: every count, reason and note keeps its own place."""
    fast = _delays(
        {-0.5: ("diverged", 0, [0.0]), 0.5: ("ok", 96, [0.0, 0.01, 0.02])}
        | {m: ("ok", 90, [0.0, 0.01, 0.03, 0.05]) for m in (0.025, 0.05, 0.1, 0.25)}
    )
    lost = _delays({0.05: (["ok"] * 36 + ["diverged"] * 60, 0, [0.0]), 0.2: ("diverged", 0, [0.0])})
    for d in (fast, lost):
        fig, ax = plt.subplots(figsize=(5.5, 3.8))
        kw = {} if step is None else {"step": step}
        plots.plot_delay_distributions(d, ax=ax, group="magnitude", censor=20.0, unit="m", min_n=52, **kw)
        fig.tight_layout()
        fig.canvas.draw()
        assert not _overlapping(ax)
        # nothing written over a box, a whisker or a flight's point
        p = _curve_points(ax, data_only=True)
        for t in ax.texts:
            b = t.get_window_extent()
            assert not ((p[:, 0] > b.x0) & (p[:, 0] < b.x1) & (p[:, 1] > b.y0) & (p[:, 1] < b.y1)).any()
        plt.close(fig)


def test_the_delay_axis_tells_zero_from_one_step(tmp_path, monkeypatch):
    """Delays of 0, 1 and 2 simulation steps and half a second: on the symmetric-log axis 0 s sits above the
    axis' bottom and one step is well clear of it; the axis label and the caption name the step."""
    d = _delays({0.5: ("ok", 96, [0.0, 0.0, 0.01, 0.02, 0.5])})
    fig, ax = plt.subplots()
    plots.plot_delay_distributions(d, ax=ax, group="magnitude", censor=20.0, step=0.01)
    fig.canvas.draw()
    y0, y1, bottom = (ax.transData.transform([[1.0, v]])[0, 1] for v in (0.0, 0.01, ax.get_ylim()[0]))
    assert ax.get_yscale() == "symlog" and y0 - bottom >= 3.0 and y1 - y0 >= 10.0
    assert "0.01 s" in ax.get_ylabel()
    pickle.dumps(fig)
    plt.close(fig)
    monkeypatch.setattr(sweep_figures.plots, "save_figure", lambda fig, stem, *a, **k: [])
    d["fault_type"] = "bias"
    ((cap, _),) = sweep_figures.delay_figure(d, "bias", ["x"], 20.0, 52, "", tmp_path, [], 1, 1, 0.01)
    assert "simulation step (0.01 s)" in cap and "symmetric-log" in cap


def _mdf_rows():
    base = V | {
        "fault_type": "bias",
        "detector": "gos",
        "sign": 1,
        "target": 0.95,
        "min_magnitude": 0.02,
        "max_magnitude": 1.0,
    }
    return pd.DataFrame(
        [
            base | {"fault_sensor": 0, "mdf": 0.05, "mdf_lo": 0.045, "mdf_hi": 0.06, "status": "fitted"},
            base
            | {"fault_sensor": 1, "mdf": np.nan, "mdf_lo": np.inf, "mdf_hi": np.inf, "status": "above grid"},
        ]
    )


def test_the_minimum_detectable_fault_is_marked_on_its_panel(monkeypatch, tmp_path):
    """x has a fitted MDF: a vertical line at it, its interval shaded, its value written above the rates; y's
    detection never reaches the target: the panel says "not reached" and draws no MDF line.  Its largest
    magnitude (every flight diverged) and its cusum curve (every flight pre-alarmed) add an "n/a" label and a
    note: every note has its own row above the rates."""
    gos, others = _cells(
        "bias",
        [0, 1],
        [0.02, 0.05, 0.1, 0.2, 0.5, 1.0],
        n=lambda det, k, m: 0 if k == 1 and (m == 1.0 or det == "cusum") else 96,
    )
    fig, caps = _detection_figure(monkeypatch, tmp_path, gos, others, "bias", ["x", "y"], mdf=_mdf_rows())
    ax_x, ax_y = _rate_axes(fig)
    (line,) = [ln for ln in ax_x.get_lines() if "MDF" in ln.get_label()]
    assert np.allclose(line.get_xdata(), 0.05)
    (span,) = [p for p in ax_x.patches if "MDF" in p.get_label()]
    box = span.get_window_extent()
    lo, hi = (ax_x.transData.transform([[v, 0.5]])[0, 0] for v in (0.045, 0.06))
    assert box.x0 == pytest.approx(lo, abs=1.0) and box.x1 == pytest.approx(hi, abs=1.0)
    (note,) = [t for t in ax_x.texts if "MDF" in t.get_text()]
    assert "0.05 m [0.045, 0.06]" in note.get_text()
    top = ax_x.transData.transform([[0.5, 1.02]])[0, 1]  # the note sits above every rate
    assert note.get_window_extent().y0 >= top
    assert not [ln for ln in ax_y.get_lines() if "MDF" in ln.get_label()]
    texts = {t.get_text(): t for t in ax_y.texts}
    assert "n/a" in texts and any(t.startswith("not drawn: cusum") for t in texts)
    assert any("not reached up to 1 m" in t for t in texts)
    top_y = ax_y.transData.transform([[0.5, 1.02]])[0, 1]
    assert all(t.get_window_extent().y0 >= top_y for t in ax_y.texts)
    assert not _overlapping(ax_x) and not _overlapping(ax_y)
    assert "minimum detectable fault" in caps[0][0]
    plt.close(fig)


def _delay_metrics():
    """GOS and cusum delay cells of sensor 0: the GOS detects fast at every magnitude but the smallest (3 flights),
    the cusum's largest magnitude has too few evaluable flights."""
    rows = []
    mags = [0.05, 0.1, 0.2, 0.5]
    for det, med in (("gos", [0.3, 0.02, 0.0, 0.0]), ("cusum", [4.0, 2.0, 0.5, 0.1])):
        for m, md in zip(mags, med):
            key = V | {"fault_type": "bias", "fault_sensor": 0, "magnitude": m, "detector": det}
            detected = 3 if det == "gos" and m == 0.05 else 80
            evaluable = 20 if det == "cusum" and m == 0.5 else 96
            rows += [
                key
                | {
                    "metric": "detection_rate",
                    "value": detected / evaluable,
                    "lo": 0.0,
                    "hi": 1.0,
                    "n": evaluable,
                },
                key | {"metric": "delay_median", "value": md, "lo": 0.8 * md, "hi": 1.3 * md, "n": detected},
                key | {"metric": "delay_p25", "value": 0.5 * md, "lo": np.nan, "hi": np.nan, "n": detected},
                key | {"metric": "delay_p75", "value": 2.0 * md, "lo": np.nan, "hi": np.nan, "n": detected},
            ]
    m = pd.DataFrame(rows)
    return m[m.detector == "gos"], m[m.detector != "gos"]


def test_the_median_delay_is_drawn_against_the_magnitude(monkeypatch, tmp_path):
    """Per detector the median delay of the cells with enough evaluable and detected flights on a line, its
    interquartile range as a band and its bootstrap interval as bars; a cell of 3 detected flights as a cross off
    the line; a cell with too few evaluable flights not at all; no figure for a type with one magnitude."""
    from lpvjax.evaluate.report.delay_magnitude import delay_vs_magnitude_figure

    gos, others = _delay_metrics()
    figs = []
    monkeypatch.setattr(
        sweep_figures.plots, "save_figure", lambda fig, stem, *a, **k: figs.append(fig) or [stem]
    )
    files = []
    caps = delay_vs_magnitude_figure(gos, others, "bias", ["x", "y"], V, 52, 0.01, 0.95, "", tmp_path, files)
    ((cap, path),) = caps
    assert path == "figures/delay_vs_magnitude_bias.png" and files == [tmp_path / "delay_vs_magnitude_bias"]
    assert "interquartile" in cap and "95% bootstrap interval of the median" in cap
    (fig,) = figs
    fig.canvas.draw()
    assert not _covered(fig)
    pickle.dumps(fig)
    ax = fig.axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines() if not ln.get_label().startswith("_")}
    g, c = lines["gos"], lines["cusum (baseline, same flights)"]
    assert np.allclose(g.get_xdata(), [0.1, 0.2, 0.5]) and np.allclose(g.get_ydata(), [0.02, 0.0, 0.0])
    assert np.allclose(c.get_xdata(), [0.05, 0.1, 0.2]) and np.allclose(c.get_ydata(), [4.0, 2.0, 0.5])
    crosses = [ln for ln in ax.get_lines() if ln.get_marker() == "x"]
    assert len(crosses) == 1 and np.allclose(crosses[0].get_xydata(), [[0.05, 0.3]])
    ys = [
        (round(float(p.vertices[:, 1].min()), 6), round(float(p.vertices[:, 1].max()), 6))
        for pc in ax.collections
        if isinstance(pc, PolyCollection)
        for p in pc.get_paths()
    ]
    assert (0.25, 8.0) in ys  # cusum's band: p25 of the 0.5 s median up to p75 of the 4 s one
    bars = [seg for lc in ax.collections if isinstance(lc, LineCollection) for seg in lc.get_segments()]
    assert any(np.allclose(s[:, 1], [3.2, 5.2]) for s in bars)  # the bootstrap interval of the 4 s median
    assert ax.get_xscale() == "log" and ax.get_yscale() == "symlog"
    assert [t.get_text() for t in fig.axes[1].texts] == [  # y has no cell: its panel says so
        "no delay: no cell with 52 evaluable flights and a detection"
    ]
    one = gos[gos.magnitude == 0.1].assign(magnitude=0.5)
    assert delay_vs_magnitude_figure(one, None, "bias", ["x"], V, 52, 0.01, 0.95, "", tmp_path, []) == []
    plt.close(fig)
