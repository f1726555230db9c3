"""The tracking of one trajectory on a hydraulic machine per controller variant (docs/hsp.md, The HSP
campaign): which feedforward the decoupled axis controller runs with, on the truth plant; errors
e = desired - actual (m) per variant, as `FeedforwardEvaluation` (the tracking artefact's).

Variants (`HYDRAULIC_VARIANTS`):
- `none`: position and pressure feedback only;
- `velocity`: the controller's velocity feedforward v_ref / v_0 (the paper's);
- `controller`: the preset's full feedforward (nominal numbers: no-load flow gain, compressibility at
  the mean pressure, the nominal model's rigid bodies and friction): the learning runs' trial 0;
- `actuator`: the identified actuator model inverted (`actuator_feedforward`) for the identified seal
  friction alone as the reference force, no rigid body (the mechanism's dynamics left out);
- `full`: the same inversion for the identified mechanism's rigid bodies and seal friction.
`full` and `actuator` differ only by the identified rigid-body forces: how much of the tracking
error the mechanism's dynamics explain. The runs are made with the safety monitors off (the
variants without feedforward exceed the HSP's 3 mm path-error threshold), so that every variant's
error is measured over the whole motion."""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
import pandas as pd

from pkmctl.control.evaluation import FeedforwardEvaluation, VariantTracking
from pkmctl.control.feedforward import IdentifiedModel, feedforward
from pkmctl.control.hydraulic_feedforward import actuator_feedforward
from pkmctl.control.tracking import motion_phases, path_error, tracking_row
from pkmctl.identification.hydraulic import ActuatorIdentification
from pkmctl.layouts.tracking import HYDRAULIC_VARIANTS
from pkmctl.layouts.trajectory import TrajectoryRecord
from pkmctl.machine.machine import Machine
from pkmctl.plant.simulate import (RunSettings, decoupled_axis_law, effective_machine, simulate_closed_loop,
                                   trajectory_reference)


def _with_feedforward(machine: Machine, mode: str) -> Machine:
    """`machine` with its decoupled controller's own feedforward set to `mode` (none, velocity, full)."""
    controller = replace(machine.controller, decoupled=replace(machine.controller.decoupled, feedforward=mode))
    return replace(machine, controller=controller)


def evaluate_hydraulic_feedforward(machine: Machine, trajectory: TrajectoryRecord, actuators: ActuatorIdentification,
                                   mechanism: IdentifiedModel, *, variants: Sequence[str] = HYDRAULIC_VARIANTS,
                                   seed: int = 0, sign_smoothing: float = 0.0, effects: dict[str, bool] | None = None,
                                   noise_level: float | None = None,
                                   progress: Callable[[str, int], None] | None = None) -> FeedforwardEvaluation:
    """Track `trajectory` on the truth plant of the hydraulic `machine` with each of `variants`
    (module docstring), every run with the same noise `seed`; `actuators` the identified cylinders,
    `mechanism` the identified base parameters (their seal friction and rigid bodies, the Coulomb
    sign smoothed over `sign_smoothing` m/s). The tracking artefact's `feedforward` of a variant is
    its reference force (N, 6) N (zero where the controller has none)."""
    if machine.controller.decoupled is None:
        raise ValueError(f"machine {machine.name!r} has no decoupled axis controller: its tracking variants are "
                         "those of `evaluate_feedforward`")
    unknown = sorted(set(variants) - set(HYDRAULIC_VARIANTS))
    if unknown or not variants:
        raise ValueError(f"variants: {unknown or 'none given'}; allowed: {', '.join(HYDRAULIC_VARIANTS)}")
    plant = replace(effective_machine(machine, effects, noise_level), safety=None)
    moving, constant = motion_phases(trajectory.twist, trajectory.length_rates)
    forces = {}
    if {"actuator", "full"} & set(variants):
        forces["full"] = feedforward(machine, trajectory, mechanism, "rigid_body_friction", sign_smoothing)
        forces["actuator"] = forces["full"] - feedforward(machine, trajectory, mechanism, "rigid_body", sign_smoothing)
    runs, rows = {}, []
    for variant in variants:
        show = None if progress is None else (lambda done, v=variant: progress(v, done))
        if variant in forces:  # the controller's full mode, so that its pressure reference is F_ref / A
            ref = trajectory_reference(machine, trajectory, forces[variant])
            run_machine = _with_feedforward(plant, "full")
            excitation = (actuator_feedforward(machine, actuators, ref)
                          - decoupled_axis_law(_with_feedforward(machine, "full"), ref).command_ff)
            reference_force = forces[variant]
        else:
            mode = {"none": "none", "velocity": "velocity", "controller": "full"}[variant]
            ref = trajectory_reference(machine, trajectory)
            run_machine, excitation = _with_feedforward(plant, mode), None
            reference_force = np.zeros_like(trajectory.lengths)
        result = simulate_closed_loop(run_machine, ref, RunSettings(seed=seed), show, command_excitation=excitation)
        run = VariantTracking(trajectory.lengths - result.true_lengths, trajectory.lengths - result.measured_lengths,
                              path_error(machine.model, result.measured_lengths, trajectory.pose), reference_force)
        runs[variant] = run
        rows += [tracking_row(variant, str(i + 1), run.error_true[:, i], run.error_measured[:, i], moving, constant)
                 for i in range(6)]
        rows.append(tracking_row(variant, "path", run.path_error, run.path_error, moving, constant))
    return FeedforwardEvaluation(trajectory.time, moving, constant, runs, pd.DataFrame(rows))
