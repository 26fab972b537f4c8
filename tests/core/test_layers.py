"""The import graph of lpvjax (every module parsed with ast, imports inside functions included): no import
circle, and no import against the layer order cli > evaluate.run > evaluate.report > evaluate.sweep >
evaluate.decisions > evaluate.stats > sim > design > the top-level modules (tests/check_layers.py)."""

from __future__ import annotations

from pathlib import Path

import check_layers as CHECK

ROOT = Path(__file__).resolve().parents[2]  # the repository (tests/core/ is two levels down)
GRAPH = CHECK.import_graph(ROOT)


def test_the_graph_sees_every_layer():
    # a parser that found no imports would pass every check below
    assert {CHECK.layer(m) for m in GRAPH} == set(CHECK.RANK)
    assert "lpvjax.evaluate.stats" in GRAPH["lpvjax.evaluate.decisions.metrics"]
    assert "lpvjax.evaluate.run" in GRAPH["lpvjax.cli.sweep"]  # an import inside a function


def test_no_import_circle():
    found = CHECK.circles(GRAPH)
    assert found == [], "import circles: " + "; ".join(" <-> ".join(c) for c in found)


def test_imports_follow_the_layers():
    bad = CHECK.back_arrows(GRAPH)
    assert bad == [], "imports against the layer order: " + "; ".join(
        f"{a} [{CHECK.layer(a)}] -> {b} [{CHECK.layer(b)}]" for a, b in bad
    )


def test_checker_finds_a_circle_and_a_back_arrow():
    graph = {
        "lpvjax.evaluate.stats.intervals": {"lpvjax.evaluate.decisions.rules"},
        "lpvjax.evaluate.decisions.rules": {"lpvjax.evaluate.stats.intervals"},
    }
    assert CHECK.circles(graph) == [sorted(graph)]
    assert CHECK.back_arrows(graph) == [
        ("lpvjax.evaluate.stats.intervals", "lpvjax.evaluate.decisions.rules")
    ]
