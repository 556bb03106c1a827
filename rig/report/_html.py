"""HTML building blocks of ``rig report``: escaped text, tables whose key numbers carry a
``data-key`` hook, images inlined as ``data:`` URIs, and the self-contained page around them.

Every number a reader signs off on is written by :func:`num` as ``<td data-key="KEY">TEXT</td>``:
KEY names where it comes from (for example ``methods.iterative.max_error_mm``, the path into
score.json), TEXT is the value at the precision shown.  The page's only script checks that every
image decoded and records the result on ``<body>`` (``data-images-ok``, ``data-images-failed``),
so a headless browser's DOM dump says whether the page rendered.
"""

from __future__ import annotations

import base64
import html
import math

__all__ = [
    "CSS",
    "IMAGE_CHECK",
    "esc",
    "fmt",
    "num",
    "text_cell",
    "table",
    "image",
    "section",
    "paragraph",
    "definitions",
    "page",
]

CSS = """
body { font: 14px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color: #1d2430;
       margin: 0; background: #f4f6f9; }
header { background: #1f3a5f; color: #fff; padding: 18px 32px 14px; }
header h1 { margin: 0 0 4px; font-size: 22px; font-weight: 600; }
header p { margin: 2px 0; color: #d7e1ee; }
main { max-width: 1180px; margin: 0 auto; padding: 8px 32px 40px; }
section { background: #fff; border: 1px solid #dde3ea; border-radius: 6px; padding: 4px 20px 16px;
          margin: 18px 0; overflow-x: auto; }
h2 { font-size: 18px; margin: 14px 0 8px; color: #1f3a5f; }
h3 { font-size: 15px; margin: 14px 0 6px; }
table { border-collapse: collapse; margin: 6px 0 10px; font-variant-numeric: tabular-nums; }
th, td { padding: 3px 9px; border-bottom: 1px solid #e6eaef; text-align: right; white-space: nowrap; }
th { background: #eef2f7; font-weight: 600; }
th:first-child, td:first-child, th.text, td.text { text-align: left; }
td.wrap { white-space: normal; max-width: 520px; }
tr:nth-child(even) td { background: #fafbfd; }
td.bad { color: #b3261e; font-weight: 600; }
img { max-width: 100%; height: auto; border: 1px solid #e6eaef; margin: 6px 0; }
.note { color: #55606e; font-size: 13px; }
.figs { display: flex; flex-wrap: wrap; gap: 12px; }
.figs img { max-width: 560px; }
img.polar { max-width: 480px; }
code { background: #eef2f7; padding: 0 3px; border-radius: 3px; }
dl { display: grid; grid-template-columns: max-content auto; gap: 2px 16px; }
dt { font-weight: 600; } dd { margin: 0; }
details { margin: 6px 0; } summary { cursor: pointer; }
pre { background: #f6f8fa; padding: 8px; overflow-x: auto; font-size: 12px; max-height: 320px; }
"""


# records on <body> whether every image decoded: a broken data: URI shows as naturalWidth 0
IMAGE_CHECK = """
window.addEventListener('load', function () {
  var bad = [];
  var imgs = document.images;
  for (var i = 0; i < imgs.length; i++) {
    if (!(imgs[i].complete && imgs[i].naturalWidth > 0)) { bad.push(imgs[i].alt || ('image ' + i)); }
  }
  document.body.setAttribute('data-images', String(imgs.length));
  document.body.setAttribute('data-images-ok', bad.length ? 'false' : 'true');
  document.body.setAttribute('data-images-failed', JSON.stringify(bad));
});
"""


def esc(text) -> str:
    """``str(text)`` escaped for HTML text and attribute values (quotes included).

    Examples
    --------
    >>> from rig.report._html import esc
    >>> esc('<b> & "q"')
    '&lt;b&gt; &amp; &quot;q&quot;'
    """
    return html.escape(str(text), quote=True)


def fmt(value, digits: int = 4, signed: bool = False) -> str:
    """A number at ``digits`` decimals, '-' for None or NaN."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:+.{digits}f}" if signed else f"{value:.{digits}f}"


def num(value, key: str | None = None, digits: int = 4, signed: bool = False, bad: bool = False) -> str:
    """A table cell with a number; ``key`` makes it machine-readable (``data-key``).

    Parameters
    ----------
    value : float, int or None
        The number ('-' for None or NaN).
    key : str, optional
        Where it comes from (``methods.map.max_error_mm``), as the cell's ``data-key``.
    digits : int, optional
        Decimals shown.
    signed : bool, optional
        Show the sign of positive numbers too.
    bad : bool, optional
        Show it in red (``class="bad"``).

    Returns
    -------
    str
        ``<td ...>TEXT</td>``.

    Examples
    --------
    >>> from rig.report._html import num
    >>> num(0.012345, "methods.map.max_error_mm")
    '<td data-key="methods.map.max_error_mm">0.0123</td>'
    >>> num(None), num(3, digits=0, bad=True)
    ('<td>-</td>', '<td class="bad">3</td>')
    """
    attrs = (f' data-key="{esc(key)}"' if key else "") + (' class="bad"' if bad else "")
    return f"<td{attrs}>{fmt(value, digits, signed)}</td>"


def text_cell(value, wrap: bool = False, bad: bool = False) -> str:
    """A table cell with text; ``wrap`` lets long text wrap, ``bad`` shows it in red."""
    classes = " ".join(c for c, on in (("text", True), ("wrap", wrap), ("bad", bad)) if on)
    return f'<td class="{classes}">{esc(value)}</td>'


def table(header: list[str], rows: list[list[str]], caption: str | None = None) -> str:
    """``rows`` are lists of ready cells (:func:`num`, :func:`text_cell`); header cells are text.

    A header over a text column (its first row's cell is a :func:`text_cell`) is left-aligned.

    Parameters
    ----------
    header : list of str
        Column titles (escaped here).
    rows : list of list of str
        The rows' cells, ready HTML.
    caption : str, optional
        A note under the table.

    Returns
    -------
    str
        ``<table>...</table>``, then the caption.

    Examples
    --------
    >>> from rig.report._html import num, table, text_cell
    >>> print(table(["method", "max error, mm"], [[text_cell("map"), num(0.0123, "methods.map.max_error_mm")]]))
    <table><thead><tr><th class="text">method</th><th>max error, mm</th></tr></thead><tbody>
    <tr><td class="text">map</td><td data-key="methods.map.max_error_mm">0.0123</td></tr>
    </tbody></table>
    """
    # a text column's header sits over its text, on the left
    first = rows[0] if rows else []
    head = "".join(
        f'<th class="text">{esc(h)}</th>'
        if i < len(first) and first[i].startswith('<td class="text')
        else f"<th>{esc(h)}</th>"
        for i, h in enumerate(header)
    )
    body = "\n".join("<tr>" + "".join(r) + "</tr>" for r in rows)
    cap = f'<p class="note">{esc(caption)}</p>' if caption else ""
    return f"<table><thead><tr>{head}</tr></thead><tbody>\n{body}\n</tbody></table>{cap}"


def image(png: bytes, alt: str, css_class: str | None = None) -> str:
    """A PNG inlined as a data: URI, so the page needs no file beside it.

    Parameters
    ----------
    png : bytes
        The PNG file's bytes (:func:`rig.core.figure_png`).
    alt : str
        Alternative text; the page's image check names a broken image by it.
    css_class : str, optional
        The ``<img>``'s class (``polar`` for the occlusion plot).

    Returns
    -------
    str
        ``<img alt=... src="data:image/png;base64,...">``.

    Examples
    --------
    >>> from rig.report import image
    >>> image(b"PNG", "polar plot", "polar")
    '<img alt="polar plot" class="polar" src="data:image/png;base64,UE5H">'
    """
    cls = f' class="{esc(css_class)}"' if css_class else ""
    return f'<img alt="{esc(alt)}"{cls} src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def section(title: str, body: str, anchor: str) -> str:
    """One section of the page: a titled box with an anchor to link to.

    Parameters
    ----------
    title : str
        The heading (escaped here).
    body : str
        The section's HTML (tables, paragraphs, images), as given.
    anchor : str
        The section's ``id`` (``report.html#anchor``).

    Returns
    -------
    str
        ``<section id=...><h2>...</h2> body </section>``.

    Examples
    --------
    >>> from rig.report import section
    >>> print(section("Summary & scope", "<p>30 trials.</p>", "summary"))
    <section id="summary"><h2>Summary &amp; scope</h2>
    <p>30 trials.</p>
    </section>
    """
    return f'<section id="{esc(anchor)}"><h2>{esc(title)}</h2>\n{body}\n</section>'


def paragraph(text: str, note: bool = False) -> str:
    return f'<p class="note">{esc(text)}</p>' if note else f"<p>{esc(text)}</p>"


def definitions(items: list[tuple[str, str]]) -> str:
    return "<dl>" + "".join(f"<dt>{esc(k)}</dt><dd>{esc(v)}</dd>" for k, v in items) + "</dl>"


def page(title: str, subtitle_lines: list[str], sections: list[str]) -> str:
    """The whole document: inline CSS, the header, the sections and the image check.

    Parameters
    ----------
    title : str
        The page's title and heading.
    subtitle_lines : list of str
        Header lines under the title (what was run).
    sections : list of str
        The sections' HTML (:func:`section`), in order.

    Returns
    -------
    str
        A self-contained HTML document: no external resources; its one script records on
        ``<body>`` whether every image decoded (``data-images-ok``).

    Examples
    --------
    >>> from rig.report import page, section
    >>> html = page("Sweep tiny", ["4 cells x 30 trials"], [section("Summary", "<p>ok</p>", "summary")])
    >>> html.startswith("<!DOCTYPE html>"), "<title>Sweep tiny</title>" in html, html.count("<section")
    (True, True, 1)
    """
    sub = "".join(f"<p>{esc(line)}</p>" for line in subtitle_lines)
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f'<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{esc(title)}</title><style>{CSS}</style></head>\n"
        f'<body data-images-ok="pending"><header><h1>{esc(title)}</h1>{sub}</header>\n<main>\n'
        + "\n".join(sections)
        + f"\n</main><script>{IMAGE_CHECK}</script></body></html>\n"
    )
