"""`pkmctl design-trajectory`: sample a task or Fourier trajectory, or optimise an excitation;
check it against every limit of the machine; write it.

With `kind: excitation` it also writes, beside the artefact, `<stem>_design.csv` (the condition
number per optimiser iteration) and `<stem>_design_summary.csv` (final and random-design condition
numbers, and the margin to every constraint on the final trajectory).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from pkmctl.artefacts import Provenance, atomic_h5, atomic_write_csv, output_group
from pkmctl.commands.common import load_stage, output_path
from pkmctl.config import DesignTrajectoryConfig, ExcitationSpec, MachinePreset
from pkmctl.errors import PkmConfigError, PkmUserError
from pkmctl.identification.base import base_parameters
from pkmctl.identification.excitation import (MARGIN_NAMES, DesignProblem, DesignResult, condition_number,
                                               motion_margins, optimise)
from pkmctl.identification.regressor import ModelStructure
from pkmctl.machine.model import nominal_model
from pkmctl.machine.motion import check_motion, strut_motion
from pkmctl.records import FourierExcitation, TrajectoryRecord, write_trajectory
from pkmctl.trajectory import FourierSpec, generate, periodic_window


MAX_SHRINK_STEPS = 30


def run(config_path: Path, output: Path | None, command_line: list[str],
        progress: Callable[[str], None] | None = None) -> Path:
    config, preset, machine_path = load_stage(config_path, DesignTrajectoryConfig)
    target = output_path(config_path, output, config.output)
    spec = config.trajectory
    if abs(spec.sample_time - preset.controller.sample_time) > 1e-12:
        raise PkmConfigError(
            f"{config_path}: trajectory.sample_time: must equal the machine's controller.sample_time "
            f"{preset.controller.sample_time} s (got {spec.sample_time})")
    design = None
    if isinstance(spec, ExcitationSpec):
        problem = excitation_problem(preset, spec)
        design = optimise(problem, progress)
        spec, record = feasible_at_sample_rate(preset, config.trajectory, design.spec, config.force_margin)
        design = replace(design, spec=spec, condition_number=condition_number(problem, spec))
    else:
        record = strut_motion(preset, generate(spec))
    if isinstance(spec, FourierSpec):
        record = replace(record, excitation=FourierExcitation(spec.fundamental_hz, spec.n_harmonics,
                                                              periodic_window(spec)))
    check_motion(preset, record, config.force_margin)
    provenance = Provenance.from_config(config, inputs=[machine_path])
    with output_group():
        if design is not None:
            write_design_tables(target, design, final_margins(preset, config.trajectory, record))
        write_artefact(target, command_line, provenance, preset, record, spec, design)
    return target


def write_artefact(target: Path, command_line: list[str], provenance: Provenance, preset: MachinePreset,
                   record: TrajectoryRecord, spec, design: DesignResult | None) -> None:
    with atomic_h5(target, "trajectory", command_line, provenance) as out:
        write_trajectory(out, record, preset)
        if design is not None:
            out.dataset("design/a", np.asarray(spec.a), "m, rad", "sine coefficients (6, n)")
            out.dataset("design/b", np.asarray(spec.b), "m, rad", "cosine coefficients (6, n)")
            out.dataset("design/offset", np.asarray(spec.offset), "m, rad", "pose the motion oscillates about")
            out.attrs("/design", condition_number=design.condition_number,
                      random_median_condition_number=float(np.median(design.random_condition_numbers))
                      if design.random_condition_numbers.size else -1.0)


def feasible_at_sample_rate(preset: MachinePreset, excitation: ExcitationSpec, spec: FourierSpec,
                            force_margin: float) -> tuple[FourierSpec, TrajectoryRecord]:
    """The design, its coefficients shrunk by 1 % steps where the final trajectory (fades included,
    every sample) crosses a limit that the optimiser's coarser grid did not see."""
    for _ in range(MAX_SHRINK_STEPS):
        record = strut_motion(preset, generate(spec))
        if final_margins(preset, excitation, record).min() >= 0:
            try:
                check_motion(preset, record, force_margin)
                return spec, record
            except PkmUserError:
                pass
        spec = FourierSpec.model_validate({**spec.model_dump(), "a": (np.asarray(spec.a) * 0.99).tolist(),
                                           "b": (np.asarray(spec.b) * 0.99).tolist()})
    check_motion(preset, record, force_margin)  # raises with the violated limit
    raise PkmUserError("the optimised excitation leaves the box or tilt limit at the sample rate")


def excitation_problem(preset: MachinePreset, spec: ExcitationSpec) -> DesignProblem:
    model = nominal_model(preset)
    return DesignProblem(preset, model, base_parameters(model, preset.limits, ModelStructure()), spec)


def final_margins(preset: MachinePreset, spec: ExcitationSpec, record: TrajectoryRecord) -> np.ndarray:
    """Margins of the final trajectory, fades included, at the controller's sample rate."""
    return motion_margins(preset, nominal_model(preset), spec, record.pose, record.pose_dot, record.pose_ddot)


def write_design_tables(target: Path, design: DesignResult, margins: np.ndarray) -> None:
    stem = target.with_suffix("")
    history = pd.DataFrame(design.history, columns=["run", "iteration", "condition_number"])
    atomic_write_csv(stem.with_name(stem.name + "_design.csv"), history)
    rows = [{"quantity": "condition_number", "value": design.condition_number},
            {"quantity": "random_feasible_median_condition_number",
             "value": float(np.median(design.random_condition_numbers)) if design.random_condition_numbers.size
             else float("nan")},
            {"quantity": "random_feasible_designs", "value": float(design.random_condition_numbers.size)}]
    rows += [{"quantity": f"margin_{name}", "value": float(m)} for name, m in zip(MARGIN_NAMES, margins)]
    binding = MARGIN_NAMES[int(np.argmin(margins))]
    rows.append({"quantity": f"binding_constraint_{binding}", "value": float(margins.min())})
    atomic_write_csv(stem.with_name(stem.name + "_design_summary.csv"), pd.DataFrame(rows))
