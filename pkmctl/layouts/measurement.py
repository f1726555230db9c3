"""Layout of the measurement artefact (kind "measurement", written by `pkmctl simulate` and
`pkmctl import-measurements`).

time (N,) s; measured/lengths (Hall sensors) m, measured/forces (motor current) N, and optionally
measured/commanded_forces N, measured/reference_lengths m, measured/feedforward N, each (N, 6);
a simulation only: truth/pose, truth/twist, truth/twist_dot, truth/lengths, truth/length_rates,
truth/disturbance (N, 6), diagnostics/substeps (N,), diagnostics/saturated (N, 6). Root
attributes: sample_time s and the machine's identity.

A machine whose actuators have their own command and states (hydraulic cylinders) writes, instead
of measured/commanded_forces, its measured/valve_commands (N, 6) (normalised, in [-1, 1], positive
opening supply to chamber A, which extends the strut), its measured chamber pressures
measured/pressure_a and measured/pressure_b (N, 6) Pa, and its continuous states under truth/
(truth/spool_position, truth/spool_rate, truth/pressure_a, truth/pressure_b). Pressures are
absolute, in Pa; the load pressure p_L = p_A - p_B is positive when it pushes the strut out; each
pressure dataset's long name and the root attribute pressure_convention say so.

A run in which a safety monitor tripped (docs/safety.md) runs on through its controlled stop, every
dataset to the stop's last sample (the time axis then ends there, or goes beyond the trajectory's
end), measured/reference_lengths the stop's reference from the trip on, and writes the group
safety/: its attributes monitor (the name), strut (1-6, 0 for the platform or the supply) and
stop_complete (1: at rest at home within the time limit), and datasets trip_time, stop_end_time
(s), value and threshold (the monitor's units), the state at the trip safety/at_trip/* (the truth
and measured signals' rows at the trip sample, their units as theirs), and diagnostics/stopping
(N,), 1 from the trip on.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from pkmctl.artefacts import ArtefactWriter, open_artefact
from pkmctl.layouts.fields import Field, check_machine, read_field, read_fields, write_fields, write_machine_identity
from pkmctl.machine.machine import Machine

TIME = Field("time", "s", "sample times", ("N",))
MEASURED = {
    "lengths": Field("measured/lengths", "m", "strut lengths from the Hall sensors", ("N", 6)),
    "forces": Field("measured/forces", "N", "strut forces from motor current, mean over each hold interval", ("N", 6)),
    "commanded_forces": Field("measured/commanded_forces", "N", "force commands held over each sample (after saturation)",
                              ("N", 6)),
    "reference_lengths": Field("measured/reference_lengths", "m", "strut length reference of the controller", ("N", 6)),
    "feedforward": Field("measured/feedforward", "N", "feedforward strut forces", ("N", 6)),
}
REQUIRED_MEASURED = ("lengths", "forces")
TRUTH = {
    "pose": Field("truth/pose", "m, m, m, rad, rad, rad", "true platform pose at the samples", ("N", 6)),
    "twist": Field("truth/twist", "m/s, rad/s", "true platform twist at the samples", ("N", 6)),
    "twist_dot": Field("truth/twist_dot", "m/s^2, rad/s^2",
                       "true twist derivative at the samples, under that sample's command", ("N", 6)),
    "lengths": Field("truth/lengths", "m", "true strut lengths", ("N", 6)),
    "length_rates": Field("truth/length_rates", "m/s", "true strut velocities", ("N", 6)),
    "disturbance": Field("truth/disturbance", "N", "random exogenous strut force", ("N", 6)),
}
PRESSURE_CONVENTION = "absolute pressure in Pa; load pressure p_L = p_A - p_B, positive when it pushes the strut out"
HYDRAULIC_MEASURED = {
    "valve_commands": Field("measured/valve_commands", "1", "valve commands held over each sample (after the limit), "
                            "normalised to [-1, 1], positive opens supply to chamber A (extends the strut)", ("N", 6)),
    "pressure_a": Field("measured/pressure_a", "Pa", "chamber A pressure, measured (with the transducer's noise); "
                        + PRESSURE_CONVENTION, ("N", 6)),
    "pressure_b": Field("measured/pressure_b", "Pa", "chamber B pressure, measured (with the transducer's noise); "
                        + PRESSURE_CONVENTION, ("N", 6)),
}
DIAGNOSTICS = {
    "substeps": Field("diagnostics/substeps", "1", "RK4 sub-steps after each sample", ("N",)),
    "saturated": Field("diagnostics/saturated", "1", "1 where the command was clipped", ("N", 6)),
}
SAFETY = {
    "trip_time": Field("safety/trip_time", "s", "time the safety monitor tripped (the controlled stop's start)", ()),
    "stop_end_time": Field("safety/stop_end_time", "s", "time of the last sample: the controlled stop complete, "
                           "or its time limit or a stroke end reached", ()),
    "stopping": Field("diagnostics/stopping", "1", "1 from the safety trip on: the controlled stop", ("N",)),
}


@dataclass(frozen=True)
class MeasurementRecord:
    """What a machine measured (fields and units: `MEASURED`); `truth` (fields: `TRUTH`) is None when
    read without it or absent."""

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


@dataclass(frozen=True)
class HydraulicRecord:
    """What a hydraulic machine measured (`HYDRAULIC_MEASURED`): time (N,) s, lengths (N, 6) m (the
    piston positions plus the home lengths), valve_commands (N, 6) normalised, pressure_a and
    pressure_b (N, 6) Pa absolute, forces (N, 6) N = A (p_A - p_B) as measured; `blocked` when the
    pistons were clamped (a leakage test: the lengths do not move)."""

    time: np.ndarray
    lengths: np.ndarray
    valve_commands: np.ndarray
    pressure_a: np.ndarray
    pressure_b: np.ndarray
    forces: np.ndarray
    blocked: bool = False

    @classmethod
    def from_simulation(cls, result) -> "HydraulicRecord":
        """The measured signals of a `SimulationResult` of a hydraulic machine."""
        if result.measured_pressures is None:
            raise ValueError("the run has no chamber pressures: not a hydraulic machine")
        return cls(result.time, result.measured_lengths, result.commanded_forces, result.measured_pressures[:, :6],
                   result.measured_pressures[:, 6:], result.measured_forces)


def write_measured(out: ArtefactWriter, record: MeasurementRecord) -> None:
    """The time and the measured signals the record holds (the optional ones only if present)."""
    write_fields(out, {"time": TIME}, {"time": record.time})
    write_fields(out, MEASURED, {key: getattr(record, key) for key in MEASURED if getattr(record, key) is not None})


def write_measurement(out: ArtefactWriter, result, machine: Machine) -> None:
    """Write a `SimulationResult` as a measurement artefact, truth and diagnostics included."""
    record = MeasurementRecord.from_simulation(result)
    state_fields = getattr(machine.actuator, "STATE_FIELDS", ())
    if getattr(machine.actuator, "command_units", "N") != "N":  # not a force command: its own dataset
        record = replace(record, commanded_forces=None)
    write_measured(out, record)
    write_fields(out, TRUTH, record.truth)
    if result.measured_pressures is not None:
        write_fields(out, HYDRAULIC_MEASURED, {"valve_commands": result.commanded_forces,
                                               "pressure_a": result.measured_pressures[:, :6],
                                               "pressure_b": result.measured_pressures[:, 6:]})
        out.attrs("/", pressure_convention=PRESSURE_CONVENTION)
    if state_fields and result.actuator_state is not None:
        table = {name: Field(f"truth/{name}", units, long_name, ("N", 6)) for name, units, long_name in state_fields}
        write_fields(out, table, {name: result.actuator_state[:, 6 * k:6 * k + 6]
                                  for k, (name, _, _) in enumerate(state_fields)})
    write_fields(out, DIAGNOSTICS, {"substeps": result.substeps, "saturated": result.saturated.astype(np.uint8)})
    if result.trip is not None:
        write_trip(out, result, state_fields)
    out.attrs("/", sample_time=float(machine.controller.sample_time))
    write_machine_identity(out, machine)


def write_trip(out: ArtefactWriter, result, state_fields: tuple) -> None:
    """The safety/ group of a run whose monitor tripped (the module's docstring)."""
    trip = result.trip
    stopping = (np.arange(len(result.time)) >= trip.sample).astype(np.uint8)
    write_fields(out, SAFETY, {"trip_time": trip.time, "stop_end_time": trip.end_time, "stopping": stopping})
    for name, value in (("value", trip.value), ("threshold", trip.threshold)):
        out.dataset(f"safety/{name}", value, trip.units, f"the monitor's {name} at the trip")
    out.attrs("safety", monitor=trip.monitor, strut=int(trip.strut), stop_complete=int(trip.stop_complete))
    rows = {"truth/" + key: (getattr(result, attr), TRUTH[key]) for key, attr in
            (("pose", "true_pose"), ("twist", "true_twist"), ("lengths", "true_lengths"),
             ("length_rates", "true_rates"))}
    rows["measured/lengths"] = (result.measured_lengths, MEASURED["lengths"])
    rows["measured/reference_lengths"] = (result.reference_lengths, MEASURED["reference_lengths"])
    for k, (name, units, long_name) in enumerate(state_fields):
        rows[f"truth/{name}"] = (result.actuator_state[:, 6 * k:6 * k + 6], Field("", units, long_name, ("N", 6)))
    for path, (signal, field) in rows.items():
        out.dataset(f"safety/at_trip/{path}", signal[trip.sample], field.units, f"at the trip: {field.long_name}")


def read_measurement(path: Path, machine: Machine, with_truth: bool = False) -> MeasurementRecord:
    """Read and check a measurement artefact made for `machine`; the truth group only on request."""
    with open_artefact(path, "measurement") as f:
        check_machine(path, f, machine, "measurement")
        dims: dict[str, int] = {}
        time = read_field(f, path, TIME, dims)
        measured = read_fields(f, path, MEASURED, dims, keys=[key for key, field in MEASURED.items()
                                                               if key in REQUIRED_MEASURED or field.path in f])
        truth = read_fields(f, path, TRUTH, dims) if with_truth and "truth" in f else None
    return MeasurementRecord(time, truth=truth, **measured)


def read_hydraulic_measurement(path: Path, machine: Machine) -> HydraulicRecord:
    """Read and check the measured signals of a hydraulic machine's measurement artefact (blocked
    when its root attribute piston_blocked says so)."""
    with open_artefact(path, "measurement") as f:
        check_machine(path, f, machine, "measurement")
        dims: dict[str, int] = {}
        time = read_field(f, path, TIME, dims)
        measured = read_fields(f, path, MEASURED, dims, keys=list(REQUIRED_MEASURED))
        hydraulic = read_fields(f, path, HYDRAULIC_MEASURED, dims)
        blocked = bool(f.attrs.get("piston_blocked", False))
    return HydraulicRecord(time, measured["lengths"], forces=measured["forces"], blocked=blocked, **hydraulic)


def write_hydraulic_record(out: ArtefactWriter, record: HydraulicRecord, machine: Machine) -> None:
    """Write a `HydraulicRecord` (a blocked-piston test's, say) as a measurement artefact: time,
    measured lengths and forces, the valve commands and pressures, and the root attribute
    piston_blocked."""
    write_measured(out, MeasurementRecord(record.time, record.lengths, record.forces))
    write_fields(out, HYDRAULIC_MEASURED, {"valve_commands": record.valve_commands, "pressure_a": record.pressure_a,
                                           "pressure_b": record.pressure_b})
    out.attrs("/", pressure_convention=PRESSURE_CONVENTION, piston_blocked=bool(record.blocked),
              sample_time=float(machine.controller.sample_time))
    write_machine_identity(out, machine)
