"""The trajectory-design stage: a task or Fourier trajectory sampled, or an excitation optimised,
then made feasible at the controller's sample rate and checked against every limit of the machine.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from pkmctl.config import DesignTrajectoryConfig, ExcitationSpec
from pkmctl.errors import PkmUserError
from pkmctl.identification.base import base_parameters
from pkmctl.identification.excitation import (MARGIN_NAMES, DesignProblem, DesignResult, condition_number,
                                               motion_margins, optimise)
from pkmctl.identification.regressor import ModelStructure
from pkmctl.trajectory.motion import check_motion, strut_motion
from pkmctl.layouts.trajectory import FourierExcitation, TrajectoryRecord
from pkmctl.trajectory.fourier import periodic_window
from pkmctl.trajectory.spec import FourierSpec, RoadSpec, TrajectorySpec
from pkmctl.trajectory.vibration import road_series
from pkmctl.trajectory.tasks import generate
from pkmctl.machine.machine import Machine

#: Shrink steps of 1 % an optimised excitation may take to become feasible at the sample rate.
MAX_SHRINK_STEPS = 30
FORCE_MARGIN = DesignTrajectoryConfig.model_fields["force_margin"].default


@dataclass(frozen=True)
class TrajectoryDesign:
    """A designed trajectory: the record (every sample, strut image and nominal forces, SI units),
    the specification it samples (for an excitation, the optimised Fourier series), and for an
    excitation the optimisation (condition-number history, random designs) and the margin (1) to
    each constraint on the final trajectory, named by `MARGIN_NAMES`."""

    trajectory: TrajectoryRecord
    spec: TrajectorySpec
    optimisation: DesignResult | None = None
    margins: np.ndarray | None = None

    @property
    def binding_constraint(self) -> str | None:
        """The constraint with the smallest margin (an excitation only)."""
        return None if self.margins is None else MARGIN_NAMES[int(np.argmin(self.margins))]


def design_trajectory(machine: Machine, spec: TrajectorySpec | ExcitationSpec, *,
                      force_margin: float = FORCE_MARGIN,
                      progress: Callable[[str], None] | None = None) -> TrajectoryDesign:
    """Sample `spec` (or optimise it, for an `ExcitationSpec`) on `machine` and check
    the motion: stroke, joint angles, box, speed, and nominal forces within `force_margin` of the
    force limit. Raises PkmUserError naming the first limit crossed.

    >>> import pkmctl
    >>> machine = pkmctl.build_machine(pkmctl.load_preset("palida"))
    >>> spec = pkmctl.CircleSpec(centre=[0, 0, 0.65], radius=0.05, path_speed=0.1, ramp_time=0.2)
    >>> design = pkmctl.design_trajectory(machine, spec)
    >>> design.trajectory.lengths.shape[1]
    6
    """
    if abs(spec.sample_time - machine.controller.sample_time) > 1e-12:
        raise ValueError(f"spec.sample_time {spec.sample_time} s must equal the machine's controller.sample_time "
                         f"{machine.controller.sample_time} s")
    optimisation = margins = None
    if isinstance(spec, ExcitationSpec):
        problem = excitation_problem(machine, spec)
        optimisation = optimise(problem, progress)
        fourier, record = feasible_at_sample_rate(machine, spec, optimisation.spec, force_margin)
        optimisation = replace(optimisation, spec=fourier, condition_number=condition_number(problem, fourier))
        margins = final_margins(machine, spec, record)
        sampled = fourier
    else:
        record = strut_motion(machine, generate(spec))
        sampled = spec
    series = road_series(sampled) if isinstance(sampled, RoadSpec) else sampled
    if isinstance(series, FourierSpec):
        record = replace(record, excitation=FourierExcitation(series.fundamental_hz, series.n_harmonics,
                                                              periodic_window(series)))
    check_motion(machine, record, force_margin)
    return TrajectoryDesign(record, sampled, optimisation, margins)


def feasible_at_sample_rate(machine: Machine, excitation: ExcitationSpec, spec: FourierSpec,
                            force_margin: float) -> tuple[FourierSpec, TrajectoryRecord]:
    """The design, its coefficients shrunk by 1 % steps where the final trajectory (fades included,
    every sample) crosses a limit that the optimiser's coarser grid did not see."""
    for _ in range(MAX_SHRINK_STEPS):
        record = strut_motion(machine, generate(spec))
        if final_margins(machine, excitation, record).min() >= 0:
            try:
                check_motion(machine, record, force_margin)
                return spec, record
            except PkmUserError:
                pass
        spec = FourierSpec.model_validate({**spec.model_dump(), "a": (np.asarray(spec.a) * 0.99).tolist(),
                                           "b": (np.asarray(spec.b) * 0.99).tolist()})
    check_motion(machine, record, force_margin)  # raises with the violated limit
    raise PkmUserError("the optimised excitation leaves the box or tilt limit at the sample rate")


def excitation_problem(machine: Machine, spec: ExcitationSpec) -> DesignProblem:
    model = machine.model
    return DesignProblem(machine, model, base_parameters(model, machine.limits, ModelStructure()), spec)


def final_margins(machine: Machine, spec: ExcitationSpec, record: TrajectoryRecord) -> np.ndarray:
    """Margins of the final trajectory, fades included, at the controller's sample rate."""
    return motion_margins(machine, machine.model, spec, record.pose, record.pose_dot, record.pose_ddot)
