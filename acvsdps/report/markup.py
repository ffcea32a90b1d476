"""A report's blocks written out: Markdown (:func:`_render_md`) and one self-contained HTML file
(:func:`_render_html`, figures embedded as base64 PNG).  A block is a tuple whose first item is its kind
(``h1``, ``p``, ``ul``, ``table``, ``img``...); both renderings are built from the same list, so they
always say the same thing."""

from __future__ import annotations

import base64
import html
from pathlib import Path
from typing import Any

import pandas as pd


def _md_cell(x: Any) -> str:
    return str(x).replace("|", "\\|").replace("\n", " ")


def _md_table(t: pd.DataFrame) -> str:
    cols = [str(c) for c in t.columns]
    lines = ["| " + " | ".join(_md_cell(c) for c in cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in t.itertuples(index=False):
        lines.append("| " + " | ".join(_md_cell(v) for v in row) + " |")
    return "\n".join(lines)


def _html_table(t: pd.DataFrame) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in t.columns)
    body = []
    for row in t.itertuples(index=False):
        cells = []
        for v in row:
            s = html.escape(str(v))
            cls = {"supported": "ok", "not supported": "bad", "inconclusive": "unk"}.get(str(v))
            cells.append(f'<td class="{cls}">{s}</td>' if cls else f"<td>{s}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _render_md(blocks: list[tuple]) -> str:
    out = []
    for b in blocks:
        kind = b[0]
        if kind == "h1":
            out.append(f"# {b[1]}")
        elif kind == "h2":
            out.append(f"## {b[1]}")
        elif kind == "h3":
            out.append(f"### {b[1]}")
        elif kind == "p":
            out.append(b[1])
        elif kind == "ul":
            out.append("\n".join(f"- {x}" for x in b[1]) if b[1] else "- none")
        elif kind == "table":
            out.append(_md_table(b[1]) if len(b[1]) else "_(empty)_")
        elif kind == "img":
            _, path, rel, title, caption = b
            out.append(f"![{title}]({rel})\n\n*{caption}*  \nPDF: [{Path(rel).with_suffix('.pdf').as_posix()}]({Path(rel).with_suffix('.pdf').as_posix()})")
    return "\n\n".join(out) + "\n"


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
table{border-collapse:collapse;margin:0.6em 0 1.2em;font-size:0.88em}th,td{border:1px solid #ccc;padding:3px 7px;text-align:left;vertical-align:top}
th{background:#f2f2f2}td.ok{background:#e5f5e0}td.bad{background:#fde0dd}td.unk{background:#f0f0f0}
figure{margin:1em 0 2em}figure img{max-width:100%;border:1px solid #ddd}figcaption{font-size:0.85em;color:#444}
.warn li{color:#8a4b00}code{background:#f4f4f4;padding:0 3px}
"""


def _render_html(blocks: list[tuple], title: str) -> str:
    out = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>{_CSS}</style></head><body>"]
    for b in blocks:
        kind = b[0]
        if kind in ("h1", "h2", "h3"):
            out.append(f"<{kind}>{html.escape(b[1])}</{kind}>")
        elif kind == "p":
            out.append(f"<p>{html.escape(b[1])}</p>")
        elif kind == "ul":
            cls = ' class="warn"' if len(b) > 2 and b[2] == "warn" else ""
            items = "".join(f"<li>{html.escape(x)}</li>" for x in b[1]) or "<li>none</li>"
            out.append(f"<ul{cls}>{items}</ul>")
        elif kind == "table":
            out.append(_html_table(b[1]) if len(b[1]) else "<p><em>(empty)</em></p>")
        elif kind == "img":
            _, path, rel, t, caption = b
            data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
            out.append(f"<figure><img alt='{html.escape(t)}' src='data:image/png;base64,{data}'>"
                       f"<figcaption>{html.escape(caption)}</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out)
