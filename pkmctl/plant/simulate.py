"""Closed-loop simulation of the truth plant (the embedded hexapod), from a reference to signals.

`simulate_closed_loop` prepares everything that is not sequential (noise, disturbances, the
computed-force gain matrices along the reference) vectorised, then runs the compiled kernel.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from pkmctl.config import FaultsConfig, FeedbackConfig, IntegratorConfig, truth_effect_names
from pkmctl.errors import PkmUserError
from pkmctl.machine.dynamics import inverse_dynamics, mass_matrix_and_bias, pack
from pkmctl.machine.kinematics import inverse_kinematics, joint_limit_violations, pose_violations
from pkmctl.machine.machine import Machine
from pkmctl.machine.model import MachineModel
from pkmctl.plant import kernel
from pkmctl.plant.control_laws import ComputedForce, DecentralisedPD, DecoupledAxis
from pkmctl.signals import raise_if_interrupted

if TYPE_CHECKING:
    from pkmctl.layouts.trajectory import TrajectoryRecord

EFFECTS = truth_effect_names()


@dataclass(frozen=True)
class Reference:
    """What the controller tracks, sampled at the controller rate (N samples).

    pose, twist, twist_dot (N, 6) are the desired platform motion; lengths, rates (N, 6) the strut
    reference (m, m/s), which learning control may correct; feedforward (N, 6) N.
    """

    time: np.ndarray
    pose: np.ndarray
    twist: np.ndarray
    twist_dot: np.ndarray
    lengths: np.ndarray
    rates: np.ndarray
    feedforward: np.ndarray


MONITOR_UNITS = ("m", "m", "rad", "m/s", "s", "Pa", "Pa")  # of kernel.MONITORS' values and thresholds


@dataclass(frozen=True)
class SafetyTrip:
    """A safety monitor that tripped (`kernel.MONITORS`) and the controlled stop it started: the
    strut (1-6; 0 for the platform or the supply), the value and threshold (`units`), the trip's
    sample and time s, whether the stop completed (at rest at home) and the time s of the run's
    last sample."""

    monitor: str
    strut: int
    value: float
    threshold: float
    units: str
    sample: int
    time: float
    stop_complete: bool
    end_time: float

    def describe(self) -> str:
        where = f"strut {self.strut}: " if self.strut else ""
        side = "below" if self.value < self.threshold else "beyond"
        stop = ("controlled stop complete" if self.stop_complete else "controlled stop NOT complete")
        return (f"safety monitor {self.monitor} tripped at t = {self.time:.4f} s ({where}{self.value:.6g} {self.units} "
                f"{side} {self.threshold:.6g} {self.units}); {stop} at t = {self.end_time:.4f} s "
                f"({self.end_time - self.time:.3f} s after the trip)")


@dataclass(frozen=True)
class SimulationResult:
    """Signals of one closed-loop run. `measured` holds what a real machine gives; `truth` the
    simulation's ground truth, kept apart so that later stages can stay honest. Shapes (N, 6)."""

    time: np.ndarray  # (N,) s
    reference_lengths: np.ndarray  # m
    measured_lengths: np.ndarray  # m, Hall sensors (noise, quantisation)
    measured_forces: np.ndarray  # N, from motor current, mean over each hold interval, with noise
    commanded_forces: np.ndarray  # N, controller output after saturation
    feedforward: np.ndarray  # N
    true_pose: np.ndarray  # m, rad
    true_twist: np.ndarray  # m/s, rad/s
    true_twist_dot: np.ndarray  # m/s^2, rad/s^2, at the samples, under that sample's command
    true_lengths: np.ndarray  # m
    true_rates: np.ndarray  # m/s
    disturbance: np.ndarray  # N, the random exogenous strut force
    substeps: np.ndarray  # (N,) RK4 sub-steps used after each sample
    saturated: np.ndarray  # (N, 6) bool, command clipped at the command limit
    actuator_state: np.ndarray | None = None  # (N, state_size) the actuators' continuous states (true)
    measured_pressures: np.ndarray | None = None  # (N, 12) Pa absolute, p_A then p_B, with sensor noise
    trip: SafetyTrip | None = None  # the tripped monitor; then the signals run on to the stop's end

    @property
    def saturation_count(self) -> np.ndarray:
        return self.saturated.sum(axis=0)


def effective_machine(machine: Machine, effects: dict[str, bool] | None, noise_level: float | None) -> Machine:
    """The machine with truth effects switched and the sensor noise level scaled as a run asks. An
    effect of another kind of machine (one the registry names but this machine has not) switched
    off is already off, and is left out."""
    if effects:
        effects = {name: on for name, on in effects.items() if on or name in machine.effects or name not in EFFECTS}
    return machine.with_effects(effects).with_noise_level(noise_level)


def band_limited_force(rng: np.random.Generator, n: int, sample_time: float, rms: float,
                       bandwidth: float) -> np.ndarray:
    """(n, 6) N: white noise through a 4th-order Butterworth low-pass at `bandwidth` Hz, scaled so
    that its stationary RMS is `rms` (by the filter's noise gain, not by the sample's RMS)."""
    from scipy import signal
    if rms == 0 or n == 0:
        return np.zeros((n, 6))
    nyquist = 0.5 / sample_time
    if bandwidth >= nyquist:
        raise PkmUserError(f"random_force.bandwidth {bandwidth} Hz must be below the Nyquist frequency {nyquist} Hz")
    sos = signal.butter(4, bandwidth / nyquist, output="sos")
    impulse = signal.sosfilt(sos, np.r_[1.0, np.zeros(int(20 / (bandwidth * sample_time)))])
    gain = np.sqrt(np.sum(impulse**2))
    warm = int(5 / (bandwidth * sample_time))
    white = rng.standard_normal((n + warm, 6))
    return signal.sosfilt(sos, white, axis=0)[warm:] * (rms / gain)


def _sensor_noise(seed: np.random.SeedSequence, shape: tuple[int, int], rms: float, level: float) -> np.ndarray:
    """Gaussian sensor noise of `rms` (its unit) scaled by the noise level, drawn from `seed`; zeros,
    not drawn, when either is 0 (each sensor has its own seed: the others' draws are the same)."""
    if rms == 0 or level == 0:
        return np.zeros(shape)
    return np.random.default_rng(seed).standard_normal(shape) * rms * level


def strut_space_gain(model: MachineModel, ref: Reference) -> np.ndarray:
    """Strut-space mass matrices M_q = J^-T M J^-1 (N, 6, 6) kg along the reference pose."""
    mass, _, jac = mass_matrix_and_bias(model, ref.pose, ref.twist)
    jinv = np.linalg.inv(jac)
    return np.einsum("nji,njk,nkl->nil", jinv, mass, jinv)


def rigid_body_feedforward(model: MachineModel, ref: Reference) -> np.ndarray:
    """Strut forces (N, 6) N of the model's rigid bodies along the reference motion."""
    return inverse_dynamics(model, ref.pose, ref.twist, ref.twist_dot)


@dataclass(frozen=True)
class RunSettings:
    """How one run is made: the feedback law, the integrator's sub-steps, the seed of the noise and
    the random force, and the faults injected (the options and defaults of `SimulateConfig`)."""

    feedback: FeedbackConfig = FeedbackConfig()
    integrator: IntegratorConfig = IntegratorConfig()
    seed: int = 0
    faults: FaultsConfig = FaultsConfig()


def simulate_closed_loop(machine: Machine, ref: Reference, settings: RunSettings,
                         progress: Callable[[int], None] | None = None, chunk: int = 2000,
                         command_excitation: np.ndarray | None = None) -> SimulationResult:
    """Run the closed loop on the truth plant of `machine` (effects and noise as it says).
    `command_excitation` (N, 6), in the command's units (N for force-controlled drives, the
    normalised valve command for valves), is added to the law's command (as a feedforward is), e.g.
    a multisine for a frequency response.

    The kernel runs `chunk` samples at a time, calling `progress(samples_done)` after each, so that
    a progress bar moves and signals are handled between chunks."""
    model = machine.truth_model
    h = machine.controller.sample_time
    n = len(ref.time)
    if n < 2 or not np.allclose(np.diff(ref.time), h, rtol=1e-9, atol=1e-12):
        raise PkmUserError(f"the reference must be sampled at the controller's sample time {h} s")
    lo, hi = machine.limits.stroke
    outside = (ref.lengths < lo) | (ref.lengths > hi)
    if outside.any():
        n_bad, strut = np.argwhere(outside)[0]
        raise PkmUserError(
            f"the strut reference leaves the stroke [{lo}, {hi}] m at sample {n_bad} (t = {ref.time[n_bad]:.4f} s), "
            f"strut {strut + 1}: {ref.lengths[n_bad, strut]:.6g} m")
    violations = pose_violations(ref.pose, machine.model, machine.limits)
    if violations:
        raise PkmUserError("the reference leaves the workspace (refused before the run): "
                           + violations[0].describe(ref.time))
    machine, loop_faults = _with_faults(machine, settings.faults)
    n_stop = 0 if machine.safety is None else int(np.ceil(machine.safety.time_limit / h)) + 1
    run_ref = ref if n_stop == 0 else _with_stop_rows(machine, ref, n_stop)
    n_run = n + n_stop  # the rows a run may fill: the reference's, and a controlled stop's after it
    seeds = np.random.SeedSequence(settings.seed).spawn(4)
    sens = machine.sensors
    len_noise = _sensor_noise(seeds[0], (n_run, 6), sens.length_noise_rms, sens.noise_level)
    force_noise = _sensor_noise(seeds[1], (n_run, 6), sens.force_noise_rms, sens.noise_level)
    truth = machine.truth
    disturbance = (band_limited_force(np.random.default_rng(seeds[2]), n_run, h, truth.random_force_rms,
                                      truth.random_force_bandwidth_hz)
                   if truth.random_force else np.zeros((n_run, 6)))
    actuator = machine.actuator
    pressure_noise = (_sensor_noise(seeds[3], (n_run, 12), sens.pressure_noise_rms, sens.noise_level)
                      if machine.controller.decoupled is not None else None)
    if command_excitation is not None:
        command_excitation = np.concatenate([command_excitation, np.zeros((n_stop, 6))])
    if command_excitation is not None and machine.controller.decoupled is None:
        run_ref = replace(run_ref, feedforward=run_ref.feedforward + command_excitation)
    law = control_law(machine, run_ref, settings.feedback, pressure_noise)
    if command_excitation is not None and machine.controller.decoupled is not None:
        law = law._replace(command_ff=_c(law.command_ff + command_excitation))
    command_max = getattr(actuator, "command_max", None)  # a kind's own command limit (a valve's 1)
    loop = kernel.LoopParams(
        sample_time=float(h), min_substeps=int(settings.integrator.substeps), adaptive=bool(settings.integrator.adaptive),
        rate_filter=float(np.exp(-2 * np.pi * machine.controller.derivative_cutoff_hz * h)),
        quantisation=float(sens.length_quantisation if sens.noise_level > 0 else 0.0),
        force_max=float(machine.limits.force_max if command_max is None else command_max),
        stroke_min=float(lo), stroke_max=float(hi),
        cardan_viscous=float(truth.cardan_viscous) if truth.cardan_friction else 0.0, **loop_faults)
    out = kernel.LoopSignals(*(np.empty((n_run, 6)) for _ in range(8)), substeps=np.empty(n_run, dtype=np.int64),
                             saturated=np.empty((n_run, 6), dtype=np.bool_),
                             actuator_state=np.empty((n_run, actuator.state_size)), reference=np.empty((n_run, 6)))
    carry = kernel.LoopCarry(state=np.zeros(12 + actuator.state_size), hold=np.zeros(actuator.hold_size),
                             rate_filter=np.zeros(6), last_reading=np.zeros(6))
    carry.state[:6] = ref.pose[0]
    if hasattr(actuator, "initial_state"):  # a kind with continuous states starts at rest, carrying the load
        static = inverse_dynamics(model, ref.pose[:1], np.zeros((1, 6)), np.zeros((1, 6)))[0]
        carry.state[12:] = actuator.initial_state(static)
    actuator_params = actuator.kernel_params(machine.home_lengths)
    safety = safety_params(machine, ref, n, pressure_noise)
    closed_loop = kernel.kernels_for(actuator_params, law).closed_loop
    args = (pack(model), actuator_params, law, loop, safety, _c(run_ref.lengths), _c(run_ref.rates),
            _c(run_ref.feedforward), len_noise, force_noise, _c(disturbance), carry)
    status, sample = kernel.STATUS_OK, 0
    for start in range(0, n, chunk):
        status, sample = closed_loop(*args, start, min(start + chunk, n), out)
        if status != kernel.STATUS_OK:
            break
        raise_if_interrupted()
        if progress is not None:
            progress(sample)
    state = safety.state
    if status == kernel.STATUS_STOPPED and not state[kernel.END]:  # the stop goes on, to its time limit
        status, sample = closed_loop(*args, sample, n_run, out)
    t_fail = sample * h
    if status == kernel.STATUS_NONFINITE:
        raise PkmUserError(f"the simulation diverged (non-finite state) at sample {sample} (t = {t_fail:.4f} s)")
    if status == kernel.STATUS_STROKE:
        raise PkmUserError(
            f"the simulated machine left the stroke {list(machine.limits.stroke)} m at sample {sample} "
            f"(t = {t_fail:.4f} s): the state diverged or the reference is infeasible")
    ran = int(state[kernel.END]) if status == kernel.STATUS_STOPPED else n
    time = run_ref.time[:ran]
    violations = joint_limit_violations(out.pose[:ran], model, machine.limits)  # the kernel checks the stroke
    if violations:
        raise PkmUserError("the simulated machine left its workspace: " + violations[0].describe(time))
    out = kernel.LoopSignals(*(signal[:ran] for signal in out))
    return SimulationResult(
        time=time, reference_lengths=out.reference, measured_lengths=out.measured_lengths,
        measured_forces=out.sensed_force, commanded_forces=out.command, feedforward=run_ref.feedforward[:ran],
        true_pose=out.pose, true_twist=out.twist, true_twist_dot=out.twist_dot, true_lengths=out.lengths,
        true_rates=out.rates, disturbance=disturbance[:ran], substeps=out.substeps, saturated=out.saturated,
        actuator_state=out.actuator_state if actuator.state_size else None,
        measured_pressures=(None if pressure_noise is None else
                            out.actuator_state[:, law.pressure_a:law.pressure_b + 6] + pressure_noise[:ran]),
        trip=None if status != kernel.STATUS_STOPPED else _safety_trip(safety.state, time))


def _with_faults(machine: Machine, faults: FaultsConfig) -> tuple[Machine, dict]:
    """The machine with its actuators' faults, and the LoopParams fields of a sensor fault. Refuses
    a fault the machine's actuators cannot have."""
    given = [name for name in type(faults).model_fields if getattr(faults, name) is not None and name != "sensor"]
    own = getattr(machine.actuator, "FAULTS", ())
    wrong = [name for name in given if name not in own]
    if wrong:
        raise PkmUserError(f"faults.{wrong[0]}: the {machine.actuator.kind} actuators of machine {machine.name!r} "
                           f"cannot have it (they take: {list(own) or 'none'})")
    if given:
        machine = replace(machine, actuator=machine.actuator.with_faults(faults))
    f = faults.sensor
    loop = {} if f is None else dict(sensor_strut=f.strut - 1, sensor_frozen=f.mode == "frozen",
                                     sensor_start=float(f.time), sensor_end=float(f.time + f.duration))
    return machine, loop


def _with_stop_rows(machine: Machine, ref: Reference, rows: int) -> Reference:
    """`ref` and `rows` samples after it at the home pose at rest: what the law and the feedforward
    read during a controlled stop (the static forces at home as the feedforward, if `ref` has one)."""
    h = machine.controller.sample_time
    home = machine.model.home_pose
    still, forces = np.zeros((rows, 6)), np.zeros((rows, 6))
    if np.any(ref.feedforward):
        forces[:] = inverse_dynamics(machine.model, home[None], np.zeros((1, 6)), np.zeros((1, 6)))[0]
    home_lengths = inverse_kinematics(home[None], machine.model).lengths[0]
    extended = (np.r_[ref.time, ref.time[-1] + h * np.arange(1, rows + 1)], np.r_[ref.pose, np.tile(home, (rows, 1))],
                np.r_[ref.twist, still], np.r_[ref.twist_dot, still], np.r_[ref.lengths, np.tile(home_lengths, (rows, 1))],
                np.r_[ref.rates, still], np.r_[ref.feedforward, forces])
    for new, old in zip(extended, (ref.time, ref.pose, ref.twist, ref.twist_dot, ref.lengths, ref.rates, ref.feedforward)):
        new.setflags(write=old.flags.writeable)  # read-only as given: the compiled kernels keep their one version
    return Reference(*extended)


def safety_params(machine: Machine, ref: Reference, n: int, pressure_noise: np.ndarray | None) -> kernel.SafetyParams:
    """The kernel's monitors and stop for `machine` along `ref` (N = n samples; disabled when the
    machine has no safety functions), with the chamber pressures' noise (N', 12) Pa."""
    s, h = machine.safety, machine.controller.sample_time
    if s is None:
        return kernel.SafetyParams(False, *(np.inf,) * 4, 0, -np.inf, np.inf, -np.inf, -1, -1, np.zeros((1, 12)),
                                   np.zeros((1, 6, 6)), np.zeros(6), 1.0, 0.0, 1.0, 0.0, 0.0, 0, 0,
                                   np.zeros(kernel.SAFETY_STATE_SIZE))
    act = machine.actuator
    watch_pressure = s.chamber_pressure is not None and hasattr(act, "pressure_a_index")
    watch_supply = s.supply_pressure_min is not None and hasattr(act, "supply_hold_index")
    p_min, p_max = s.chamber_pressure if watch_pressure else (-np.inf, np.inf)

    def threshold(value):
        return np.inf if value is None else float(value)

    return kernel.SafetyParams(
        enabled=True, strut_error=threshold(s.strut_path_error), platform_position=threshold(s.platform_position_error),
        platform_angle=threshold(s.platform_angle_error), speed=threshold(s.strut_speed),
        saturation_samples=(2**62 if s.valve_saturation_time is None else int(np.ceil(s.valve_saturation_time / h))),
        pressure_min=float(p_min), pressure_max=float(p_max),
        supply_min=float(s.supply_pressure_min) if watch_supply else -np.inf,
        pressure_a=int(act.pressure_a_index) if watch_pressure else -1,
        supply_index=int(act.supply_hold_index) if watch_supply else -1,
        pressure_noise=_c(np.zeros((1, 12)) if pressure_noise is None or not watch_pressure else pressure_noise),
        inverse_jacobian=_c(np.linalg.inv(inverse_kinematics(ref.pose, machine.model).jacobian)),
        home_lengths=_c(inverse_kinematics(machine.model.home_pose[None], machine.model).lengths[0]),
        deceleration=float(s.deceleration), dwell=float(s.dwell), return_speed=float(s.return_speed),
        home_tolerance=float(s.home_tolerance), rest_speed=float(s.rest_speed),
        stop_samples=int(np.ceil(s.time_limit / h)), reference_samples=int(n),
        state=np.zeros(kernel.SAFETY_STATE_SIZE))


def _safety_trip(state: np.ndarray, time: np.ndarray) -> SafetyTrip:
    """What the kernel's safety state says of a trip, times from the run's `time` (s)."""
    code, sample = int(state[kernel.MONITOR]), int(state[kernel.TRIP_SAMPLE])
    value, bound = float(state[kernel.VALUE]), float(state[kernel.BOUND])
    if kernel.MONITORS[code - 1] == "valve_saturation":  # counted in samples: as seconds
        h = time[1] - time[0]
        value, bound = value * h, bound * h
    return SafetyTrip(kernel.MONITORS[code - 1], int(state[kernel.STRUT]), value, bound, MONITOR_UNITS[code - 1],
                      sample, float(time[sample]), bool(state[kernel.COMPLETE]), float(time[-1]))


def control_law(machine: Machine, ref: Reference, feedback: FeedbackConfig,
                pressure_noise: np.ndarray | None = None) -> DecentralisedPD | ComputedForce | DecoupledAxis:
    """The kernel's control law: the machine's decentralised controller (PD, or for hydraulic
    cylinders the decoupled axis controller, with the chamber pressure noise (N, 12) Pa), or
    computed-force feedback along the reference (natural frequency and damping of `feedback`, the
    nominal strut-space mass)."""
    if machine.controller.decoupled is not None:
        if feedback.law != "pd":
            raise PkmUserError(f"feedback law {feedback.law!r} is for direct drives; a hydraulic machine has its "
                               "decoupled axis controller (feedback: {law: pd})")
        return decoupled_axis_law(machine, ref, pressure_noise)
    if feedback.law == "computed_force":
        omega = 2 * np.pi * feedback.bandwidth_hz
        return ComputedForce(kp=float(omega**2), kd=float(2 * feedback.damping * omega),
                             strut_mass=_c(strut_space_gain(machine.model, ref)))
    return DecentralisedPD(kp=float(machine.controller.kp), kd=float(machine.controller.kd))


def reference_forces(machine: Machine, ref: Reference) -> np.ndarray:
    """Strut forces (N, 6) N the reference motion needs: its feedforward when given, else the
    nominal model's rigid bodies and friction (viscous, Coulomb with the exact sign)."""
    if np.any(ref.feedforward):
        return ref.feedforward
    model = machine.model
    return (rigid_body_feedforward(model, ref) + model.viscous * ref.rates + model.coulomb * np.sign(ref.rates))


def decoupled_axis_law(machine: Machine, ref: Reference, pressure_noise: np.ndarray | None = None) -> DecoupledAxis:
    """The decoupled axis controller of a hydraulic machine along `ref` (docs/hsp.md): its gains in
    command units (v_0, the no-load speed at full opening), and the feedforward the controller's
    `feedforward` asks for: none, velocity (v_ref / v_0), or full (also the reference force as the
    load pressure's reference and the compressibility flow F_dot / K_h at the reference)."""
    ctrl, act, h = machine.controller.decoupled, machine.actuator, machine.controller.sample_time
    n = len(ref.time)
    v0 = act.speed_at_load(0.0)
    command_ff, pressure_ref = np.zeros((n, 6)), np.zeros((n, 6))
    if ctrl.feedforward in ("velocity", "full"):
        command_ff += ref.rates / v0
    if ctrl.feedforward == "full":
        forces = reference_forces(machine, ref)
        pressure_ref = forces / act.area
        p_m = act.mean_pressure()
        stiffness = act.hydraulic_stiffness(ref.lengths - machine.home_lengths, p_m + 0.5 * pressure_ref,
                                            p_m - 0.5 * pressure_ref)
        command_ff += np.gradient(forces, h, axis=0) / stiffness / v0
    delay = int(ctrl.delay_samples)
    return DecoupledAxis(
        kx=float(ctrl.position_gain / v0), kp=float(ctrl.pressure_gain),
        hp_pole=float(np.exp(-2 * np.pi * ctrl.pressure_highpass_hz * h)),
        p_range=float(act.supply_pressure - act.return_pressure), flow_linearisation=bool(ctrl.flow_linearisation),
        delay=delay, pressure_a=int(act.pressure_a_index), pressure_b=int(act.pressure_b_index), command_ff=_c(command_ff),
        pressure_ref=_c(pressure_ref), pressure_noise=_c(np.zeros((n, 12)) if pressure_noise is None else pressure_noise),
        memory=np.zeros(6 * (2 + max(delay, 1))))


def reference_from_motion(model: MachineModel, time: np.ndarray, pose: np.ndarray, twist: np.ndarray,
                          twist_dot: np.ndarray, feedforward: np.ndarray | None = None) -> Reference:
    """A strut reference from a desired platform motion (inverse kinematics of the model)."""
    kin = inverse_kinematics(pose, model)
    ff = np.zeros_like(pose) if feedforward is None else feedforward
    return Reference(time, pose, twist, twist_dot, kin.lengths, kin.rates(twist), ff)


def trajectory_reference(machine: Machine, trajectory: "TrajectoryRecord", feedforward: np.ndarray | None = None,
                         *, feedback_law: str = "pd", length_correction: np.ndarray | None = None) -> Reference:
    """The reference of a trajectory record: its strut lengths (plus `length_correction` (N, 6) m)
    and rates, and `feedforward` (N, 6) N. Computed-force feedback without a feedforward gets the
    nominal model's rigid-body forces, the other laws none."""
    lengths = trajectory.lengths if length_correction is None else trajectory.lengths + length_correction
    ref = Reference(trajectory.time, trajectory.pose, trajectory.twist, trajectory.twist_dot, lengths,
                    trajectory.length_rates, np.zeros_like(lengths) if feedforward is None else feedforward)
    if feedforward is None and feedback_law == "computed_force":
        ref = replace(ref, feedforward=rigid_body_feedforward(machine.model, ref))
    return ref


def simulate(machine: Machine, trajectory: "TrajectoryRecord", settings: RunSettings = RunSettings(), *,
             feedforward: np.ndarray | None = None, length_correction: np.ndarray | None = None,
             effects: dict[str, bool] | None = None, noise_level: float | None = None,
             progress: Callable[[int], None] | None = None) -> SimulationResult:
    """The closed loop of the truth plant of `machine` (truth effects switched by `effects`, sensor
    noise scaled to `noise_level` when given) tracking `trajectory`, with `feedforward` (N, 6) N
    and a strut reference correction (N, 6) m.

    >>> import pkmctl
    >>> machine = pkmctl.build_machine(pkmctl.load_preset("palida"))
    >>> circle = pkmctl.design_trajectory(machine, pkmctl.CircleSpec(
    ...     centre=[0, 0, 0.65], radius=0.05, path_speed=0.1, ramp_time=0.2)).trajectory
    >>> run = pkmctl.simulate(machine, circle, pkmctl.RunSettings(seed=1))
    >>> run.measured_lengths.shape == circle.lengths.shape
    True
    """
    ref = trajectory_reference(machine, trajectory, feedforward, feedback_law=settings.feedback.law,
                               length_correction=length_correction)
    return simulate_closed_loop(effective_machine(machine, effects, noise_level), ref, settings, progress)


def _c(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)

