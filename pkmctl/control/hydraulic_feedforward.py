"""Valve-command feedforward from the identified actuator model of a hydraulic machine (docs/hsp.md,
Actuator identification): the identified chamber equations and valve inverted along a reference.

Per cylinder, with the reference force F_ref (the controller's: `reference_forces`) as the load
pressure p_L = F_ref / A about the mean pressure (p_A = p_m + p_L / 2), the flow chamber A needs is

    Q_A = A l_ref' + V_A p_A' / (beta_0 g(p_A)) + C_i p_L,

the spool opening that passes it x = Q_A / (K s(p_s - p_A)) (Q_A > 0) or Q_A / (K s(p_A - p_T)),
and the command through the inverse of the valve's second order, u = x + 2 zeta x' / w + x'' / w^2,
advanced by the controller's computing delay. K, beta_0, w and C_i per cylinder are the identified
ones (a leakage not identified: the preset's). Where the flow reverses, the opening's slope jumps
(the orifice's root switches from the supply's drop to the tank's), and the valve's inverse makes a
spike of a few samples there (about 2 % of the samples of the standard regime beyond +-1: the kernel
clips them).
"""
from __future__ import annotations

import numpy as np

from pkmctl.identification.hydraulic import ActuatorIdentification
from pkmctl.machine.machine import Machine
from pkmctl.plant.simulate import Reference, reference_forces

__all__ = ["actuator_feedforward"]


def actuator_feedforward(machine: Machine, identified: ActuatorIdentification, ref: Reference) -> np.ndarray:
    """Valve commands (N, 6), normalised, along `ref` (the controller's reference, sampled at its
    sample time) from the identified cylinders. To use it in place of the decoupled controller's own
    feedforward, add it less the law's `command_ff` as the run's command excitation."""
    act, h = machine.actuator, machine.controller.sample_time
    lin = act.linear_below
    root = lambda dp: dp / np.sqrt(np.sqrt(dp * dp + lin * lin))  # noqa: E731  (the orifice's smoothed root)
    load = reference_forces(machine, ref) / act.area
    p_a = act.mean_pressure() + 0.5 * load
    v_a, _ = act.volumes(ref.lengths - machine.home_lengths)
    leakage = np.where(np.isnan(identified.internal_leakage), act.internal_leakage, identified.internal_leakage)
    compliance = act.bulk_modulus / (identified.bulk_modulus * act.bulk_at(p_a))  # 1 / (beta_0 g(p_A))
    flow = act.area * ref.rates + v_a * np.gradient(p_a, h, axis=0) * compliance + leakage * load
    opening = np.where(flow >= 0, flow / (identified.flow_gain * root(act.supply_pressure - p_a)),
                       flow / (identified.flow_gain * root(p_a - act.return_pressure)))
    w = 2.0 * np.pi * identified.valve_frequency_hz
    rate = np.gradient(opening, h, axis=0)
    command = opening + 2.0 * act.valve_damping * rate / w + np.gradient(rate, h, axis=0) / w**2
    delay = int(machine.controller.decoupled.delay_samples)
    if delay:
        command = np.concatenate([command[delay:], np.repeat(command[-1:], delay, axis=0)])
    return command
