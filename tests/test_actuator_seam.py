"""The actuator seam: an actuator kind defined here, outside pkmctl, simulates through the unchanged
kernel, and agrees with an independent formulation of the same physics.

The toy kind is an ideal force source behind a first-order lag of its own, F' = (F_c - F) / tau, its
force a continuous state that the kernel integrates by RK4 with the mechanics. The direct drive with
every drive effect off but its current loop (and no viscous friction) is the same physics, solved
another way: its lag in closed form, through the moment-matched stage values. The two must converge
to the same motion at RK4's fourth order, and the toy's force must follow the exact discrete
solution of its lag.
"""
from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
import pytest

from pkmctl.config import IntegratorConfig
from pkmctl.machine.kinematics import pose_rates_to_twist
from pkmctl.plant.actuators import SEAM, kind_module, register_kind
from pkmctl.plant.simulate import RunSettings, reference_from_motion, simulate_closed_loop
from pkmctl.trajectory import CircleSpec, generate

TAU = 2e-3  # s, slower than a sample, so that the lag shapes the motion
MECHANISM_OFF = {"leg_spread": False, "cardan_friction": False, "random_force": False}


class ToyLagParams(NamedTuple):
    time_constant: float  # s


class ToyLagImplementation:
    @staticmethod
    def hold_start(p, hold, x, f_cmd):
        for i in range(6):
            x[i] = f_cmd[i]

    @staticmethod
    def substep_begin(p, hold, t0, dt, weights):
        return None

    @staticmethod
    def strut_force(p, hold, x, f_cmd, weights, stage, lengths, rates, out):
        for i in range(6):
            out[i] = x[i]

    @staticmethod
    def state_derivative(p, hold, x, f_cmd, lengths, rates, out):
        for i in range(6):
            out[i] = (f_cmd[i] - x[i]) / p.time_constant

    @staticmethod
    def sample_end(p, hold, x, f_cmd, sample_time):
        return None

    @staticmethod
    def sensed_force(p, hold, x, f_cmd, sample_time, out):
        for i in range(6):
            out[i] = x[i]

    @staticmethod
    def rate_slopes(p, rates, out):
        return False


register_kind(ToyLagParams, ToyLagImplementation)


@dataclass(frozen=True)
class ToyLag:
    """Six ideal force sources with a first-order lag (s), no effects of their own."""

    time_constant: float

    kind = "toy_lag"
    EFFECTS: tuple[str, ...] = ()
    hold_size = 0
    state_size = 6

    def with_effects(self, effects: dict[str, bool]) -> "ToyLag":
        return self

    def kernel_params(self, home_lengths: np.ndarray) -> ToyLagParams:
        return ToyLagParams(float(self.time_constant))


@pytest.fixture(scope="module")
def reference(machine):
    spec = CircleSpec(centre=(0.0, 0.0, 0.65), radius=0.03, path_speed=0.15, laps=1, ramp_time=0.2,
                      rest_before=0.05, rest_after=0.05)
    samples = generate(spec)
    twist, twist_dot = pose_rates_to_twist(samples.pose, samples.pose_dot, samples.pose_ddot)
    return reference_from_motion(machine.model, samples.time, samples.pose, twist, twist_dot)


def _settings(substeps: int) -> RunSettings:
    return RunSettings(integrator=IntegratorConfig(substeps=substeps, adaptive=False))


@pytest.fixture(scope="module")
def machines(machine):
    """The toy kind and the direct drive reduced to the same lag, both noise-free."""
    quiet = machine.with_effects(MECHANISM_OFF).with_noise_level(0.0)
    toy = replace(quiet, actuator=ToyLag(TAU))
    drive = quiet.with_effects({name: name == "current_loop" for name in quiet.actuator.EFFECTS})
    return toy, replace(drive, actuator=replace(drive.actuator, viscous=np.zeros(6), time_constant=TAU))


@pytest.fixture(scope="module")
def runs(machines, reference):
    """Toy and drive runs with 4 RK4 sub-steps per sample, and the toy machine."""
    toy, drive = machines
    return simulate_closed_loop(toy, reference, _settings(4)), simulate_closed_loop(drive, reference, _settings(4)), toy


def test_a_kind_defined_outside_pkmctl_simulates(runs, reference):
    toy_run, _, toy = runs
    assert toy.effects == ("leg_spread", "cardan_friction", "random_force")
    assert np.isfinite(toy_run.true_lengths).all()
    # it tracks: PD on a lagged force source follows the circle within a millimetre
    assert np.abs(reference.lengths - toy_run.true_lengths).max() < 1e-3


def test_the_toy_force_follows_the_exact_solution_of_its_lag(runs, machine):
    """F_k+1 = F_c,k + (F_k - F_c,k) exp(-h / tau) with the command held over each sample: RK4 with
    4 sub-steps of h / tau = 0.125 each has a relative error of about 0.125^5 / 120 = 2.5e-7 per step."""
    toy_run = runs[0]
    h = machine.controller.sample_time
    force, command = toy_run.measured_forces, toy_run.commanded_forces
    exact = command[:-1] + (force[:-1] - command[:-1]) * np.exp(-h / TAU)
    scale = np.abs(command).max()
    assert scale > 50.0
    assert np.abs(force[1:] - exact).max() < 1e-6 * scale
    assert np.abs(force[1:] - command[:-1]).max() > 1e-2 * scale  # the lag is not negligible


def test_the_toy_kind_and_the_direct_drive_converge_to_the_same_motion(runs, machines, reference):
    """Integrated by RK4 (toy) or in closed form (direct drive), the same lag gives the same motion
    up to the toy's RK4 error, which falls 16-fold per halved step: measured 7.4e-8 m at 4 sub-steps
    and 4.4e-9 m at 8 (ratio 16.9), against strut motions of centimetres."""
    toy_run, drive_run, _ = runs
    coarse = np.abs(toy_run.true_lengths - drive_run.true_lengths).max()
    toy, drive = machines
    fine = np.abs(simulate_closed_loop(toy, reference, _settings(8)).true_lengths
                  - simulate_closed_loop(drive, reference, _settings(8)).true_lengths).max()
    assert fine < 2e-8 and 10 < coarse / fine < 24, (coarse, fine)
    assert np.ptp(toy_run.true_lengths) > 0.01


def test_a_kind_must_implement_every_seam_function():
    class Incomplete(NamedTuple):
        gain: float

    namespace = type("Partial", (), {f.__name__: staticmethod(lambda *a: None) for f in SEAM[:-1]})
    with pytest.raises(TypeError, match="rate_slopes"):
        register_kind(Incomplete, namespace)


def test_built_in_kinds_are_found_by_name():
    assert kind_module("direct_drive").KIND == "direct_drive"
    assert kind_module("hydraulic").KIND == "hydraulic"
    with pytest.raises(ValueError, match="no actuator kind 'pneumatic'; built in: \\['direct_drive', 'hydraulic'\\]"):
        kind_module("pneumatic")


def test_another_process_still_loads_the_cached_kernel(runs, tmp_path):
    """The toy kind was compiled above in this process; its types must not reach numba's disk cache
    of the shared kernel, or every later process that cannot import this test module would fail to
    load it (the kernels of kinds from outside pkmctl are compiled uncached)."""
    script = ("import pkmctl\n"
              "machine = pkmctl.build_machine(pkmctl.load_preset('palida'))\n"
              "circle = pkmctl.design_trajectory(machine, pkmctl.CircleSpec(centre=[0, 0, 0.65], radius=0.01,\n"
              "    path_speed=0.05, laps=1, ramp_time=0.1, rest_before=0.0, rest_after=0.0)).trajectory\n"
              "print(pkmctl.simulate(machine, circle).true_lengths.shape[1])\n")
    done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and done.stdout == "6\n", done.stderr[-2000:]
