"""Pieces of pincal's HTML pages: escaping, numbers with their units, tables, sections, the stylesheet.

Shared by the calibration report (:mod:`pincal.report.html_page`) and the
accuracy report (:mod:`pincal.report.accuracy`).
"""

from __future__ import annotations

import html

import numpy as np

def escape(value) -> str:
    """HTML-escaped text."""
    return html.escape(str(value), quote=True)


def length_text(metres: float | None) -> str:
    """A length in mm, or in µm below 0.1 mm, with four significant digits."""
    if metres is None or not np.isfinite(metres):
        return "—"
    if abs(metres) < 1e-4:
        return f"{metres * 1e6:.4g} µm"
    return f"{metres * 1e3:.4g} mm"


def angle_text(radians: float | None) -> str:
    """An orientation error in mrad (and degrees)."""
    if radians is None:
        return "—"
    return f"{radians * 1e3:.4g} mrad ({np.degrees(radians):.3g}°)"


def fixed(value: float, decimals: int = 6) -> str:
    """``value`` with ``decimals`` decimals, never as "-0.000000"."""
    return f"{round(value, decimals) + 0.0:.{decimals}f}"


def small(value: float, unit: str, sign: bool = False) -> str:
    """A small quantity (change or std) in thousandths of its unit: mm, mrad, mrad/(N m)."""
    value = round(value * 1e3, 4) + 0.0
    text = f"{value:+.4f}" if sign else f"{value:.4f}"
    return f"{text} {'mm' if unit == 'm' else 'm' + unit}"


def table(header: list[str] | None, rows: list[list[str]], css: list[str] | None = None, cls: str = "") -> str:
    """An HTML table; cells are HTML already (escape before), ``css`` gives a class per row."""
    head = "<thead><tr>" + "".join(f"<th>{h}</th>" for h in header) + "</tr></thead>" if header else ""
    body = []
    for k, row in enumerate(rows):
        attr = f' class="{css[k]}"' if css and css[k] else ""
        body.append(f"<tr{attr}>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>")
    klass = f' class="{cls}"' if cls else ""
    return f"<table{klass}>{head}<tbody>{''.join(body)}</tbody></table>"


def section(anchor: str, heading: str, content: str) -> str:
    return f'<section id="{anchor}">\n<h2>{escape(heading)}</h2>\n{content}\n</section>'


CSS = """
body{margin:0;background:#f4f5f7;color:#222;font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,
"DejaVu Sans",sans-serif}
main{max-width:1180px;margin:0 auto;padding:16px 28px 40px;background:#fff;min-height:100vh}
h1{font-size:24px;margin:10px 0 12px;overflow-wrap:anywhere}
h2{font-size:19px;border-bottom:2px solid #d0d4da;padding-bottom:4px;margin:30px 0 12px}
h3{font-size:15px;margin:18px 0 6px}
nav{margin:10px 0 0;font-size:13px}
nav a{color:#1f5fa8;text-decoration:none}
table{border-collapse:collapse;margin:6px 0 14px;font-size:13px}
th,td{padding:4px 10px;text-align:left;vertical-align:top;border-bottom:1px solid #e3e6ea}
th{background:#e9edf2;font-weight:600}
tbody tr:nth-child(even){background:#f7f8fa}
table.numbers :is(td,th):not(:first-child){font-variant-numeric:tabular-nums;text-align:right}
table.facts td:first-child{font-weight:600;white-space:nowrap}
table.parameters :is(td,th):nth-child(n+3):nth-child(-n+6){font-variant-numeric:tabular-nums;text-align:right;
white-space:nowrap}
table.parameters tr.fixed td{color:#8a8f96;background:#eceef0}
code{font:12px ui-monospace,"DejaVu Sans Mono",monospace}
.box{padding:10px 14px;margin:12px 0;border-radius:4px;border-left:6px solid}
.box.error{background:#fdecea;border-color:#c62828}
.box.warning{background:#fff6e0;border-color:#e0a800}
.bad{color:#c62828;font-weight:600}
.verdict{font-size:16px;padding:10px 14px;margin:12px 0;border-radius:4px;border-left:6px solid}
.verdict.good{background:#e8f5e9;border-color:#2e7d32}
.verdict.warning{background:#fff6e0;border-color:#e0a800}
.verdict.error{background:#fdecea;border-color:#c62828}
.box ul{margin:6px 0 0;padding-left:22px}
table.correlations tr.strong td{font-weight:600}
table.correlations td:nth-child(3){font-variant-numeric:tabular-nums;text-align:right}
.bar{display:inline-block;height:10px;background:#1f77b4;vertical-align:middle}
.note{color:#555;font-size:13px;margin:4px 0 8px}
.figures{display:grid;grid-template-columns:repeat(2,minmax(0,1fr));gap:18px}
figure{margin:0}
figure.wide{grid-column:1/-1}
figure img{display:block;max-width:100%;height:auto;margin:0 auto;border:1px solid #e3e6ea}
figcaption{font-size:12.5px;color:#555;margin-top:4px}
@media (max-width:760px){main{padding:10px 12px 30px}table{display:block;overflow-x:auto;max-width:100%}
.figures{grid-template-columns:1fr}}
"""


__all__ = ["CSS", "angle_text", "escape", "fixed", "length_text", "section", "small", "table"]
