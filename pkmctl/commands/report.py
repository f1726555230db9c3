"""`pkmctl report`: read a campaign's artefacts and write, into one folder and all together or not
at all, `report.html` (self-contained), `report.pdf` (the same content as one document),
`figures/<name>.png` and `.pdf`, `tables/<name>.csv`, and
`figure_data.h5` (kind "report": every series each figure plots, with units and source)."""
from __future__ import annotations

import io
import os
import pickle
import signal
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import matplotlib.style
import pandas as pd

from pkmctl.artefacts import Provenance, atomic_h5, atomic_write_bytes, atomic_write_csv, output_group
from pkmctl.commands.common import check_inputs, load_stage, output_path
from pkmctl.config import HydraulicReportConfig, MachinePreset, ReportConfig
from pkmctl.configio import load_config, resolve_path, top_level_value
from pkmctl.errors import PkmError, PkmUserError
from pkmctl.report import html
from pkmctl.report import pdf as document_pdf
from pkmctl.report import hydraulic_figures, hydraulic_tables
from pkmctl.report.figures import ReportFigure, all_figures
from pkmctl.report.hydraulic_sources import load_hydraulic_campaign
from pkmctl.report.sources import load_campaign
from pkmctl.report.tables import Table, all_tables
from pkmctl.layouts.report import write_figure_data

PNG_DPI = 110
# no creation date in the PDF (the same artefacts give the same files); matplotlib's PNG has none
PDF_METADATA = {"CreationDate": None}


@dataclass(frozen=True)
class Report:
    """What makes one kind of report: its config model, the loader of its artefacts, its tables,
    figures and sections (each a function of the loaded campaign)."""

    config: type
    load: Callable
    tables: Callable
    figures: Callable
    sections: Callable


PALIDA = Report(ReportConfig, load_campaign, all_tables, all_figures, html.sections)
HYDRAULIC = Report(HydraulicReportConfig, load_hydraulic_campaign, hydraulic_tables.all_tables,
                   hydraulic_figures.all_figures, lambda _: hydraulic_tables.SECTIONS)


def _kind(config_path: Path) -> Report:
    """The report of the machine the config names: a hydraulic machine's (the HSP campaign's) or
    PaLiDA's. A config whose machine cannot be read is left to PaLiDA's, whose loading says what is wrong."""
    try:
        machine = top_level_value(config_path, "machine")
        preset = load_config(resolve_path(config_path, machine), MachinePreset) if isinstance(machine, str) else None
    except (PkmError, OSError):
        preset = None
    return HYDRAULIC if preset is not None and preset.actuator.kind == "hydraulic" else PALIDA


def run(config_path: Path, output: Path | None, command_line: list[str], *, strict: bool = False,
        warn: Callable[[str], None] | None = None) -> tuple[Path, list[ReportFigure], list[Table]]:
    kind = _kind(config_path)
    config, machine, machine_path = load_stage(config_path, kind.config)
    folder = output_path(config_path, output, config.output)
    if folder.exists() and not folder.is_dir():
        raise PkmUserError(f"cannot write the report into {folder}: it is a file, not a folder")
    if not folder.parent.is_dir():
        raise PkmUserError(f"cannot write the report into {folder}: folder {folder.parent} does not exist")
    campaign = kind.load(config_path, config, machine)
    check_inputs([s.path for s in campaign.sources], strict, warn)
    tables = kind.tables(campaign)
    layout = kind.sections(campaign)
    with matplotlib.style.context("default"):  # a user's matplotlibrc does not change the report
        figures = kind.figures(campaign)
        rendered = _render_all(figures)
        document = document_pdf.render(config.title, layout, [(f, png) for f, png, _ in rendered], tables,
                                       [f"{s.path}\n{s.config_yaml}" for s in campaign.sources], PNG_DPI)
    provenance = Provenance.from_config(config, inputs=[machine_path] + [s.path for s in campaign.sources],
                                        digests={s.path: s.sha256 for s in campaign.sources})
    created = [d for d in (folder, folder / "figures", folder / "tables") if not d.exists()]
    for d in created:
        d.mkdir()
    try:
        with output_group():
            for f, png, pdf in rendered:
                atomic_write_bytes(folder / "figures" / f"{f.name}.png", png)
                atomic_write_bytes(folder / "figures" / f"{f.name}.pdf", pdf)
            for t in tables:
                atomic_write_csv(folder / "tables" / f"{t.name}.csv", pd.DataFrame(t.rows, columns=t.columns, dtype=object))
            with atomic_h5(folder / "figure_data.h5", "report", command_line, provenance) as out:
                write_figure_data(out, figures, machine)
            page = html.render(campaign, [(f, png) for f, png, _ in rendered], tables, layout)
            atomic_write_bytes(folder / "report.pdf", document)
            atomic_write_bytes(folder / "report.html", page.encode("utf-8"))
    except BaseException:
        for d in reversed(created):
            if d.is_dir() and not any(d.iterdir()):
                d.rmdir()
        raise
    _remove_stale(folder, {f"{f.name}.{suffix}" for f in figures for suffix in ("png", "pdf")},
                  {f"{t.name}.csv" for t in tables})
    return folder / "report.html", figures, tables


def _remove_stale(folder: Path, figure_files: set[str], table_files: set[str]) -> None:
    """Remove the figures and tables of an earlier report in `folder` that this one no longer has."""
    for sub, pattern, keep in (("figures", "*.png", figure_files), ("figures", "*.pdf", figure_files),
                               ("tables", "*.csv", table_files)):
        for path in (folder / sub).glob(pattern):
            if path.name not in keep:
                path.unlink(missing_ok=True)


def _render_all(figures: list[ReportFigure]) -> list[tuple[ReportFigure, bytes, bytes]]:
    """Each figure as (figure, PNG bytes, PDF bytes), in order. Every other figure is rendered by a
    forked copy of this process on another core when there is one (the same bytes: the child holds
    the same figures), which halves the report's longest step; if the child fails, this process
    renders its figures itself."""
    def both(f: ReportFigure) -> tuple[bytes, bytes]:
        png = _render(f, "png")
        f.figure.set_layout_engine("none")  # the vector copy keeps the layout the PNG was drawn with
        return png, _render(f, "pdf")

    theirs = figures[1::2]
    if not theirs or len(os.sched_getaffinity(0)) < 2:
        return [(f, *both(f)) for f in figures]
    read, write = os.pipe()
    child = os.fork()
    if child == 0:
        os.close(read)
        for sig in (signal.SIGINT, signal.SIGTERM):  # the parent reports an interruption; the child just ends
            signal.signal(sig, signal.SIG_DFL)
        try:
            with os.fdopen(write, "wb") as pipe:
                pipe.write(pickle.dumps([both(f) for f in theirs]))
        finally:
            os._exit(0)
    os.close(write)
    try:
        mine = [both(f) for f in figures[0::2]]
        with os.fdopen(read, "rb") as pipe:
            sent = pipe.read()
    except BaseException:
        os.kill(child, signal.SIGKILL)
        os.waitpid(child, 0)
        raise
    os.waitpid(child, 0)
    try:
        rendered = pickle.loads(sent)
    except (pickle.UnpicklingError, EOFError):  # the child ended without sending them all
        rendered = [both(f) for f in theirs]
    ordered = [mine[k // 2] if k % 2 == 0 else rendered[k // 2] for k in range(len(figures))]
    return [(f, png, pdf) for f, (png, pdf) in zip(figures, ordered)]


def _render(f: ReportFigure, fmt: str) -> bytes:
    buffer = io.BytesIO()
    f.figure.savefig(buffer, format=fmt, dpi=PNG_DPI, metadata=PDF_METADATA if fmt == "pdf" else None)
    return buffer.getvalue()
