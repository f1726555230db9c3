"""The truth plant's models and switches (pkmctl.plant.kernel, pkmctl.plant.simulate,
pkmctl.machine.model): strut friction, the random disturbance force, the per-leg spread, the effect
switches, seeded reproducibility, the stroke check, and the static error of the PD loop.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import signal

from pkmctl.errors import PkmUserError
from pkmctl.machine.dynamics import inverse_dynamics
from pkmctl.machine.kinematics import inverse_kinematics, pose_rates_to_twist
from pkmctl.machine.machine import MECHANISM_EFFECTS
from pkmctl.plant.actuators import direct_drive
from pkmctl.plant.actuators.direct_drive import strut_friction
from pkmctl.presets import build_machine, load_preset, shipped_presets
from pkmctl.plant.simulate import (
    EFFECTS,
    RunSettings,
    SimulationResult,
    band_limited_force,
    effective_machine,
    reference_from_motion,
    simulate_closed_loop,
)
from pkmctl.trajectory import quintic_step

PALIDA_EFFECTS = MECHANISM_EFFECTS + direct_drive.EFFECTS  # the direct-drive machine's
PER_LEG = ("stator_mass", "stator_com", "stator_inertia", "slider_mass", "slider_com", "slider_inertia")


# ----------------------------------------------------------------------------- helpers
def _hold(model, pose, duration: float, sample_time: float = 1e-3):
    """A reference that holds `pose` at rest for `duration` s."""
    n = int(round(duration / sample_time)) + 1
    poses = np.repeat(np.asarray(pose, dtype=float)[None], n, axis=0)
    zero = np.zeros((n, 6))
    return reference_from_motion(model, np.arange(n) * sample_time, poses, zero, zero)


def _vertical_move(model, z_end: float, duration: float = 1.0, move: float = 0.6, start: float = 0.1):
    """A reference that rises from home to height z_end (rest-to-rest quintic), then holds."""
    time = np.arange(int(round(duration / 1e-3)) + 1) * 1e-3
    s, ds, dds = (np.asarray(a) for a in quintic_step(np.clip((time - start) / move, 0.0, 1.0)))
    n = len(time)
    pose = np.repeat(model.home_pose[None], n, axis=0)
    pose_dot, pose_ddot = np.zeros((n, 6)), np.zeros((n, 6))
    rise = z_end - model.home_pose[2]
    pose[:, 2] += rise * s
    pose_dot[:, 2] = rise * ds / move
    pose_ddot[:, 2] = rise * dds / move**2
    twist, twist_dot = pose_rates_to_twist(pose, pose_dot, pose_ddot)
    return reference_from_motion(model, time, pose, twist, twist_dot)


def _z_at_stroke_end(model, length: float) -> float:
    """Height of the level, centred platform whose struts are all `length` m long."""
    gap = model.base_points[0, :2] - model.platform_points[0, :2]
    return float(np.sqrt(length**2 - gap @ gap))


# ----------------------------------------------------------------------------- strut friction
@pytest.fixture(scope="module")
def friction(preset):
    t = preset.truth
    return dict(viscous=preset.friction.viscous, coulomb=preset.friction.coulomb, static=t.stribeck.static,
                v_stribeck=t.stribeck.stribeck_velocity, v_sign=t.coulomb.sign_smoothing_velocity)


def _f(v, p, dry=True, stribeck=True):
    return strut_friction(float(v), p["viscous"], p["coulomb"], p["static"], p["v_stribeck"],
                          p["v_sign"], dry, stribeck)


VELOCITIES = np.r_[0.0, np.geomspace(1e-6, 2.0, 60)]  # m/s


@pytest.mark.parametrize("stribeck", [False, True])
def test_strut_friction_is_odd(friction, stribeck):
    for v in VELOCITIES:
        assert _f(-v, friction, True, stribeck) == -_f(v, friction, True, stribeck)
    assert _f(0.0, friction, True, stribeck) == 0.0


def test_strut_friction_without_stribeck_is_viscous_plus_smoothed_coulomb(friction):
    p = friction
    for v in np.r_[-VELOCITIES, VELOCITIES]:
        expected = p["viscous"] * v + p["coulomb"] * np.tanh(v / p["v_sign"])
        assert _f(v, p, True, False) == pytest.approx(expected, rel=1e-14, abs=1e-14)
        assert _f(v, p, False, False) == pytest.approx(p["viscous"] * v, rel=1e-15, abs=0)
        assert _f(v, p, False, True) == pytest.approx(p["viscous"] * v, rel=1e-15, abs=0)  # dry off wins
    # the sign is smoothed over v_sign: the full Coulomb level well above it
    assert _f(20 * p["v_sign"], p, True, False) - p["viscous"] * 20 * p["v_sign"] == pytest.approx(
        p["coulomb"], rel=1e-12)


def test_strut_friction_stribeck_rises_to_static_at_small_speed(friction):
    """With Stribeck the dry part peaks close to the static level (12 N) at a speed between the
    sign smoothing and the Stribeck velocity, and falls to the Coulomb level (8 N) above it."""
    p = friction
    v = np.linspace(1e-6, 3 * p["v_stribeck"], 3000)
    dry = np.array([_f(x, p, True, True) for x in v]) - p["viscous"] * v
    peak = int(np.argmax(dry))
    assert 0.95 * p["static"] <= dry[peak] <= p["static"]
    assert p["v_sign"] < v[peak] < p["v_stribeck"]
    assert np.all(np.diff(dry[peak:]) < 0)  # falls monotonically after the peak
    fast = 10 * p["v_stribeck"]
    assert _f(fast, p, True, True) - p["viscous"] * fast == pytest.approx(p["coulomb"], rel=1e-12)
    # the Stribeck term at v_stribeck: (static - coulomb) / e above Coulomb
    vs = p["v_stribeck"]
    expected = p["coulomb"] + (p["static"] - p["coulomb"]) * np.exp(-1.0)
    assert _f(vs, p, True, True) - p["viscous"] * vs == pytest.approx(expected * np.tanh(vs / p["v_sign"]), rel=1e-13)
    assert _f(vs, p, True, True) > _f(vs, p, True, False) + 1.0


# ----------------------------------------------------------------------------- random force
@pytest.fixture(scope="module")
def random_force(preset):
    rf = preset.truth.random_force
    h = preset.controller.sample_time
    return rf, h, band_limited_force(np.random.default_rng(2024), int(60 / h), h, rf.rms, rf.bandwidth)


def test_band_limited_force_rms(random_force):
    rf, _, force = random_force
    assert force.shape == (60000, 6)
    rms = np.sqrt(np.mean(force**2, axis=0))
    np.testing.assert_allclose(rms, rf.rms, rtol=0.10)
    assert abs(force.mean()) < 0.1 * rf.rms
    corr = np.corrcoef(force.T)
    assert np.abs(corr - np.eye(6)).max() < 0.1  # independent per strut


def test_band_limited_force_is_band_limited(random_force):
    """Less than 1 % of the power above twice the bandwidth (Welch periodogram)."""
    rf, h, force = random_force
    freq, psd = signal.welch(force, fs=1.0 / h, nperseg=4096, axis=0)
    total = psd.sum(axis=0)
    above = psd[freq > 2 * rf.bandwidth].sum(axis=0) / total
    below = psd[freq <= rf.bandwidth].sum(axis=0) / total
    assert np.all(above < 0.01), above
    assert np.all(below > 0.8), below


def test_band_limited_force_seeded_and_checked(preset):
    rf = preset.truth.random_force
    a = band_limited_force(np.random.default_rng(5), 500, 1e-3, rf.rms, rf.bandwidth)
    b = band_limited_force(np.random.default_rng(5), 500, 1e-3, rf.rms, rf.bandwidth)
    c = band_limited_force(np.random.default_rng(6), 500, 1e-3, rf.rms, rf.bandwidth)
    assert np.array_equal(a, b) and not np.allclose(a, c)
    assert np.array_equal(band_limited_force(np.random.default_rng(5), 10, 1e-3, 0.0, 20.0), np.zeros((10, 6)))
    with pytest.raises(PkmUserError, match="Nyquist"):
        band_limited_force(np.random.default_rng(5), 10, 1e-3, 0.5, 600.0)


# ----------------------------------------------------------------------------- leg spread
def test_nominal_model_has_identical_legs(nominal, preset):
    for name in PER_LEG + ("viscous", "coulomb"):
        arr = getattr(nominal, name)
        assert arr.shape[0] == 6
        assert np.array_equal(arr, np.repeat(arr[:1], 6, axis=0)), name
    assert nominal.stator_mass[0] == preset.stator.mass and nominal.slider_com[0] == preset.slider.com_from_tip


def test_truth_model_spread_within_fraction(nominal, truth, preset):
    fraction = preset.truth.leg_spread.fraction
    assert preset.truth.leg_spread.enabled and fraction == 0.03
    factors = []
    for name in PER_LEG:
        t, n = getattr(truth, name), getattr(nominal, name)
        if t.ndim == 3:  # an inertia tensor is scaled as a whole, so it stays physical
            f = t[:, 0, 0] / n[:, 0, 0]
            np.testing.assert_allclose(t, f[:, None, None] * n, rtol=1e-14, atol=0)
        else:
            f = t / n
        factors.append(f)
    factors = np.array(factors)
    assert factors.shape == (6, 6)
    assert np.all(np.abs(factors - 1.0) <= fraction)
    assert np.abs(factors - 1.0).max() > 0.5 * fraction  # a spread is really drawn
    assert len(np.unique(factors)) == factors.size  # every leg and quantity its own factor
    for name in ("base_points", "platform_points", "cardan_axes", "home_pose", "gravity", "platform_com",
                 "platform_inertia", "viscous", "coulomb"):
        assert np.array_equal(getattr(truth, name), getattr(nominal, name)), name
    assert truth.platform_mass == nominal.platform_mass


def test_truth_model_reproducible_from_seed(preset, machine, truth):
    again = build_machine(preset).truth_model
    for field in dataclasses.fields(truth):
        assert np.array_equal(getattr(again, field.name), getattr(truth, field.name)), field.name
    other_seed = preset.model_copy(update={"truth": preset.truth.model_copy(update={"seed": preset.truth.seed + 1})})
    other = build_machine(other_seed).truth_model
    assert not np.allclose(other.stator_mass, truth.stator_mass)
    off = machine.with_effects({"leg_spread": False})
    assert np.array_equal(off.truth_model.stator_mass, machine.model.stator_mass)
    wide = preset.model_copy(update={"truth": preset.truth.model_copy(
        update={"leg_spread": preset.truth.leg_spread.model_copy(update={"fraction": 0.2})})})
    f = build_machine(wide).truth_model.slider_mass / machine.model.slider_mass
    assert np.all(np.abs(f - 1) <= 0.2) and np.abs(f - 1).max() > 0.03


# ----------------------------------------------------------------------------- effect switches
def test_the_machine_switches_every_effect_of_the_config(machine):
    """One registry: the effects a config may name are those the machines (mechanism + their actuator
    kinds) switch, each machine its own."""
    assert sorted(machine.effects) == sorted(PALIDA_EFFECTS)
    every = set()
    for name in shipped_presets():
        every |= set(build_machine(load_preset(name)).effects)
    assert sorted(every) == sorted(EFFECTS)


def _switched(machine) -> dict[str, bool]:
    """Which effects are on, read from the kernel's parameters and the machine's truth."""
    p = machine.actuator.kernel_params(machine.home_lengths)
    t = machine.truth
    return {"coulomb": p.dry_friction, "stribeck": p.stribeck, "force_ripple": p.ripple_amplitude.size > 0,
            "current_loop": p.lag_time_constant > 0, "cable_drag": p.cable_stiffness > 0,
            "leg_spread": t.leg_spread, "cardan_friction": t.cardan_friction, "random_force": t.random_force}


@pytest.mark.parametrize("name", PALIDA_EFFECTS)
def test_with_effects_switches_exactly_the_named_effect(machine, name):
    before = _switched(machine)
    assert all(before.values())  # the preset has every effect on
    off = machine.with_effects({name: False})
    assert {k for k, v in _switched(off).items() if v != before[k]} == {name}
    assert _switched(machine) == before  # the input is untouched
    assert _switched(off.with_effects({name: True})) == before


def test_several_effects_and_noise(machine):
    eff = effective_machine(machine, {"stribeck": False, "cable_drag": False, "coulomb": True}, 0.25)
    assert sorted(k for k, v in _switched(eff).items() if not v) == ["cable_drag", "stribeck"]
    assert eff.sensors.noise_level == 0.25 and machine.sensors.noise_level == 1.0
    assert effective_machine(machine, None, None) == machine
    with pytest.raises(ValueError, match="unknown truth effect"):
        machine.with_effects({"stribek": False})


def test_kernel_params_follow_the_switches(machine, truth):
    full = machine.actuator.kernel_params(machine.home_lengths)
    assert full.lag_time_constant == 3e-4 and full.ripple_amplitude.size == 2 and full.cable_stiffness == 30.0
    assert machine.truth.cardan_viscous == 0.05
    np.testing.assert_allclose(full.home_lengths, inverse_kinematics(truth.home_pose[None], truth).lengths[0],
                               rtol=0, atol=0)
    off = machine.with_effects({name: False for name in machine.effects})
    assert effective_machine(machine, {name: False for name in EFFECTS}, None) == off  # others' effects: off
    bare = off.actuator.kernel_params(off.home_lengths)
    assert not bare.dry_friction and not bare.stribeck
    assert bare.lag_time_constant == 0.0 and bare.ripple_amplitude.size == 0 and bare.cable_stiffness == 0.0
    assert np.array_equal(bare.static, bare.coulomb)  # no Stribeck: the static level is the Coulomb level
    again = machine.actuator.kernel_params(machine.home_lengths)
    assert np.array_equal(full.ripple_phase, again.ripple_phase)  # ripple phases from the truth seed


# ----------------------------------------------------------------------------- seeded runs
@pytest.fixture(scope="module")
def seeded_runs(machine, nominal):
    """Three runs of the full truth plant at nominal noise holding home for 0.3 s: seeds 7, 7, 8."""
    ref = _hold(nominal, nominal.home_pose, 0.3)
    return [simulate_closed_loop(machine, ref, RunSettings(seed=s)) for s in (7, 7, 8)]


def test_same_seed_same_run(seeded_runs):
    a, b, _ = seeded_runs
    for field in dataclasses.fields(SimulationResult):
        assert np.array_equal(getattr(a, field.name), getattr(b, field.name)), field.name


def test_other_seed_other_noise(seeded_runs, preset):
    a, _, c = seeded_runs
    for name in ("measured_lengths", "measured_forces", "disturbance", "true_lengths"):
        assert not np.array_equal(getattr(a, name), getattr(c, name)), name
    assert np.array_equal(a.reference_lengths, c.reference_lengths)
    # the Hall noise has its stated size and the readings their quantisation
    sens = preset.sensors
    for run in (a, c):
        err = run.measured_lengths - run.true_lengths
        rms = np.sqrt(np.mean(err**2))
        assert rms == pytest.approx(np.hypot(sens.length_noise_rms, sens.length_quantisation / np.sqrt(12)), rel=0.1)
        steps = run.measured_lengths / sens.length_quantisation
        assert np.abs(steps - np.round(steps)).max() < 1e-6
    # the runs differ by noise only: their true motions stay within a few noise levels of each other
    assert np.abs(a.true_lengths - c.true_lengths).max() < 10 * sens.length_noise_rms


# ----------------------------------------------------------------------------- stroke
def test_reference_starting_outside_the_stroke_raises(machine, nominal):
    pose = nominal.home_pose.copy()
    pose[2] = 1.3
    with pytest.raises(PkmUserError, match=r"stroke \[0\.5, 1\.0\] m at sample 0"):
        simulate_closed_loop(machine, _hold(nominal, pose, 0.1), RunSettings())


@pytest.mark.parametrize("beyond", [0.01, 0.3])
def test_reference_leaving_the_stroke_raises(preset, nominal, beyond):
    """A move that runs the struts `beyond` m past the stroke's end: the run stops with an error
    naming the stroke, never returns signals."""
    z_end = _z_at_stroke_end(nominal, preset.limits.stroke[1] + beyond)
    ref = _vertical_move(nominal, z_end)
    assert ref.lengths.max() == pytest.approx(preset.limits.stroke[1] + beyond, abs=1e-9)
    with pytest.raises(PkmUserError, match="stroke"):
        simulate_closed_loop(effective_machine(build_machine(preset), None, 0.0), ref, RunSettings())


def test_reference_slightly_outside_the_stroke_raises(preset, nominal):
    z_end = _z_at_stroke_end(nominal, preset.limits.stroke[1] + 1e-4)
    ref = _vertical_move(nominal, z_end)
    assert ref.lengths.max() > preset.limits.stroke[1]
    with pytest.raises(PkmUserError, match="stroke"):
        simulate_closed_loop(effective_machine(build_machine(preset), None, 0.0), ref, RunSettings())


# ----------------------------------------------------------------------------- PD static error
def test_pd_static_error_is_gravity_load_over_kp(preset, nominal):
    """All truth effects off, noise 0, PD holding home: the struts settle short of the reference by
    F_static / kp, F_static the strut forces that hold the machine at rest (inverse dynamics)."""
    eff = effective_machine(build_machine(preset), {name: False for name in EFFECTS}, 0.0)
    ref = _hold(nominal, nominal.home_pose, 1.0)
    res = simulate_closed_loop(eff, ref, RunSettings())
    static = inverse_dynamics(nominal, nominal.home_pose[None], np.zeros((1, 6)), np.zeros((1, 6)))[0]
    kp = eff.controller.kp
    assert np.all(static > 10.0)  # a real load on every strut
    error = ref.lengths[-1] - res.true_lengths[-1]
    np.testing.assert_allclose(error, static / kp, rtol=0.02)
    assert np.abs(res.true_rates[-100:]).max() < 1e-3 * np.abs(error).max()  # settled
    np.testing.assert_allclose(res.commanded_forces[-1], static, rtol=0.02)
    # and it sagged from rest, at the start the error was 0
    np.testing.assert_allclose(res.true_lengths[0], ref.lengths[0], rtol=0, atol=1e-15)
