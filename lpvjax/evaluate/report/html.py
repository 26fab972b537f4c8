"""report.html: report.md as one self-contained page (inline CSS, figures as ``data:`` URIs, no script).

The page is converted from the report's own Markdown, so it holds exactly what report.md holds; only the order
differs: the per-sensor summary and the key results come first, then the run's description and every other
section in report.md's order, with a table of contents linking to each section.  The converter reads the subset
of Markdown the report writes -- ``#``/``##``/``###`` headings, paragraphs, ``- `` lists (nested by indent), pipe
tables, fenced code blocks, ``**bold**``, ``*italic*``, ```code```, images and links -- and escapes every piece of
text.  An image that cannot be embedded (missing, or not an image) becomes a visible ``missing-figure`` note.
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Sequence
from pathlib import Path

from ...io import atomic_write_text
from .summary import SECTION

__all__ = ["FIRST_SECTIONS", "markdown_to_html", "report_html", "write_report_html"]

#: The sections report.html shows first (in this order), before the run's description and the rest.
FIRST_SECTIONS = (SECTION, "Key results")

#: The heading report.html gives the text between the title and the first section (what ran, the designs).
ABOUT = "About this run"

_MIME = {
    ".png": "image/png",
    ".jpg": "image/jpeg",
    ".jpeg": "image/jpeg",
    ".gif": "image/gif",
    ".svg": "image/svg+xml",
    ".webp": "image/webp",
}

_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
_FENCE = re.compile(r"^\s*(`{3,}|~{3,})\s*([\w+-]*)")
_ITEM = re.compile(r"^(\s*)-\s+(.*)$")
_SEPARATOR = re.compile(r"^\s*\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?\s*$")
_IMAGE_LINE = re.compile(r"^\s*!\[(.*)\]\(([^()\s]+)\)\s*$")
_CELL_SPLIT = re.compile(r"(?<!\\)\|")
_NUMBER = re.compile(r"^[-+−]?(\d|\.\d)")
_NOT_A_VALUE = ("", "–", "-", "—")
_SAFE_URL = re.compile(r"^(https?:|mailto:|#|[^:]*$)", re.IGNORECASE)

_CSS = """
:root{--fg:#1c232b;--muted:#5a6572;--line:#d5dbe1;--zebra:#f3f5f8;--head:#e6ebf0;--accent:#0a58a8}
*{box-sizing:border-box}
body{margin:0;color:var(--fg);font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,"Noto Sans",sans-serif;
display:grid;grid-template-columns:14.5rem minmax(0,1fr)}
nav.toc{position:sticky;top:0;height:100vh;overflow:auto;padding:.8rem .9rem;border-right:1px solid var(--line);
background:#f8f9fb;font-size:12.5px}
nav.toc p{margin:0 0 .4rem;font-weight:600}
nav.toc ul{list-style:none;margin:0;padding-left:0}nav.toc ul ul{padding-left:.9rem}
nav.toc li{margin:.15rem 0}
a{color:var(--accent);text-decoration:none}a:hover{text-decoration:underline}
main{padding:.6rem 1.6rem 4rem;min-width:0}
h1{font-size:1.45rem;margin:.3rem 0 .4rem}
h2{font-size:1.2rem;margin:1.6rem 0 .5rem;padding-bottom:.15rem;border-bottom:1px solid var(--line)}
h3{font-size:1.02rem;margin:1.2rem 0 .4rem}
p{margin:.4rem 0 .6rem;max-width:75rem}
ul{margin:.3rem 0 .7rem;padding-left:1.3rem}li{margin:.12rem 0;max-width:75rem}
.table{overflow-x:auto;margin:.4rem 0 .9rem}
table{border-collapse:collapse;font-size:12.5px}
th,td{border:1px solid var(--line);padding:.2rem .45rem;text-align:left;vertical-align:top}
thead th{background:var(--head);font-weight:600}
tbody tr:nth-child(even){background:var(--zebra)}
th.num,td.num{text-align:right;font-variant-numeric:tabular-nums}
code{font:12px ui-monospace,SFMono-Regular,Menlo,Consolas,monospace;background:#eef1f4;padding:0 .2em;
border-radius:3px}
pre{background:#f6f8fa;border:1px solid var(--line);padding:.5rem .7rem;overflow:auto;font-size:12px}
pre code{background:none;padding:0}
figure{margin:.8rem 0}img{max-width:100%;height:auto;border:1px solid var(--line)}
.missing-figure{color:#a00;font-weight:600}
@media (max-width:900px){body{display:block}nav.toc{position:static;height:auto;border-right:0}}
@media print{body{display:block}nav.toc{display:none}}
""".strip()


def write_report_html(markdown: str, path: str | Path) -> Path:
    """Write ``markdown`` (the text of report.md) as the self-contained page ``path`` (atomically); figures
    are read relative to ``path``'s folder.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    atomic_write_text(path, report_html(markdown, path.parent))
    return path


def report_html(markdown: str, base: str | Path | None = None, first: Sequence[str] = FIRST_SECTIONS) -> str:
    """The page of a report: its title, the sections ``first`` (in that order), the text before the first
    section (under "About this run"), then every other section in the report's order, with a table of contents.

    ``base``: the folder the report's image paths are relative to (``None``: no image is embedded).
    """
    title, preamble, sections = _split(markdown)
    at = [k for name in first for k, s in enumerate(sections) if s[0] == name]
    lead = [sections[k] for k in at]
    rest = [s for k, s in enumerate(sections) if k not in at]
    about = [(ABOUT, f"## {ABOUT}\n\n" + preamble)] if preamble.strip() else []
    slugs = _Slugs()
    body, toc = [], []
    for _, text in lead + about + rest:
        part, heads = _blocks(text.splitlines(), Path(base) if base is not None else None, slugs)
        body.append(part)
        toc += heads
    t = html.escape(title or "Sweep report")
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{t}</title>\n<style>\n{_CSS}\n</style>\n</head>\n<body>\n"
        f'<nav class="toc" aria-label="Contents">\n<p>Contents</p>\n{_toc(toc)}\n</nav>\n'
        f"<main>\n<h1>{_inline(title or 'Sweep report', None)}</h1>\n" + "\n".join(body) + "\n</main>\n"
        "</body>\n</html>\n"
    )


def markdown_to_html(markdown: str, base: str | Path | None = None) -> str:
    """The report's Markdown subset as an HTML fragment (headings with ``id`` anchors); images under ``base``
    embedded as ``data:`` URIs (``None``: none embedded)."""
    body, _ = _blocks(markdown.splitlines(), Path(base) if base is not None else None, _Slugs())
    return body


def _split(markdown: str) -> tuple[str, str, list[tuple[str, str]]]:
    """The title (the first ``#`` heading), the text before the first ``##`` section and the sections (name,
    text), read outside fenced code blocks."""
    title, pre, sections = "", [], []
    fence: str | None = None
    for line in markdown.splitlines():
        m = _FENCE.match(line)
        if fence is None and m:
            fence = m.group(1)
        elif fence is not None and _closes(line, fence):
            fence = None
        elif fence is None:
            h = _HEADING.match(line)
            if h and len(h.group(1)) == 1 and not title and not sections:
                title = h.group(2)
                continue
            if h and len(h.group(1)) == 2:
                sections.append([h.group(2), [line]])
                continue
        (sections[-1][1] if sections else pre).append(line)
    return title, "\n".join(pre), [(name, "\n".join(lines)) for name, lines in sections]


class _Slugs:
    """Unique anchor ids from heading texts."""

    def __init__(self) -> None:
        self.seen: dict[str, int] = {}

    def __call__(self, text: str) -> str:
        s = re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"
        n = self.seen.get(s, 0)
        self.seen[s] = n + 1
        return s if n == 0 else f"{s}-{n + 1}"


def _blocks(lines: list[str], base: Path | None, slugs: _Slugs) -> tuple[str, list[tuple[int, str, str]]]:
    """The HTML of ``lines`` and their headings (level, anchor, text)."""
    out: list[str] = []
    heads: list[tuple[int, str, str]] = []
    para: list[str] = []
    i, n = 0, len(lines)

    def flush() -> None:
        if para:
            out.append(f"<p>{_inline(' '.join(x.strip() for x in para), base)}</p>")
            para.clear()

    while i < n:
        line = lines[i]
        fence = _FENCE.match(line)
        if fence:
            flush()
            mark, lang = fence.group(1), fence.group(2)
            j = i + 1
            while j < n and not _closes(lines[j], mark):
                j += 1
            cls = f' class="language-{html.escape(lang)}"' if lang else ""
            code = html.escape("\n".join(lines[i + 1 : j]))
            out.append(f"<pre><code{cls}>{code}</code></pre>")
            i = j + 1
            continue
        h = _HEADING.match(line)
        if h:
            flush()
            level, text = len(h.group(1)), h.group(2)
            anchor = slugs(text)
            heads.append((level, anchor, text))
            out.append(f'<h{level} id="{anchor}">{_inline(text, base)}</h{level}>')
            i += 1
            continue
        if line.lstrip().startswith("|") and i + 1 < n and _SEPARATOR.match(lines[i + 1]):
            flush()
            j = i + 2
            while j < n and lines[j].lstrip().startswith("|"):
                j += 1
            out.append(_table(lines[i], lines[i + 2 : j], base))
            i = j
            continue
        if _ITEM.match(line):  # a list may interrupt a paragraph
            flush()
            j = i
            while j < n and lines[j].strip() and (_ITEM.match(lines[j]) or lines[j][:1].isspace()):
                j += 1
            out.append(_list(lines[i:j], base))
            i = j
            continue
        img = _IMAGE_LINE.match(line)
        if img:
            flush()
            out.append(f"<figure>{_image(img.group(1), img.group(2), base)}</figure>")
            i += 1
            continue
        if not line.strip():
            flush()
        else:
            para.append(line)
        i += 1
    flush()
    return "\n".join(out), heads


def _closes(line: str, mark: str) -> bool:
    """Whether ``line`` closes the fenced block opened by ``mark`` (the same character, at least as many)."""
    s = line.strip()
    return len(s) >= len(mark) and set(s) == {mark[0]}


def _cells(line: str) -> list[str]:
    parts = _CELL_SPLIT.split(line.strip())
    if parts and not parts[0].strip():
        parts = parts[1:]
    if parts and not parts[-1].strip():
        parts = parts[:-1]
    return [p.strip().replace("\\|", "|") for p in parts]


def _numeric(values: list[str]) -> bool:
    """A column of numbers (right-aligned): every value starts with a number, "n/a" and dashes aside."""
    real = [v for v in values if v not in _NOT_A_VALUE and not v.startswith("n/a")]
    return bool(real) and all(_NUMBER.match(v) for v in real)


def _table(head: str, rows: list[str], base: Path | None) -> str:
    cols = _cells(head)
    body = [_cells(r) for r in rows]
    body = [(r + [""] * (len(cols) - len(r)))[: len(cols)] for r in body]
    num = [_numeric([r[k] for r in body if k < len(r)]) for k in range(len(cols))]
    cls = lambda k: ' class="num"' if k < len(num) and num[k] else ""  # noqa: E731
    th = "".join(f'<th scope="col"{cls(k)}>{_inline(c, base)}</th>' for k, c in enumerate(cols))
    tr = "\n".join(
        "<tr>"
        + "".join(f"<td{cls(k)}>{_inline(_keep(c) if num[k] else c, base)}</td>" for k, c in enumerate(r))
        + "</tr>"
        for r in body
    )
    return (
        f'<div class="table"><table>\n<thead><tr>{th}</tr></thead>\n<tbody>\n{tr}\n</tbody>\n</table></div>'
    )


def _keep(value: str) -> str:
    """A number's pieces kept on one line where a narrow column wraps it: an interval, a number and its unit,
    a count and its share (``88/96 = 91.7 %``)."""
    value = re.sub(r"\[[^\[\]]*\]", lambda m: m.group(0).replace(" ", "\u00a0"), value)
    value = re.sub(r"(?<=\d) (?=(%|[A-Za-z]{1,3}(/s)?)($|[\s\[(]))", "\u00a0", value)  # 0.1 m, 12.5 %
    return value.replace(" = ", "\u00a0=\u00a0")


def _list(lines: list[str], base: Path | None) -> str:
    """Nested ``<ul>`` from ``- `` items (deeper indent: a sub-list; an indented line without a marker
    continues its item)."""
    out: list[str] = []
    stack: list[int] = []  # the indents of the open lists
    for line in lines:
        m = _ITEM.match(line)
        if not m:  # a continuation of the item above
            out[-1] = out[-1] + " " + _inline(line.strip(), base)
            continue
        indent, text = len(m.group(1).expandtabs(4)), m.group(2)
        if not stack or indent > stack[-1]:
            out.append("<ul>")
            stack.append(indent)
        else:
            while len(stack) > 1 and indent < stack[-1]:
                out.append("</li></ul>")
                stack.pop()
            out.append("</li>")
        out.append("<li>" + _inline(text, base))
    out += ["</li></ul>"] * len(stack)
    return "".join(out)


def _image(alt: str, src: str, base: Path | None) -> str:
    """An ``<img>`` with the file ``src`` (under ``base``) as a ``data:`` URI, or a visible note when it cannot be
    embedded (no base, a path outside it, a missing file, not an image)."""
    alt_text = html.escape(_plain(alt), quote=True)
    mime = _MIME.get(Path(src).suffix.lower())
    path = (base / src).resolve() if base is not None else None
    inside = path is not None and base is not None and path.is_relative_to(base.resolve())
    if mime is None or path is None or not inside or not path.is_file():
        return f'<p class="missing-figure">figure not embedded: {html.escape(src)}</p>'
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img src="data:{mime};base64,{data}" alt="{alt_text}">'


def _plain(text: str) -> str:
    """Inline Markdown as plain text (an image's alt text)."""
    return re.sub(r"\*\*|`|(?<![\w*])\*(?=\S)|(?<=\S)\*(?![\w*])", "", text)


def _inline(text: str, base: Path | None) -> str:
    """Inline Markdown as HTML: code spans first (their text verbatim), then images, links, bold, italic; every
    piece of text escaped."""
    out = []
    for k, part in enumerate(re.split(r"(`[^`]+`)", text)):
        if k % 2:
            out.append(f"<code>{html.escape(part[1:-1])}</code>")
        else:
            out.append(_emphasis(part, base))
    return "".join(out)


def _emphasis(text: str, base: Path | None) -> str:
    pieces: list[str] = []
    pos = 0
    for m in re.finditer(r"(!?)\[([^\[\]]*)\]\(([^()\s]+)\)", text):
        pieces.append(_bold_italic(html.escape(text[pos : m.start()], quote=False)))
        label, url = m.group(2), m.group(3)
        if m.group(1):
            pieces.append(_image(label, url, base))
        elif _SAFE_URL.match(url):
            pieces.append(
                f'<a href="{html.escape(url, quote=True)}">{_bold_italic(html.escape(label, quote=False))}</a>'
            )
        else:  # a scheme that is no web address: the text only
            pieces.append(_bold_italic(html.escape(label, quote=False)))
        pos = m.end()
    pieces.append(_bold_italic(html.escape(text[pos:], quote=False)))
    return "".join(pieces)


def _bold_italic(escaped: str) -> str:
    s = re.sub(r"\*\*(?=\S)(.+?)(?<=\S)\*\*", r"<strong>\1</strong>", escaped)
    return re.sub(r"(?<![\w*])\*(?=[^\s*])(.+?)(?<=[^\s*])\*(?![\w*])", r"<em>\1</em>", s)


def _toc(heads: list[tuple[int, str, str]]) -> str:
    """The table of contents: every ``##`` section, its ``###`` subsections nested."""
    out: list[str] = ["<ul>"]
    open_item = open_sub = False
    for level, anchor, text in heads:
        if level not in (2, 3):
            continue
        link = f'<a href="#{anchor}">{html.escape(_plain(text))}</a>'
        if level == 3 and open_item:
            out.append("" if open_sub else "<ul>")
            out.append(f"<li>{link}</li>")
            open_sub = True
            continue
        out.append(("</ul>" if open_sub else "") + ("</li>" if open_item else ""))
        out.append(f"<li>{link}")  # a ### without a ## above: listed as a section
        open_item, open_sub = True, False
    out.append(("</ul>" if open_sub else "") + ("</li>" if open_item else "") + "</ul>")
    return "".join(out)
