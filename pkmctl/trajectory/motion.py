"""A desired platform motion in strut space, and its check against every limit of the machine."""
from __future__ import annotations

import numpy as np

from pkmctl.errors import PkmUserError
from pkmctl.machine.dynamics import inverse_dynamics
from pkmctl.machine.kinematics import (clearance_violations, inverse_kinematics, pose_rates_to_twist, strut_accelerations,
                                      workspace_violations)
from pkmctl.layouts.trajectory import TrajectoryRecord
from pkmctl.trajectory import TrajectorySamples
from pkmctl.machine.machine import Machine

MAX_LISTED = 5


def nominal_strut_forces(machine: Machine, pose: np.ndarray, twist: np.ndarray, twist_dot: np.ndarray,
                         rates: np.ndarray) -> np.ndarray:
    """Strut forces (N, 6) N of the nominal model: rigid bodies, viscous and Coulomb friction (exact
    sign; docs/machine-model.md, Drive and friction)."""
    model = machine.model
    rigid = inverse_dynamics(model, pose, twist, twist_dot)
    return rigid + model.viscous * rates + model.coulomb * np.sign(rates)


def strut_motion(machine: Machine, samples: TrajectorySamples) -> TrajectoryRecord:
    """The trajectory with twist, strut lengths, rates, accelerations and nominal forces. Where they
    cannot be computed (a singular pose, numbers that overflow) they are NaN, which `check_motion`
    refuses, naming the first such sample."""
    with np.errstate(all="ignore"):
        twist, twist_dot = pose_rates_to_twist(samples.pose, samples.pose_dot, samples.pose_ddot)
        kin = inverse_kinematics(samples.pose, machine.model)
        rates = kin.rates(twist)
        accelerations = strut_accelerations(kin, twist, twist_dot)
        try:
            forces = nominal_strut_forces(machine, samples.pose, twist, twist_dot, rates)
        except np.linalg.LinAlgError:  # a singular mass matrix or Jacobian somewhere on the motion
            forces = np.full_like(rates, np.nan)
    return TrajectoryRecord(samples.time, samples.pose, samples.pose_dot, samples.pose_ddot, twist, twist_dot,
                            kin.lengths, rates, accelerations, forces, samples.description)


def check_motion(machine: Machine, record: TrajectoryRecord, force_margin: float) -> None:
    """Raise PkmUserError listing where the motion leaves the workspace or exceeds a limit: stroke,
    cardan and ball-joint ranges, the clearance between legs and the platform's box (where the
    machine states them), Jacobian conditioning, strut speed and acceleration, and the nominal
    forces against `force_margin` times the force limit."""
    _refuse_non_finite(record, ("pose", "twist", "twist_dot", "lengths", "length_rates", "length_accelerations"))
    with np.errstate(all="ignore"):
        kin = inverse_kinematics(record.pose, machine.model)
        found = [v.describe(record.time) for v in
                 workspace_violations(kin, machine.limits, record.length_rates, record.length_accelerations)
                 + clearance_violations(record.pose, machine.model, machine.limits)]
    if not found:
        _refuse_non_finite(record, ("nominal_forces",))
    bound = force_margin * machine.limits.force_max
    excess = np.abs(record.nominal_forces) > bound
    for strut in np.flatnonzero(excess.any(axis=0)):
        n = int(np.argmax(excess[:, strut]))
        found.append(f"sample {n} (t = {record.time[n]:.4f} s), strut {strut + 1}: nominal force "
                     f"{record.nominal_forces[n, strut]:.1f} N beyond {bound:.1f} N "
                     f"({force_margin:g} of the {machine.limits.force_max:g} N limit)")
    if found:
        more = f" (and {len(found) - MAX_LISTED} more)" if len(found) > MAX_LISTED else ""
        raise PkmUserError("the trajectory is infeasible: " + "; ".join(found[:MAX_LISTED]) + more)


def _refuse_non_finite(record: TrajectoryRecord, names: tuple[str, ...]) -> None:
    for name in names:
        bad = ~np.isfinite(getattr(record, name)).all(axis=1)
        if bad.any():
            n = int(np.argmax(bad))
            raise PkmUserError(f"the trajectory is infeasible: sample {n} (t = {record.time[n]:.4f} s): its "
                               f"{name.replace('_', ' ')} cannot be computed (a singular pose of the machine, or "
                               "a motion or preset whose numbers overflow)")
