"""One self-contained HTML page: inline CSS and a little vanilla JavaScript (table sorting,
gallery filtering, click to enlarge), images as ``data:`` URIs, and a Content-Security-Policy
that forbids every request, so the page works opened from disk and fetches nothing.

The building blocks take plain values and return HTML strings; text is always escaped here.
"""

from __future__ import annotations

import base64
import hashlib
import math
from collections.abc import Iterable, Sequence
from html import escape

CSS = """
body{font:14px/1.4 system-ui,sans-serif;margin:0;color:#222;background:#fafafa}
header{background:#2e3436;color:#eee;padding:10px 20px}header h1{margin:0;font-size:20px}
nav a{color:#cde;margin-right:14px}
section{padding:6px 20px 20px;border-bottom:1px solid #ddd}
h2{margin:14px 0 8px}
dl.counts{display:grid;grid-template-columns:max-content auto;gap:2px 16px;margin:0}
dl.counts dt{color:#555}dl.counts dd{margin:0;font-weight:600}
.plots img{width:360px;margin:4px;border:1px solid #ddd;background:#fff}
.grid{display:flex;flex-wrap:wrap;gap:8px}
figure.tile{margin:0;width:220px;background:#fff;border:1px solid #ccc;padding:3px}
figure.tile img{width:100%;cursor:zoom-in;display:block}
figure.tile figcaption{font-size:12px;overflow-wrap:anywhere}
.note{color:#666;font-style:italic}
table{border-collapse:collapse;background:#fff}
td,th{border:1px solid #ccc;padding:2px 8px;text-align:left}
th button{font:inherit;font-weight:600;border:0;background:none;cursor:pointer;padding:0}
tr.wrong td{background:#fde8e8}
.error{color:#a40000}.warning{color:#8f5902}.info{color:#555}
li.problem{margin:4px 0}li.problem img{width:120px;vertical-align:middle;cursor:zoom-in}
.scroll{max-height:480px;overflow:auto;display:inline-block}
#lightbox{position:fixed;inset:0;background:rgba(0,0,0,.85);display:none;align-items:center;
justify-content:center;cursor:zoom-out}
#lightbox img{max-width:92vw;max-height:92vh;width:auto;min-width:50vw;image-rendering:auto}
"""

JS = """
(function () {
  const box = document.getElementById('lightbox'), big = box.querySelector('img');
  document.addEventListener('click', function (e) {
    const t = e.target;
    if (t.matches && t.matches('img.thumb')) {
      big.src = t.src; big.alt = t.alt; box.style.display = 'flex';
    } else if (box.contains(t)) {
      box.style.display = 'none';
    }
  });
  document.addEventListener('keydown', function (e) {
    if (e.key === 'Escape') box.style.display = 'none';
  });
  // sortable tables: numbers by their data-v (NaN, i.e. none, always last), text by text
  document.querySelectorAll('table.sortable').forEach(function (table) {
    table.querySelectorAll('th button').forEach(function (btn, col) {
      btn.addEventListener('click', function () {
        const num = btn.dataset.type === 'num', body = table.tBodies[0];
        const asc = btn.dataset.dir !== 'asc';
        btn.dataset.dir = asc ? 'asc' : 'desc';
        function key(r) {
          const c = r.cells[col];
          return num ? parseFloat(c.dataset.v) : c.textContent;
        }
        const rows = Array.from(body.rows);
        rows.sort(function (a, b) {
          const x = key(a), y = key(b);
          if (!num) return asc ? x.localeCompare(y) : y.localeCompare(x);
          if (isNaN(x) || isNaN(y)) return isNaN(x) - isNaN(y);
          return asc ? x - y : y - x;
        });
        rows.forEach(function (r) { body.appendChild(r); });
      });
    });
  });
  // the gallery filter: id or name contains the text, and the sample has the problem
  const text = document.getElementById('gallery-filter');
  const code = document.getElementById('gallery-problem');
  function filter() {
    const q = text.value.trim().toLowerCase(), p = code.value;
    let shown = 0;
    document.querySelectorAll('#gallery figure.tile').forEach(function (f) {
      const hay = (f.dataset.id + ' ' + f.dataset.names).toLowerCase();
      const has = (' ' + f.dataset.problems + ' ').includes(' ' + p + ' ');
      const ok = (!q || hay.includes(q)) && (!p || has);
      f.style.display = ok ? '' : 'none';
      if (ok) shown++;
    });
    document.getElementById('gallery-shown').textContent = shown;
  }
  if (text) { text.addEventListener('input', filter); code.addEventListener('change', filter); }
})();
"""


def csp() -> str:
    """The page's Content-Security-Policy: no request of any kind; only its own inline script
    runs (by its SHA-256, so an injected ``<script>`` or ``on...=`` attribute would not); no
    form may be sent, no ``<base>`` may redirect links, no frame may load. A policy in a
    ``<meta>`` cannot forbid being framed (``frame-ancestors`` works only as a header) nor
    following a link (``navigate-to`` is implemented by no browser): docs/report.md."""
    digest = base64.b64encode(hashlib.sha256(JS.encode("utf-8")).digest()).decode("ascii")
    return (
        "default-src 'none'; img-src data:; style-src 'unsafe-inline'; "
        f"script-src 'sha256-{digest}'; base-uri 'none'; form-action 'none'; frame-src 'none'"
    )


def page(title: str, nav: Sequence[tuple[str, str]], sections: Iterable[str]) -> str:
    """The whole document: ``nav`` (anchor id, label) links, then the sections."""
    links = "".join(f'<a href="#{escape(i)}">{escape(label)}</a>' for i, label in nav)
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f'<meta http-equiv="Content-Security-Policy" content="{csp()}">'
        '<link rel="icon" href="data:,">'
        f"<title>{escape(title)}</title><style>{CSS}</style></head><body>"
        f"<header><h1>{escape(title)}</h1><nav>{links}</nav></header>"
        + "".join(sections)
        + '<div id="lightbox"><img alt=""></div>'
        + f"<script>{JS}</script></body></html>\n"
    )


def section(anchor: str, title: str, body: str) -> str:
    return f'<section id="{escape(anchor)}"><h2>{escape(title)}</h2>{body}</section>'


def counts(rows: Iterable[tuple[str, str, object]]) -> str:
    """A definition list of (key, label, value); each value's ``dd`` has ``data-count=key``."""
    items = "".join(
        f'<dt>{escape(label)}</dt><dd data-count="{escape(key)}">{escape(str(v))}</dd>'
        for key, label, v in rows
    )
    return f'<dl class="counts">{items}</dl>'


def png(data: bytes, alt: str) -> str:
    uri = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
    return f'<img src="{uri}" alt="{escape(alt)}" class="thumb">'


def jpeg_uri(image, quality: int = 80) -> str:
    """An RGB uint8 image as a ``data:image/jpeg;base64,`` URI."""
    from .imageio import encode_image

    data = encode_image(image, ".jpg", quality=quality)
    return "data:image/jpeg;base64," + base64.b64encode(data).decode("ascii")


def tile(uri: str, caption: str, attrs: dict[str, str]) -> str:
    """A gallery tile; ``attrs`` become ``data-`` attributes (for filtering)."""
    data = "".join(f' data-{k}="{escape(v)}"' for k, v in attrs.items())
    return (
        f'<figure class="tile"{data}><img class="thumb" src="{uri}" alt="{escape(caption)}">'
        f"<figcaption>{escape(caption)}</figcaption></figure>"
    )


def note(text: str) -> str:
    return f'<p class="note">{escape(text)}</p>'


def cell(v: object) -> str:
    """A table cell; numbers carry ``data-v`` (NaN for none) so that sorting is numeric."""
    if isinstance(v, bool):
        return f'<td data-v="{int(v)}">{"yes" if v else "no"}</td>'
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return '<td data-v="NaN">–</td>'
    if isinstance(v, (int, float)):
        shown = f"{v:.4g}" if isinstance(v, float) else str(v)
        return f'<td data-v="{v!r}">{shown}</td>'
    return f"<td>{escape(str(v))}</td>"


def table(
    headers: Sequence[tuple[str, str]],
    rows: Iterable[Sequence[object]],
    table_id: str = "",
    row_classes: Iterable[str] | None = None,
) -> str:
    """A sortable table: ``headers`` (label, "num" or "text"), one cell per value."""
    head = "".join(
        f'<th><button type="button" data-type="{kind}">{escape(label)}</button></th>'
        for label, kind in headers
    )
    classes = iter(row_classes) if row_classes is not None else None
    body = "".join(
        f'<tr class="{next(classes) if classes else ""}">' + "".join(map(cell, r)) + "</tr>"
        for r in rows
    )
    tid = f' id="{escape(table_id)}"' if table_id else ""
    return (
        f'<div class="scroll"><table class="sortable"{tid}><thead><tr>{head}</tr></thead>'
        f"<tbody>{body}</tbody></table></div>"
    )
