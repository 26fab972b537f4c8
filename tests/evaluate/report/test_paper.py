"""``lpvjax paper`` on the real default design (short tuning run, 50 s flights: both paper faults occur)."""

import json

import numpy as np
import pytest

HORIZON = 50.0  # the paper-faulty y bias starts at 45 s, so this keeps both faults
TUNE_N = 100  # >= required_runs(0.05, 4, "joint") = 99
SIGNATURE_N = 24  # flights over which the signature example's outcomes are counted
FIGS = ("fig4", "fig5", "fig6", "fig7", "fig8")


def _check_png(path):
    from PIL import Image

    assert path.exists(), path
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", path
    with Image.open(path) as im:
        im.verify()  # raises on a truncated/corrupt file
    with Image.open(path) as im:
        w, h = im.size
    assert w > 200 and h > 100, (path, im.size)


LABELS: dict = {}  # figure name -> [(xlabel, ylabel, title) per axes], recorded as the figures are saved


@pytest.fixture(scope="module")
def paper_run(default_design, tmp_path_factory):
    from lpvjax.evaluate.report import paper

    real = paper.save_figure

    def record(fig, stem, **kw):
        LABELS[stem.name] = [(ax.get_xlabel(), ax.get_ylabel(), ax.get_title()) for ax in fig.axes]
        return real(fig, stem, **kw)

    out = tmp_path_factory.mktemp("paper")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(paper, "save_figure", record)
        sig = paper.reproduce(
            default_design,
            out,
            seed=0,
            horizon=HORIZON,
            tune_n=TUNE_N,
            design_path="the/design",
            signature_n=SIGNATURE_N,
        )
    return out, sig


@pytest.mark.slow
def test_paper_axes_labelled_with_time_units_and_sensor_names(paper_run, default_design):
    sensors = list(default_design.sensors)
    for name in ("fig5", "fig6", "fig7", "fig8"):
        axes = LABELS[name]
        assert any(x == "t (s)" for x, _, _ in axes), name  # the time axis, with its unit
        assert all(y for _, y, _ in axes), name  # every panel says what it shows
    assert all("(m)" in y or "(rad)" in y for _, y, _ in LABELS["fig6"])
    assert [y for _, y, _ in LABELS["fig5"]][:4] == ["m", "m", "m", "rad"]
    ys = [y for _, y, _ in LABELS["fig7"]]
    assert ys[: len(sensors)] == [
        f"‖r¬{s}‖/τ(r¬{s})" for s in sensors
    ]  # residuals named by the excluded sensor
    assert "r1" not in " ".join(ys) and "r0" not in " ".join(ys)


@pytest.mark.slow
def test_paper_records_its_run(paper_run, default_design):
    out, sig = paper_run
    run = json.loads((out / "run.json").read_text())
    assert run["command"] == "paper" and run["seed"] == 0 and run["horizon"] == HORIZON
    assert run["design"] == "the/design" and run["design_hash"] == default_design.hash
    assert "lpvjax" in run["versions"] and run["thresholds"] == pytest.approx(sig["thresholds"])


@pytest.mark.slow
def test_paper_figures_and_signature_files(paper_run, default_design):
    out, sig = paper_run
    for f in FIGS:
        _check_png(out / f"{f}.png")
    text = (out / "signature.md").read_text()
    p = len(default_design.sensors)
    assert len(sig["signature"]) == p and set(sig["signature"]) <= {"0", "1"}
    assert f"S = [{' '.join(sig['signature'])}]" in text and f"**{sig['isolated']}**" in text
    # the isolation follows the design's incidence matrix: a unique exact column match, else unknown/none
    inc = np.asarray(default_design.arrays["incidence"], int)
    s = np.array([int(c) for c in sig["signature"]])
    match = [k for k in range(p) if np.array_equal(inc[:, k], s)]
    expected = "none" if not s.any() else default_design.sensors[match[0]] if len(match) == 1 else "unknown"
    assert sig["isolated"] == expected
    if s.any():  # first alarm at or after the z-sinusoid onset (12 s), inside the flight
        assert 12.0 <= sig["detection_time"] < HORIZON
    notes = (out / "notes.md").read_text()
    assert (
        f"{TUNE_N} fault-free flights of {HORIZON:g} s" in notes
        and f"{HORIZON:g} s (the paper's: 60 s)" in notes
    )
    thr = np.asarray(sig["thresholds"])
    assert thr.shape == (p,) and np.all(np.isfinite(thr)) and np.all(thr > 0)


@pytest.mark.slow
def test_paper_fig4_scheduling_curves_are_convex_weights(paper_run, default_design):
    from lpvjax.design.lpv import scheduling

    _, sig = paper_run
    f4 = sig["fig4"]
    rho, t = f4["rho"], f4["t"]
    h = len(default_design.arrays["psi_vertices"])
    assert rho.shape == (t.size, h) and t.size == int(round(HORIZON / 0.01))
    assert np.all(rho >= 0)
    np.testing.assert_allclose(rho.sum(axis=1), 1.0, rtol=0, atol=1e-12)
    # the plotted curves are Eq. 47 evaluated at the scheduling yaw (paper-notes §4, §24)
    ref = np.asarray(
        scheduling(f4["psi_s"], default_design.arrays["psi_vertices"], float(default_design.arrays["sigma"]))
    )
    np.testing.assert_allclose(rho, ref, rtol=0, atol=1e-9)
    # the flight changes heading (set points 1.2217 -> 0.5 -> 1.0 rad): the weights are not constant
    assert np.ptp(rho, axis=0).max() > 0.05


@pytest.mark.slow
def test_paper_cli_with_thresholds_file(paper_run, design_dir, tmp_path, capsys):
    from lpvjax.cli.main import main

    _, sig = paper_run
    thr = tmp_path / "thr.json"
    thr.write_text(json.dumps({"thresholds": sig["thresholds"], "persistence": 1}))
    out = tmp_path / "cli"
    rc = main(
        [
            "paper",
            "--design",
            design_dir,
            "--thresholds",
            str(thr),
            "--horizon",
            str(HORIZON),
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    stdout = capsys.readouterr().out
    assert f"signature {sig['signature']} -> {sig['isolated']}" in stdout  # same seed, same thresholds
    for f in FIGS:
        _check_png(out / f"{f}.png")
    assert "given thresholds" in (out / "notes.md").read_text()


def test_paper_cli_short_horizon_is_one_line_error(design_dir, tmp_path, capsys):
    from lpvjax.cli.main import main

    thr = tmp_path / "thr.json"
    thr.write_text(json.dumps({"thresholds": [1.0, 1.0, 1.0, 1.0], "persistence": 1}))
    rc = main(
        [
            "paper",
            "--design",
            design_dir,
            "--thresholds",
            str(thr),
            "--horizon",
            "30",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and "horizon: 30 s" in err and "onset 45 s" in err
    assert not (tmp_path / "o").exists()  # refused before simulating or writing


def test_paper_says_compiling_once():
    # `lpvjax paper` prints "compiling (one-time, ...)" once, not once per study
    from lpvjax.evaluate.report.paper import compile_once

    lines = []
    say = compile_once(lines.append)
    for m in (
        "paper: tuning",
        "compiling (one-time, ~9 s)...",
        "compiling (one-time, ~9 s)...",
        "paper: figures",
        "compiling (one-time, ~3 s)...",
    ):
        say(m)
    assert sum(s.startswith("compiling") for s in lines) == 1 and "one-time" not in " ".join(lines)
    assert lines[0] == "paper: tuning" and lines[-1] == "paper: figures"


@pytest.mark.slow
def test_the_signature_example_counts_its_outcomes_over_flights_with_intervals(paper_run, default_design):
    from lpvjax.evaluate.report import paper
    from lpvjax.sim import SimOptions

    out, sig = paper_run
    rows = sig["outcomes"]
    rules = {r["rule"] for r in rows}
    assert rules == {"peak signature", "directional"}  # tuned thresholds bring the directional rule's inputs
    for fault, (_, answer) in paper.SIGNATURE_FAULTS.items():
        for rule in rules:
            mine = [r for r in rows if r["fault"] == fault and r["rule"] == rule]
            assert sum(r["count"] for r in mine) == SIGNATURE_N and all(r["n"] == SIGNATURE_N for r in mine)
            assert [r["outcome"] for r in mine if r["paper"]] == [answer]  # listed even when never reached
            for r in mine:
                assert r["lo"] <= r["share"] <= r["hi"] and r["share"] == pytest.approx(
                    r["count"] / SIGNATURE_N
                )
    text = (out / "signature.md").read_text()
    assert f"## Over {SIGNATURE_N} flights" in text
    assert json.loads((out / "run.json").read_text())["signature_n"] == SIGNATURE_N
    # the counts are of the figures' flight and its neighbours: one flight from the same seed is the figures' one
    one = paper.signature_outcomes(
        default_design,
        SimOptions(n=1, seed=0, persistence=1, horizon=HORIZON),
        np.asarray(sig["thresholds"]),
        2.0,
        None,
    )
    got = {r["fault"]: r["outcome"] for r in one if r["count"] == 1}
    assert got == {"z sinusoid": sig["isolated"], "y bias": sig["y_bias_isolated"]}
