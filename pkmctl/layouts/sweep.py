"""Layout of a sweep's table artefact `table.h5` (kind "sweep", written by `pkmctl sweep`), the
same table as `table.csv`: P points.

`point` (P,) 1; `status`, `message` (P,) text; `keys/<key>` (P,) text, each point's value of a
sweep key as written (mappings as JSON); `done` (P,) 1, 1 where the point finished;
`figures/<column>` (P,) in the column's unit, 0 where `done` is 0; `summaries/<figure>/`:
`parameter` (R,) text, `points` (R,) 1, `within_3_sigma_fraction` (R,) 1, `normalised_error_rms`
(R,) 1 for a normalised-error figure (rows: each parameter, then `overall`).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import h5py
import numpy as np

from pkmctl.artefacts import ArtefactWriter, open_artefact, read_dataset
from pkmctl.errors import PkmUserError

if TYPE_CHECKING:
    from pkmctl.sweep.table import SweepTable

SUMMARY_COLUMNS = ("parameter", "points", "within_3_sigma_fraction", "normalised_error_rms")


@dataclass(frozen=True)
class SweepTableData:
    """A sweep's table as `table.h5` holds it: per point (P) its index, status, failure message, the
    text of each varied key's value (`keys`, by key name), `done`; `figures`: column ->
    (values (P,), unit), 0 where the point did not finish; `summaries`: normalised-error figure ->
    column of SUMMARY_COLUMNS -> (R,) rows (each parameter, then `overall`)."""

    path: Path
    point: np.ndarray
    status: np.ndarray
    message: np.ndarray
    done: np.ndarray
    keys: dict[str, np.ndarray]
    figures: dict[str, tuple[np.ndarray, str]]
    summaries: dict[str, dict[str, np.ndarray]]


def read_sweep_table(path: Path) -> SweepTableData:
    """The table artefact `path` (kind "sweep"); PkmUserError naming what is wrong with it."""
    path = Path(path)
    with open_artefact(path, "sweep") as f:
        point = read_dataset(f, "point", "1")
        status, message = read_dataset(f, "status", ""), read_dataset(f, "message", "")
        done = read_dataset(f, "done", "1").astype(bool)
        keys = {name: read_dataset(f, f"keys/{name}", "") for name in _names(f, "keys")}
        figures = {}
        for name in _names(f, "figures"):
            dataset = f[f"figures/{name}"]
            figures[name] = (read_dataset(f, f"figures/{name}").astype(float), str(dataset.attrs.get("units", "")))
        summaries = {name: {column: read_dataset(f, f"summaries/{name}/{column}") for column in SUMMARY_COLUMNS}
                     for name in _names(f, "summaries")}
    count = len(point)
    for name, values in [("status", status), ("message", message), ("done", done)] + \
            [(f"keys/{k}", v) for k, v in keys.items()] + [(f"figures/{k}", v) for k, (v, _) in figures.items()]:
        if np.shape(values) != (count,):
            raise PkmUserError(f"{path}: dataset {name!r} has shape {np.shape(values)}; expected ({count},), one per point")
    return SweepTableData(path, point, status, message, done, keys, figures, summaries)


def _names(f: h5py.File, group: str) -> list[str]:
    """The members of `group` (by name; none if it is absent)."""
    return list(f[group]) if isinstance(f.get(group), h5py.Group) else []


def write_sweep_table(out: ArtefactWriter, table: SweepTable, keys: tuple[str, ...]) -> None:
    """The table's columns as datasets (keys as text, figures as numbers with their units)."""
    frame = table.frame
    done = (frame.status == "done").to_numpy()
    out.dataset("point", frame.point.to_numpy(dtype=np.int64), "1", "index of the point in the sweep's order")
    out.dataset("status", frame.status.astype(str).to_numpy(), "", "done, failed or not run")
    out.dataset("message", frame.message.astype(str).to_numpy(), "", "why the point failed")
    out.dataset("done", done.astype(np.uint8), "1", "1 where the point finished")
    for key in keys:
        out.dataset(f"keys/{key}", frame[key].map(str).to_numpy(), "", f"value of {key} in each point")
    for column, unit in table.units.items():
        values = np.where(done, frame[column].where(done, 0.0).to_numpy(dtype=float), 0.0)
        out.dataset(f"figures/{column}", values, unit, "0 where the point did not finish")
    for name, summary in table.summaries.items():
        out.dataset(f"summaries/{name}/parameter", summary.parameter.to_numpy(dtype=str), "", "base parameter")
        out.dataset(f"summaries/{name}/points", summary.points.to_numpy(dtype=np.int64), "1", "finished points")
        out.dataset(f"summaries/{name}/within_3_sigma_fraction", summary.within_3_sigma_fraction_1.to_numpy(float),
                    "1", "fraction of points whose truth lies within 3 sigma of the estimate")
        out.dataset(f"summaries/{name}/normalised_error_rms", summary.normalised_error_rms_1.to_numpy(float), "1",
                    "RMS of (estimate - nominal) / sigma")
