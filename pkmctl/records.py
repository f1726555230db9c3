"""Layouts of the trajectory and measurement artefacts: what each holds, with units, and readers
that check shapes. File mechanics (atomic writes, provenance, schema checks) are in `artefacts`.

Trajectory artefact (kind "trajectory"), N samples at the controller rate:
    time (N,) s; pose (N, 6) m, rad; pose_dot, pose_ddot (N, 6) their time derivatives;
    twist, twist_dot (N, 6) m/s, rad/s and m/s^2, rad/s^2 (world frame);
    lengths, length_rates, length_accelerations (N, 6) m, m/s, m/s^2 (nominal inverse kinematics);
    nominal_forces (N, 6) N (nominal rigid body and friction, as checked against the force limit).
Measurement artefact (kind "measurement"):
    time; measured/lengths (Hall), measured/forces (motor current), measured/commanded_forces,
    measured/reference_lengths, measured/feedforward; truth/pose, truth/twist, truth/lengths,
    truth/length_rates, truth/disturbance (simulation only); diagnostics/substeps,
    diagnostics/saturated.
Both carry root attributes `machine_name` and `machine_sha256` (the preset's canonical content), so
that a stage can refuse inputs made for another machine.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from pkmctl.artefacts import ArtefactWriter, open_artefact, read_attribute, read_dataset
from pkmctl.config import MachinePreset
from pkmctl.configio import config_to_canonical_yaml, sha256_text
from pkmctl.errors import PkmUserError
from pkmctl.identification.excitation import MARGIN_NAMES

if TYPE_CHECKING:
    from pkmctl.control.evaluation import FeedforwardEvaluation
    from pkmctl.trajectory.design import TrajectoryDesign


def machine_sha256(preset: MachinePreset) -> str:
    """Identity of a machine preset: sha256 of its canonical content (not of the file's bytes)."""
    return sha256_text(config_to_canonical_yaml(preset))


def write_machine_identity(out: ArtefactWriter, preset: MachinePreset) -> None:
    out.attrs("/", machine_name=preset.name, machine_sha256=machine_sha256(preset))


def check_machine(path: Path, file, preset: MachinePreset, what: str) -> None:
    """Refuse an artefact (open as `file`) made for another machine preset than `preset`."""
    name, sha = (read_attribute(file, key, str, default="") for key in ("machine_name", "machine_sha256"))
    if sha != machine_sha256(preset):
        raise PkmUserError(
            f"{path}: this {what} was made for machine {name!r} (preset sha256 {sha[:12]}), but the config "
            f"names machine {preset.name!r} (sha256 {machine_sha256(preset)[:12]}); remake it with this machine")


_TRAJECTORY_UNITS = {
    "time": ("s", "time"), "pose": ("m, m, m, rad, rad, rad", "platform pose x, y, z, roll, pitch, yaw"),
    "pose_dot": ("m/s, rad/s", "time derivative of the pose coordinates"),
    "pose_ddot": ("m/s^2, rad/s^2", "second time derivative of the pose coordinates"),
    "twist": ("m/s, rad/s", "platform twist (v, omega), world frame"),
    "twist_dot": ("m/s^2, rad/s^2", "time derivative of the twist"),
    "lengths": ("m", "strut lengths"), "length_rates": ("m/s", "strut velocities"),
    "length_accelerations": ("m/s^2", "strut accelerations"),
    "nominal_forces": ("N", "strut forces of the nominal model (rigid body and friction)"),
}


@dataclass(frozen=True)
class TrajectoryRecord:
    """A desired motion with its strut-space image (see the module docstring for units)."""

    time: np.ndarray
    pose: np.ndarray
    pose_dot: np.ndarray
    pose_ddot: np.ndarray
    twist: np.ndarray
    twist_dot: np.ndarray
    lengths: np.ndarray
    length_rates: np.ndarray
    length_accelerations: np.ndarray
    nominal_forces: np.ndarray
    description: str = ""
    excitation: "FourierExcitation | None" = None


@dataclass(frozen=True)
class FourierExcitation:
    """What identification needs of a Fourier excitation: its fundamental (Hz), harmonics, and the
    window [start, end) s of whole periods at full amplitude."""

    fundamental_hz: float
    harmonics: int
    window: tuple[float, float]


def write_trajectory(out: ArtefactWriter, record: TrajectoryRecord, preset: MachinePreset) -> None:
    for name, (units, long_name) in _TRAJECTORY_UNITS.items():
        out.dataset(name, getattr(record, name), units, long_name)
    out.attrs("/", description=record.description, sample_time=float(preset.controller.sample_time))
    if record.excitation is not None:
        ex = record.excitation
        out.attrs("/excitation", fundamental_hz=ex.fundamental_hz, harmonics=ex.harmonics,
                  window_start=ex.window[0], window_end=ex.window[1])
    write_machine_identity(out, preset)


def read_trajectory(path: Path, preset: MachinePreset) -> TrajectoryRecord:
    """Read and check a trajectory artefact made for `preset`."""
    with open_artefact(path, "trajectory") as f:
        check_machine(path, f, preset, "trajectory")
        data = {name: _read(f, path, name, units) for name, (units, _) in _TRAJECTORY_UNITS.items()}
        description = read_attribute(f, "description", str, default="")
        excitation = _read_excitation(f, path, data["time"]) if "excitation" in f else None
    n = len(data["time"])
    for name, array in data.items():
        expected = (n,) if name == "time" else (n, 6)
        if array.shape != expected:
            raise PkmUserError(f"{path}: dataset {name!r} has shape {array.shape}, expected {expected}")
    return TrajectoryRecord(**data, description=description, excitation=excitation)


def _read_excitation(f, path: Path, time: np.ndarray) -> FourierExcitation:
    """The /excitation attributes, checked: a positive fundamental, whole harmonics >= 1, and a
    window [start, end) s of at least one period inside the trajectory's time span."""
    fundamental, start, end = (read_attribute(f, key, float, "/excitation")
                               for key in ("fundamental_hz", "window_start", "window_end"))
    harmonics = read_attribute(f, "harmonics", int, "/excitation")
    if fundamental <= 0 or harmonics < 1:
        raise PkmUserError(f"{path}: /excitation has fundamental_hz {fundamental:g} and harmonics {harmonics}; "
                           "a positive fundamental and at least one harmonic are needed")
    if time.size and not (time[0] <= start < end <= time[-1] + 1e-9 * max(1.0, abs(time[-1]))):
        raise PkmUserError(f"{path}: /excitation window [{start:g}, {end:g}) s is not an interval inside the "
                           f"trajectory's time span [{time[0]:g}, {time[-1]:g}] s")
    return FourierExcitation(fundamental, harmonics, (start, end))


@dataclass(frozen=True)
class MeasurementRecord:
    """What a machine measured (SI units); `truth` is None when read without it or absent."""

    time: np.ndarray
    lengths: np.ndarray
    forces: np.ndarray
    commanded_forces: np.ndarray | None = None  # optional in an imported measurement
    reference_lengths: np.ndarray | None = None
    feedforward: np.ndarray | None = None
    truth: dict[str, np.ndarray] | None = None

    @classmethod
    def from_simulation(cls, result) -> "MeasurementRecord":
        """What a `SimulationResult` measured, with its truth (the measurement artefact's content)."""
        truth = {"pose": result.true_pose, "twist": result.true_twist, "twist_dot": result.true_twist_dot,
                 "lengths": result.true_lengths, "length_rates": result.true_rates, "disturbance": result.disturbance}
        return cls(result.time, result.measured_lengths, result.measured_forces, result.commanded_forces,
                   result.reference_lengths, result.feedforward, truth)


MEASURED = {
    "lengths": ("m", "strut lengths from the Hall sensors"),
    "forces": ("N", "strut forces from motor current, mean over each hold interval"),
    "commanded_forces": ("N", "force commands held over each sample (after saturation)"),
    "reference_lengths": ("m", "strut length reference of the controller"),
    "feedforward": ("N", "feedforward strut forces"),
}
REQUIRED_MEASURED = ("lengths", "forces")
TRUTH = {
    "pose": ("m, m, m, rad, rad, rad", "true platform pose at the samples"),
    "twist": ("m/s, rad/s", "true platform twist at the samples"),
    "twist_dot": ("m/s^2, rad/s^2", "true twist derivative at the samples, under that sample's command"),
    "lengths": ("m", "true strut lengths"), "length_rates": ("m/s", "true strut velocities"),
    "disturbance": ("N", "random exogenous strut force"),
}


def write_measurement(out: ArtefactWriter, result, preset: MachinePreset) -> None:
    """Write a `SimulationResult` as a measurement artefact."""
    record = MeasurementRecord.from_simulation(result)
    out.dataset("time", record.time, "s", "sample times")
    for name, (units, long_name) in MEASURED.items():
        out.dataset(f"measured/{name}", getattr(record, name), units, long_name)
    for name, (units, long_name) in TRUTH.items():
        out.dataset(f"truth/{name}", record.truth[name], units, long_name)
    out.dataset("diagnostics/substeps", result.substeps, "1", "RK4 sub-steps after each sample")
    out.dataset("diagnostics/saturated", result.saturated.astype(np.uint8), "1", "1 where the command was clipped")
    out.attrs("/", sample_time=float(preset.controller.sample_time))
    write_machine_identity(out, preset)


def read_measurement(path: Path, preset: MachinePreset, with_truth: bool = False) -> MeasurementRecord:
    """Read and check a measurement artefact made for `preset`; the truth group only on request."""
    with open_artefact(path, "measurement") as f:
        check_machine(path, f, preset, "measurement")
        time = _read(f, path, "time", "s")
        measured = {name: _read(f, path, f"measured/{name}", units) for name, (units, _) in MEASURED.items()
                    if name in REQUIRED_MEASURED or f"measured/{name}" in f}
        truth = None
        if with_truth and "truth" in f:
            truth = {name: _read(f, path, f"truth/{name}", units) for name, (units, _) in TRUTH.items()}
    for name, array in measured.items():
        if array.shape != (len(time), 6):
            raise PkmUserError(f"{path}: dataset 'measured/{name}' has shape {array.shape}, expected ({len(time)}, 6)")
    return MeasurementRecord(time, truth=truth, **measured)


def read_strut_signal(path: Path, kind: str, name: str, units: str, preset: MachinePreset,
                      n_samples: int) -> np.ndarray:
    """A (N, 6) strut signal `name` from an artefact of `kind` (a feedforward or a correction),
    checked against the machine and the trajectory's length."""
    with open_artefact(path, kind) as f:
        check_machine(path, f, preset, f"{kind} artefact")
        array = _read(f, path, name, units)
    if array.shape != (n_samples, 6):
        raise PkmUserError(f"{path}: dataset {name!r} has shape {array.shape}, but the trajectory has "
                           f"{n_samples} samples of 6 struts")
    return array


def read_numbers(f, path: Path, name: str, units: str | None = None) -> np.ndarray:
    """A numeric dataset of an open artefact, its units checked when given."""
    return _read(f, path, name, units)


def _read(f, path: Path, name: str, units: str | None = None) -> np.ndarray:
    if name not in f:
        raise PkmUserError(f"{path}: dataset {name!r} is missing")
    array = read_dataset(f, name, units)
    if isinstance(array, str) or array.dtype.kind not in "biuf":
        raise PkmUserError(f"{path}: dataset {name!r} holds {'text' if isinstance(array, str) else array.dtype}, "
                           "expected real numbers")
    return np.asarray(array, dtype=float)



def write_design(out: ArtefactWriter, design: "TrajectoryDesign") -> None:
    """The optimised excitation's series and condition numbers, group `/design` of its trajectory."""
    spec, optimisation = design.spec, design.optimisation
    out.dataset("design/a", np.asarray(spec.a), "m, rad", "sine coefficients (6, n)")
    out.dataset("design/b", np.asarray(spec.b), "m, rad", "cosine coefficients (6, n)")
    out.dataset("design/offset", np.asarray(spec.offset), "m, rad", "pose the motion oscillates about")
    randoms = optimisation.random_condition_numbers
    out.attrs("/design", condition_number=optimisation.condition_number,
              random_median_condition_number=float(np.median(randoms)) if randoms.size else -1.0)


def design_history_table(design: "TrajectoryDesign") -> pd.DataFrame:
    """The condition number per optimiser run and iteration (`<stem>_design.csv`)."""
    return pd.DataFrame(design.optimisation.history, columns=["run", "iteration", "condition_number"])


def design_summary_table(design: "TrajectoryDesign") -> pd.DataFrame:
    """Final and random-design condition numbers and the margin to every constraint
    (`<stem>_design_summary.csv`: columns quantity, value)."""
    randoms = design.optimisation.random_condition_numbers
    rows = [{"quantity": "condition_number", "value": design.optimisation.condition_number},
            {"quantity": "random_feasible_median_condition_number",
             "value": float(np.median(randoms)) if randoms.size else float("nan")},
            {"quantity": "random_feasible_designs", "value": float(randoms.size)}]
    rows += [{"quantity": f"margin_{name}", "value": float(m)} for name, m in zip(MARGIN_NAMES, design.margins)]
    rows.append({"quantity": f"binding_constraint_{design.binding_constraint}", "value": float(design.margins.min())})
    return pd.DataFrame(rows)


def write_tracking(out: ArtefactWriter, evaluation: "FeedforwardEvaluation", preset: MachinePreset) -> None:
    """The tracking artefact (kind "tracking"): times, phase masks, and per variant the errors
    e = desired - actual of the true and measured lengths, the path error and the feedforward."""
    out.dataset("time", evaluation.time, "s", "sample times")
    out.dataset("moving", evaluation.moving.astype(np.uint8), "1", "1 where the desired motion moves")
    out.dataset("constant_velocity", evaluation.constant_velocity.astype(np.uint8), "1",
                "1 in the constant-velocity phase")
    for variant, run in evaluation.runs.items():
        out.dataset(f"{variant}/error_true", run.error_true, "m", "desired minus true strut length")
        out.dataset(f"{variant}/error_measured", run.error_measured, "m", "desired minus measured strut length")
        out.dataset(f"{variant}/path_error", run.path_error, "m", "Cartesian path error of the measured pose")
        out.dataset(f"{variant}/feedforward", run.feedforward, "N", "feedforward strut forces")
    write_machine_identity(out, preset)
