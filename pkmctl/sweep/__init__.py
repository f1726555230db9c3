"""Sweeps: a chain of stages run for many points on Dask (`run_sweep`), the per-point artefacts
named by the hash of their config and inputs, and the table of the figures the sweep names."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pkmctl.sweep.execute import Outcome, Progress, execute
from pkmctl.sweep.plan import SweepPlan, plan_sweep
from pkmctl.errors import PkmError
from pkmctl.sweep.table import SweepTable, point_figures, sweep_table

__all__ = ["Outcome", "Progress", "SweepPlan", "SweepResult", "SweepTable", "plan_sweep", "run_sweep"]


@dataclass(frozen=True)
class SweepResult:
    """A sweep that ran (whole, or until a signal): its plan, every point's outcome in point order,
    the table, and the signal number that stopped it (None if it ran to the end)."""

    plan: SweepPlan
    outcomes: list[Outcome]
    table: SweepTable
    interrupted: int | None

    @property
    def failed(self) -> list[Outcome]:
        return [o for o in self.outcomes if o.status == "failed"]


def run_sweep(path: Path | SweepPlan, client=None, *, scheduler: str | None = None, workers: int | None = None,
              progress: Callable[[Progress], None] | None = None) -> SweepResult:
    """Validate the sweep config `path` (or take its plan), run the points not done yet on Dask
    (`client`, else the scheduler at `scheduler`, the config's or DASK_SCHEDULER_ADDRESS, else a
    local cluster of `workers` processes), and build the table from the artefacts."""
    plan = path if isinstance(path, SweepPlan) else plan_sweep(path)
    read: dict[int, list] = {}

    def finished(outcome: Outcome) -> None:  # read its figures while the other points run
        if outcome.status == "done":
            try:
                read[outcome.index] = point_figures(plan, plan.points[outcome.index])
            except PkmError:
                pass  # read again, and reported, when the table is built

    outcomes, interrupted = execute(plan, client, scheduler=scheduler, workers=workers, progress=progress,
                                    finished=finished)
    return SweepResult(plan, outcomes, sweep_table(plan, outcomes, read), interrupted)
