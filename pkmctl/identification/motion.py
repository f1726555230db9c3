"""Platform motion recovered from measured strut lengths: the states where the model is evaluated.

Forward kinematics of the Hall readings gives poses; their velocities and accelerations come from
one of two routes:
- "fourier": a least-squares Fourier series of the excitation's form (its fundamental, `harmonics`
  harmonics) over its whole periods, differentiated analytically (eq. 10);
- "zero_phase": a forward-backward Butterworth low-pass and central differences, one cutoff for
  every coordinate: the one that minimises the predicted error of the platform's inertial force
  (`common_cutoff`, each coordinate weighted by the platform's mass or moment of inertia), or the
  one given. The measured forces and the model's regressor must go through the same filter
  (`parallel_filter`, for the fit and for predictions): the measured forces hold the inertia of the
  closed loop's vibrations above the cutoff, which the smoothed accelerations do not, and filtering
  both sides alike removes it from both (unfiltered, it biased the fit by up to 9 sigma).
A force held over [t_k, t_k + T) (its mean is what the current sensor reports) belongs to the model
evaluated at t_k + T/2, so the states are evaluated there.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pkmctl.identification.derivatives import common_cutoff, fourier_fit, zero_phase_derivatives, zero_phase_lowpass
from pkmctl.machine.kinematics import forward_kinematics, inverse_kinematics, pose_rates_to_twist
from pkmctl.machine.model import MachineModel
from pkmctl.layouts.trajectory import FourierExcitation


@dataclass(frozen=True)
class MotionEstimate:
    """States at the M evaluation times, with the forces measured there (SI units).

    rows (M,) index the measurement's samples used; time (M,) the evaluation times t_k + T/2;
    pose, twist, twist_dot (M, 6); rates (M, 6) strut speeds m/s; forces (M, 6) N as measured;
    filter_hz the cutoff of `parallel_filter` on the zero-phase route (None on the Fourier route)."""

    route: str
    rows: np.ndarray
    time: np.ndarray
    pose: np.ndarray
    twist: np.ndarray
    twist_dot: np.ndarray
    rates: np.ndarray
    forces: np.ndarray
    filter_hz: float | None = None
    edge: int = 0

    @property
    def interior(self) -> slice:
        """The rows away from the ends, where the zero-phase filter's end effects (`edge` rows, one
        time constant 1 / filter_hz) do not reach: the rows to fit and to validate on."""
        return slice(self.edge, len(self.time) - self.edge)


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
        if cutoff_hz is None:
            inertia = np.r_[np.full(3, model.platform_mass), np.diag(model.platform_inertia)]
            cutoff = common_cutoff(time, poses, pose_noise_rms(model, length_noise), inertia)
        else:
            cutoff = float(cutoff_hz)
        smooth, d1, d2 = zero_phase_derivatives(time, poses, cutoff)
        rows = np.arange(len(time) - 1)
        t_eval = time[rows] + 0.5 * step
        # At the middle of each hold interval: cubic Hermite midpoints of the smoothed motion.
        pose = 0.5 * (smooth[:-1] + smooth[1:]) - 0.125 * step * (d1[1:] - d1[:-1])
        pose_dot = 0.5 * (d1[:-1] + d1[1:]) - 0.125 * step * (d2[1:] - d2[:-1])
        pose_ddot = 0.5 * (d2[:-1] + d2[1:])
    twist, twist_dot = pose_rates_to_twist(pose, pose_dot, pose_ddot)
    rates = inverse_kinematics(pose, model).rates(twist)
    if route == "fourier":
        return MotionEstimate(route, rows, t_eval, pose, twist, twist_dot, rates, forces[rows])
    edge = min(int(np.ceil(1.0 / (cutoff * step))), len(rows) // 4)
    return MotionEstimate(route, rows, t_eval, pose, twist, twist_dot, rates, forces[rows], cutoff, edge)


def parallel_filter(signal: np.ndarray, motion: MotionEstimate) -> np.ndarray:
    """`signal` (M, ...) on the rows of `motion` (its forces, or a regressor) low-passed at the
    motion's filter_hz (unchanged on the Fourier route): apply it to measured and modelled forces
    alike."""
    if motion.filter_hz is None:
        return signal
    step = float(motion.time[1] - motion.time[0])
    return zero_phase_lowpass(signal, step, motion.filter_hz)


def score_block(motions: list[MotionEstimate]) -> int:
    """Samples per block of summed scores for the covariance (`fit`): 1 / (16 fc T) for rows
    low-passed at fc with sample time T, the smallest over the motions (3 at 20 Hz and 1 kHz); 1
    when no rows were filtered (Fourier route). The blocks are then sampled 4 times above the
    scores' band (up to 2 fc): unblocked, the prewhitening VAR of such oversampled scores is near a
    unit root (its recolouring amplifies round-off and overstated S five-fold on a short run); with
    blocks as long as the band allows (1 / (4 fc T)), too few remain and the sigmas came out 1.2 to
    1.6 times too small (benchmarks/study_logged_identification.py)."""
    blocks = [max(1, int(round(1.0 / (16.0 * m.filter_hz * (m.time[1] - m.time[0])))))
              for m in motions if m.filter_hz is not None]
    return min(blocks, default=1)
