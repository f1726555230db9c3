"""Learning control one trial at a time, for a machine reached only through files: the design from
a measured response (`ilc_design`) and the step from one trial to the next (`ilc_step`). The trial
loop of the simulator (`control.learning.run_trials`) takes each update from `next_correction` here.
Nothing here imports the plant simulator. Signals (N, k) m, time first; e = desired - measured.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pkmctl.config import LawConfig
from pkmctl.control import ilc
from pkmctl.control.laws import design_law
from pkmctl.control.laws.base import GatedDesign, LawDesign, coupled_factors, gate
from pkmctl.control.resampling import resampled
from pkmctl.control.response import FrequencyResponse
from pkmctl.errors import PkmUserError
from pkmctl.machine.dynamics import mass_matrix_and_bias
from pkmctl.machine.kinematics import Violation, strut_violations
from pkmctl.machine.machine import Machine


@dataclass(frozen=True)
class Schedule:
    """How many trials, learning in trials 0 .. freeze_after - 1 only (None: in every trial), and
    the stop: e_RMS of a trial beyond `divergence_factor` times trial 0's."""

    trials: int
    freeze_after: int | None = None
    divergence_factor: float = 3.0


def diverged(e_rms: np.ndarray, factor: float) -> bool:
    """Whether the last trial's worst e_RMS of `e_rms` (J, k) m exceeds `factor` times trial 0's."""
    return bool(e_rms[-1].max() > factor * e_rms[0].max())


def next_correction(law: LawDesign, u: np.ndarray, e: np.ndarray, trial: int, schedule: Schedule) -> np.ndarray:
    """The correction (N, k) m after trial `trial` (correction u, measured error e (N, k) m): the
    law's update while the schedule learns, else u itself, the same object (frozen: a caller that
    limits a new correction leaves it alone)."""
    learning_trials = schedule.trials if schedule.freeze_after is None else schedule.freeze_after
    return u if trial + 1 > learning_trials else law.update(u, e)


def nyquist_problems(frequencies: list[tuple[str, float]], sample_time: float) -> list[tuple[str, str]]:
    """(key, what is wrong) for each option's frequency (key, Hz) not below the Nyquist frequency of
    the machine's controller (sample time s)."""
    nyquist = 0.5 / sample_time
    return [(key, f"{value:g} Hz must be below the Nyquist frequency {nyquist:g} Hz of the machine's "
                  f"controller (sample time {sample_time:g} s)") for key, value in frequencies if not value < nyquist]


def check_coherence(response: FrequencyResponse, band_hz: float, min_coherence: float) -> None:
    """Refuse a response whose diagonal coherence, averaged over its frequencies up to `band_hz`,
    is below `min_coherence` for any channel (too noisy to design from)."""
    band = response.freqs <= band_hz
    if not band.any():
        band = response.freqs == response.freqs.min()
    k = response.response.shape[1]
    diagonal = response.coherence[band][:, np.arange(k), np.arange(k)]  # (F, k)
    mean = diagonal.mean(axis=0)
    worst = int(np.argmin(mean))
    if mean[worst] < min_coherence:
        low = int(np.argmin(diagonal[:, worst]))
        raise PkmUserError(
            f"the response has too little coherence to design from: G[{worst + 1},{worst + 1}] (channel "
            f"{worst + 1}) has a mean coherence of {mean[worst]:.3f} up to {band_hz:.1f} Hz (lowest "
            f"{diagonal[low, worst]:.3f} at {response.freqs[band][low]:.1f} Hz); min_coherence is {min_coherence:g}: "
            "measure again with a larger multisine rms or more periods")


def ilc_design(response: FrequencyResponse, law: LawConfig, n_samples: int, *, force: bool = False,
               min_coherence: float = 0.0) -> GatedDesign:
    """The law of `law` tuned on the measured `response` for trials of `n_samples`, with its coupled
    gate (PkmUserError when it fails, unless `force`); a response whose coherence in the law's band
    is below `min_coherence` is refused first (0: not checked)."""
    law_design = design_law(law, response, n_samples)
    if min_coherence > 0:
        check_coherence(response, law_design.band_hz, min_coherence)
    design = coupled_factors(response, law_design)
    gate(design, force)
    return design


@dataclass(frozen=True)
class TrialHistory:
    """The trials so far: the correction each ran with (J, N, k) m, its measured error (J, N, k) m,
    e_RMS (J, k) m, the trigger offset found (J,) samples; the noise floor (k,) m or None."""

    corrections: np.ndarray
    errors: np.ndarray
    e_rms: np.ndarray
    offsets: np.ndarray
    floor: np.ndarray | None = None

    def extended(self, u: np.ndarray, e: np.ndarray, offset: int, floor: np.ndarray | None) -> "TrialHistory":
        return TrialHistory(np.concatenate([self.corrections, u[None]]), np.concatenate([self.errors, e[None]]),
                            np.concatenate([self.e_rms, ilc.e_rms(e)[None]]), np.append(self.offsets, offset),
                            self.floor if floor is None else floor)

    @classmethod
    def empty(cls, n: int, k: int) -> "TrialHistory":
        return cls(np.zeros((0, n, k)), np.zeros((0, n, k)), np.zeros((0, k)), np.zeros(0, dtype=int))


def check_trial(time: np.ndarray, logged_reference: np.ndarray | None, n_samples: int, machine: Machine,
                design: str) -> None:
    """Refuse a trial (its time (M,) s and logged reference) of another length than the `n_samples`
    of the design (`design` names it), at another sample time than the machine's, or without its
    logged reference (the trigger offset is found from it)."""
    h = float(machine.controller.sample_time)
    if len(time) != n_samples:
        raise PkmUserError(f"the trial has {len(time)} samples, but {design} was designed for trials of {n_samples} "
                           f"({n_samples * h:g} s at {h:g} s): log the whole trial, no more")
    step = float(np.median(np.diff(time)))
    if abs(step - h) > 1e-6 * h:
        raise PkmUserError(f"the trial is sampled every {step:.9g} s, but machine {machine.name!r} and {design} "
                           f"sample every {h:g} s")
    if logged_reference is None:
        raise PkmUserError("the trial has no logged reference (reference_1_m ... reference_6_m); ilc-step needs it "
                           "to find the trigger offset: log the controller's strut reference")


def trigger_offset(commanded: np.ndarray, logged: np.ndarray, search: int) -> int:
    """The samples d by which the log starts after the played file (negative: before), within
    +-`search`, that fit the logged reference (N, k) m to the commanded one (N, k) m best in least
    squares: logged[n] = commanded[n + d]; of equal fits the smallest |d| (a reference at rest fits any)."""
    n = len(commanded)
    best, best_cost = 0, np.inf
    for d in sorted(range(-min(search, n - 2), min(search, n - 2) + 1), key=abs):
        a, b = (logged[: n - d], commanded[d:]) if d >= 0 else (logged[-d:], commanded[: n + d])
        cost = float(np.mean((a - b) ** 2))
        if cost < best_cost * (1 - 1e-9):
            best, best_cost = d, cost
    return best


def aligned_error(reference: np.ndarray, measured: np.ndarray, d: int) -> np.ndarray:
    """e = reference - measured (N, k) m of a log that starts d samples after the played file
    (measured[n] is sample n + d); the |d| samples the log does not cover hold the error of the
    nearest sample that it does."""
    n = len(reference)
    e = np.empty_like(reference)
    if d >= 0:
        e[d:] = reference[d:] - measured[: n - d]
        e[:d] = e[d]
    else:
        e[: n + d] = reference[: n + d] - measured[-d:]
        e[n + d:] = e[n + d - 1]
    return e


def offset_words(lag: int, h: float) -> str:
    return f"{abs(lag)} samples ({abs(lag) * h:g} s) {'after' if lag > 0 else 'before'} the played file"


def aligned_trial(reference: np.ndarray, correction: np.ndarray, measured: np.ndarray, logged: np.ndarray,
                  max_offset: int, h: float, what: str = "", played: str = "the correction") -> tuple[int, np.ndarray]:
    """The trigger offset of a run that played reference + correction (N, k) m, found from the reference
    it logged (N, k) m, and its error aligned by it (N, k) m. PkmUserError: a logged reference that no
    shift brings within 1e-9 m + 1e-3 x RMS(correction) RMS of the played one (the run played another
    correction than `played`), an offset beyond `max_offset` samples."""
    commanded = reference + correction
    lag = trigger_offset(commanded, logged, max(3 * max_offset, 50))
    n = len(commanded)
    a, b = (logged[: n - lag], commanded[lag:]) if lag >= 0 else (logged[-lag:], commanded[: n + lag])
    mismatch, tolerance = float(np.sqrt(np.mean((a - b) ** 2))), 1e-9 + 1e-3 * float(np.sqrt(np.mean(correction**2)))
    if mismatch > tolerance:
        raise PkmUserError(f"{what}its logged reference differs from the reference plus {played} by {mismatch:.3g} m RMS "
                           f"at the best trigger offset ({lag} samples; at most {tolerance:.3g} m): this trial played "
                           f"another correction than {played}: give the correction it played")
    if abs(lag) > max_offset:
        raise PkmUserError(f"{what}trigger offset: the log starts {offset_words(lag, h)} (its logged reference against "
                           f"the played one); at most max_offset_samples = {max_offset} are aligned: check the trigger "
                           "of the logger")
    return lag, aligned_error(reference, measured, lag)


def corrected_forces(machine: Machine, pose: np.ndarray, twist: np.ndarray, forces: np.ndarray,
                     correction: np.ndarray) -> np.ndarray:
    """The strut forces (N, 6) N of the corrected motion: the model's `forces` (N, 6) N along the
    desired motion (pose, twist (N, 6)) plus the inertia of the correction, M_q d^2u/dt^2, M_q the
    strut-space mass matrix J^-T M J^-1 of the nominal model (the correction is microns: its change of
    pose, gravity and friction is left out)."""
    h = float(machine.controller.sample_time)
    accel = np.gradient(np.gradient(correction, h, axis=0), h, axis=0)
    mass, _, jac = mass_matrix_and_bias(machine.model, pose, twist)
    jinv = np.linalg.inv(jac)
    m_q = np.swapaxes(jinv, 1, 2) @ mass @ jinv
    return forces + np.einsum("nij,nj->ni", m_q, accel)


def check_limits(machine: Machine, time: np.ndarray, reference: np.ndarray, rates: np.ndarray,
                 accelerations: np.ndarray, correction: np.ndarray, forces: np.ndarray | None, stroke_margin: float,
                 sample_time: float | None = None, what: str = "the corrected reference",
                 advice: str = "lower the law's gain or change the task") -> None:
    """Refuse a corrected reference as the controller CSV holds it (resampled to `sample_time` s when
    given, `control.resampling`) that leaves the stroke (by `stroke_margin` m inside it) or exceeds the
    speed or the acceleration limit (`machine.kinematics.strut_violations`), or whose forces (N, 6) N
    (on the design's grid; None: not checked) exceed the force limit, naming the sample, its time and the strut: the
    desired motion's time (N,) s, lengths, rates, accelerations (N, 6) m, m/s, m/s^2 and the
    correction (N, 6) m; the message calls the signal `what` and ends with `advice`."""
    lim = machine.limits
    step = float(np.median(np.diff(time))) if sample_time is None else sample_time
    grid, written, _ = resampled(time, np.concatenate([reference, rates, accelerations, correction], axis=1), step)
    lengths, speed, accel, u = np.split(written, 4, axis=1)
    du = np.gradient(u, step, axis=0)
    found = strut_violations(lengths + u, lim, speed + du, accel + np.gradient(du, step, axis=0), stroke_margin)
    where, bad = grid, np.zeros(1, dtype=bool) if forces is None else np.abs(forces) > lim.force_max
    if not found and bad.any():
        n, strut = (int(i) for i in np.argwhere(bad)[0])
        found, where = [Violation(n, strut + 1, "strut force", float(abs(forces[n, strut])), lim.force_max, "N")], time
    if found:
        raise PkmUserError(f"{what} crosses a limit at {found[0].describe(where)} (the stroke taken {stroke_margin:g} m "
                           f"inside the machine's, checked as the controller CSV holds it); nothing was written: {advice}")


@dataclass(frozen=True)
class StepResult:
    """One step: the next trial's correction (N, k) m, the history with this trial, the trigger
    offset found (samples), whether the error reached the floor, and messages for the user."""

    correction: np.ndarray
    history: TrialHistory
    offset: int
    at_floor: bool
    messages: tuple[str, ...]


def ilc_step(machine: Machine, design: GatedDesign, reference: np.ndarray, measured: np.ndarray,
             logged_reference: np.ndarray, correction: np.ndarray, history: TrialHistory, *,
             time: np.ndarray, rates: np.ndarray, accelerations: np.ndarray, pose: np.ndarray, twist: np.ndarray,
             forces: np.ndarray, schedule: Schedule, sample_time: float | None = None, max_offset: int = 5,
             stroke_margin: float = 0.005, floor: np.ndarray | None = None,
             twin: tuple[np.ndarray, np.ndarray] | None = None, floor_factor: float = 1.2, growing_trials: int = 3,
             growth_margin: float = 0.05, names: dict[str, str] | None = None) -> StepResult:
    """From trial J = len(history) of the correction (N, 6) m: its measured lengths (N, 6) m and the
    reference the controller logged (N, 6) m (to find the trigger offset, at most `max_offset` samples)
    -> the next correction, checked against the machine's limits along the desired motion (`time` (N,) s;
    `reference`, `rates`, `accelerations` (N, 6) m, m/s, m/s^2; pose, twist (N, 6); model forces (N, 6) N)
    as the controller CSV at `sample_time` s (None: the design's) holds it, and the history extended.
    PkmUserError: an offset beyond `max_offset`, an error grown past the schedule's divergence factor
    or by more than `growth_margin` (a fraction) in each of the last `growing_trials` trials (0: not
    checked) while some strut is above `floor_factor` x its floor (noise at the floor grows a little as
    often as not), a corrected reference outside the limits. The floor (k,) m: `floor`, else from a `twin` run
    without learning at trial 0 (its measured lengths and logged reference (N, 6) m, aligned as the
    trial is), else the history's. `names`: what the messages call the "measurement", the
    "correction" and the "twin" (file names; by default "the trial", ...)."""
    h = float(machine.controller.sample_time)
    trial = len(history.e_rms)
    names = {"measurement": "the trial", "correction": "the correction", "twin": "the twin run", **(names or {})}
    lag, e = aligned_trial(reference, correction, measured, logged_reference, max_offset, h,
                           f"{names['measurement']}: ", names["correction"])
    messages = [f"trigger offset found and aligned: the log starts {offset_words(lag, h)}"] if lag else []
    if floor is None and twin is not None:
        twin_lag, e_twin = aligned_trial(reference, np.zeros_like(correction), *twin, max_offset, h, f"{names['twin']}: ",
                                         "no correction")
        if twin_lag:
            messages.append(f"trigger offset of the twin run found and aligned: its log starts {offset_words(twin_lag, h)}")
        floor = ilc.e_rms((e - e_twin) / np.sqrt(2.0))
    extended = history.extended(correction, e, lag, floor)
    if diverged(extended.e_rms, schedule.divergence_factor):
        raise PkmUserError(f"learning diverged: e_RMS reached {1e6 * extended.e_rms[-1].max():.1f} um in trial {trial}, "
                           f"more than {schedule.divergence_factor:g} times trial 0's "
                           f"{1e6 * extended.e_rms[0].max():.1f} um; stop the iteration (the lowest error was in trial "
                           f"{int(np.argmin(extended.e_rms.max(axis=1)))}); nothing was written")
    worst = extended.e_rms.max(axis=1)
    above = extended.floor is None or bool(np.any(extended.e_rms[-1] > floor_factor * extended.floor))  # per strut
    recent = worst[-growing_trials - 1:]
    if (growing_trials and len(worst) > growing_trials and above
            and np.all(recent[1:] > (1.0 + growth_margin) * recent[:-1])):
        raise PkmUserError(f"the error grew by more than {100 * growth_margin:g} % in each of the last {growing_trials} "
                           "trials ("
                           + " -> ".join(f"{1e6 * w:.2f}" for w in worst[-growing_trials - 1:])
                           + f" um): learning does not converge on this machine; stop the iteration (the lowest error "
                           f"was in trial {int(np.argmin(worst))}); nothing was written")
    u = next_correction(design.law, correction, e, trial, schedule)
    check_limits(machine, time, reference, rates, accelerations, u, corrected_forces(machine, pose, twist, forces, u),
                 stroke_margin, sample_time)
    at_floor = extended.floor is not None and bool(np.all(extended.e_rms[-1] <= floor_factor * extended.floor))
    if at_floor:
        ratio = extended.e_rms[-1] / extended.floor
        messages.append(f"e_RMS is within {floor_factor:g} x the noise floor on every strut (worst e_RMS "
                        f"{1e6 * extended.e_rms[-1].max():.2f} um; largest ratio {ratio.max():.2f}, strut "
                        f"{int(np.argmax(ratio)) + 1}): the error has reached the floor, more trials learn noise")
    return StepResult(u, extended, lag, at_floor, tuple(messages))
