"""The self-contained HTML page of a report: figures embedded as PNG data, tables, provenance; no
external resources, no timestamps (the same artefacts give the same page)."""
from __future__ import annotations

import base64
import html

from pkmctl.report import claims
from pkmctl.report.figures import ReportFigure
from pkmctl.report.numbers import cell_text
from pkmctl.report.sources import Campaign
from pkmctl.report.tables import Table

SECTIONS = (
    ("claims", "The paper's claims and this campaign", [], ["claims", "beyond"]),
    ("summary", "Summary", [], ["summary"]),
    ("excitation", "Excitation", ["excitation"], ["conditioning"]),
    ("identification", "Identification", ["validation_forces", "validation_residuals"], ["parameters", "validation"]),
    ("feedforward", "Model-based feedforward", ["tracking_struts", "tracking_path"], ["tracking"]),
    ("learning", "Iterative learning control", ["nyquist", "learning_curves", "loops", "noise_study", "periodograms",
                                                "actuator_history", "long_runs"],
     ["designs", "learning_results", "per_trial"]),
    ("provenance", "Provenance", [], ["provenance"]),
)


def sections(c: Campaign) -> tuple:
    """SECTIONS, with a section of the sweeps before the provenance when the report config names any
    (their figures and tables are named sweep_1, sweep_2, ...)."""
    if not c.sweeps:
        return SECTIONS
    names = [f"sweep_{k + 1}" for k in range(len(c.sweeps))]
    return SECTIONS[:-1] + (("sweeps", "Sweeps", names, names),) + SECTIONS[-1:]

STYLE = """
body { font-family: sans-serif; max-width: 1100px; margin: 2em auto; color: #222; line-height: 1.4; }
h1 { border-bottom: 2px solid #446; } h2 { border-bottom: 1px solid #aab; margin-top: 2em; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.85em; }
th, td { border: 1px solid #ccd; padding: 2px 6px; text-align: right; }
th { background: #eef; vertical-align: bottom; } td.text { text-align: left; } td { vertical-align: top; }
td.v-holds { background: #e6f4e6; } td.v-fails { background: #fbe3e3; }
td.v-differs { background: #fdf3d8; } td.v-untestable { background: #eeeeee; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; } figcaption { font-size: 0.9em; color: #444; }
nav a { margin-right: 1em; } pre { background: #f6f6f9; padding: 0.5em; overflow-x: auto; font-size: 0.8em; }
.caption { font-size: 0.9em; color: #444; }
"""


def cell(value) -> str:
    """A table cell: numbers to 6 significant digits (numbers.cell_text), text escaped."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f'<td class="text">{html.escape(str(value))}</td>'
    return f"<td>{cell_text(value)}</td>"


VERDICT_CLASSES = ((claims.DIFFERS, "differs"), (claims.FAILS, "fails"), (claims.UNTESTABLE, "untestable"),
                   (claims.HOLDS, "holds"))


def _verdict_cell(value: str) -> str:
    """A verdict cell, coloured by its verdict (the text starts with it)."""
    verdict, kind = next((v, k) for v, k in VERDICT_CLASSES if value.startswith(v))
    return f'<td class="text v-{kind}"><b>{html.escape(verdict)}</b>{html.escape(value[len(verdict):])}</td>'


def _table(t: Table) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in t.columns)
    verdict = t.columns.index("verdict") if "verdict" in t.columns else -1
    body = "\n".join("<tr>" + "".join(_verdict_cell(v) if k == verdict else cell(v) for k, v in enumerate(row))
                     + "</tr>" for row in t.rows)
    caption = f'<p class="caption">{html.escape(t.caption)}</p>' if t.caption else ""
    return (f'<h3 id="table-{t.name}">{html.escape(t.title)}</h3>{caption}\n'
            f'<table data-table="{t.name}"><thead><tr>{head}</tr></thead>\n<tbody>\n{body}\n</tbody></table>')


def _figure(f: ReportFigure, png: bytes) -> str:
    data = base64.b64encode(png).decode("ascii")
    return (f'<figure id="figure-{f.name}"><img alt="{html.escape(f.title)}" src="data:image/png;base64,{data}">'
            f"<figcaption><b>{html.escape(f.title)}.</b> {html.escape(f.caption)} "
            f"(figures/{f.name}.png, figures/{f.name}.pdf; plotted data in figure_data.h5, group /{f.name})"
            "</figcaption></figure>")


def render(c: Campaign, figures: list[tuple[ReportFigure, bytes]], tables: list[Table], layout: tuple | None = None) -> str:
    """The whole page; `figures` pairs each figure with its PNG bytes; `layout` the sections (as
    SECTIONS; default `sections(c)`)."""
    layout = sections(c) if layout is None else layout
    by_name = {f.name: (f, png) for f, png in figures}
    table_by_name = {t.name: t for t in tables}
    parts = [f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{html.escape(c.config.title)}"
             f"</title><style>{STYLE}</style></head><body>", f"<h1>{html.escape(c.config.title)}</h1>",
             "<nav>" + "".join(f'<a href="#{key}">{title}</a>' for key, title, _, _ in layout) + "</nav>"]
    for key, title, figure_names, table_names in layout:
        parts.append(f'<h2 id="{key}">{title}</h2>')
        parts += [_table(table_by_name[n]) for n in table_names if n in table_by_name]
        parts += [_figure(*by_name[n]) for n in figure_names if n in by_name]
    parts.append("<h3>Configs of the input artefacts</h3>")
    for source in c.sources:
        parts.append(f"<details><summary>{html.escape(str(source.path))}</summary>"
                     f"<pre>{html.escape(source.config_yaml)}</pre></details>")
    parts.append("</body></html>\n")
    return "\n".join(parts)
