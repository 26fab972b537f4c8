"""The design cache of a sweep: synthesis once per config, reuse, infeasible designs, and real sweeps over designs.

The fake-synthesis tests return the session's real default design (its arrays, with the asked config in its
metadata), so the cache reads and writes real design files without an LMI solve; the last test runs two real
syntheses (one feasible, one infeasible) and the real simulator.
"""

import dataclasses
import json
import os
import shutil
import time
import tomllib

import pandas as pd
import pytest
from fakesim import fake_runner

from lpvjax.design.file import Design, DesignConfig
from lpvjax.errors import ConfigError, SynthesisError
from lpvjax.evaluate.run import run_sweep
from lpvjax.evaluate.sweep.design_cache import FAILURE, PARTIAL_MAX_AGE_S, cache_entry, resolve_named
from lpvjax.evaluate.sweep.designs import NamedDesign, design_key
from lpvjax.evaluate.sweep.spec import parse_spec
from lpvjax.progress import Reporter, reporting

INFEASIBLE = "LMI observer (Theorem 1 Eq. 21 + Corollary 1 disk) is infeasible (clarabel: solver error)"


class FakeSynth:
    """``synthesize`` stand-in: counts its calls; the default design's arrays, or a SynthesisError for a disk
    radius below 0.1 (as a real infeasible disk)."""

    def __init__(self, base: Design):
        self.base, self.calls = base, []

    def __call__(self, config):
        self.calls.append(config)
        if config.disk[1] < 0.1:
            raise SynthesisError(INFEASIBLE)
        if config.sensors == ("x", "y", "psi"):
            raise ConfigError("sensors ['x', 'y', 'psi'] leave the system unobservable")
        meta = dict(self.base.meta) | {"config": config.as_dict(), "gamma": 0.03 + config.decay}
        return dataclasses.replace(self.base, meta=meta, path=None, origin="")


@pytest.fixture
def synth(default_design):
    return FakeSynth(default_design)


ENTRIES = (
    NamedDesign("nominal"),
    NamedDesign("slow", {"decay": 0.05}),
    NamedDesign("tight", {"disk": [-0.05, 0.05], "decay": 0.01}),
)


def test_each_config_is_synthesized_once_and_reused(tmp_path, synth):
    designs, rec = resolve_named(ENTRIES, tmp_path / "c", synth=synth)
    assert [c.decay for c in synth.calls] == [0.2, 0.05, 0.01]
    assert list(designs) == ["nominal", "slow"] and list(rec) == ["nominal", "slow", "tight"]
    for nd in ENTRIES:
        entry = cache_entry(tmp_path / "c", nd.config())
        assert entry.name == design_key(nd.config()) and rec[nd.name]["key"] == entry.name
        assert rec[nd.name]["synthesized"] and rec[nd.name]["path"] == str(entry.resolve())
    assert (tmp_path / "c" / rec["slow"]["key"] / "design.npz").exists()
    assert rec["slow"]["design_hash"] == designs["slow"].hash and rec["slow"]["overrides"] == {"decay": 0.05}
    assert rec["slow"]["config"]["decay"] == 0.05 and rec["slow"]["status"] == "ok"
    assert rec["tight"]["status"] == "infeasible" and rec["tight"]["reason"] == INFEASIBLE
    assert rec["tight"]["error"] == "SynthesisError" and rec["tight"]["design_hash"] is None
    fail = json.loads((tmp_path / "c" / rec["tight"]["key"] / FAILURE).read_text())
    assert fail["reason"] == INFEASIBLE and fail["config"]["disk"] == [-0.05, 0.05]
    assert not list((tmp_path / "c").glob(".partial-*"))  # every entry renamed into place
    before = {n: os.stat(tmp_path / "c" / r["key"]).st_mtime_ns for n, r in rec.items()}

    # the second resolution synthesizes nothing, the infeasible design included
    lines = []
    with reporting(Reporter(lines.append)):
        designs2, rec2 = resolve_named(ENTRIES, tmp_path / "c", synth=synth)
    assert any(s.startswith("design tight: infeasible (cached in") for s in lines)
    assert len(synth.calls) == 3
    assert not any(r["synthesized"] for r in rec2.values()) and rec2["tight"]["reason"] == INFEASIBLE
    assert designs2["slow"].hash == designs["slow"].hash and "cached" in designs2["slow"].origin
    assert {n: os.stat(tmp_path / "c" / r["key"]).st_mtime_ns for n, r in rec2.items()} == before


def test_damaged_or_foreign_entries_are_made_again(tmp_path, synth):
    entries = ENTRIES[:2]
    _, rec = resolve_named(entries, tmp_path, synth=synth)
    npz = tmp_path / rec["nominal"]["key"] / "design.npz"
    npz.write_bytes(npz.read_bytes()[:100])  # truncated
    js = tmp_path / rec["slow"]["key"] / "design.json"  # another design's file under this key
    meta = json.loads(js.read_text())
    meta["config"]["decay"] = 0.07
    js.write_text(json.dumps(meta))
    lines = []
    with reporting(Reporter(lines.append)):
        designs, rec2 = resolve_named(entries, tmp_path, synth=synth)
    assert len(synth.calls) == 4 and all(r["synthesized"] for r in rec2.values())
    assert any("unusable: it cannot be read" in s for s in lines)
    assert any("unusable: its design was made from another config" in s for s in lines)
    assert designs["slow"].meta["config"]["decay"] == 0.05


def test_leftover_partial_entries_are_removed_when_old(tmp_path, synth):
    old, young = tmp_path / ".partial-abc-12345678", tmp_path / ".partial-def-12345678"
    for p in (old, young):
        p.mkdir()
        (p / "design.npz").write_bytes(b"half")
    t = time.time() - PARTIAL_MAX_AGE_S - 10
    os.utime(old, (t, t))
    resolve_named(ENTRIES[:1], tmp_path, synth=synth)
    assert not old.exists() and young.exists()  # a young one may be another sweep's synthesis in progress


def test_a_config_the_synthesis_rejects_names_the_design(tmp_path, synth):
    bad = NamedDesign("no-z", {"sensors": ["x", "y", "psi"]})
    with pytest.raises(ConfigError, match=r"^\[designs.no-z\]: sensors \['x', 'y', 'psi'\] leave the system"):
        resolve_named((ENTRIES[0], bad), tmp_path, synth=synth)
    assert not list(tmp_path.glob(".partial-*")) and not cache_entry(tmp_path, bad.config()).exists()


SPEC = """\
[sweep]
name = "designs"
n = 40
seed = 3

[thresholds]
far = 0.05
tune_n = 400
validate_n = 200

[scenario]
horizon = 30.0
eval_start = 2.0

[designs.nominal]
[designs.slow]
decay = 0.05
[designs.tight]
disk = [-0.05, 0.05]
decay = 0.01

[grid]
magnitude = [0.1, 0.3]
sensor = ["x", 2]
onset = [10.0]
"""


def _spec(text=SPEC):
    return parse_spec(tomllib.loads(text), text, "spec.toml")


SEEDS: list = []


def _by_decay(design, point, n, seed, thresholds, scenario, **kw):
    """The fake simulator with a fault gain that depends on the design (the slow design sees faults better)."""
    SEEDS.append((point.design, point.fault_sensor, point.magnitude, n, seed))
    gain = 9.0 if design.meta["config"]["decay"] < 0.1 else 4.0
    return fake_runner(design, point, n, seed, thresholds, scenario, gain=gain)


@pytest.mark.slow
def test_sweep_over_named_designs_reuses_cache_and_lists_the_infeasible(tmp_path, synth, monkeypatch):
    from lpvjax.design import synthesis

    monkeypatch.setattr(synthesis, "synthesize", synth)
    out = tmp_path / "out"
    SEEDS.clear()
    warn = pytest.warns(
        UserWarning,
        match=r"^design tight is infeasible, left out of the sweep \(the report lists "
        r"it; cached in .*, delete it to try again\): LMI observer",
    )
    with warn:
        run = run_sweep(_spec(), out, runner=_by_decay)
    assert len(synth.calls) == 3 and list(run.designs) == ["nominal", "slow"]
    assert set(run.decided["design"]) == {"nominal", "slow"}
    # common random numbers: every cell of every design flies the same n flights of the same seed
    points = [c for c in SEEDS if c[0] != "default"]  # the tuning flights run as design "default"
    assert {c[3:] for c in points} == {(40, 3)} and len(points) == 2 * (2 * 2 + 1)
    assert {c[1:] for c in points if c[0] == "nominal"} == {c[1:] for c in points if c[0] == "slow"}
    report = (out / "report.md").read_text()
    sec = report[report.index("## Which design isolates best at 5 % FAR") : report.index("\n## Designs\n")]
    assert "**Best: `slow`**" in sec and "runner-up `nominal`" in sec
    assert "- **tight** (key `" in sec and INFEASIBLE in sec
    assert "Paired against the reference `nominal`" in sec and "Holm p correct" in sec
    man = json.loads((out / "manifest.json").read_text())
    assert [d["name"] for d in man["designs"]] == ["nominal", "slow", "tight"]
    assert man["designs"][1]["key"] == design_key(DesignConfig(decay=0.05))
    assert man["designs"][2]["status"] == "infeasible"
    d = pd.read_csv(out / "designs.csv")
    assert list(d["design"]) == ["nominal", "slow", "tight"] and d.loc[2, "reason"] == INFEASIBLE
    assert d.loc[1, "score"] > d.loc[0, "score"]
    pairs = pd.read_csv(out / "design_pairs.csv")
    assert set(pairs["design"]) == {"slow"} and len(pairs) == 4  # 2 sensors x 2 magnitudes
    assert pairs["only design"].sum() > pairs["only ref"].sum() and (pairs["pairs"] == 40).all()
    assert (out / "designs" / design_key(DesignConfig()) / "design.npz").exists()

    # a second run: nothing synthesized, nothing simulated; the cache may live elsewhere too
    with warn:
        again = run_sweep(_spec(), out, runner=_by_decay)
    assert len(synth.calls) == 3 and again.ran == 0 and again.skipped == run.ran
    shutil.move(out / "designs", tmp_path / "shared")
    with warn:
        cached = run_sweep(
            _spec(),
            tmp_path / "other",
            runner=_by_decay,
            design_cache=tmp_path / "shared",
        )
    assert len(synth.calls) == 3 and not (tmp_path / "other" / "designs").exists()
    assert cached.design_records["slow"]["path"] == str(
        (tmp_path / "shared" / design_key(DesignConfig(decay=0.05))).resolve()
    )


@pytest.mark.slow
def test_every_design_infeasible_is_one_line_exit_2(tmp_path, synth, monkeypatch, capsys):
    from lpvjax.cli.main import main
    from lpvjax.design import synthesis

    monkeypatch.setattr(synthesis, "synthesize", synth)
    text = SPEC.replace(
        "[designs.nominal]\n[designs.slow]\ndecay = 0.05\n",
        "[designs.tiny]\ndisk = [-0.06, 0.06]\ndecay = 0.01\n",
    )
    spec = tmp_path / "s.toml"
    spec.write_text(text)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err.startswith("lpvjax: error: every design of [designs] is infeasible, nothing to sweep: tiny: LMI")
        and "tight: LMI" in err
        and "\n" not in err
    )
    assert not (tmp_path / "o" / "report.md").exists()


REAL = """\
[sweep]
name = "real-designs"
n = 8
seed = 7
design_cache = "{cache}"

[thresholds]
file = "{thr}"

[scenario]
horizon = 12.0
eval_start = 5.0

[designs.nominal]
[designs.identity-W]
weighting = "identity"
[designs.tight-disk]
disk = [-0.05, 0.05]
decay = 0.09

[grid]
magnitude = [1.0]
sensor = ["y"]
onset = [8.0]
"""


@pytest.mark.slow
def test_real_sweep_over_two_designs_and_an_infeasible_one(
    tmp_path, design_dir, default_design, capsys, monkeypatch
):
    """Real LMI solves (identity-W feasible, tight-disk infeasible) and the real simulator; the nominal design is
    the session's, placed in the cache under its key, so the sweep must not synthesize it."""
    from lpvjax.cli.main import main

    p = default_design.arrays["incidence"].shape[0]
    thr = tmp_path / "thr.json"
    thr.write_text(
        json.dumps(
            {
                "thresholds": [0.9] * p,
                "persistence": 1,  # inputs, not expected outputs
                "onset_noise": {"mean": [0.1] * p, "std": [0.05] * p},
            }
        )
    )
    cache = tmp_path / "cache"
    shutil.copytree(design_dir, cache / design_key(DesignConfig()))
    spec = tmp_path / "real.toml"
    spec.write_text(REAL.format(cache=cache, thr=thr))
    out = tmp_path / "o"
    with pytest.warns(
        UserWarning,
        match=r"^design tight-disk is infeasible, left out of the sweep \(the report "
        r"lists it; .*\): LMI observer",
    ):
        assert main(["sweep", str(spec), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"design nominal: cached in {cache / design_key(DesignConfig())}" in err
    assert "design identity-W: synthesizing" in err and "design tight-disk: synthesizing" in err
    man = {d["name"]: d for d in json.loads((out / "manifest.json").read_text())["designs"]}
    assert man["nominal"]["design_hash"] == default_design.hash and not man["nominal"]["synthesized"]
    assert man["identity-W"]["synthesized"] and man["identity-W"]["config"]["weighting"] == "identity"
    assert man["tight-disk"]["status"] == "infeasible" and "infeasible" in man["tight-disk"]["reason"]
    pts = pd.concat([pd.read_parquet(f) for f in (out / "points").glob("*.parquet")], ignore_index=True)
    assert sorted(pts["design"].unique()) == ["identity-W", "nominal"] and len(pts) == 2 * 2 * 8
    report = (out / "report.md").read_text()
    assert "## Which design isolates best at the given thresholds" in report
    assert "- **tight-disk** (key `" in report and "LMI observer" in report
    # resumed: no synthesis, no simulation (the infeasible design's failure is cached too)
    from lpvjax.design import synthesis

    def boom(*a, **k):
        raise AssertionError("synthesized again")

    monkeypatch.setattr(synthesis, "synthesize", boom)
    with pytest.warns(UserWarning, match="design tight-disk is infeasible"):
        assert main(["sweep", str(spec), "--out", str(out), "--no-progress"]) == 0
    assert "0 points simulated, 4 reused" in capsys.readouterr().out
