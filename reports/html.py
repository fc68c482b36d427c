"""Render a :class:`~mcloads.reports.document.Document` as one self-contained HTML file.

Inline CSS, PNG figures as base64 data URIs, no scripts, no external fonts or links: the
file opens from a file manager and can be mailed as is. Every piece of text goes through
:func:`html.escape`.
"""

from __future__ import annotations

import base64
from html import escape

from .document import Document, Fig, Para, Table

CSS = """
body{font-family:"DejaVu Sans",Arial,Helvetica,sans-serif;font-size:14px;color:#111;
 margin:0;background:#fff;line-height:1.4}
main{max-width:1100px;margin:0 auto;padding:24px 32px 64px}
h1{font-size:26px;margin:0 0 4px}
h2{font-size:20px;border-bottom:2px solid #234;padding-bottom:3px;margin-top:36px}
h3{font-size:16px;margin-top:24px;color:#234}
.subtitle{color:#333;font-size:15px;margin:0 0 12px}
.banner{background:#b00020;color:#fff;font-weight:bold;font-size:18px;padding:8px 14px;
 margin:10px 0;letter-spacing:.05em;text-align:center}
.note{background:#eef3f8;border-left:4px solid #4a78a8;padding:6px 10px;margin:8px 0}
.warn{background:#fff5e0;border-left:4px solid #d48a00;padding:6px 10px;margin:8px 0}
.mono{font-family:"DejaVu Sans Mono",Consolas,monospace;font-size:12px}
nav.toc{background:#f6f7f9;border:1px solid #dde;padding:8px 18px;margin:16px 0;columns:2}
nav.toc a{color:#123;text-decoration:none}
nav.toc a:hover{text-decoration:underline}
nav.toc .l2{margin-left:18px;font-size:13px}
table{border-collapse:collapse;margin:6px 0 4px;font-size:12.5px}
th,td{border:1px solid #c8ccd2;padding:2px 7px;vertical-align:top}
th{background:#e9edf2;text-align:center;font-weight:600}
td.r{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
td.l{text-align:left}
tr:nth-child(even) td{background:#fafbfc}
tr.flag td{background:#ffe1e1;color:#7a0010;font-weight:600}
caption{caption-side:top;text-align:left;font-weight:600;padding:4px 0;font-size:13px}
figure{margin:14px 0 18px}
figure img{max-width:100%;height:auto;border:1px solid #e2e4e8}
figcaption{font-size:13px;color:#222;margin-top:3px}
footer{color:#555;font-size:12px;margin-top:40px;border-top:1px solid #ccc;padding-top:6px}
@media print{nav.toc{columns:1} h2{page-break-before:always} figure{page-break-inside:avoid}}
"""


def _para(p: Para) -> str:
    cls = {"p": "", "note": "note", "warn": "warn", "banner": "banner", "mono": "mono"}
    c = cls.get(p.kind, "")
    attr = f' class="{c}"' if c else ""
    tag = "div" if p.kind in ("banner", "note", "warn") else "p"
    return f"<{tag}{attr}>{escape(p.text)}</{tag}>"


def _table(t: Table) -> str:
    align = t.align or ["l"] * len(t.columns)
    out = [f'<table id="table-{t.number}"><caption>Table {t.number}. '
           f"{escape(t.caption)}</caption><thead><tr>"]
    out += [f"<th>{escape(c)}</th>" for c in t.columns]
    out.append("</tr></thead><tbody>")
    flags = t.flagged or [False] * len(t.rows)
    for row, fl in zip(t.rows, flags):
        out.append(('<tr class="flag">' if fl else "<tr>")
                   + "".join(f'<td class="{a}">{escape(v)}</td>'
                             for v, a in zip(row, align)) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _fig(f: Fig) -> str:
    if f.png is None:
        return ""
    b64 = base64.b64encode(f.png).decode("ascii")
    cap = escape(f.caption)
    return (f'<figure id="figure-{f.number}"><img src="data:image/png;base64,{b64}" '
            f'alt="Figure {f.number}: {cap}"><figcaption><b>Figure {f.number}.</b> {cap}'
            "</figcaption></figure>")


def render_html(doc: Document) -> str:
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             '<meta name="viewport" content="width=device-width, initial-scale=1">',
             f"<title>{escape(doc.title)}</title><style>{CSS}</style></head><body><main>",
             f'<header id="top"><h1>{escape(doc.title)}</h1>',
             f'<p class="subtitle">{escape(doc.subtitle)}</p></header>',
             '<nav class="toc" id="contents"><b>Contents</b>']
    for s in doc.sections:
        parts.append(f'<div class="l{s.level}"><a href="#{escape(s.sid)}">{s.number} '
                     f"{escape(s.title)}</a></div>")
    parts.append("</nav>")
    for s in doc.sections:
        h = "h2" if s.level == 1 else "h3"
        parts.append(f'<section id="{escape(s.sid)}"><{h}>{s.number} {escape(s.title)}</{h}>')
        for b in s.blocks:
            if isinstance(b, Para):
                parts.append(_para(b))
            elif isinstance(b, Table):
                parts.append(_table(b))
            elif isinstance(b, Fig):
                parts.append(_fig(b))
        parts.append("</section>")
    parts.append(f"<footer>{escape(doc.footer)}</footer></main></body></html>")
    return "\n".join(parts)
