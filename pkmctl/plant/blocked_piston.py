"""A blocked-piston leakage test on the truth plant of a hydraulic machine (docs/hsp.md, Actuator
identification): every piston clamped at one position, its valve stepped through small openings
without a controller, the chamber pressures integrated by the actuator kind's own equations (the
seam's `state_derivative`, as the kernel calls it: `pkmctl.plant.actuators.hydraulic`, its truth
effects as the machine has them) with RK4, one step per controller sample, the command held over
the sample. Numba's cache keys on this file only: after editing hydraulic.py, delete the caches. With the piston still, the valve's flow
can only go to compressing the oil and to the leakage, which normal motion cannot separate.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from pkmctl.config import BlockedPistonConfig
from pkmctl.layouts.measurement import HydraulicRecord
from pkmctl.machine.machine import Machine
from pkmctl.plant.actuators import hydraulic, state_derivative

__all__ = ["blocked_piston_test"]


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _integrate(p, commands, lengths, sample_time, x, out):
    """RK4 of the cylinders' states x (24,) under commands (N, 6) with the pistons at lengths (6,) m
    and at rest; out (N, 24) receives the state at each sample, before its step."""
    size = x.shape[0]
    k1, k2, k3, k4, tmp = np.empty(size), np.empty(size), np.empty(size), np.empty(size), np.empty(size)
    rates = np.zeros(6)
    hold = np.array([0.0, hydraulic.supply_at(p, 0.0)])
    h = sample_time
    for n in range(commands.shape[0]):
        out[n] = x
        u = commands[n]
        state_derivative(p, hold, x, u, lengths, rates, k1)
        tmp[:] = x + 0.5 * h * k1
        state_derivative(p, hold, tmp, u, lengths, rates, k2)
        tmp[:] = x + 0.5 * h * k2
        state_derivative(p, hold, tmp, u, lengths, rates, k3)
        tmp[:] = x + h * k3
        state_derivative(p, hold, tmp, u, lengths, rates, k4)
        x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        hold[0] += h
        hold[1] = hydraulic.supply_at(p, hold[0])


def blocked_piston_test(machine: Machine, test: BlockedPistonConfig = BlockedPistonConfig(), *,
                        noise_level: float | None = None) -> HydraulicRecord:
    """The measured signals (`HydraulicRecord`, blocked) of the test on `machine`'s truth plant: every
    valve given the same staircase of `test.openings` (each held `test.step_time` s), at the
    controller's sample time, the pistons clamped at `test.piston` m; the sensors' noise (seed
    `test.seed`, scaled by `noise_level` when given) on pressures, lengths and forces."""
    act = machine.actuator
    if getattr(act, "kind", None) != hydraulic.KIND:
        raise ValueError(f"a blocked-piston test needs hydraulic actuators; machine {machine.name!r} has "
                         f"{getattr(act, 'kind', 'none')!r}")
    h = machine.controller.sample_time
    per_step = int(round(test.step_time / h))
    commands = np.repeat(np.asarray(test.openings, dtype=float), per_step)[:, None] * np.ones(6)
    n = len(commands)
    lengths = machine.home_lengths + test.piston
    x = act.initial_state(np.zeros(6))
    states = np.empty((n, act.state_size))
    _integrate(act.kernel_params(machine.home_lengths), np.ascontiguousarray(commands), lengths, float(h), x, states)
    sens = machine.sensors
    level = sens.noise_level if noise_level is None else float(noise_level)
    rng = [np.random.default_rng(s) for s in np.random.SeedSequence(test.seed).spawn(3)]
    true = states[:, hydraulic.PRESSURE_A:hydraulic.PRESSURE_B + 6]
    pressures = true + rng[0].standard_normal(true.shape) * sens.pressure_noise_rms * level
    measured = lengths + rng[1].standard_normal((n, 6)) * sens.length_noise_rms * level
    if level > 0 and sens.length_quantisation > 0:
        measured = np.round(measured / sens.length_quantisation) * sens.length_quantisation
    forces = act.area * (true[:, :6] - true[:, 6:]) + rng[2].standard_normal((n, 6)) * sens.force_noise_rms * level
    return HydraulicRecord(np.arange(n) * h, measured, commands, pressures[:, :6], pressures[:, 6:], forces,
                           blocked=True)
