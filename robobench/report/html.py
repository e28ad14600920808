"""The self-contained HTML page: inline CSS, figures as base64 PNG, no external resource.

One file that can be mailed or archived and still shows everything, readable at 1280 px.
Every string that comes from the store is escaped here; nothing else in the report writes HTML
by hand except through these helpers.
"""

from __future__ import annotations

import base64
import html as _html
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import pandas as pd

CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 0;
       color: #1d1d1f; background: #fafafa; line-height: 1.45; font-size: 15px; }
main { max-width: 1220px; margin: 0 auto; padding: 16px 24px 48px; background: #fff; }
h1 { font-size: 26px; margin: 8px 0 4px; }
h2 { font-size: 21px; margin-top: 36px; border-bottom: 2px solid #e3e3e3; padding-bottom: 4px; }
h3 { font-size: 17px; margin-top: 24px; }
.meta { color: #666; font-size: 13px; }
nav { background: #f3f5f8; padding: 8px 14px; border-radius: 6px; font-size: 14px; }
nav ul { margin: 4px 0; padding-left: 20px; columns: 2; }
a { color: #0b5cad; }
.tablewrap { overflow-x: auto; margin: 8px 0 16px; }
table { border-collapse: collapse; font-size: 13px; }
caption { caption-side: top; text-align: left; color: #444; padding: 2px 0 6px;
          font-size: 13px; }
th, td { border: 1px solid #dcdcdc; padding: 3px 8px; vertical-align: top; }
th { background: #f0f2f5; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
tr:nth-child(even) td { background: #fbfbfc; }
figure { margin: 12px 0 22px; }
figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-size: 13px; color: #333; margin-top: 4px; }
.warn { background: #fff4e5; border: 1px solid #f0b45c; border-radius: 6px;
        padding: 8px 14px; margin: 12px 0; font-size: 13px; }
.warn ul { margin: 4px 0; padding-left: 20px; }
.error { background: #fdecea; border: 2px solid #d62728; border-radius: 6px;
         padding: 8px 14px; margin: 12px 0; font-size: 13px; }
.error ul { margin: 4px 0; padding-left: 20px; }
.nodata { color: #777; font-style: italic; margin: 6px 0; }
code { font-size: 12.5px; background: #f3f3f3; padding: 0 3px; border-radius: 3px; }
"""


def esc(text: object) -> str:
    """HTML-escape anything (store strings may contain <, & or quotes)."""
    return _html.escape(str(text), quote=True)


def _is_num(v: object) -> bool:
    if isinstance(v, bool):
        return False
    if isinstance(v, (int, float)):
        return True
    s = str(v).strip()
    return bool(s) and (s[0].isdigit() or s[0] in "-—") and len(s) < 40


def table(df: pd.DataFrame, caption: str = "", max_rows: int = 400) -> str:
    """A frame as an HTML table (index dropped); numbers right-aligned; long tables cut."""
    if df is None or df.empty:
        return nodata("no rows")
    shown = df.iloc[:max_rows]
    head = "".join(f"<th>{esc(c)}</th>" for c in shown.columns)
    body = []
    for row in shown.itertuples(index=False):
        cells = "".join(
            f'<td class="num">{esc(v)}</td>' if _is_num(v) else f"<td>{esc(v)}</td>"
            for v in row)
        body.append(f"<tr>{cells}</tr>")
    cap = caption
    if len(df) > max_rows:
        cap = f"{caption} (first {max_rows} of {len(df)} rows; all in the CSV)".strip()
    cap_html = f"<caption>{esc(cap)}</caption>" if cap else ""
    return (f'<div class="tablewrap"><table>{cap_html}<thead><tr>{head}</tr></thead>'
            f'<tbody>{"".join(body)}</tbody></table></div>')


def figure(png: bytes, caption: str, number: int, files: Sequence[str] = ()) -> str:
    """An embedded PNG with a numbered caption and relative links to its PNG/SVG files."""
    b64 = base64.b64encode(png).decode("ascii")
    links = ", ".join(f'<a href="{esc(f)}">{esc(f.rsplit("/", 1)[-1])}</a>' for f in files)
    tail = f" Files: {links}." if links else ""
    return (f'<figure><img alt="Figure {number}" src="data:image/png;base64,{b64}">'
            f"<figcaption><b>Figure {number}.</b> {esc(caption)}{tail}</figcaption></figure>")


def nodata(text: str) -> str:
    """The one line a section shows instead of its content when there is nothing to show."""
    return f'<p class="nodata">{esc(text)}</p>'


def paragraph(text: str) -> str:
    return f"<p>{esc(text)}</p>"


def warning_box(title: str, items: Iterable[str], css: str = "warn") -> str:
    """A box listing ``items`` under ``title`` ('' when there is nothing to list)."""
    items = list(items)
    if not items:
        return ""
    lis = "".join(f"<li>{esc(i)}</li>" for i in items[:200])
    more = f"<li>… and {len(items) - 200} more</li>" if len(items) > 200 else ""
    return f'<div class="{css}"><b>{esc(title)}</b><ul>{lis}{more}</ul></div>'


def error_box(title: str, items: Iterable[str]) -> str:
    """A red box: something the report should show could not be drawn."""
    return warning_box(title, items, css="error")


@dataclass
class PageSection:
    anchor: str
    title: str
    body: str
    level: int = 2


def page(title: str, meta: str, sections: Sequence[PageSection], preface: str = "") -> str:
    """The whole document: title, meta line, preface (warnings), contents, sections."""
    toc = "".join(f'<li><a href="#{esc(s.anchor)}">{esc(s.title)}</a></li>'
                  for s in sections if s.level == 2)
    parts = []
    for s in sections:
        tag = f"h{s.level}"
        parts.append(f'<section id="{esc(s.anchor)}"><{tag}>{esc(s.title)}</{tag}>'
                     f"{s.body}</section>")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{esc(title)}</title><style>{CSS}</style></head><body><main>"
            f"<h1>{esc(title)}</h1><p class=\"meta\">{esc(meta)}</p>{preface}"
            f"<nav><b>Contents</b><ul>{toc}</ul></nav>{''.join(parts)}</main></body></html>\n")
