"""The evaluation of feedforward: one trajectory tracked under PD only and with each feedforward
variant, on the truth plant; tracking errors e = desired - actual (m) per variant."""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pkmctl.config import EvaluateFeedforwardConfig
from pkmctl.control.feedforward import IdentifiedModel, feedforward, feedforward_forces, mean_leg_base_parameters
from pkmctl.control.tracking import motion_phases, path_error, tracking_row
from pkmctl.plant.simulate import RunSettings, effective_machine, simulate
from pkmctl.layouts.trajectory import TrajectoryRecord
from pkmctl.machine.machine import Machine

VARIANTS = tuple(EvaluateFeedforwardConfig.model_fields["variants"].default)


@dataclass(frozen=True)
class VariantTracking:
    """One variant's run: errors of the true and measured strut lengths (N, 6) m, the Cartesian path
    error of the measured pose (N,) m, and the feedforward it fed (N, 6) N."""

    error_true: np.ndarray
    error_measured: np.ndarray
    path_error: np.ndarray
    feedforward: np.ndarray


@dataclass(frozen=True)
class FeedforwardEvaluation:
    """Every variant's run on one trajectory: times (N,) s, the masks (N,) bool of the moving and
    constant-velocity phases, the runs by variant, and the table (per variant and strut `1`-`6` or
    `path`: RMS and largest error (m) of the true and the measured lengths while moving, and of the
    true ones at constant velocity)."""

    time: np.ndarray
    moving: np.ndarray
    constant_velocity: np.ndarray
    runs: dict[str, VariantTracking]
    table: pd.DataFrame


def evaluate_feedforward(machine: Machine, trajectory: TrajectoryRecord, identified: IdentifiedModel, *,
                         variants: Sequence[str] = VARIANTS, seed: int = 0, sign_smoothing: float = 0.0,
                         effects: dict[str, bool] | None = None, noise_level: float | None = None,
                         progress: Callable[[str, int], None] | None = None) -> FeedforwardEvaluation:
    """Track `trajectory` on the truth plant of `machine` (effects and noise level as given) with
    each of `variants`: `pd` (no feedforward), the identified model's `rigid_body`,
    `rigid_body_friction` or `nominal` forces (`pkmctl.feedforward`), or `exact` (the base
    parameters of the plant's mean leg, which only a simulation knows). Every run has the same
    noise `seed`. `progress(variant, samples_done)` follows the runs."""
    unknown = sorted(set(variants) - set(VARIANTS))
    if unknown or not variants:
        raise ValueError(f"variants: {unknown or 'none given'}; allowed: {', '.join(VARIANTS)}")
    model = machine.model
    moving, constant = motion_phases(trajectory.twist, trajectory.length_rates)
    runs, rows = {}, []
    for variant in variants:
        if variant == "pd":
            forces = np.zeros_like(trajectory.lengths)
        elif variant == "exact":
            plant = effective_machine(machine, effects, noise_level)
            forces = feedforward_forces(model, identified, mean_leg_base_parameters(plant.truth_model, identified, plant),
                                        trajectory.pose, trajectory.twist, trajectory.twist_dot, sign_smoothing)
        else:
            forces = feedforward(machine, trajectory, identified, variant, sign_smoothing)
        show = None if progress is None else (lambda done, v=variant: progress(v, done))
        result = simulate(machine, trajectory, RunSettings(seed=seed), feedforward=forces, effects=effects,
                          noise_level=noise_level, progress=show)
        run = VariantTracking(trajectory.lengths - result.true_lengths, trajectory.lengths - result.measured_lengths,
                              path_error(model, result.measured_lengths, trajectory.pose), forces)
        runs[variant] = run
        rows += [tracking_row(variant, str(i + 1), run.error_true[:, i], run.error_measured[:, i], moving, constant)
                 for i in range(6)]
        rows.append(tracking_row(variant, "path", run.path_error, run.path_error, moving, constant))
    return FeedforwardEvaluation(trajectory.time, moving, constant, runs, pd.DataFrame(rows))
