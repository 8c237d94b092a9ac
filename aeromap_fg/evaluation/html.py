"""A self-contained HTML page of an evaluation: figures, tables and per-flight rows.

``report.html`` opens from the run directory in any browser with no server: every
figure is embedded as a data URI (so the page survives being mailed or moved), with
links to the PDF / SVG beside it; a click opens a figure full screen, where the wheel
zooms and a drag pans. Tables carry each method's colour swatch and line style, the
same as in the figures. Once loaded, the page states in ``<body data-figures=...>``
how many of its figures decoded (``"loaded/total"``), which the headless-browser test
reads.
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path
from typing import Sequence

from aeromap_fg.evaluation.style import MethodStyle

CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:0 auto;max-width:1200px;padding:1em 2em;
color:#222;background:#fff}
h1{font-size:1.5em;margin-bottom:.2em} h2{font-size:1.2em;margin-top:1.6em;border-bottom:1px solid #ddd}
.meta{color:#666;font-size:.9em}
.figs{display:flex;flex-wrap:wrap;gap:1.2em}
figure{margin:0;flex:1 1 420px;max-width:560px}
figure img{width:100%;cursor:zoom-in;border:1px solid #eee}
figcaption{font-size:.85em;color:#444} figcaption a{color:#0072B2;margin-left:.4em}
table{border-collapse:collapse;font-size:.85em;margin:.5em 0}
th,td{padding:.25em .6em;border-bottom:1px solid #e4e4e4;text-align:right;white-space:nowrap}
th{background:#f6f6f6;position:sticky;top:0} td.l,th.l{text-align:left}
td.best{font-weight:bold}
.sw{display:inline-block;width:2.2em;height:0;border-top:3px solid;vertical-align:middle;margin-right:.5em}
#zoom{position:fixed;inset:0;background:rgba(20,20,20,.92);display:none;overflow:hidden;cursor:grab;z-index:10}
#zoom img{position:absolute;left:0;top:0;transform-origin:0 0;background:#fff;max-width:none}
#zoom .hint{position:absolute;right:1em;top:.5em;color:#ddd;font-size:.85em}
.tw{overflow-x:auto;max-width:100%}
input#filter{margin:.3em 0;padding:.2em .4em;width:20em}
"""

JS = """
(function(){
  function status(){
    var imgs=[].slice.call(document.querySelectorAll('img.fig'));
    var ok=imgs.filter(function(i){return i.complete&&i.naturalWidth>0;}).length;
    document.body.setAttribute('data-figures', ok+'/'+imgs.length);
    var el=document.getElementById('figstatus'); if(el){el.textContent=ok+' of '+imgs.length+' figures loaded';}
  }
  window.addEventListener('load', status);
  var z=document.getElementById('zoom'), zi=z.querySelector('img'), s=1, x=0, y=0, drag=null;
  function apply(){zi.style.transform='translate('+x+'px,'+y+'px) scale('+s+')';}
  document.querySelectorAll('img.fig').forEach(function(im){
    im.addEventListener('click', function(){
      zi.src=im.src; z.style.display='block';
      var w=window.innerWidth, h=window.innerHeight;
      s=Math.min(w/im.naturalWidth, h/im.naturalHeight); x=(w-im.naturalWidth*s)/2; y=(h-im.naturalHeight*s)/2; apply();
    });
  });
  z.addEventListener('wheel', function(e){
    e.preventDefault(); var f=e.deltaY<0?1.2:1/1.2; x=e.clientX-(e.clientX-x)*f; y=e.clientY-(e.clientY-y)*f; s*=f; apply();
  }, {passive:false});
  z.addEventListener('mousedown', function(e){drag=[e.clientX-x, e.clientY-y, e.clientX, e.clientY];});
  window.addEventListener('mousemove', function(e){if(drag){x=e.clientX-drag[0]; y=e.clientY-drag[1]; apply();}});
  window.addEventListener('mouseup', function(e){
    if(drag&&Math.abs(e.clientX-drag[2])+Math.abs(e.clientY-drag[3])<4){z.style.display='none';} drag=null;});
  document.addEventListener('keydown', function(e){if(e.key==='Escape'){z.style.display='none';}});
  var f=document.getElementById('filter');
  if(f){f.addEventListener('input', function(){
    var q=f.value.toLowerCase();
    document.querySelectorAll('#perflight tbody tr').forEach(function(r){
      r.style.display=r.textContent.toLowerCase().indexOf(q)>=0?'':'none';});
  });}
})();
"""


def _data_uri(png: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(png.read_bytes()).decode("ascii")


def _swatch(st: MethodStyle | None) -> str:
    if st is None:
        return ""
    dash = "dashed" if st.dashed else "solid"
    return f'<span class="sw" style="border-top-color:{st.color};border-top-style:{dash}"></span>'


def _cell(v, key: str) -> str:
    from aeromap_fg.evaluation.tables import _fmt

    return html.escape(_fmt(v, key))


def table_html(rows: list[dict], styles: dict[str, MethodStyle], headers: dict[str, str] | None = None,
               table_id: str | None = None, best: bool = True) -> str:
    """An HTML table of summary rows, method cells with the method's swatch; the best value per column bold."""
    from aeromap_fg.evaluation.tables import _header

    if not rows:
        return "<p>(no rows)</p>"
    keys = list(rows[0])
    bests = {}
    if best:
        for k in keys:
            if k in ("method", "flight", "n", "nees", "max_3d_m"):
                continue
            vals = [r[k] for r in rows if isinstance(r.get(k), (int, float)) and math.isfinite(r[k])]
            if len(vals) > 1:
                bests[k] = max(vals) if k == "success_pct" else min(vals)
    out = [f'<div class="tw"><table{f" id={table_id!r}" if table_id else ""}><thead><tr>']
    out += [f'<th class="{"l" if k in ("method", "flight") else ""}">{html.escape((headers or {}).get(k, _header(k)))}</th>'
            for k in keys]
    out.append("</tr></thead><tbody>")
    for r in rows:
        out.append("<tr>")
        for k in keys:
            v = r.get(k)
            if k == "method":
                out.append(f'<td class="l">{_swatch(styles.get(v))}{html.escape(str(v))}</td>')
            elif k == "flight":
                out.append(f'<td class="l">{html.escape(str(v))}</td>')
            else:
                cls = ' class="best"' if k in bests and v == bests[k] else ""
                out.append(f"<td{cls}>{_cell(v, k)}</td>")
        out.append("</tr>")
    out.append("</tbody></table></div>")
    return "".join(out)


def write_html(
    path: str | Path,
    *,
    title: str,
    figures: Sequence[tuple[str, Path]],
    tables: Sequence[tuple[str, str]],
    styles: dict[str, MethodStyle],
    per_flight: list[dict] | None = None,
    links: Sequence[tuple[str, str]] = (),
    meta: str = "",
) -> Path:
    """Write the report page.

    ``figures``: ``(caption, PNG path)``; the PDF/SVG beside each PNG are linked.
    ``tables``: ``(heading, HTML)`` (see :func:`table_html`). ``per_flight``: rows with a
    leading ``flight`` column, shown with a text filter. ``links``: ``(text, relative
    href)``, e.g. the per-flight pages.
    """
    path = Path(path)
    base = path.parent
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
             f"<meta name='viewport' content='width=device-width, initial-scale=1'><style>{CSS}</style></head>",
             f"<body data-figures='0/{len(figures)}'><h1>{html.escape(title)}</h1>",
             f"<p class='meta'>{html.escape(meta)} <span id='figstatus'></span></p>"]
    for heading, body in tables:
        parts.append(f"<h2>{html.escape(heading)}</h2>{body}")
    if figures:
        parts.append("<h2>Figures</h2><p class='meta'>Click a figure to zoom (wheel: zoom, drag: pan, Esc: close).</p>"
                     "<div class='figs'>")
        for caption, png in figures:
            png = Path(png)
            vec = [f'<a href="{html.escape(str(p.relative_to(base)) if p.is_relative_to(base) else p.as_uri())}">'
                   f"{p.suffix[1:].upper()}</a>" for p in (png.with_suffix(".pdf"), png.with_suffix(".svg")) if p.is_file()]
            parts.append(f"<figure><img class='fig' alt='{html.escape(caption)}' src='{_data_uri(png)}'>"
                         f"<figcaption>{html.escape(caption)}{''.join(vec)}</figcaption></figure>")
        parts.append("</div>")
    if per_flight:
        parts.append("<h2>Per flight</h2><input id='filter' placeholder='filter rows (flight or method)'>")
        parts.append(table_html(per_flight, styles, table_id="perflight", best=False))
    if links:
        parts.append("<h2>Per-flight reports</h2><ul>")
        parts += [f"<li><a href='{html.escape(href)}'>{html.escape(text)}</a></li>" for text, href in links]
        parts.append("</ul>")
    parts.append("<div id='zoom'><span class='hint'>wheel: zoom · drag: pan · click / Esc: close</span><img alt=''></div>")
    parts.append(f"<script>{JS}</script></body></html>")
    path.write_text("".join(parts), encoding="utf-8")
    return path
