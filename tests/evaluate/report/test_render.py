"""Figures drawn by worker processes are the same files as figures drawn in this process."""

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.ticker import FuncFormatter

from lpvjax.evaluate.report import plots, render
from lpvjax.io import atomic_write_bytes


def _figure(seed: int, formatter: bool = False):
    rng = np.random.default_rng(seed)
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot(np.arange(20), rng.normal(size=20), marker="o", label="a")
    ax.fill_between(np.arange(20), -1, 1, alpha=0.2)
    ax.set_title(f"figure {seed}")
    ax.legend()
    if formatter:  # a lambda does not pickle: this figure is drawn in the parent
        ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:g} u"))
    return fig


@pytest.mark.slow
def test_worker_drawn_figures_are_the_bytes_drawn_in_process(tmp_path):
    here, there = tmp_path / "here", tmp_path / "there"
    here.mkdir()
    there.mkdir()
    for k in range(3):
        plots.save_figure(_figure(k, formatter=k == 2), here / f"f{k}")
    with render.rendering(atomic_write_bytes, workers=1):
        with plots.figure_formats(["pdf"]):
            first = plots.save_figure(_figure(0), there / "f0")
        assert not first[0].exists()  # handed to the worker: written when its bytes arrive
        render.wait()
        assert all(p.exists() for p in first)
        plots.save_figure(_figure(1), there / "f1")
        plots.save_figure(_figure(2, formatter=True), there / "f2")
        assert (there / "f2.png").exists()  # did not pickle: drawn here at once
    for k in range(3):  # every file written by the block's end, byte for byte the in-process drawing
        assert (there / f"f{k}.png").read_bytes() == (here / f"f{k}.png").read_bytes(), k
    assert (there / "f0.pdf").read_bytes()[:4] == b"%PDF"


def test_render_workers_come_from_the_environment(monkeypatch):
    monkeypatch.setenv("LPVJAX_RENDER_WORKERS", "0")
    assert render.default_workers() == 0
    monkeypatch.setenv("LPVJAX_RENDER_WORKERS", "many")
    with pytest.raises(ValueError, match="LPVJAX_RENDER_WORKERS"):
        render.default_workers()
    monkeypatch.delenv("LPVJAX_RENDER_WORKERS")
    assert render.default_workers() >= 1
