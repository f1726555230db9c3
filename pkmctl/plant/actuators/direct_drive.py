"""The linear direct drive (PaLiDA's actuator): a current-controlled linear motor on a guided slider.

Force along the strut (docs/machine-model.md, Drive and friction):

    F = F_c + (F_k - F_c) e(t)  +  sum_c A_c sin(2 pi l / P_c + phi_ic)  -  F_friction(l_dot)  -  k_cable (l - l_home)

with the current loop's lag e(t) = exp(-(t - t_k) / tau) from the force at the sample F_k (the hold
state), force ripple of the magnets, viscous + smoothed Coulomb/Stribeck friction, and the cable
chain's spring. The force sensor (the motor current) reads the force averaged over the hold interval.
Effects: coulomb, stribeck, force_ripple, current_loop, cable_drag, each switchable.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numba as nb
import numpy as np

from pkmctl.plant.actuators import register_kind

KIND = "direct_drive"
EFFECTS = ("coulomb", "stribeck", "force_ripple", "current_loop", "cable_drag")
_JIT = dict(cache=True, nogil=True, error_model="numpy")


class DirectDriveParams(NamedTuple):
    """The kernel's numbers of six direct drives (SI); an effect switched off has its value 0 or
    its flag False."""

    viscous: np.ndarray  # (6,) N s/m
    coulomb: np.ndarray  # (6,) N
    static: np.ndarray  # (6,) N, the Stribeck peak
    stribeck_velocity: float  # m/s
    sign_velocity: float  # m/s, tanh smoothing of the sign
    dry_friction: bool
    stribeck: bool
    lag_time_constant: float  # s, 0: no current-loop lag
    ripple_amplitude: np.ndarray  # (C,) N
    ripple_period: np.ndarray  # (C,) m
    ripple_phase: np.ndarray  # (6, C) rad
    cable_stiffness: float  # N/m
    home_lengths: np.ndarray  # (6,) m, where the cable spring is relaxed


@dataclass(frozen=True)
class DirectDrive:
    """Six linear direct drives with their truth effects (SI units); `enabled` names the effects on."""

    viscous: np.ndarray  # (6,) N s/m
    coulomb: np.ndarray  # (6,) N
    sign_smoothing_velocity: float  # m/s
    static: float  # N
    stribeck_velocity: float  # m/s
    ripple_amplitude: np.ndarray  # (C,) N
    ripple_period: np.ndarray  # (C,) m
    ripple_phase: np.ndarray  # (6, C) rad, drawn from the truth seed
    time_constant: float  # s, current loop
    cable_stiffness: float  # N/m
    enabled: frozenset[str]

    kind = KIND
    EFFECTS = EFFECTS
    hold_size = 6  # the produced force at the sample, N
    state_size = 0

    def with_effects(self, effects: dict[str, bool]) -> "DirectDrive":
        """These drives with the named effects switched on or off."""
        on = {name for name, value in effects.items() if value}
        return replace(self, enabled=(self.enabled - set(effects)) | on)

    def kernel_params(self, home_lengths: np.ndarray) -> DirectDriveParams:
        """The numbers the kernel reads, the switched-off effects zeroed."""
        on = self.enabled
        ripple = "force_ripple" in on
        count = len(self.ripple_amplitude) if ripple else 0
        return DirectDriveParams(
            viscous=_c(self.viscous), coulomb=_c(self.coulomb),
            static=self.static * np.ones(6) if "stribeck" in on else _c(self.coulomb),
            stribeck_velocity=float(self.stribeck_velocity), sign_velocity=float(self.sign_smoothing_velocity),
            dry_friction="coulomb" in on, stribeck="stribeck" in on,
            lag_time_constant=float(self.time_constant) if "current_loop" in on else 0.0,
            ripple_amplitude=_c(self.ripple_amplitude[:count]), ripple_period=_c(self.ripple_period[:count]),
            ripple_phase=_c(self.ripple_phase[:, :count]),
            cable_stiffness=float(self.cable_stiffness) if "cable_drag" in on else 0.0,
            home_lengths=_c(home_lengths),
        )


def from_preset(preset) -> DirectDrive:
    """The drives of a validated machine preset (its `friction` and the drive effects of `truth`)."""
    truth = preset.truth
    components = truth.force_ripple.components
    rng = np.random.default_rng(np.random.SeedSequence(truth.seed).spawn(2)[1])
    return DirectDrive(
        viscous=preset.friction.viscous * np.ones(6), coulomb=preset.friction.coulomb * np.ones(6),
        sign_smoothing_velocity=truth.coulomb.sign_smoothing_velocity,
        static=truth.stribeck.static, stribeck_velocity=truth.stribeck.stribeck_velocity,
        ripple_amplitude=np.array([c.amplitude for c in components], dtype=float),
        ripple_period=np.array([c.period for c in components], dtype=float),
        ripple_phase=rng.uniform(0.0, 2.0 * np.pi, size=(6, len(components))),
        time_constant=truth.current_loop.time_constant, cable_stiffness=truth.cable_drag.stiffness,
        enabled=frozenset(name for name in EFFECTS if getattr(truth, name).enabled),
    )


def _c(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


# --- the compiled force law -----------------------------------------------------------------------

@nb.njit(**_JIT)
def strut_friction(v, viscous, coulomb, static, v_stribeck, v_sign, dry_on, stribeck_on):
    """Friction force (N) opposing strut velocity v (m/s): viscous + smoothed Coulomb/Stribeck
    (docs/machine-model.md, Drive and friction)."""
    f = viscous * v
    if dry_on:
        level = coulomb
        if stribeck_on:
            level += (static - coulomb) * np.exp(-(v / v_stribeck) ** 2)
        f += level * np.tanh(v / v_sign)
    return f


@nb.njit(**_JIT)
def _phi(k, z):
    """phi_k(z) = sum_j z^j / (j + k)!, the exponential-integrator functions (phi_0 = exp)."""
    if abs(z) < 1.0:
        term = 1.0
        for j in range(1, k + 1):
            term /= j
        total = term
        for j in range(1, 30):
            term *= z / (j + k)
            total += term
        return total
    value = np.exp(z)
    fact = 1.0
    for j in range(k):
        value = (value - 1.0 / fact) / z
        fact *= j + 1
    return value


@nb.njit(**_JIT)
def lag_stage_values(t0, dt, tau):
    """Stage values (e1, e2, e3, e4) of the lag transient exp(-t / tau) for one classical RK4 step
    over [t0, t0 + dt]. For a force f(t) acting on a double integrator, RK4 gives the velocity
    change dt (e1 + 2 e2 + 2 e3 + e4) / 6 and the position change dt^2 (e1 + e2 + e3) / 6 (with
    e2 = e3). These values make both exact for the transient, whose time constant is shorter than a
    sample, through its moments m0 = int_0^dt e / dt and m1 = int_0^dt (dt - s) e / dt^2, both
    exp(-t0 / tau) phi_k(-dt / tau):
        e1 = e(t0),  e2 = e3 = 3 m1 - e1 / 2,  e4 = 6 m0 - 12 m1 + e1.
    For a polynomial of degree <= 2 they are its values at the RK4 nodes, so the method keeps its
    order; sampling exp(-t / tau) at the nodes instead gives a large quadrature error. See
    docs/machine-model.md, Integrator."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    base = np.exp(-t0 / tau)
    z = -dt / tau
    m0, m1 = base * _phi(1, z), base * _phi(2, z)
    e1 = base
    e2 = 3.0 * m1 - 0.5 * e1
    return e1, e2, e2, 6.0 * m0 - 12.0 * m1 + e1


class _Implementation:
    """The seam functions of the direct drive (see pkmctl.plant.actuators)."""

    @staticmethod
    def hold_start(p, hold, x, f_cmd):
        for i in range(6):
            hold[i] = f_cmd[i]

    @staticmethod
    def substep_begin(p, hold, t0, dt, weights):
        e1, e2, e3, e4 = lag_stage_values(t0, dt, p.lag_time_constant)
        weights[0], weights[1], weights[2], weights[3] = e1, e2, e3, e4

    @staticmethod
    def strut_force(p, hold, x, f_cmd, weights, stage, lengths, rates, out):
        decay = weights[stage]
        for i in range(6):
            f = f_cmd[i] + (hold[i] - f_cmd[i]) * decay
            for c in range(p.ripple_amplitude.shape[0]):
                f += p.ripple_amplitude[c] * np.sin(2.0 * np.pi * lengths[i] / p.ripple_period[c] + p.ripple_phase[i, c])
            f -= strut_friction(rates[i], p.viscous[i], p.coulomb[i], p.static[i], p.stribeck_velocity,
                                p.sign_velocity, p.dry_friction, p.stribeck)
            f -= p.cable_stiffness * (lengths[i] - p.home_lengths[i])
            out[i] = f

    @staticmethod
    def state_derivative(p, hold, x, f_cmd, lengths, rates, out):
        return None

    @staticmethod
    def sample_end(p, hold, x, f_cmd, sample_time):
        tau = p.lag_time_constant
        decay = np.exp(-sample_time / tau) if tau > 0.0 else 0.0
        for i in range(6):
            hold[i] = f_cmd[i] + (hold[i] - f_cmd[i]) * decay

    @staticmethod
    def sensed_force(p, hold, x, f_cmd, sample_time, out):
        tau = p.lag_time_constant
        mean = tau / sample_time * (1.0 - np.exp(-sample_time / tau)) if tau > 0.0 else 0.0
        for i in range(6):
            out[i] = f_cmd[i] + (hold[i] - f_cmd[i]) * mean

    @staticmethod
    def rate_slopes(p, rates, out):
        if not p.dry_friction:
            return False
        for i in range(6):
            peak = p.static[i] if p.stribeck else p.coulomb[i]
            x = min(abs(rates[i]) / p.sign_velocity, 30.0)
            out[i] = np.sqrt(p.viscous[i] + peak / p.sign_velocity / np.cosh(x) ** 2)
        return True


register_kind(DirectDriveParams, _Implementation)
