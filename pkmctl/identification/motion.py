"""Platform motion recovered from measured strut lengths: the states where the model is evaluated.

Forward kinematics of the Hall readings gives poses; their velocities and accelerations come from
one of two routes:
- "fourier": a least-squares Fourier series of the excitation's form (its fundamental, `harmonics`
  harmonics) over its whole periods, differentiated analytically (eq. 10);
- "zero_phase": a forward-backward Butterworth low-pass and central differences, the cutoff chosen
  for the sensor noise.
A force held over [t_k, t_k + T) (its mean is what the current sensor reports) belongs to the model
evaluated at t_k + T/2, so the states are evaluated there.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pkmctl.identification.derivatives import fourier_fit, zero_phase_derivatives
from pkmctl.machine.kinematics import forward_kinematics, inverse_kinematics, pose_rates_to_twist
from pkmctl.machine.model import MachineModel
from pkmctl.records import FourierExcitation


@dataclass(frozen=True)
class MotionEstimate:
    """States at the M evaluation times, with the forces measured there (SI units).

    rows (M,) index the measurement's samples used; time (M,) the evaluation times t_k + T/2;
    pose, twist, twist_dot (M, 6); rates (M, 6) strut speeds m/s; forces (M, 6) N."""

    route: str
    rows: np.ndarray
    time: np.ndarray
    pose: np.ndarray
    twist: np.ndarray
    twist_dot: np.ndarray
    rates: np.ndarray
    forces: np.ndarray


def pose_noise_rms(model: MachineModel, length_noise: float) -> np.ndarray:
    """RMS (6,) of the pose noise that white strut-length noise of `length_noise` m causes at home."""
    jac = inverse_kinematics(model.home_pose[None], model).jacobian[0]
    jinv = np.linalg.inv(jac)
    return np.sqrt(np.sum(jinv**2, axis=1)) * length_noise


def estimate_motion(model: MachineModel, time: np.ndarray, lengths: np.ndarray, forces: np.ndarray,
                    route: str, *, excitation: FourierExcitation | None = None, harmonics: int | None = None,
                    cutoff_hz: float | None = None, length_noise: float = 0.0) -> MotionEstimate:
    """The motion of a measurement by `route` (see the module docstring).

    The Fourier route needs `excitation` and uses `harmonics` (default: the excitation's own; more
    harmonics hold more of the closed loop's response to unmodelled effects, such as the motors'
    force ripple, but feed more sensor noise into the regressor, which biases the estimate);
    the zero-phase route uses `cutoff_hz`, or one chosen for `length_noise` (m RMS)."""
    step = float(time[1] - time[0])
    poses = forward_kinematics(lengths, model, model.home_pose)
    if route == "fourier":
        if excitation is None:
            raise ValueError("the Fourier route needs the excitation's fundamental and window")
        fit = fourier_fit(time, poses, excitation.fundamental_hz,
                          harmonics or excitation.harmonics, excitation.window)
        rows = np.flatnonzero(fit.mask)
        t_eval = time[rows] + 0.5 * step
        pose, pose_dot, pose_ddot = fit.shifted(0.5 * step)
    else:
        noise = pose_noise_rms(model, length_noise) if cutoff_hz is None else None
        smooth, d1, d2 = zero_phase_derivatives(time, poses, cutoff_hz, noise_rms=noise)
        rows = np.arange(len(time) - 1)
        t_eval = time[rows] + 0.5 * step
        # At the middle of each hold interval: cubic Hermite midpoints of the smoothed motion.
        pose = 0.5 * (smooth[:-1] + smooth[1:]) - 0.125 * step * (d1[1:] - d1[:-1])
        pose_dot = 0.5 * (d1[:-1] + d1[1:]) - 0.125 * step * (d2[1:] - d2[:-1])
        pose_ddot = 0.5 * (d2[:-1] + d2[1:])
    twist, twist_dot = pose_rates_to_twist(pose, pose_dot, pose_ddot)
    rates = inverse_kinematics(pose, model).rates(twist)
    return MotionEstimate(route, rows, t_eval, pose, twist, twist_dot, rates, forces[rows])
