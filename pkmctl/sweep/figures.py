"""The figures a sweep's table names, read from one point's artefacts: (column, unit, value), each
column named with its unit (`e_last_m`, `z_m_plat_1`)."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from pkmctl.config import SweepFigure
from pkmctl.machine.machine import Machine
from pkmctl.layouts.learning import read_learning_summary
from pkmctl.layouts.parameters import read_parameter_table

LEARNING_UNITS = {"e_rms_first": "m", "e_rms_last": "m", "noise_floor": "m", "e_rms_last_over_floor": "1",
                  "gate_factor": "1"}


def figure_values(figure: SweepFigure, artefact: Path, machine: Machine,
                  cache: dict | None = None) -> list[tuple[str, str, float]]:
    """The columns of `figure` for one point, from the artefact of its stage. With `cache` (a dict
    kept over the figures of one point), each artefact is read once for all the figures read from
    it (a learning summary takes about 0.05 s to read: its recorded config is parsed)."""
    def read(reader):
        if cache is None:
            return reader(artefact, machine)
        key = (Path(artefact), reader)
        if key not in cache:
            cache[key] = reader(artefact, machine)
        return cache[key]

    if figure.quantity in LEARNING_UNITS:
        run = read(_learning_summary)
        value = {"e_rms_first": lambda: run.e_rms_true[0].max(), "e_rms_last": lambda: run.e_rms_true[-1].max(),
                 "noise_floor": lambda: run.noise_floor.max(),
                 "e_rms_last_over_floor": lambda: (run.e_rms_true[-1] / run.noise_floor).max(),
                 "gate_factor": lambda: run.factor}[figure.quantity]()
        unit = LEARNING_UNITS[figure.quantity]
        return [(f"{figure.name}_{unit}", unit, float(value))]
    table = read(read_parameter_table)
    if figure.quantity == "condition_number":
        return [(f"{figure.name}_1", "1", float(table.condition_number))]
    values = {"estimate": table.estimate, "std": table.std,
              "normalised_error": (table.estimate - table.nominal) / table.std}[figure.quantity]
    units = ["1"] * len(table.names) if figure.quantity == "normalised_error" else table.units
    return [(f"{figure.name}_{name}_{_unit(unit)}", unit, float(v)) for name, unit, v in zip(table.names, units, values)]


def _learning_summary(artefact: Path, machine: Machine):
    return read_learning_summary(artefact, machine, with_signals=False)


def _unit(unit: str) -> str:
    """A unit as a column-name suffix: `kg m^2` -> `kg_m2`, `N s/m` -> `N_s_per_m`."""
    text = unit.replace("/", " per ").replace("^", "")
    return re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_") or "1"


def normalised_error_summary(z: np.ndarray, names: list[str]) -> list[dict]:
    """Per parameter and overall: points, fraction within 3 sigma, RMS of the normalised errors,
    from z (P, B) of the finished points."""
    rows = [{"parameter": name, "points": len(column), "within_3_sigma_fraction_1": float(np.mean(np.abs(column) <= 3)),
             "normalised_error_rms_1": float(np.sqrt(np.mean(column ** 2)))} for name, column in zip(names, z.T)]
    rows.append({"parameter": "overall", "points": int(z.shape[0]),
                 "within_3_sigma_fraction_1": float(np.mean(np.abs(z) <= 3)),
                 "normalised_error_rms_1": float(np.sqrt(np.mean(z ** 2)))})
    return rows
