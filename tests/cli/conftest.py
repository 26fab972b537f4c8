"""Fixtures of the CLI tests."""

from __future__ import annotations

import pytest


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
