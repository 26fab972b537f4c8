"""lpvjax compare on two fake sweeps sharing seeds."""

import tomllib

import pytest

import lpvjax.evaluate as sweep
from lpvjax.evaluate import stats
from lpvjax.cli.main import main
from lpvjax.cli.compare import compare_tables
from fakesim import FakeDesign, fake_runner
from fakesim import SPEC


def _sw(tmp, gain):
    spec = sweep.parse_spec(tomllib.loads(SPEC), SPEC, "s.toml")
    r = lambda *a, **k: fake_runner(*a, gain=gain, **k)
    return sweep.run_sweep(spec, tmp, runner=r, designs={"A": FakeDesign()}, progress=False, report=False,
                           log=lambda s: None)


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
