"""Issue 22: hostile inputs -- silent wrong results, tracebacks and unbounded runs.

Every error made on purpose is one line ``lpvjax: error: ...`` with exit code 2, before any expensive work
(the ``no_work`` fixture makes design resolution, synthesis, sweeps and simulation fail the test).
"""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
from fakesim import SPEC, FakeDesign, fake_runner

import lpvjax.evaluate as sweep
from lpvjax.cli.main import main
from lpvjax.errors import ConfigError


def run_cli(args, capsys):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code, err, *needles):
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and err.startswith("lpvjax: error: ") and "Traceback" not in err, err
    for n in needles:
        assert n in err, err


@pytest.fixture
def no_work(monkeypatch):
    """Make finding, synthesizing and simulating a design fail the test: errors must come before them."""
    def forbidden(*a, **k):
        raise AssertionError("expensive work started before the error")

    import lpvjax.design.resolve
    import lpvjax.design.synthesis
    import lpvjax.evaluate.run
    import lpvjax.sim.stream

    monkeypatch.setattr(lpvjax.design.resolve, "resolve_design", forbidden)
    monkeypatch.setattr(lpvjax.design.synthesis, "synthesize", forbidden)
    monkeypatch.setattr(lpvjax.evaluate.run, "run_sweep", forbidden)
    monkeypatch.setattr(lpvjax.sim.stream, "simulate_to", forbidden)


def _spec(text=SPEC, source="spec.toml"):
    return sweep.parse_spec(tomllib.loads(text), text, source)


def _sweep(tmp, spec, runner=fake_runner, **kw):
    return sweep.run_sweep(spec, tmp, runner=runner, designs={"A": FakeDesign()}, progress=False,
                           log=lambda s: None, report=False, **kw)


# ------------------------------------------------------------------ 1: the [fault] table reaches the points
def test_1_sweep_points_get_the_fault_table(tmp_path):
    from lpvjax.evaluate.decisions.points import point_scenario

    seen = []

    def runner(design, point, n, seed, thresholds, scenario, **kw):
        if point.fault_sensor >= 0:
            seen.append(point_scenario(point, scenario).faults[0].to_obj())
        return fake_runner(design, point, n, seed, thresholds, scenario, **kw)

    text = SPEC.replace("[grid]", "[fault]\nduration = 0.5\n\n[grid]")
    _sweep(tmp_path / "o", _spec(text), runner)
    assert seen
    for f in seen:   # before: no end (the [fault] table was dropped)
        assert f.get("end") == pytest.approx(10.5), f
    plain = _sweep(tmp_path / "p", _spec())
    with_fault = _sweep(tmp_path / "q", _spec(text))
    assert set(plain.decided["point_hash"]) != set(with_fault.decided["point_hash"])
