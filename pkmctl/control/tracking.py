"""Tracking errors of a closed-loop run against its desired motion (SI units)."""
from __future__ import annotations

import numpy as np

from pkmctl.machine.kinematics import forward_kinematics
from pkmctl.machine.model import MachineModel

CONSTANT_SPEED_TOLERANCE = 0.01  # relative: the constant-velocity phase is within 1 % of the top speed


def motion_phases(twist: np.ndarray, length_rates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(moving, constant_velocity) masks (N,): where any strut moves, and where the platform's path
    speed stays within 1 % of its largest value (the circle's laps; a motion without a plateau
    has only its peak)."""
    moving = np.abs(length_rates).max(axis=1) > 1e-9
    speed = np.linalg.norm(twist[:, :3], axis=1)
    constant = moving & (speed >= (1 - CONSTANT_SPEED_TOLERANCE) * speed.max()) if speed.max() > 0 else moving
    return moving, constant


def path_error(model: MachineModel, measured_lengths: np.ndarray, desired_pose: np.ndarray) -> np.ndarray:
    """Cartesian path error (N,) m: distance between the platform origin from forward kinematics of
    the measured lengths and the desired one."""
    pose = forward_kinematics(measured_lengths, model, desired_pose)
    return np.linalg.norm(pose[:, :3] - desired_pose[:, :3], axis=1)


def rms(x: np.ndarray, axis: int = 0) -> np.ndarray:
    return np.sqrt(np.mean(np.square(x), axis=axis))


def tracking_row(variant: str, strut: str, true_err: np.ndarray, meas_err: np.ndarray, moving: np.ndarray,
                 constant: np.ndarray) -> dict:
    """One row of the tracking table: RMS and largest error (m) of one strut (or the path) while the
    desired motion moves, on the true and the measured lengths, and on the true ones in the
    constant-velocity phase; `true_err`, `meas_err` (N,) m, masks (N,) bool."""
    return {"variant": variant, "strut": strut,
            "rms_true_m": float(rms(true_err[moving])), "max_true_m": float(np.abs(true_err[moving]).max()),
            "rms_measured_m": float(rms(meas_err[moving])), "max_measured_m": float(np.abs(meas_err[moving]).max()),
            "rms_true_constant_velocity_m": float(rms(true_err[constant])),
            "max_true_constant_velocity_m": float(np.abs(true_err[constant]).max())}
