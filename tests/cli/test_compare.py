"""lpvjax compare on two fake sweeps sharing seeds."""

import tomllib

import pytest
from fakesim import SPEC, FakeDesign, fake_runner

import lpvjax.evaluate as sweep
from lpvjax.cli.main import main
from lpvjax.errors import ConfigError
from lpvjax.evaluate import stats
from lpvjax.evaluate.report.compare import compare_tables


def _sw(tmp, gain):
    spec = sweep.parse_spec(tomllib.loads(SPEC), SPEC, "s.toml")

    def r(*a, **k):
        return fake_runner(*a, gain=gain, **k)

    return sweep.run_sweep(
        spec, tmp, runner=r, designs={"A": FakeDesign()}, progress=False, report=False, log=lambda s: None
    )


@pytest.mark.slow
def test_compare_paired_mcnemar(tmp_path, capsys):
    a = _sw(tmp_path / "a", 6.0)
    b = _sw(tmp_path / "b", 3.0)  # weaker fault signature: fewer detections on the same seeds
    t = compare_tables(a.decided, b.decided)
    assert len(t) == 6
    row = t[(t.fault_sensor == 0) & (t.magnitude == 0.3)].iloc[0]
    da = a.decided[(a.decided.fault_sensor == 0) & (a.decided.magnitude == 0.3)].sort_values("realization")
    db = b.decided[(b.decided.fault_sensor == 0) & (b.decided.magnitude == 0.3)].sort_values("realization")
    ref = stats.mcnemar(da["detected"].to_numpy(), db["detected"].to_numpy())
    assert (row.a_only, row.b_only) == (ref.b, ref.c) and row.mcnemar_p == pytest.approx(ref.pvalue)
    assert row.a_only > 0 and row.mcnemar_p < 0.05
    assert main(["compare", str(tmp_path / "a"), str(tmp_path / "b")]) == 0
    assert "mcnemar_p" in capsys.readouterr().out
    assert main(["compare", str(tmp_path / "a"), str(tmp_path / "nothing")]) == 2


def _cell(detected, delay, pre_alarmed=None):
    import numpy as np
    import pandas as pd

    n = len(detected)
    t = pd.DataFrame(
        {
            "realization": np.arange(n),
            "fault_type": "bias",
            "fault_sensor": 0,
            "magnitude": 1.0,
            "onset": 20.0,
            "status": "ok",
            "detected": detected,
            "detection_delay": np.where(detected, delay, np.nan),
        }
    )
    if pre_alarmed is not None:
        t["pre_alarmed"] = pre_alarmed
    return t


def test_compare_a_design_that_misses_more_does_not_look_faster():
    import numpy as np

    n = 40
    a = _cell(np.ones(n, bool), np.full(n, 1.0))  # A: every flight detected after 1 s
    b = _cell(np.arange(n) % 2 == 0, np.full(n, 0.5))  # B: half missed, the rest after 0.5 s
    r = compare_tables(a, b).iloc[0]
    assert r["n_pairs"] == n and r["b_only"] == 0 and r["a_only"] == 20
    # misses are censored (slower than any detection): B's median censored delay is inf, A is the faster one
    assert r["delay_med_a"] == 1.0 and np.isinf(r["delay_med_b"])
    assert r["delay_diff_med"] < 0 and r["delay_p"] < 0.01
    assert "mw_p" not in r.index and r["delay_test"].startswith("Wilcoxon signed rank")
    # the same delays without misses: B is faster, and the paired test says so
    r2 = compare_tables(a, _cell(np.ones(n, bool), np.full(n, 0.5))).iloc[0]
    assert r2["delay_diff_med"] == 0.5 and r2["delay_p"] < 0.01
    # pre-alarmed pairs are left out and counted
    pa = np.zeros(n, bool)
    pa[:3] = True
    r3 = compare_tables(_cell(np.ones(n, bool), np.full(n, 1.0), pa), b).iloc[0]
    assert (r3["n_pairs"], r3["n_excluded"]) == (n - 3, 3)


@pytest.mark.slow
def test_load_run_keeps_the_decisions_of_a_simulate_folder(design_dir, tmp_path):
    import json

    import pandas as pd

    from lpvjax.evaluate.report.compare import load_run

    thr = tmp_path / "thr.json"
    thr.write_text(json.dumps({"thresholds": [0.24, 0.1, 0.25, 0.26], "persistence": 1}))
    out = tmp_path / "run"
    args = [
        "simulate",
        "--design",
        str(design_dir),
        "--scenario",
        "paper-bias",
        "--n",
        "2",
        "--no-progress",
        "--out",
        str(out),
    ]
    assert main(args + ["--thresholds", str(thr), "--rule", "earliest", "--window", "0.5"]) == 0
    stored = pd.read_parquet(out / "realizations.parquet")
    stored["isolated"] = [7, 8]  # marks: only a reader of the stored decisions returns them
    stored.to_parquet(out / "realizations.parquet", index=False)
    t = load_run(out, window=2.0)  # its own decisions (earliest rule, 0.5 s), not re-decided at 2 s
    assert t["isolated"].tolist() == [7, 8]


@pytest.mark.slow
def test_compare_pairs_flights_within_a_detector_never_across(tmp_path):
    text = SPEC.replace("onset = [10.0]", 'onset = [10.0]\ndetector = ["gos", "cusum"]')
    spec = sweep.parse_spec(tomllib.loads(text), text, "s.toml")
    runs = [
        sweep.run_sweep(
            spec,
            tmp_path / n,
            runner=lambda *a, g=g, **k: fake_runner(*a, gain=g, **k),
            designs={"A": FakeDesign()},
            progress=False,
            report=False,
            log=lambda s: None,
        )
        for n, g in (("a", 6.0), ("b", 3.0))
    ]
    t = compare_tables(runs[0].decided, runs[1].decided)
    assert len(t) == 12 and set(t["detector"]) == {"gos", "cusum"}
    assert (t["n_pairs"] + t["n_excluded"] == 40).all()  # each flight paired once, within its detector
    two = runs[0].decided.assign(design=["A", "B"] * (len(runs[0].decided) // 2))
    with pytest.raises(ConfigError, match="holds several designs"):
        compare_tables(two, runs[1].decided)


def test_compare_says_when_every_matched_flight_is_pre_alarmed():
    # `compare run-thr run-thr` says the matched flights are all pre-alarmed, not "no matching faulty cells"
    import numpy as np

    a = _cell(np.zeros(20, bool), 0.0, pre_alarmed=np.ones(20, bool))
    with pytest.raises(ConfigError, match=r"1 faulty cells match.*pre-alarmed .*A 20/20, B 20/20"):
        compare_tables(a, a.copy())


def test_compare_float32_rounding_of_delays_is_no_delay_shift():
    """A float32 run and a float64 run of the same flights alarm at the same samples; their delays differ by the
    rounding of an onset float32 cannot represent (about a microsecond): ties, not a significant shift."""
    import numpy as np

    n = 30
    rng = np.random.default_rng(5)
    steps = rng.integers(3, 40, n) * 0.01  # alarms on the 0.01 s grid
    a = _cell(np.ones(n, bool), steps)
    b = _cell(np.ones(n, bool), steps + 1.2e-6 * np.sign(rng.standard_normal(n)))
    r = compare_tables(a, b).iloc[0]
    assert r["delay_diff_med"] == 0.0 and np.isnan(r["delay_p"])  # every pair a tie: no test to run
    # one whole sample later on every flight is a shift
    r2 = compare_tables(a, _cell(np.ones(n, bool), steps + 0.01)).iloc[0]
    assert abs(r2["delay_diff_med"] + 0.01) < 1e-12 and r2["delay_p"] < 0.01


def test_compare_with_a_run_flown_without_thresholds_says_so():
    import numpy as np

    a = _cell(np.zeros(20, bool), 0.0, pre_alarmed=np.ones(20, bool))
    a.attrs["lpvjax_decided_without_thresholds"] = True
    b = _cell(np.ones(20, bool), 0.5, pre_alarmed=np.zeros(20, bool))
    with pytest.raises(
        ConfigError, match=r"A flew without thresholds .*compare runs flown with --thresholds"
    ) as e:
        compare_tables(a, b)
    assert "thresholds too low" not in str(e.value)


def test_compare_pairs_isolation_too():
    """Both runs detect every flight; A isolates all 30 to the faulty sensor, B 18 (12 to another sensor): the
    isolation shares and their McNemar test (12 discordant pairs, exact: p = 2 / 2**12)."""
    import numpy as np

    n = 30
    a = _cell(np.ones(n, bool), np.full(n, 0.5)).assign(isolated=0)
    b = _cell(np.ones(n, bool), np.full(n, 0.5)).assign(isolated=np.where(np.arange(n) < 18, 0, 2))
    r = compare_tables(a, b).iloc[0]
    assert (r["iso_a"], r["iso_b"]) == (1.0, 0.6)
    assert abs(r["iso_mcnemar_p"] - 2.0 / 2**12) < 1e-12
