"""Layout of the trajectory artefact (kind "trajectory", written by `pkmctl design-trajectory`).

N samples at the controller rate: time (N,) s; pose (N, 6) m, rad; pose_dot, pose_ddot (N, 6) its
time derivatives; twist, twist_dot (N, 6) m/s, rad/s and m/s^2, rad/s^2 (world frame); lengths,
length_rates, length_accelerations (N, 6) m, m/s, m/s^2 (nominal inverse kinematics);
nominal_forces (N, 6) N (nominal rigid body and friction, as checked against the force limit).
Root attributes: description, sample_time; a Fourier trajectory's `/excitation` (fundamental_hz,
harmonics, window_start, window_end s); an optimised excitation's `/design` (its coefficients and
condition numbers) and, beside the artefact, its two design tables (CSV).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pkmctl.artefacts import ArtefactWriter, open_artefact, read_attribute
from pkmctl.errors import PkmUserError
from pkmctl.identification.excitation import MARGIN_NAMES
from pkmctl.layouts.fields import Field, check_machine, read_fields, write_fields, write_machine_identity
from pkmctl.machine.machine import Machine

if TYPE_CHECKING:
    import pandas as pd

    from pkmctl.trajectory.design import TrajectoryDesign

TRAJECTORY = {
    "time": Field("time", "s", "time", ("N",)),
    "pose": Field("pose", "m, m, m, rad, rad, rad", "platform pose x, y, z, roll, pitch, yaw", ("N", 6)),
    "pose_dot": Field("pose_dot", "m/s, rad/s", "time derivative of the pose coordinates", ("N", 6)),
    "pose_ddot": Field("pose_ddot", "m/s^2, rad/s^2", "second time derivative of the pose coordinates", ("N", 6)),
    "twist": Field("twist", "m/s, rad/s", "platform twist (v, omega), world frame", ("N", 6)),
    "twist_dot": Field("twist_dot", "m/s^2, rad/s^2", "time derivative of the twist", ("N", 6)),
    "lengths": Field("lengths", "m", "strut lengths", ("N", 6)),
    "length_rates": Field("length_rates", "m/s", "strut velocities", ("N", 6)),
    "length_accelerations": Field("length_accelerations", "m/s^2", "strut accelerations", ("N", 6)),
    "nominal_forces": Field("nominal_forces", "N", "strut forces of the nominal model (rigid body and friction)",
                            ("N", 6)),
}
DESIGN = {
    "a": Field("design/a", "m, rad", "sine coefficients (6, n)", (6, "n")),
    "b": Field("design/b", "m, rad", "cosine coefficients (6, n)", (6, "n")),
    "offset": Field("design/offset", "m, rad", "pose the motion oscillates about", (6,)),
}


@dataclass(frozen=True)
class TrajectoryRecord:
    """A desired motion with its strut-space image (fields and units: `TRAJECTORY`), its
    description, and the Fourier excitation it is, if it is one."""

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


def write_trajectory(out: ArtefactWriter, record: TrajectoryRecord, machine: Machine) -> None:
    write_fields(out, TRAJECTORY, {key: getattr(record, key) for key in TRAJECTORY})
    out.attrs("/", description=record.description, sample_time=float(machine.controller.sample_time))
    if record.excitation is not None:
        ex = record.excitation
        out.attrs("/excitation", fundamental_hz=ex.fundamental_hz, harmonics=ex.harmonics,
                  window_start=ex.window[0], window_end=ex.window[1])
    write_machine_identity(out, machine)


def read_trajectory(path: Path, machine: Machine) -> TrajectoryRecord:
    """Read and check a trajectory artefact made for `machine`."""
    with open_artefact(path, "trajectory") as f:
        check_machine(path, f, machine, "trajectory")
        data = read_fields(f, path, TRAJECTORY)
        description = read_attribute(f, "description", str, default="")
        excitation = _read_excitation(f, path, data["time"]) if "excitation" in f else None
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


def write_design(out: ArtefactWriter, design: "TrajectoryDesign") -> None:
    """The optimised excitation's series and condition numbers, group `/design` of its trajectory."""
    spec, optimisation = design.spec, design.optimisation
    write_fields(out, DESIGN, {key: np.asarray(getattr(spec, key)) for key in DESIGN})
    randoms = optimisation.random_condition_numbers
    out.attrs("/design", condition_number=optimisation.condition_number,
              random_median_condition_number=float(np.median(randoms)) if randoms.size else -1.0)


def design_history_table(design: "TrajectoryDesign") -> pd.DataFrame:
    """The condition number per optimiser run and iteration (`<stem>_design.csv`)."""
    import pandas as pd  # here: only a design's tables need it, and its import costs a third of a second
    return pd.DataFrame(design.optimisation.history, columns=["run", "iteration", "condition_number"])


def design_summary_table(design: "TrajectoryDesign") -> pd.DataFrame:
    """Final and random-design condition numbers and the margin to every constraint
    (`<stem>_design_summary.csv`: columns quantity, value)."""
    import pandas as pd
    randoms = design.optimisation.random_condition_numbers
    rows = [{"quantity": "condition_number", "value": design.optimisation.condition_number},
            {"quantity": "random_feasible_median_condition_number",
             "value": float(np.median(randoms)) if randoms.size else float("nan")},
            {"quantity": "random_feasible_designs", "value": float(randoms.size)}]
    rows += [{"quantity": f"margin_{name}", "value": float(m)} for name, m in zip(MARGIN_NAMES, design.margins)]
    rows.append({"quantity": f"binding_constraint_{design.binding_constraint}", "value": float(design.margins.min())})
    return pd.DataFrame(rows)


def read_design_figures(path: Path) -> dict[str, float]:
    """The numeric attributes of an excitation's `/design` group (condition numbers), empty for a
    trajectory that was not optimised."""
    with open_artefact(path, "trajectory") as f:
        if "design" not in f:
            return {}
        return {key: read_attribute(f, key, float, "/design") for key, value in f["design"].attrs.items()
                if isinstance(value, (int, float, np.number)) and not isinstance(value, (bool, np.bool_))}
