"""`pkmctl design-trajectory`: sample a task or Fourier trajectory, or optimise an excitation
(`pkmctl.design_trajectory`), and write it.

With `kind: excitation` it also writes, beside the artefact, `<stem>_design.csv` (the condition
number per optimiser iteration) and `<stem>_design_summary.csv` (final and random-design condition
numbers, and the margin to every constraint on the final trajectory).
"""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from pkmctl.artefacts import Provenance, atomic_h5, atomic_write_csv, output_group
from pkmctl.commands.common import load_stage, output_path
from pkmctl.config import DesignTrajectoryConfig
from pkmctl.errors import PkmConfigError
from pkmctl.layouts.trajectory import design_history_table, design_summary_table, write_design, write_trajectory
from pkmctl.trajectory.design import TrajectoryDesign, design_trajectory


def run(config_path: Path, output: Path | None, command_line: list[str],
        progress: Callable[[str], None] | None = None, *, overrides: dict | None = None
        ) -> tuple[Path, TrajectoryDesign]:
    """Returns the artefact written and the design."""
    config, machine, machine_path = load_stage(config_path, DesignTrajectoryConfig, overrides)
    target = output_path(config_path, output, config.output)
    if abs(config.trajectory.sample_time - machine.controller.sample_time) > 1e-12:
        raise PkmConfigError(
            f"{config_path}: trajectory.sample_time: must equal the machine's controller.sample_time "
            f"{machine.controller.sample_time} s (got {config.trajectory.sample_time})")
    design = design_trajectory(machine, config.trajectory, force_margin=config.force_margin, progress=progress)
    provenance = Provenance.from_config(config, inputs=[machine_path])
    stem = target.with_suffix("")
    with output_group():
        if design.optimisation is not None:
            atomic_write_csv(stem.with_name(stem.name + "_design.csv"), design_history_table(design))
            atomic_write_csv(stem.with_name(stem.name + "_design_summary.csv"), design_summary_table(design))
        with atomic_h5(target, "trajectory", command_line, provenance) as out:
            write_trajectory(out, design.trajectory, machine)
            if design.optimisation is not None:
                write_design(out, design)
    return target, design
