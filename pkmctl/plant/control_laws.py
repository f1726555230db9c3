"""The controller seam: the feedback law of the sampled closed loop, per kind.

Sensing (noise, quantisation, the filtered rate) and the command limit are the kernel's; a law turns
the strut errors, and if it needs them the actuators' continuous states x (a hydraulic cylinder's
chamber pressures, to which the law adds its own sensor noise), into the command. A law is a
NamedTuple of its numbers and an implementation of `command`, registered with `register_law` (see
pkmctl.plant.seam); decentralised PD, computed-force feedback and the hydraulic cylinders' decoupled
axis controller are built in.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pkmctl.plant.seam import register


def command(law, n, error, error_rate, feedforward, x, out):
    """out (6,): the command of sample n before the command limit (N for a force-controlled drive,
    the normalised valve command for a valve), from the strut errors (6,) m, their rates (6,) m/s,
    the sample's feedforward (6,) N and the actuators' continuous state x (state_size,) at the
    sample (true values: a law that measures them adds its sensors' noise)."""


def register_law(params_class: type, implementations: object) -> None:
    """Register `implementations.command` for the law parameters `params_class` (a NamedTuple class)."""
    register(params_class, implementations, (command,))


class DecentralisedPD(NamedTuple):
    """u_i = ff_i + kp e_i + kd e_dot_i per strut (kp N/m, kd N s/m)."""

    kp: float
    kd: float


class ComputedForce(NamedTuple):
    """u = ff + M_q(n) (kp e + kd e_dot): the PD scaled by the nominal strut-space mass matrix along
    the reference, strut_mass (N, 6, 6) kg."""

    kp: float
    kd: float
    strut_mass: np.ndarray


class DecoupledAxis(NamedTuple):
    """The decoupled single-axis controller of hydraulic cylinders (docs/hsp.md), per cylinder i:

        u_i = [kx e_i - kp HP(p_L,i - p_ref[n, i]) + command_ff[n, i]] / f_lin,i

    applied `delay` samples later. kx (1/m) on the strut error, kp (1/Pa) on the measured load
    pressure p_L = p_A - p_B (chamber pressures from x at pressure_a / pressure_b, plus
    pressure_noise (N, 12) Pa, A then B), HP a first-order high-pass of pole hp_pole, command_ff
    (N, 6) the feedforward in command units, and f_lin = sqrt(max(1 - sign(u) p_L / p_range, 0.1))
    when flow_linearisation (else 1). memory (6 (2 + max(delay, 1)),) holds the filter and the delay
    line and must start at zero."""

    kx: float
    kp: float
    hp_pole: float
    p_range: float
    flow_linearisation: bool
    delay: int
    pressure_a: int
    pressure_b: int
    command_ff: np.ndarray
    pressure_ref: np.ndarray
    pressure_noise: np.ndarray
    memory: np.ndarray


class _PD:
    @staticmethod
    def command(law, n, error, error_rate, feedforward, x, out):
        for i in range(6):
            out[i] = feedforward[i] + (law.kp * error[i] + law.kd * error_rate[i])


class _ComputedForce:
    @staticmethod
    def command(law, n, error, error_rate, feedforward, x, out):
        for i in range(6):
            u = feedforward[i]
            for j in range(6):
                u += law.strut_mass[n, i, j] * (law.kp * error[j] + law.kd * error_rate[j])
            out[i] = u


class _DecoupledAxis:
    @staticmethod
    def command(law, n, error, error_rate, feedforward, x, out):
        mem = law.memory
        for i in range(6):
            p_l = (x[law.pressure_a + i] + law.pressure_noise[n, i]) - (x[law.pressure_b + i] + law.pressure_noise[n, 6 + i])
            pe = p_l - law.pressure_ref[n, i]
            if n == 0:
                mem[6 + i] = pe
            mem[i] = law.hp_pole * (mem[i] + pe - mem[6 + i])
            mem[6 + i] = pe
            u = law.kx * error[i] - law.kp * mem[i] + law.command_ff[n, i]
            if law.flow_linearisation:
                r = 1.0 - p_l / law.p_range if u >= 0.0 else 1.0 + p_l / law.p_range
                u /= np.sqrt(max(r, 0.1))
            if law.delay == 0:
                out[i] = u
            else:
                slot = 12 + 6 * (n % law.delay) + i
                out[i] = mem[slot]
                mem[slot] = u


register_law(DecentralisedPD, _PD)
register_law(ComputedForce, _ComputedForce)
register_law(DecoupledAxis, _DecoupledAxis)
