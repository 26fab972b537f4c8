"""report.html (lpvjax.evaluate.report.html) and the per-sensor summary (lpvjax.evaluate.report.summary).

The fast tests read the converter's output with the standard library's HTML parser; the slow ones write a whole
report with the fake simulator and open report.html in a headless Chromium.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import math
import os
import re
import shutil
import struct
import subprocess
import tomllib
import zlib
from html.parser import HTMLParser
from pathlib import Path

import pytest
from fakesim import SPEC, FakeDesign, fake_runner

from lpvjax.evaluate.report.html import markdown_to_html, report_html
from lpvjax.evaluate.report.summary import SECTION, summary_magnitude

# ------------------------------------------------------------------ the page's structure, read back


class _Page(HTMLParser):
    """What a page holds: its elements (tag, attributes), the text of each table cell, script and style
    elements, and every resource address."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.cells: list[tuple[str, str | None, str]] = []  # (th|td, class, text)
        self._cell: list | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag in ("th", "td"):
            self._cell = [tag, a.get("class"), ""]

    def handle_endtag(self, tag):
        if tag in ("th", "td") and self._cell is not None:
            self.cells.append((self._cell[0], self._cell[1], self._cell[2]))
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell[2] += data

    def all(self, tag: str) -> list[dict]:
        return [a for t, a in self.tags if t == tag]


def _read(page: str) -> _Page:
    p = _Page()
    p.feed(page)
    p.close()
    return p


def _png(width: int, height: int) -> bytes:
    """A grey PNG of the given size (no image library needed)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    raw = b"".join(b"\x00" + b"\x80" * width for _ in range(height))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")
    )


def test_pipe_tables_become_html_tables_with_numeric_columns_right_aligned():
    md = (
        "| sensor | magnitude | rate | key |\n|---|---|---|---|\n"
        "| x | 0.05 m | 88/96 = 91.7 % [84.4, 95.7] | default\\|p1 |\n"
        "| psi | 1 rad | n/a (0 evaluable) | a<b |\n"
    )
    page = _read(markdown_to_html(md))
    heads = [c for c in page.cells if c[0] == "th"]
    body = [c for c in page.cells if c[0] == "td"]
    assert [c[2] for c in heads] == ["sensor", "magnitude", "rate", "key"]
    assert len(body) == 8 and len(page.all("thead")) == 1 and len(page.all("tbody")) == 1
    # numbers (n/a aside) right-aligned, words not; the escaped pipe is a character of its cell
    assert [c[1] for c in heads] == [None, "num", "num", None]
    assert body[3][2] == "default|p1" and body[7][2] == "a<b"
    # an interval is not broken over two lines
    assert "[84.4,\u00a095.7]" in body[2][2]


def test_text_is_escaped_and_unsafe_links_lose_their_address():
    md = "A <script>alert(1)</script> & **bold** `a<b>` [ok](figures/x.pdf) [bad](javascript:alert(1))\n"
    out = markdown_to_html(md)
    page = _read(out)
    assert "<script>" not in out and "&lt;script&gt;" in out and "&amp;" in out
    assert "<strong>bold</strong>" in out and "<code>a&lt;b&gt;</code>" in out
    assert [a["href"] for a in page.all("a")] == ["figures/x.pdf"]
    assert "bad" in out


def test_lists_nest_by_indent_and_code_blocks_stay_verbatim():
    md = "- one\n  - one.a **b**\n- two\n\n```toml\n# not a heading\n[x] <y>\n```\n"
    out = markdown_to_html(md)
    assert out.count("<ul>") == 2 and out.count("<li>") == 3
    assert re.search(r"<li>one<ul><li>one\.a <strong>b</strong></li></ul></li><li>two</li></ul>", out)
    assert '<pre><code class="language-toml"># not a heading\n[x] &lt;y&gt;</code></pre>' in out
    assert "<h1" not in out


def test_images_are_embedded_as_data_uris_and_a_missing_one_is_flagged(tmp_path):
    (tmp_path / "figures").mkdir()
    png = _png(3, 2)
    (tmp_path / "figures" / "a.png").write_bytes(png)
    md = "![Rate vs m [onset, T] (95 %)](figures/a.png)\n\n![gone](figures/missing.png)\n\n![up](../a.png)\n"
    page = _read(markdown_to_html(md, tmp_path))
    imgs = page.all("img")
    assert len(imgs) == 1
    assert imgs[0]["src"] == "data:image/png;base64," + base64.b64encode(png).decode()
    assert imgs[0]["alt"] == "Rate vs m [onset, T] (95 %)"
    flagged = [a for a in page.all("p") if a.get("class") == "missing-figure"]
    assert len(flagged) == 2  # the missing file, and a path outside the report's folder


def test_the_page_puts_summary_and_key_results_first_and_links_every_section():
    md = (
        "# Sweep report: t\n\nWhat ran.\n\n## Definitions\n\nd\n\n## Key results\n\n- k\n\n"
        f"## {SECTION}\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n## Isolation\n\n### Which residuals fire\n\nw\n\n"
        "## Configuration\n\n```toml\n## not a section\n```\n"
    )
    out = report_html(md)
    page = _read(out)
    heads = [(t, a["id"]) for t, a in page.tags if t in ("h2", "h3")]
    assert [h for _, h in heads] == [
        "summary-per-sensor",
        "key-results",
        "about-this-run",
        "definitions",
        "isolation",
        "which-residuals-fire",
        "configuration",
    ]
    toc = [a["href"] for a in page.all("a")]
    assert toc == ["#" + h for _, h in heads]
    assert out.index("What ran.") > out.index('id="key-results"')
    # self-contained: no script, no external stylesheet, no resource address
    assert not page.all("script") and not page.all("link") and len(page.all("style")) == 1
    assert "## not a section" in out


@pytest.mark.parametrize(
    "row,expect",
    [
        ({"status": "fitted", "mdf": 0.053}, 0.1),
        ({"status": "fitted", "mdf": 0.1}, 0.1),  # a grid point at the MDF is at or above it
        ({"status": "between grid points", "mdf_lo": 0.05, "mdf_hi": 0.2}, 0.2),
        ({"status": "below grid", "min_magnitude": 0.05}, 0.05),
        ({"status": "above grid", "max_magnitude": 0.2}, None),
        ({"status": "no usable cells"}, None),
        ({"status": "fitted", "mdf": 0.3}, None),  # beyond the grid's largest magnitude
    ],
)
def test_the_summary_reads_the_smallest_grid_bias_at_or_above_the_mdf(row, expect):
    assert summary_magnitude(row, [0.025, 0.05, 0.1, 0.2]) == expect


def _cell(sensor: int, magnitude: float, **metrics) -> list[dict]:
    """Metric rows of one cell: ``name=(value, lo, hi, count, n)``."""
    key = {
        "design": "A",
        "fault_type": "bias" if sensor >= 0 else "none",
        "fault_sensor": sensor,
        "magnitude": magnitude,
        "onset": 20.0,
        "persistence": 1,
        "disturbance": math.nan,
        "threshold_scale": 1.0,
        "variant": "default",
        "detector": "gos",
    }
    return [
        key | {"metric": m, "value": v[0], "lo": v[1], "hi": v[2], "count": v[3], "n": v[4]}
        for m, v in metrics.items()
    ]


def _counts(total: int, diverged: int, pre: int = 0) -> dict:
    nan = math.nan
    valid = total - diverged
    return {
        "n_total": (total, nan, nan, nan, nan),
        "n_valid": (valid, nan, nan, nan, nan),
        "n_diverged": (diverged, nan, nan, nan, nan),
        "n_pre_alarmed": (pre, nan, nan, nan, nan),
    }


def test_the_summary_reads_each_value_at_the_mdf_cell_and_says_why_one_has_none():
    """x: the MDF (0.07 m) is reached at 0.1 m, whose cell has every number; y: the cell at its MDF has 10
    evaluable flights (86 diverged), too few for a rate, so its row gives that reason instead of numbers."""
    import types

    import pandas as pd

    from lpvjax.evaluate.report.common import ReportContext, cell_lookup

    rows = []
    for k in (0, 1):
        rows += _cell(k, 0.05, detection_rate=(0.5, 0.4, 0.6, 48, 96), **_counts(96, 0))
        rows += _cell(k, 0.05, lost_control_rate=(0.0, 0.0, 0.04, 0, 96))
    rows += _cell(
        0,
        0.1,
        detection_rate=(1.0, 0.96, 1.0, 96, 96),
        delay_median=(0.02, 0.01, 0.03, 96, 96),
        isolation_accuracy=(0.9375, 0.87, 0.97, 90, 96),
        track_x_rmse_dev=(0.0749, 0.0732, 0.0764, 96, 96),
        lost_control_rate=(0.0, 0.0, 0.04, 0, 96),
        **_counts(96, 0),
    )
    rows += _cell(
        1,
        0.1,
        detection_rate=(1.0, 0.72, 1.0, 10, 10),
        delay_median=(0.0, 0.0, 0.0, 10, 10),
        isolation_accuracy=(1.0, 0.72, 1.0, 10, 10),
        lost_control_rate=(86 / 96, 0.82, 0.95, 86, 96),
        **_counts(96, 86),
    )
    rows += _cell(-1, 0.0, false_alarm_rate=(0.0, 0.0, 0.038, 0, 96), **_counts(96, 0))
    metrics = pd.DataFrame(rows)
    keys = [c for c in metrics.columns if c not in ("metric", "value", "lo", "hi", "count", "n")]
    mdf = pd.DataFrame(
        [
            {**metrics.iloc[0][keys].to_dict(), "fault_sensor": k, "sign": 1, "status": "fitted", "mdf": m}
            | {"mdf_lo": m * 0.9, "mdf_hi": m * 1.1}
            for k, m in ((0, 0.07), (1, 0.08))
        ]
    ).drop(columns="magnitude")
    claims = pd.DataFrame(
        [
            {**r[keys].to_dict(), "verdict": v}
            for r, v in (
                (metrics[(metrics.fault_sensor == 0) & (metrics.magnitude == 0.1)].iloc[0], "supported"),
                (metrics[metrics.fault_sensor < 0].iloc[0], "refuted"),
            )
        ]
    )
    spec = types.SimpleNamespace(level=0.95, detection_target=0.95, far=0.01, threshold_file=None)
    thresholds = {
        "A|p1": {"detector": "gos", "validation": {"verdict": "pass", "false_alarms": 2, "n": 1000}}
    }
    run = types.SimpleNamespace(spec=spec, thresholds=thresholds)
    ctx = ReportContext(run, ["x", "y"], metrics, cell_lookup(metrics), 52, [])
    from lpvjax.evaluate.report.summary import sensor_summary

    text = "\n".join(sensor_summary(ctx, mdf, claims))
    table = {r["sensor"]: r for r in _md_table(text, f"## {SECTION}")}
    x, y = table["x"], table["y"]
    assert x["minimum detectable bias"] == "0.07 m [0.063, 0.077]" and x["at"] == "0.1 m"
    assert x["median delay (s)"] == "0.02 [0.01, 0.03]"
    assert x["isolation (correct / detected)"] == "90/96 = 93.8 % [87.0, 97.0]"
    assert x["tracking cost (Δ RMSE)"] == "0.0749 m [0.0732, 0.0764]"
    assert x["lost control"] == "0/96 = 0.0 %" and x["detection ≥ 0.95"] == "met"
    assert x["false alarms per flight"] == "0/96 = 0.0 % [0.0, 3.8]"
    assert x["FAR ≤ 1 %"] == "sweep: not met; held-out 2/1000: met"
    assert y["at"] == "0.1 m"
    assert (
        y["median delay (s)"] == y["isolation (correct / detected)"] == "n/a (10 evaluable: 86/96 diverged)"
    )
    assert y["lost control"] == "86/96 = 89.6 %" and y["detection ≥ 0.95"] == "–"


# ------------------------------------------------------------------ a whole report (fake simulator)

REPORT_SPEC = SPEC.replace("magnitude = [0.1, 0.3, 1.0]", "magnitude = [-0.5, 0.3, 0.5, 1.0]").replace(
    'sensor = ["x", 2]', 'sensor = ["x", "psi"]'
)


def _runner(design, point, n, seed, thresholds, scenario, **kw):
    """Fake flights, faults twice as visible as the fake's default; psi biases of 1 rad diverge in 38 of 40
    flights (a cell the tables call n/a)."""
    res = fake_runner(design, point, n, seed, thresholds, scenario, **({"gain": 12.0} | kw))
    if point.fault_sensor == 3 and point.magnitude == 1.0:
        res.table.loc[res.table.index[2:], "status"] = "diverged"
    return res


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    import lpvjax.evaluate as sweep

    out = tmp_path_factory.mktemp("report")
    spec = sweep.parse_spec(tomllib.loads(REPORT_SPEC), REPORT_SPEC, "spec.toml")
    sweep.run_sweep(spec, out, runner=_runner, designs={"A": FakeDesign()})
    return out


def _md_table(text: str, after: str) -> list[dict]:
    """The first pipe table after the line ``after`` in ``text``, as rows of column -> cell."""
    lines = text[text.index(after) :].splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("|"))
    split = lambda ln: [c.strip() for c in re.split(r"(?<!\\)\|", ln.strip())[1:-1]]  # noqa: E731
    cols = split(lines[i])
    rows = []
    for ln in lines[i + 2 :]:
        if not ln.startswith("|"):
            break
        rows.append(dict(zip(cols, split(ln))))
    return rows


def _section_row(text: str, section: str, sensor: str, magnitude: str, ft: str = "bias") -> dict:
    start = text.index(f"**{ft}** faults", text.index(f"## {section}\n"))
    rows = _md_table(text[start:], f"**{ft}** faults")
    return next(r for r in rows if r["sensor"] == sensor and r["magnitude"] == magnitude)


@pytest.mark.slow
def test_the_summary_repeats_the_numbers_of_the_report_sections(report):
    text = (report / "report.md").read_text()
    assert text.index("# Sweep report") < text.index(f"## {SECTION}\n") < text.index("## Definitions\n")
    rows = {r["sensor"]: r for r in _md_table(text, f"## {SECTION}\n")}
    assert set(rows) == {"x (m < 0)", "x (m > 0)", "y", "z", "psi (m < 0)", "psi (m > 0)"}
    assert rows["y"]["minimum detectable bias"] == "n/a (no bias fault on y in this sweep)"
    mdf = {(r["sensor"], r["sign"]): r for r in _md_table(text, "## Minimum detectable fault")}
    fa = _md_table(text, "## False alarms\n")[0]
    checked = 0
    for label, r in rows.items():
        if "(" not in label:
            continue
        s, sign = label.split(" ", 1)
        assert r["minimum detectable bias"] == mdf[(s, sign.strip("()"))]["MDF [95% CI]"]
        assert (
            r["false alarms per flight"] == f"{fa['with a false alarm']}/{fa['valid']} = {fa['per flight']}"
        )
        if r["at"].startswith("n/a"):
            continue
        det = _section_row(text, "Detection per sensor and signed magnitude", s, r["at"])
        iso = _section_row(text, "Isolation", s, r["at"])
        track = _section_row(text, "Tracking", s, r["at"])
        unit = r["at"].split(" ")[-1]
        assert r["median delay (s)"] == det["delay median (s)"]
        assert r["isolation (correct / detected)"].endswith(iso["correct (from the first alarm)"])
        assert r["isolation (correct / detected)"].split("/")[1].split(" ")[0] == iso["detected"]
        value, _, interval = track[f"{s} change"].partition(" ")
        assert r["tracking cost (Δ RMSE)"] == f"{value} {unit} {interval}"
        checked += 1
    assert checked == 4  # x and psi, each on both signs
    assert rows["psi (m > 0)"]["lost control"].endswith("(worst 38/40 at 1 rad)")


# ------------------------------------------------------------------ in a browser

_BROWSER_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--enable-logging=stderr",
    "--v=0",
    "--window-size=1280,900",
]

#: Run first in the page (a test copy only): records every error event -- a script error, a resource that
#: failed to load (captured: such events do not bubble) -- and, once the page has loaded, writes what it found
#: (the errors, each image's natural size, the tables with a header row) into an element that --dump-dom prints.
_PROBE = """
(function () {
  var errors = [];
  window.addEventListener("error", function (e) {
    var t = e.target;
    if (t && t !== window && (t.src || t.href)) { errors.push("failed to load " + (t.src || t.href).slice(-80)); }
    else { errors.push("script error: " + e.message); }
  }, true);
  window.addEventListener("load", function () {
    var images = Array.prototype.map.call(document.images, function (i) {
      return {src: i.getAttribute("src").slice(0, 22), width: i.naturalWidth, height: i.naturalHeight,
              complete: i.complete};
    });
    var out = document.createElement("pre");
    out.id = "lpvjax-probe";
    var tables = document.querySelectorAll("table > thead > tr:first-child > th:first-child").length;
    out.textContent = JSON.stringify({errors: errors, images: images, tables: tables});
    document.body.appendChild(out);
  });
})();
"""


def _chromium() -> str:
    """The browser; without one the test fails (the slow tier needs it: `.ci/run` installs Debian's)."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    pytest.fail("no headless browser: chromium not on PATH (Debian: apt-get install chromium)")


@dataclasses.dataclass
class _Rendered:
    errors: list[str]  # script errors and failed loads (the probe), and every console message
    images: list[dict]
    tables: int
    screenshot: Path


@pytest.fixture
def chromium() -> str:
    """The browser (asked for first, so that a machine without one skips before writing a report)."""
    return _chromium()


def _render(page: Path, work: Path, screenshot: Path, browser: str) -> _Rendered:
    """Open ``page`` in headless Chromium -- a copy with the probe first in its head, in the folder ``work``, away
    from the files beside the page: a self-contained page needs none -- and return what the probe and the
    console report; write a 1280 × 900 screenshot."""
    work.mkdir(parents=True, exist_ok=True)
    text = page.read_text(encoding="utf-8")
    probed = work / page.name
    probed.write_text(re.sub(r"<head>", lambda m: m.group(0) + f"<script>{_PROBE}</script>", text, count=1))
    cmd = [browser, *_BROWSER_FLAGS, f"--user-data-dir={work / 'profile'}"]
    cmd += [f"--screenshot={screenshot}", "--dump-dom", probed.as_uri()]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    found = re.search(r'<pre id="lpvjax-probe">(.*?)</pre>', done.stdout, re.S)
    assert found, f"the page did not finish loading (chromium exit {done.returncode}): {done.stderr[-2000:]}"
    probe = json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    console = [ln for ln in done.stderr.splitlines() if ":CONSOLE" in ln]
    return _Rendered(probe["errors"] + console, probe["images"], probe["tables"], screenshot)


def _clean(r: _Rendered) -> list[str]:
    """What is wrong with a rendered page (empty: it rendered cleanly)."""
    bad = list(r.errors)
    bad += [f"image {i['src']} not drawn" for i in r.images if not (i["complete"] and i["width"] > 0)]
    return bad


def _keep_artefact(path: Path) -> None:
    dest = os.environ.get("LPVJAX_TEST_ARTEFACTS")
    if dest:
        Path(dest).mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, Path(dest) / path.name)


@pytest.mark.slow
def test_report_html_renders_in_a_browser_with_every_table_and_figure(chromium, report, tmp_path):
    page = report / "report.html"
    md = (report / "report.md").read_text()
    man = json.loads((report / "manifest.json").read_text())
    assert "report.html" in man["files"]  # one set with report.md, atomically
    shot = tmp_path / "artefacts" / "report_html.png"
    shot.parent.mkdir()
    r = _render(page, tmp_path / "browser", shot, chromium)
    assert _clean(r) == []
    figures = re.findall(r"^!\[.*\]\((figures/[^)]+\.png)\)$", md, re.M)
    assert len(figures) >= 4 and len(r.images) == len(figures)
    assert all(i["src"].startswith("data:image/png;base64") and i["height"] > 0 for i in r.images)
    assert r.tables == md.count("\n|---|")
    assert shot.stat().st_size > 10_000 and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert struct.unpack(">II", shot.read_bytes()[16:24]) == (1280, 900)
    _keep_artefact(shot)
    # the control: the same check flags a page with a missing image and a script error
    broken = tmp_path / "broken" / "broken.html"
    broken.parent.mkdir()
    broken.write_text(
        '<!DOCTYPE html><html><head><meta charset="utf-8"><title>b</title></head><body><table><thead><tr>'
        '<th>a</th></tr></thead></table><img src="missing.png" alt="m"><script>notDefined();</script></body></html>'
    )
    bad = _clean(_render(broken, tmp_path / "browser-broken", tmp_path / "broken.png", chromium))
    assert any("failed to load" in b and "missing.png" in b for b in bad), bad
    assert any("notDefined" in b for b in bad), bad
    assert any("not drawn" in b for b in bad), bad
