"""Layout of the report's data artefact `figure_data.h5` (kind "report", written by `pkmctl
report`): per figure a group `<figure>/` holding every series it plots, each dataset with its
units and, as its long name, the artefact and dataset it came from."""
from __future__ import annotations

from collections.abc import Sequence

from pkmctl.artefacts import ArtefactWriter
from pkmctl.layouts.fields import write_machine_identity
from pkmctl.machine.machine import Machine


def write_figure_data(out: ArtefactWriter, figures: Sequence, machine: Machine) -> None:
    """The series of every `ReportFigure` (its `data`: name -> series with values, units, source)."""
    for figure in figures:
        for name, series in figure.data.items():
            out.dataset(f"{figure.name}/{name}", series.values, series.units, series.source)
    write_machine_identity(out, machine)
