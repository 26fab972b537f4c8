"""The one progress reporter: line-based when not on a terminal, rate and ETA without compile time."""

import io

from lpvjax.progress import Progress


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_lines_rate_excludes_compile_and_reused_units(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr("lpvjax.progress.time.perf_counter", clock)
    out = io.StringIO()
    p = Progress(100, "realizations", stream=out)
    clock.t = 12.0
    p.update(50, exclude=10.0)           # 50 units in 2 s of work (10 s compiling)
    clock.t = 13.0
    p.update(25, computed=False)         # 25 reused from disk: count, but do not speed up the rate
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and "\r" not in out.getvalue()   # not a terminal: one line per update
    assert "50/100 realizations, 25/s" in lines[0] and "eta    2 s" in lines[0]
    assert "75/100 realizations, 16.7/s" in lines[1] and "eta    2 s" in lines[1]


def test_disabled_is_silent():
    out = io.StringIO()
    p = Progress(3, "points", enabled=False, stream=out)
    p.update(3)
    assert out.getvalue() == "" and p.done == 3
