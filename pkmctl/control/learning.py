"""The trial loop of iterative learning control: u_{j+1} = update(u_j, e_j) on a plant's reference
correction, trial after trial, with any learning law (`control.laws`) and any plant that runs a
trial (`Plant`); the simulated hexapod is one (`SimulatedPlant`). Signals (N, k) m, time first."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from pkmctl.config import FeedbackConfig
from pkmctl.control import ilc
from pkmctl.control.laws.base import LawDesign
from pkmctl.control.learning_step import Schedule, diverged, next_correction
from pkmctl.errors import PkmUserError
from pkmctl.machine.machine import Machine
from pkmctl.plant.simulate import Reference, RunSettings, simulate_closed_loop

#: The trial index of the noise-floor run: a run without learning whose noise differs from trial 0's.
TWIN_TRIAL = 1_000_003


@dataclass(frozen=True)
class TrialOutput:
    """One trial: the measured output (N, k) m, and the true one (N, k) m where the plant knows it;
    `stopped`, what stopped it (a safety monitor's trip and the controlled stop), else ""."""

    measured: np.ndarray
    true: np.ndarray | None = None
    stopped: str = ""


class Plant(Protocol):
    """Anything that runs one trial: the desired output `reference` (N, k) m, `run(correction, trial)`
    with the reference correction (N, k) m of trial `trial` (its noise seed on a simulation), and
    `limit(correction)`, the correction it accepts (for instance inside the stroke)."""

    reference: np.ndarray

    def run(self, correction: np.ndarray, trial: int) -> TrialOutput: ...

    def limit(self, correction: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class SimulatedPlant:
    """The simulated hexapod as a plant: the truth plant of `machine` tracking `ref` under `feedback`,
    trial j with noise seed `seed + j`; corrected references kept `stroke_margin` m inside the stroke."""

    machine: Machine
    ref: Reference
    feedback: FeedbackConfig
    seed: int
    stroke_margin: float

    @property
    def reference(self) -> np.ndarray:
        return self.ref.lengths

    def run(self, correction: np.ndarray, trial: int) -> TrialOutput:
        result = simulate_closed_loop(self.machine, replace(self.ref, lengths=self.ref.lengths + correction),
                                      RunSettings(self.feedback, seed=self.seed + trial))
        return TrialOutput(result.measured_lengths, result.true_lengths,
                           "" if result.trip is None else result.trip.describe())

    def limit(self, correction: np.ndarray) -> np.ndarray:
        lo, hi = self.machine.limits.stroke
        corrected = np.clip(self.ref.lengths + correction, lo + self.stroke_margin, hi - self.stroke_margin)
        return corrected - self.ref.lengths


@dataclass(frozen=True)
class TrialRecord:
    """Trials 0..J-1: corrections (J, N, k) m, measured and true errors (J, N, k) m, e_RMS (J, k);
    the noise floor (k,) m: eq. 29 of floor_error, the non-repeating error (e_a - e_b) / sqrt(2)
    (N, k) m of trial 0 and a run without learning that differs only in its noise seed (true
    lengths); freeze_after: the first trial that ran with the frozen correction (J if none did);
    stopped: why the trial after the last one ended the iteration (a safety trip), else ""."""

    corrections: np.ndarray
    errors_measured: np.ndarray
    errors_true: np.ndarray
    e_rms_measured: np.ndarray
    e_rms_true: np.ndarray
    noise_floor: np.ndarray
    floor_error: np.ndarray
    diverged: bool
    freeze_after: int
    stopped: str = ""


def run_trials(plant: Plant, law: LawDesign, schedule: Schedule,
               progress: Callable[[int, np.ndarray], None] | None = None) -> TrialRecord:
    """Iterative learning over the trials: u_{j+1} = limit(law.update(u_j, e_j)), learning from the
    measured output; stops early when e_RMS exceeds `divergence_factor` times trial 0's (then
    `diverged`). With `freeze_after` F, only trials 0 .. F - 1 update the correction. The noise floor
    compares trial 0 with a run without learning of another noise draw (`TWIN_TRIAL`); without a
    true output the errors of the measured one stand in for it. A trial that a safety monitor
    stopped ends the iteration (`stopped` says why; the trials before it are kept); when trial 0 or
    the twin run stops, there is nothing to learn from (PkmUserError)."""
    reference = plant.reference
    twin = plant.run(np.zeros_like(reference), TWIN_TRIAL)
    if twin.stopped:
        raise PkmUserError(f"the run without learning (noise floor) was stopped: {twin.stopped}")
    learning_trials = schedule.trials if schedule.freeze_after is None else schedule.freeze_after
    u = np.zeros_like(reference)
    corrections, meas, true, rms_meas, rms_true = [], [], [], [], []
    has_diverged, stopped = False, ""
    for trial in range(schedule.trials):
        output = plant.run(u, trial)
        if output.stopped:
            stopped = f"trial {trial} was stopped, the learning ends with the trials before it: {output.stopped}"
            if trial == 0:
                raise PkmUserError(f"trial 0 was stopped, nothing to learn from: {output.stopped}")
            break
        e_meas = reference - output.measured
        e_true = e_meas if output.true is None else reference - output.true
        corrections.append(u.copy())
        meas.append(e_meas)
        true.append(e_true)
        rms_meas.append(ilc.e_rms(e_meas))
        rms_true.append(ilc.e_rms(e_true))
        if progress:
            progress(trial, rms_true[-1])
        if diverged(np.array(rms_meas), schedule.divergence_factor):
            has_diverged = True
            break
        step = next_correction(law, u, e_meas, trial, schedule)
        u = u if step is u else plant.limit(step)
    twin_output = twin.measured if twin.true is None else twin.true
    floor_error = (true[0] - (reference - twin_output)) / np.sqrt(2.0)
    return TrialRecord(np.array(corrections), np.array(meas), np.array(true), np.array(rms_meas),
                       np.array(rms_true), ilc.e_rms(floor_error), floor_error, has_diverged,
                       min(learning_trials, schedule.trials), stopped)
