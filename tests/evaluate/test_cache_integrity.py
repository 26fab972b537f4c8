"""A sweep's cached files say what they are and carry a checksum: a point file or a thresholds cache that is
damaged, swapped for another or edited is recomputed after a warning, never trusted."""

from __future__ import annotations

import json
import shutil
import tomllib

import pandas as pd
import pyarrow.parquet as pq
import pytest
from fakesim import SPEC, FakeDesign, fake_runner

import lpvjax.evaluate as sweep
from lpvjax.io import INTEGRITY, json_integrity_problem, read_checked_table, to_json

SMALL = SPEC.replace("\nn = 40\n", "\nn = 16\n").replace(
    "magnitude = [0.1, 0.3, 1.0]", "magnitude = [0.3, 1.0]"
)
SMALL = SMALL.replace('sensor = ["x", 2]', 'sensor = ["x"]')


def _run(out):
    spec = sweep.parse_spec(tomllib.loads(SMALL), SMALL, "spec.toml")
    return sweep.run_sweep(
        spec,
        out,
        runner=fake_runner,
        designs={"A": FakeDesign()},
        report=False,
    )


def _point_record(path):
    rec = json.loads(pq.read_schema(path).metadata[INTEGRITY.encode()])
    rec.pop("sha256")
    return rec


def _thr_record(path):
    rec = dict(json.loads(path.read_text())[INTEGRITY])
    rec.pop("sha256")
    return rec


def test_point_and_thresholds_files_record_what_they_are(tmp_path):
    run = _run(tmp_path / "o")
    points = sorted((tmp_path / "o" / "points").glob("*.parquet"))
    assert len(points) == 3 and run.ran == 3
    for p in points:
        rec = _point_record(p)
        assert rec == {"key": p.stem, "n": 16, "seed": 3, "dtype": "float32", "design": "fake-design-A"}
        tab = pd.read_parquet(p)
        assert read_checked_table(p, rec)[1] is None
        assert set(tab["point_hash"]) == {p.stem}
    (thr,) = (tmp_path / "o" / "thresholds").glob("*.json")
    rec = _thr_record(thr)
    assert rec["key"] == thr.stem and rec["design"] == "fake-design-A" and rec["dtype"] == "float32"
    assert rec["n"] == 400 and json_integrity_problem(thr, rec) is None
    assert INTEGRITY not in run.thresholds["A|p1"]  # the record stays in the file


@pytest.mark.slow
def test_every_flipped_bit_of_a_point_or_thresholds_file_is_detected_or_harmless(tmp_path):
    _run(tmp_path / "o")
    detected = harmless = 0
    for path in sorted((tmp_path / "o" / "points").glob("*.parquet")):
        data, rec, orig = path.read_bytes(), _point_record(path), pd.read_parquet(path)
        for off in range(0, len(data), 97):
            flipped = bytearray(data)
            flipped[off] ^= 1 << (off % 8)
            path.write_bytes(bytes(flipped))
            tab, problem = read_checked_table(path, rec)
            if tab is None:
                detected += 1
            else:  # a byte no value depends on (padding, statistics): the table read is the same
                pd.testing.assert_frame_equal(tab, orig, check_exact=True)
                harmless += 1
        path.write_bytes(data)
    (thr,) = (tmp_path / "o" / "thresholds").glob("*.json")
    text, rec = thr.read_bytes(), _thr_record(thr)
    canon = to_json(json.loads(text))
    for off in range(0, len(text), 97):
        flipped = bytearray(text)
        flipped[off] ^= 1 << (off % 8)
        thr.write_bytes(bytes(flipped))
        if json_integrity_problem(thr, rec) is not None:
            detected += 1
        else:
            assert to_json(json.loads(thr.read_text())) == canon
            harmless += 1
    assert detected > 0 and detected + harmless > 100


def test_a_file_without_its_record_or_of_another_point_is_not_trusted(tmp_path):
    _run(tmp_path / "o")
    a, b, _ = sorted((tmp_path / "o" / "points").glob("*.parquet"))
    rec_b = _point_record(b)
    shutil.copyfile(a, b)  # one point file copied over another
    assert read_checked_table(b, rec_b) == (None, f"of another key ({a.stem!r}, this run's {b.stem!r})")
    pd.read_parquet(a).to_parquet(b, index=False)  # a readable table that says nothing of what it is
    assert read_checked_table(b, rec_b)[1] == "damaged (no readable record of what it is)"
    assert read_checked_table(a, {**_point_record(a), "n": 32})[1] == "of another n (16, this run's 32)"


def test_a_resumed_sweep_recomputes_swapped_points_and_edited_thresholds(tmp_path):
    out = tmp_path / "o"
    base = _run(out)
    a, b, c = sorted((out / "points").glob("*.parquet"))
    shutil.copyfile(a, b)  # without the check: a cell gone, another counted twice
    with pytest.warns(UserWarning, match=f"{b} is of another key .*; recomputing this point"):
        again = _run(out)
    assert again.ran == 1 and again.skipped == 2
    pd.testing.assert_frame_equal(again.metrics, base.metrics, check_exact=True)
    (thr,) = (out / "thresholds").glob("*.json")
    d = json.loads(thr.read_text())
    d["thresholds"][0] *= 10  # one edited value: every point would fly at the wrong threshold
    thr.write_text(json.dumps(d))
    with pytest.warns(
        UserWarning, match=r"thresholds cache .* does not match its checksum\); tuning them again"
    ):
        retuned = _run(out)
    assert json_integrity_problem(thr, _thr_record(thr)) is None

    def tuned(run):  # what the tuning found (its wall time aside)
        return {
            k: {kk: vv for kk, vv in v.items() if kk != "wall_seconds"} for k, v in run.thresholds.items()
        }

    assert retuned.ran == 0 and tuned(retuned) == tuned(base)  # tuned again, the same: the points reused
    pd.testing.assert_frame_equal(retuned.metrics, base.metrics, check_exact=True)
    c.write_bytes(c.read_bytes()[:100])  # truncated: damaged, recomputed the same
    with pytest.warns(UserWarning, match=f"{c} is damaged .*; recomputing this point"):
        fixed = _run(out)
    assert fixed.ran == 1
    pd.testing.assert_frame_equal(fixed.decided, base.decided, check_exact=True)


def test_a_truncated_thresholds_cache_is_tuned_again_with_a_warning(tmp_path):
    # the sweep goes on (no stop asking the user to delete the file): the warning says it tunes them again
    out = tmp_path / "o"
    base = _run(out)
    (thr,) = (out / "thresholds").glob("*.json")
    thr.write_bytes(thr.read_bytes()[:50])
    with pytest.warns(
        UserWarning, match=rf"thresholds cache {thr} is damaged \(JSONDecodeError.*tuning them again"
    ):
        again = _run(out)
    assert json_integrity_problem(thr, _thr_record(thr)) is None and again.ran == 0
    pd.testing.assert_frame_equal(again.metrics, base.metrics, check_exact=True)


def test_a_point_file_holds_the_table_as_to_parquet_stores_it(tmp_path):
    run = _run(tmp_path / "o")
    for p in sorted((tmp_path / "o" / "points").glob("*.parquet")):
        tab = pd.read_parquet(p)
        tab.to_parquet(tmp_path / "plain.parquet", index=False)
        assert pq.read_table(p).equals(pq.read_table(tmp_path / "plain.parquet"))
        mine = run.decided[run.decided["point_hash"] == p.stem].reset_index(drop=True)
        pd.testing.assert_frame_equal(tab, mine, check_exact=True)
