"""The whole report as one PDF (`report.pdf`): the same sections, tables and figures as the HTML
page, written by matplotlib's PdfPages with no creation date (the same artefacts give the same
bytes).

Tables are set in a monospaced font on A4 landscape pages: a table whose cells are short is laid
out in columns (numbers as on the page, font shrunk to fit, columns split over several pages
when it would fall below `MIN_FONT_PT`); a table with long texts (claims, provenance) is laid out
as one block per row, "column: value", wrapped to the page width. Each figure is a page of its
own size holding the figure as the HTML page shows it (its PNG, pixel for pixel: re-drawing every
figure as vectors would double the report's time; the vector drawing of each figure is
`figures/<name>.pdf`), its title and caption above it."""
from __future__ import annotations

import io
import textwrap

from matplotlib import rc_context
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure
from matplotlib.image import imread

from pkmctl.report.figures import ReportFigure
from pkmctl.report.numbers import cell_text
from pkmctl.report.tables import Table

PAGE_IN = (11.69, 8.27)       # A4 landscape [in]
MARGIN_IN = 0.5
MAX_FONT_PT, MIN_FONT_PT = 8.0, 4.5
CHAR_WIDTH = 0.6              # Courier's advance per point of font size
LINE_HEIGHT = 1.3             # line pitch per point of font size
WRAP_CELL = 28                # a table cell is wrapped at this many characters
LONG_TEXT = 100               # a table with a longer cell is laid out as blocks
METADATA = {"CreationDate": None, "Creator": "pkmctl report"}
# the text pages in the PDF's own fonts (Courier, Helvetica): nothing to embed, and ten times faster
# than laying out every glyph of an embedded font
CORE_FONTS = {"pdf.use14corefonts": True}


def _usable_pt() -> tuple[float, float]:
    return 72 * (PAGE_IN[0] - 2 * MARGIN_IN), 72 * (PAGE_IN[1] - 2 * MARGIN_IN)


def _text_pages(pdf: PdfPages, heading: str, lines: list[str], font_pt: float) -> None:
    """`lines` of monospaced text under `heading`, as many pages as they need."""
    _, height = _usable_pt()
    per_page = max(1, int((height - 3 * MAX_FONT_PT) // (LINE_HEIGHT * font_pt)))
    for start in range(0, max(len(lines), 1), per_page):
        fig = Figure(figsize=PAGE_IN)
        top = 1 - MARGIN_IN / PAGE_IN[1]
        left = MARGIN_IN / PAGE_IN[0]
        title = heading if start == 0 else f"{heading} (continued)"
        fig.text(left, top, title, fontsize=MAX_FONT_PT + 3, fontweight="bold", va="top", family="Helvetica")
        first, pitch = top - 2.6 * MAX_FONT_PT / 72 / PAGE_IN[1], LINE_HEIGHT * font_pt / 72 / PAGE_IN[1]
        for k, line in enumerate(lines[start:start + per_page]):  # one text per line: an even pitch
            fig.text(left, first - (k + 1) * pitch, line, fontsize=font_pt, va="baseline", family="Courier")
        with rc_context(CORE_FONTS):
            pdf.savefig(fig)


def _wrap(text: str, width: int) -> list[str]:
    return textwrap.wrap(text, width, break_long_words=True, break_on_hyphens=False) or [""]


def _blocks(t: Table) -> tuple[list[str], float]:
    width_pt, _ = _usable_pt()
    font = MAX_FONT_PT
    chars = int(width_pt / (CHAR_WIDTH * font))
    label = max(len(c) for c in t.columns) + 2
    lines = _wrap(t.caption, chars) + [""] if t.caption else []
    for row in t.rows:
        for column, value in zip(t.columns, row):
            wrapped = _wrap(cell_text(value), chars - label)
            lines += [f"{column + ':':<{label}}{wrapped[0]}"] + [" " * label + w for w in wrapped[1:]]
        lines.append("")
    return lines, font


def _grid_lines(columns: list[str], rows: list[list[str]]) -> list[str]:
    cells = [[_wrap(c, WRAP_CELL) for c in columns]] + [[_wrap(c, WRAP_CELL) for c in row] for row in rows]
    widths = [max(len(line) for row in cells for line in row[k]) for k in range(len(columns))]
    lines = []
    for n, row in enumerate(cells):
        for k in range(max(len(c) for c in row)):
            lines.append("  ".join(f"{(c[k] if k < len(c) else ''):>{w}}" for c, w in zip(row, widths)).rstrip())
        if n == 0:
            lines.append("  ".join("-" * w for w in widths))
    return lines


def _columns(t: Table) -> tuple[list[str], float]:
    """The table in columns, split into column groups (the first column repeated) that fit."""
    width_pt, _ = _usable_pt()
    rows = [[cell_text(v) for v in row] for row in t.rows]
    fit = int(width_pt / (CHAR_WIDTH * MIN_FONT_PT))
    groups, current = [], [0]
    for k in range(1, len(t.columns)):
        trial = current + [k]
        if len(_grid_lines([t.columns[j] for j in trial], [[r[j] for j in trial] for r in rows])[0]) > fit \
                and len(current) > 1:
            groups.append(current)
            current = [0, k]
        else:
            current = trial
    groups.append(current)
    grids = [_grid_lines([t.columns[j] for j in group], [[r[j] for j in group] for r in rows]) for group in groups]
    widest = max(len(line) for grid in grids for line in grid)
    font = min(MAX_FONT_PT, max(MIN_FONT_PT, width_pt / (CHAR_WIDTH * widest)))
    lines = _wrap(t.caption, int(width_pt / (CHAR_WIDTH * font))) + [""] if t.caption else []
    for grid in grids:
        lines += grid + [""]
    return lines, font


def _table_page(pdf: PdfPages, section: str, t: Table) -> None:
    long = any(len(cell_text(v)) > LONG_TEXT for row in t.rows for v in row)
    lines, font = _blocks(t) if long else _columns(t)
    _text_pages(pdf, f"{section}: {t.title}", lines, font)


def _figure_page(pdf: PdfPages, section: str, f: ReportFigure, png: bytes, dpi: float) -> None:
    """The figure as the page shows it (its PNG at `dpi`, pixel for pixel), its caption above."""
    image = imread(io.BytesIO(png), format="png")[..., :3]  # opaque: no alpha channel to embed
    height_px, width_px = image.shape[:2]
    chars = int(width_px / dpi * 72 / (CHAR_WIDTH * MAX_FONT_PT)) - 4
    caption = _wrap(f"{section}. {f.title}. {f.caption}", chars)
    caption_in = (len(caption) + 1.5) * LINE_HEIGHT * MAX_FONT_PT / 72
    fig = Figure(figsize=(width_px / dpi, height_px / dpi + caption_in), dpi=dpi)
    for k, line in enumerate(caption):
        fig.text(0.01, 1 - (0.5 + LINE_HEIGHT * (k + 1)) * MAX_FONT_PT / 72 / fig.get_figheight(), line,
                 fontsize=MAX_FONT_PT, va="baseline", family="Helvetica")
    ax = fig.add_axes((0.0, 0.0, 1.0, height_px / dpi / fig.get_figheight()))
    ax.imshow(image, interpolation="none", aspect="auto")  # "none": embedded as it is, not resampled
    ax.set_axis_off()
    with rc_context(CORE_FONTS):
        pdf.savefig(fig, dpi=dpi)


def render(title: str, sections, figures: list[tuple[ReportFigure, bytes]], tables: list[Table],
           provenance: list[str], dpi: float) -> bytes:
    """The report PDF: `sections` as html.SECTIONS (key, title, figure names, table names), each
    figure with its PNG rendered at `dpi`, then the configs of the inputs (`provenance`: one text
    per source)."""
    by_figure = {f.name: (f, png) for f, png in figures}
    by_table = {t.name: t for t in tables}
    buffer = io.BytesIO()
    with PdfPages(buffer, metadata=METADATA) as pdf:
        contents = [f"{k + 1}. {name}" for k, (_, name, _, _) in enumerate(sections)]
        _text_pages(pdf, title, ["Contents", ""] + contents, MAX_FONT_PT + 2)
        for k, (_, name, figure_names, table_names) in enumerate(sections):
            heading = f"{k + 1}. {name}"
            for n in table_names:
                if n in by_table:
                    _table_page(pdf, heading, by_table[n])
            for n in figure_names:
                if n in by_figure:
                    _figure_page(pdf, heading, *by_figure[n], dpi)
        width_pt, _ = _usable_pt()
        chars = int(width_pt / (CHAR_WIDTH * MIN_FONT_PT))
        lines = [w for text in provenance for line in text.splitlines() for w in _wrap(line, chars)]
        _text_pages(pdf, "Configs of the input artefacts", lines, MIN_FONT_PT)
    return buffer.getvalue()
