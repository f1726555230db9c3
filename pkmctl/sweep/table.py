"""The sweep's table, built from the per-point artefacts in point order (so it is the same whether
one worker or many ran the points, and after a resume): per point its index, its values, its
status and failure message, and the figures of the finished points."""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from pkmctl.sweep.execute import Outcome
from pkmctl.sweep.figures import figure_values, normalised_error_summary
from pkmctl.sweep.plan import Point, SweepPlan


@dataclass(frozen=True)
class SweepTable:
    """`frame`: one row per point (columns `point`, the sweep keys, `status`, `message`, the
    figures with their units in the names; a figure cell is None where the point did not
    finish); `units` of the figure columns; `summaries`: per normalised-error figure, its rows
    per parameter and overall (points, fraction within 3 sigma, RMS)."""

    frame: pd.DataFrame
    units: dict[str, str]
    summaries: dict[str, pd.DataFrame]


def point_figures(plan: SweepPlan, point: Point) -> list[tuple[str, str, float]]:
    """The figure columns (column, unit, value) of a finished point, read from its artefacts (each
    artefact once)."""
    runs, read, columns = {run.name: run for run in point.stages}, {}, []
    for figure in plan.config.figures:
        run = runs[figure.stage]
        columns += figure_values(figure, run.artefact, plan.machines[run.machine], read)
    return columns


def sweep_table(plan: SweepPlan, outcomes: list[Outcome],
                figures: dict[int, list[tuple[str, str, float]]] | None = None) -> SweepTable:
    """The table of `plan`'s points given their outcomes (in point order); `figures`: the figure
    columns of points already read (`point_figures`, by point index), the others are read here."""
    rows, units, figures = [], {}, figures or {}
    for point, outcome in zip(plan.points, outcomes):
        row: dict[str, Any] = {"point": point.index}
        row.update({key: _cell(point.values[key]) for key in plan.keys})
        row.update(status=outcome.status, message=outcome.message)
        if outcome.status == "done":
            read = figures[point.index] if point.index in figures else point_figures(plan, point)
            for column, unit, value in read:
                row[column] = value
                units[column] = unit
        rows.append(row)
    columns = ["point", *plan.keys, "status", "message", *units]
    frame = pd.DataFrame([[row.get(c) for c in columns] for row in rows], columns=columns, dtype=object)
    summaries = {}
    done = frame[frame.status == "done"]
    for figure in plan.config.figures:
        if figure.quantity == "normalised_error" and len(done):
            names = [c for c in units if c.startswith(f"{figure.name}_")]
            z = done[names].to_numpy(dtype=float)
            summaries[figure.name] = pd.DataFrame(normalised_error_summary(
                z, [c.removeprefix(f"{figure.name}_").removesuffix("_1") for c in names]))
    return SweepTable(frame, units, summaries)


def _cell(value: Any) -> Any:
    """A point's value as a table cell: numbers and text as they are, mappings and lists as JSON."""
    if isinstance(value, (dict, list)):
        return json.dumps(value, sort_keys=True)
    return value.item() if isinstance(value, np.generic) else value
