"""Linear analysis of a hydraulic machine about a pose at rest (docs/hsp.md): its modal frequencies
from the cylinders' hydraulic stiffness and the mass matrix, and the linearised single axis of its
decoupled controller with that loop's margins (SI units; frequencies in Hz)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg

from pkmctl.machine.dynamics import inverse_dynamics, mass_matrix_and_bias
from pkmctl.machine.kinematics import inverse_kinematics
from pkmctl.machine.machine import Machine


@dataclass(frozen=True)
class Modes:
    """Modal frequencies (6,) Hz ascending, mode shapes (6, 6) (columns, twist coordinates, mass
    normalised: phi^T M phi = 1), the mass matrix M (6, 6), the strut Jacobian J (6, 6) (strut
    rates = J twist) and the cylinders' hydraulic stiffnesses K_h (6,) N/m at the pose."""

    frequencies: np.ndarray
    shapes: np.ndarray
    mass: np.ndarray
    jacobian: np.ndarray
    stiffness: np.ndarray


def static_pressures(machine: Machine, pose: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Piston positions y (6,) m, p_A and p_B (6,) Pa absolute of the nominal machine at rest at
    `pose` (home by default), the cylinders carrying the static load about the mean pressure."""
    model = machine.model
    pose = model.home_pose if pose is None else np.asarray(pose, dtype=float)
    force = inverse_dynamics(model, pose[None], np.zeros((1, 6)), np.zeros((1, 6)))[0]
    act = machine.actuator
    p_l = force / act.area
    y = inverse_kinematics(pose[None], model).lengths[0] - machine.home_lengths
    return y, act.mean_pressure() + 0.5 * p_l, act.mean_pressure() - 0.5 * p_l


def modal_frequencies(machine: Machine, pose: np.ndarray | None = None) -> Modes:
    """The six undamped modes of the nominal machine at rest at `pose` with every valve closed:
    K phi = omega^2 M phi with K = J^T diag(K_h) J, K_h = A^2 (beta(p_A) / V_A + beta(p_B) / V_B)."""
    model = machine.model
    pose = model.home_pose if pose is None else np.asarray(pose, dtype=float)
    mass, _, jac = mass_matrix_and_bias(model, pose[None], np.zeros((1, 6)))
    mass, jac = mass[0], jac[0]
    y, p_a, p_b = static_pressures(machine, pose)
    k_h = machine.actuator.hydraulic_stiffness(y, p_a, p_b)
    stiffness = jac.T @ np.diag(k_h) @ jac
    omega2, shapes = linalg.eigh(stiffness, mass)
    return Modes(np.sqrt(omega2) / (2 * np.pi), shapes, mass, jac, k_h)


@dataclass(frozen=True)
class AxisLoop:
    """The linearised single axis of the decoupled controller at mid stroke: frequency grid (Hz),
    loop gain L, sensitivity S = 1 / (1 + L), closed loop T = L / (1 + L) (complex (F,)), and the
    peaks |S|max, |T|max, the gain crossover (Hz) and phase margin (deg)."""

    frequency: np.ndarray
    loop: np.ndarray
    sensitivity_peak: float
    closed_loop_peak: float
    crossover_hz: float
    phase_margin_deg: float
    hydraulic_hz: float
    poles: np.ndarray  # closed-loop poles (1/s), the delay and hold as a Pade approximant
    least_damping: float  # the smallest damping ratio among the oscillatory poles (< 0: unstable)

    @property
    def stable(self) -> bool:
        return bool(np.all(self.poles.real < 0))


def axis_loop(machine: Machine, axis_mass: float | None = None,
              frequency: np.ndarray | None = None) -> AxisLoop:
    """One cylinder with mass `axis_mass` kg (default: the smallest diagonal element of the
    strut-space mass matrix J^-T M J^-1 at home), linearised at mid stroke and the mean pressure:

        y / x_v = K_q A / [(C s + K_c)(m s^2 + b s) + A^2 s],   p_L = (m s^2 + b s) y / A
        C = V_t / (4 beta), K_q = A v_0, K_c the leakage's flow-pressure coefficient

    the valve's second order, the controller's delay and zero-order hold e^(-s T d) (1 - e^(-s T)) / (s T),
    the high-passed pressure feedback closed as an inner loop, and the position gain."""
    act, ctrl, h = machine.actuator, machine.controller.decoupled, machine.controller.sample_time
    modes = modal_frequencies(machine)
    if axis_mass is None:
        jinv = np.linalg.inv(modes.jacobian)
        axis_mass = float(np.min(np.diag(jinv.T @ modes.mass @ jinv)))
    f = np.logspace(-1, np.log10(0.5 / h), 4000) if frequency is None else np.asarray(frequency, dtype=float)
    s = 2j * np.pi * f
    area, beta = act.area, act.bulk_modulus
    v_t = 2 * (act.dead_volume + area * act.half_stroke)
    c = v_t / (4 * beta)
    k_q = area * act.speed_at_load(0.0)
    k_c = act.internal_leakage  # leakage across the piston; the null leakage's is smaller
    b = float(act.viscous[0])
    wv, zv = 2 * np.pi * act.valve_frequency_hz, act.valve_damping
    valve = wv**2 / (s**2 + 2 * zv * wv * s + wv**2)
    denominator = (c * s + k_c) * (axis_mass * s**2 + b * s) + area**2 * s
    position = k_q * area / denominator
    pressure = position * (axis_mass * s**2 + b * s) / area
    delay = np.exp(-s * h * ctrl.delay_samples) * (1 - np.exp(-s * h)) / (s * h)
    wc = 2 * np.pi * ctrl.pressure_highpass_hz
    highpass = s / (s + wc)
    inner = 1 + ctrl.pressure_gain * highpass * delay * valve * pressure
    kx = ctrl.position_gain / act.speed_at_load(0.0)
    loop = kx * delay * valve * position / inner
    sens = 1 / (1 + loop)
    mag = np.abs(loop)
    cross = int(np.argmax(mag < 1.0)) if np.any(mag < 1.0) else len(f) - 1
    margin = 180.0 + np.degrees(np.angle(loop[cross]))
    omega_h = np.sqrt(area**2 / c / axis_mass)
    poles = _closed_loop_poles(axis_mass, b, c, k_c, area, k_q, wv, zv, (ctrl.delay_samples + 0.5) * h, wc,
                               ctrl.pressure_gain, kx)
    oscillatory = poles[np.abs(poles.imag) > 1e-6]
    damping = -oscillatory.real / np.abs(oscillatory)
    return AxisLoop(f, loop, float(np.abs(sens).max()), float(np.abs(loop * sens).max()), float(f[cross]),
                    float((margin + 180.0) % 360.0 - 180.0), float(omega_h / (2 * np.pi)), poles,
                    float(damping.min()) if damping.size else 1.0)


def _closed_loop_poles(m, b, c, k_c, area, k_q, wv, zv, delay, wc, kp, kx) -> np.ndarray:
    """Roots of 1 + kp HP D G_v P_p + kx D G_v P_y = 0 (the characteristic polynomial, every transfer
    function a ratio of polynomials, the delay D = exp(-s delay) as its (3, 3) Pade approximant)."""
    P = np.polynomial.Polynomial
    x = delay
    pade_num = P([120, -60 * x, 12 * x**2, -x**3])
    pade_den = P([120, 60 * x, 12 * x**2, x**3])
    valve_den = P([wv**2, 2 * zv * wv, 1.0])
    plant_den = P([k_c, c]) * P([0.0, b, m]) + P([0.0, area**2])
    highpass_den = P([wc, 1.0])
    char = (pade_den * valve_den * plant_den * highpass_den
            + kp * P([0.0, 1.0]) * pade_num * wv**2 * k_q * P([0.0, b, m])
            + kx * highpass_den * pade_num * wv**2 * k_q * area)
    return char.roots()
