"""Layout of a sweep's table artefact `table.h5` (kind "sweep", written by `pkmctl sweep`), the
same table as `table.csv`: P points.

`point` (P,) 1; `status`, `message` (P,) text; `keys/<key>` (P,) text, each point's value of a
sweep key as written (mappings as JSON); `done` (P,) 1, 1 where the point finished;
`figures/<column>` (P,) in the column's unit, 0 where `done` is 0; `summaries/<figure>/`:
`parameter` (R,) text, `points` (R,) 1, `within_3_sigma_fraction` (R,) 1, `normalised_error_rms`
(R,) 1 for a normalised-error figure (rows: each parameter, then `overall`).
"""
from __future__ import annotations

import numpy as np

from pkmctl.artefacts import ArtefactWriter
from pkmctl.sweep.table import SweepTable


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
