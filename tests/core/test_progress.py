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
    p.update(40, exclude=10.0)  # the first chunk: its time holds more than the compile time it reports
    clock.t = 14.0
    p.update(25, exclude=1.0)  # 25 units in 1 s of work (1 s compiling)
    clock.t = 15.0
    p.update(10, computed=False)  # 10 reused from disk: count, but do not speed up the rate
    lines = out.getvalue().splitlines()
    assert len(lines) == 3 and "\r" not in out.getvalue()  # not a terminal: one line per update
    assert "40/100 realizations, ?/s" in lines[0] and "eta   ? s" in lines[0]
    assert "65/100 realizations, 25/s" in lines[1] and "eta    1 s" in lines[1]
    assert "75/100 realizations, 12.5/s" in lines[2] and "eta    2 s" in lines[2]


def test_first_chunk_is_left_out_of_the_rate(monkeypatch):
    """The first chunk's time (set-up, tracing, first transfers beyond the compile time it reports) does not
    set the rate: it would make the first ETAs several times too long."""
    clock = _Clock()
    monkeypatch.setattr("lpvjax.progress.time.perf_counter", clock)
    out = io.StringIO()
    p = Progress(1000, "realizations", stream=out)
    clock.t = 30.0
    p.update(100, exclude=10.0)  # 20 s beyond the compile time: a slow first chunk
    assert p.eta() is None
    for _ in range(4):  # then 100 realizations per second
        clock.t += 1.0
        p.update(100)
    assert p.rate() == 100.0 and p.eta() == 5.0  # the truth: 500 left at 100/s (from t0: 500 / 25 = 20 s)


def test_disabled_is_silent():
    out = io.StringIO()
    p = Progress(3, "points", enabled=False, stream=out)
    p.update(3)
    assert out.getvalue() == "" and p.done == 3


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_terminal_bar_is_tqdm_with_our_rate_and_wrapped_lines(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr("lpvjax.progress.time.perf_counter", clock)
    out = _Tty()
    p = Progress(4, "stages", stream=out)
    clock.t = 3.0
    p.update(2, exclude=2.0)  # 2 units in 1 s of work
    p.wrap(lambda s: out.write(s + "\n"))("observer: done")
    clock.t = 4.0
    p.update(2)
    text = out.getvalue()
    assert "\r" in text and "4/4 stages" in text  # redrawn in place by tqdm
    assert "2/s" in text  # 4 units / (4 s - 2 s compiling): our rate, not tqdm's
    assert "observer: done\n" in text
    assert p._bar is None  # closed when done


def test_reporting_is_scoped_and_nests():
    from lpvjax.progress import Reporter, ambient, reporting

    outer, inner = Progress(2, "flights", enabled=False), Progress(1, "flights", enabled=False)
    assert ambient() == Reporter() and ambient().log is None and not ambient().progress
    with reporting(Reporter(bar=outer, progress=True)):
        assert ambient().bar is outer and ambient().progress
        with reporting(ambient().replace(bar=inner, log=print)) as rep:
            assert ambient() is rep and rep == Reporter(print, True, inner)
        assert ambient().bar is outer and ambient().log is None
    assert ambient() == Reporter()


def test_reporter_says_to_its_log_and_prefixes_nested_lines():
    from lpvjax.progress import Reporter

    lines: list[str] = []
    rep = Reporter(lines.append)
    rep.say("design: using design")
    rep.prefixed("  ").say("observer: gamma = 1")
    Reporter().say("nowhere")  # no log: nothing, no error
    assert Reporter().prefixed("  ") == Reporter()
    assert lines == ["design: using design", "  observer: gamma = 1"]
    assert rep.open(3, "stages").enabled is False and Reporter(progress=True).open(3, "stages").enabled


def test_terminal_bar_has_no_empty_field(monkeypatch):
    # no empty field such as "[00:09, , 0.669/s, eta ...]"
    clock = _Clock()
    monkeypatch.setattr("lpvjax.progress.time.perf_counter", clock)
    out = _Tty()
    p = Progress(4, "points", stream=out)
    clock.t = 1.0
    p.update(1, label="bias x m=0.5")
    p.close()
    text = out.getvalue()
    assert "?/s, eta   ? s" in text and ", ," not in text  # one update: no rate yet
