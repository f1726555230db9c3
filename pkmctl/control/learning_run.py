"""The learning stage: measure the closed loop around a motion, tune the learning law, gate it on
the coupled convergence factor, and run the trials on the simulated plant (SI units)."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pkmctl.config import LearningConfig
from pkmctl.control.laws.base import GatedDesign
from pkmctl.control.learning import SimulatedPlant, TrialRecord, run_trials
from pkmctl.control.learning_step import Schedule, ilc_design, nyquist_problems
from pkmctl.control.plant_measurement import measure_response
from pkmctl.control.response import FrequencyResponse
from pkmctl.errors import PkmUserError
from pkmctl.machine.machine import Machine
from pkmctl.plant.simulate import RunSettings, effective_machine, trajectory_reference
from pkmctl.layouts.trajectory import TrajectoryRecord

#: The most trial-samples (trials x samples of the trajectory) one run keeps: each is stored for
#: every strut as error (true and measured) and correction, about 0.7 GB at this bound.
MAX_TRIAL_SAMPLES = 5_000_000


@dataclass(frozen=True)
class LearningRun:
    """A learning run: the measured k x k response it was designed from, the law's design with its
    gate factors, and the trials (corrections and errors e = desired - actual per trial, e_RMS, the
    noise floor; `trials.diverged` when it stopped on the divergence factor)."""

    time: np.ndarray
    response: FrequencyResponse
    design: GatedDesign
    trials: TrialRecord


def config_problems(config: LearningConfig, sample_time: float, n_samples: int) -> list[tuple[str, str]]:
    """What the options and the machine's sample time (s) alone decide, for a trajectory of
    `n_samples`: (key, what is wrong) per problem. Every frequency below the Nyquist frequency, a
    multisine period that excites at least one bin, trials that fit in memory."""
    m = config.measurement
    problems = nyquist_problems([("measurement.top_hz", m.top_hz), *config.law.frequencies()], sample_time)
    n_period = int(round(m.period_s / sample_time))
    if n_period < 4 or int(m.top_hz * n_period * sample_time) < 1:
        problems.append(("measurement.period_s", f"{m.period_s:g} s with top_hz {m.top_hz:g} Hz excites no "
                         f"frequency; the period must hold at least one period of top_hz and 4 samples of "
                         f"{sample_time:g} s"))
    if config.trials * n_samples > MAX_TRIAL_SAMPLES:
        problems.append(("trials", f"{config.trials} trials of {n_samples} samples are {config.trials * n_samples} "
                         f"trial-samples; at most {MAX_TRIAL_SAMPLES} are kept in one run (at most "
                         f"{MAX_TRIAL_SAMPLES // n_samples} trials of this trajectory)"))
    return problems


def require_measurable(label: str, n_samples: int, config: LearningConfig, sample_time: float) -> None:
    """The motion the response is measured around (`label` names it) must last two multisine periods."""
    if n_samples < 2 * int(round(config.measurement.period_s / sample_time)):
        raise PkmUserError(f"{label}: the motion lasts {n_samples * sample_time:g} s, but measuring the response "
                           f"needs at least two periods of measurement.period_s = {config.measurement.period_s:g} s; "
                           "shorten the period or use a longer trajectory (measurement.trajectory)")


def learn(machine: Machine, trajectory: TrajectoryRecord, config: LearningConfig = LearningConfig(), *,
          feedforward: np.ndarray | None = None, around: TrajectoryRecord | None = None,
          progress: Callable[[str], None] | None = None) -> LearningRun:
    """Learning control of the strut references of `trajectory` on the truth plant of `machine`
    (`config.effects`, `config.noise_level`): the response measured around `trajectory` (or around
    `around`, a longer or steadier motion), the law of `config` tuned on it and gated (PkmUserError
    if the coupled factor reaches 1 in its band, unless `config.gate.force`), then `config.trials`
    trials. Feedforward (N, 6) N: `feedforward`, else the trajectory's nominal forces with
    `config.nominal_feedforward`, else none (computed force: the nominal rigid-body forces).

    >>> import pkmctl
    >>> machine = pkmctl.build_machine(pkmctl.load_preset("palida"))
    >>> circle = pkmctl.design_trajectory(machine, pkmctl.CircleSpec(
    ...     centre=[0, 0, 0.65], radius=0.05, path_speed=0.1, ramp_time=0.2)).trajectory
    >>> run = pkmctl.learn(machine, circle, pkmctl.LearningConfig(trials=3))
    >>> bool(run.trials.e_rms_true[-1].max() < run.trials.e_rms_true[0].max())
    True
    """
    if feedforward is not None and (config.nominal_feedforward or around is not None):
        raise ValueError("give feedforward forces or nominal_feedforward, not both; a feedforward made for the "
                         "task cannot be used around another motion (`around`)")
    h = float(machine.controller.sample_time)
    problems = config_problems(config, h, len(trajectory.time))
    if problems:
        raise ValueError("; ".join(f"{key}: {text}" for key, text in problems))
    motion = trajectory if around is None else around
    require_measurable("the trajectory" if around is None else "the motion `around`", len(motion.time), config, h)

    def reference(record: TrajectoryRecord, forces: np.ndarray | None):
        if forces is None and config.nominal_feedforward:
            forces = record.nominal_forces
        return trajectory_reference(machine, record, forces, feedback_law=config.feedback.law)

    ref = reference(trajectory, feedforward)
    plant = effective_machine(machine, config.effects, config.noise_level)
    response = measure_response(plant, ref if around is None else reference(around, None),
                                RunSettings(config.feedback, seed=config.seed), config.measurement, progress)
    design = ilc_design(response, config.law, len(trajectory.time), force=config.gate.force)
    show = None if progress is None else (
        lambda j, rms: progress(f"trial {j + 1}/{config.trials}: e_RMS {1e6 * rms.max():.1f} um"))
    trials = run_trials(SimulatedPlant(plant, ref, config.feedback, config.seed, config.stroke_margin), design.law,
                        Schedule(config.trials, config.freeze_after, config.divergence_factor), show)
    return LearningRun(trajectory.time, response, design, trials)
