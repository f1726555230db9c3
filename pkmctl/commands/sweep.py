"""`pkmctl sweep`: validate every point of a sweep config, run the points not done yet on Dask
(`pkmctl.sweep.run_sweep`), and write the table of their figures: `table.csv` and `table.h5`
(kind "sweep") in the sweep's output folder, `<figure>_summary.csv` for each normalised-error
figure, and `run_log.csv` (the points this run ran: status, worker address, wall and CPU time s).
Interrupted, it writes the table of the points finished so far."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pandas as pd

from pkmctl.artefacts import Provenance, atomic_h5, atomic_write_csv, output_group
from pkmctl.commands.common import output_path
from pkmctl.errors import PkmInterrupted, PkmUserError
from pkmctl.layouts.sweep import write_sweep_table
from pkmctl.signals import clear_interruption
from pkmctl.sweep import Progress, SweepResult, plan_sweep, run_sweep


def run(config_path: Path, output: Path | None, command_line: list[str], *, scheduler: str | None = None,
        workers: int | None = None, progress: Callable[[Progress], None] | None = None) -> SweepResult:
    """Run the sweep and write its table; raise PkmInterrupted (naming what was kept) after a signal."""
    plan = plan_sweep(config_path, output)
    folder = output_path(config_path, output, plan.config.output)
    if folder.exists() and not folder.is_dir():
        raise PkmUserError(f"cannot write the sweep into {folder}: it is a file, not a folder")
    if not folder.parent.is_dir():
        raise PkmUserError(f"cannot write the sweep into {folder}: folder {folder.parent} does not exist")
    folder.mkdir(exist_ok=True)
    result = run_sweep(plan, scheduler=scheduler, workers=workers, progress=progress)
    if result.interrupted is not None:
        clear_interruption()  # the sweep stopped on it; what finished is written
    table = result.table
    provenance = Provenance.from_config(plan.config, inputs=[plan.path, *dict.fromkeys(
        run.config for point in plan.points for run in point.stages)])
    with output_group():
        atomic_write_csv(folder / "table.csv", table.frame)
        atomic_write_csv(folder / "run_log.csv", pd.DataFrame(
            [(o.index, o.status, o.worker, o.seconds, o.cpu_seconds) for o in result.outcomes if o.worker],
            columns=["point", "status", "worker", "wall_time_s", "cpu_time_s"]))
        for name, summary in table.summaries.items():
            atomic_write_csv(folder / f"{name}_summary.csv", summary)
        with atomic_h5(folder / "table.h5", "sweep", command_line, provenance) as out:
            write_sweep_table(out, table, plan.keys)
    if result.interrupted is not None:
        done = sum(o.status == "done" for o in result.outcomes)
        raise PkmInterrupted(result.interrupted, f"{done} of {len(result.outcomes)} points finished and kept; "
                                                 f"wrote {folder / 'table.csv'} for them")
    return result

