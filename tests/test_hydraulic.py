"""The hydraulic actuator kind and the HSP preset, each model checked against an independent
computation: the one-axis linearisation (hydraulic stiffness 4 beta A^2 / V_t, valve flow gain,
steady speed at load), a free oscillation against the modal analysis, the vapour-pressure floor,
the sign conventions, the controller's delay, step halving of the closed loop, and the standard
regime's tracking. SI units; pressures absolute in Pa.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import pkmctl
from pkmctl.configio import config_to_canonical_yaml
from pkmctl.config import IntegratorConfig
from pkmctl.machine.dynamics import pack
from pkmctl.plant import kernel
from pkmctl.plant.actuators import hydraulic
from pkmctl.plant.control_laws import _DecoupledAxis
from pkmctl.plant.hydraulic_analysis import axis_loop, modal_frequencies, static_pressures
from pkmctl.plant.simulate import RunSettings, decoupled_axis_law, simulate, trajectory_reference
from pkmctl.presets import platform_with_specimen
from pkmctl.trajectory.vibration import vibration_sine

BAR = 1e5


@pytest.fixture(scope="module")
def preset():
    return pkmctl.load_preset("hsp")


@pytest.fixture(scope="module")
def hsp(preset):
    return pkmctl.build_machine(preset)


def _derivative(p, x, u, lengths, rates, supply=None):
    out = np.zeros(24)
    hold = np.array([0.0, p.supply if supply is None else supply])
    hydraulic._Implementation.state_derivative(p, hold, x, np.asarray(u, dtype=float), lengths, rates, out)
    return out


def _rest_state(act, p_a, p_b):
    x = np.zeros(24)
    x[12:18], x[18:24] = p_a, p_b
    return x


# ----------------------------------------------------------------------------- preset
def test_the_preset_states_its_numbers(hsp, preset):
    act = hsp.actuator
    assert act.kind == "hydraulic" and hsp.controller.sample_time == 2e-4
    assert act.area == pytest.approx(7.66e-4, rel=1e-3)  # 40 mm bore, 25 mm rod
    assert act.area * (act.supply_pressure - act.return_pressure) == pytest.approx(15.9e3, rel=0.01)
    np.testing.assert_allclose(hsp.home_lengths, 0.72, atol=1e-3)  # mid stroke of 0.62-0.82 m
    assert act.speed_at_load(0.0) == pytest.approx(1.2, rel=0.02)  # the valve's size: 1.2 m/s at no load,
    assert act.speed_at_load((act.supply_pressure - act.return_pressure) / 3) == pytest.approx(0.98, abs=0.02)


def test_the_specimen_joins_the_platform(preset):
    mass, com, inertia = platform_with_specimen(preset)
    assert mass == 105.0
    assert com[2] == pytest.approx((80 * 0.05 + 25 * 0.15) / 105)
    d_p, d_s = 0.05 - com[2], 0.15 - com[2]
    assert inertia[0, 0] == pytest.approx(4.5 + 0.42 + 80 * d_p**2 + 25 * d_s**2)
    assert inertia[2, 2] == pytest.approx(8.0 + 0.67)  # the COMs on the z axis: no shift about z
    empty = preset.model_copy(update={"specimen": preset.specimen.model_copy(update={"mass": 0.0})})
    assert platform_with_specimen(empty)[0] == 80.0


def test_palida_keeps_its_canonical_form():
    """The sections added for a second machine do not appear in a preset that does not use them,
    so PaLiDA's identity (recorded in every artefact) is unchanged."""
    text = config_to_canonical_yaml(pkmctl.load_preset("palida"))
    for key in ("specimen", "decoupled", "leakage", "supply_ripple", "pressure_noise_rms", "bulk_modulus_spread",
                "safety", "leg_clearance", "platform_box"):
        assert key not in text
    assert "kind: direct_drive" in text and "pd:" in text


def test_each_hydraulic_effect_switches_its_number(hsp):
    full = hsp.actuator.kernel_params(hsp.home_lengths)
    off = hsp.with_effects({name: False for name in hsp.effects}).actuator.kernel_params(hsp.home_lengths)
    assert full.dry_friction and not off.dry_friction and off.coulomb.max() == 0
    assert full.valve_omega == pytest.approx(2 * np.pi * 120 * 1.05) and off.valve_omega == pytest.approx(2 * np.pi * 120)
    assert np.ptp(full.bulk) > 0 and np.all(np.abs(full.bulk / 1e9 - 1) <= 0.05) and np.ptp(off.bulk) == 0
    assert full.internal_leakage > 0 and full.null_opening > 0 and off.internal_leakage == off.null_opening == 0
    assert full.ripple_amplitude == 2e5 and off.ripple_amplitude == 0


# ----------------------------------------------------------------------------- one axis, analytic
def test_hydraulic_stiffness_is_4_beta_a2_over_vt(hsp):
    """With the valve at null and no leakage, the force rate per strut rate is -K_h, and at mid
    stroke K_h = 4 beta A^2 / V_t (the textbook one-axis linearisation)."""
    act = hsp.with_effects({"leakage": False, "bulk_modulus_spread": False}).actuator
    p = act.kernel_params(hsp.home_lengths)
    p_m = act.mean_pressure()
    x = _rest_state(act, p_m, p_m)
    v = 0.01
    d = _derivative(p, x, np.zeros(6), hsp.home_lengths, v * np.ones(6))
    force_rate = act.area * (d[12:18] - d[18:24])
    v_t = 2 * (act.dead_volume + act.area * act.half_stroke)
    analytic = 4 * 1.0e9 * act.area**2 / v_t
    np.testing.assert_allclose(-force_rate / v, analytic, rtol=1e-4)
    assert act.hydraulic_stiffness(0.0, p_m, p_m) == pytest.approx(analytic, rel=1e-4)
    # off centre the smaller chamber stiffens: K_h(y) = beta A^2 (1/V_A + 1/V_B), checked by finite differences
    y = 0.06
    d = _derivative(p, x, np.zeros(6), hsp.home_lengths + y, v * np.ones(6))
    v_a, v_b = act.dead_volume + act.area * (act.half_stroke + y), act.dead_volume + act.area * (act.half_stroke - y)
    np.testing.assert_allclose(-act.area * (d[12:18] - d[18:24]) / v, 1e9 * act.area**2 * (1 / v_a + 1 / v_b), rtol=1e-4)


def test_valve_flow_and_its_signs(hsp):
    """Positive command opens supply to A: p_A rises, p_B falls, the strut is pushed out. The flow
    gain dQ_A/dx_v at null, by finite differences, is K sqrt(p_s - p_A) opening and K sqrt(p_A - p_T)
    closing (the edge to supply, the edge to tank), and
    a steady piston speed v balances the flows at full opening (the no-load speed of the rating)."""
    act = hsp.with_effects({"leakage": False}).actuator
    p = act.kernel_params(hsp.home_lengths)
    p_m = act.mean_pressure()
    x = _rest_state(act, p_m, p_m)
    x[:6] = 0.2
    d = _derivative(p, x, np.zeros(6), hsp.home_lengths, np.zeros(6))
    assert np.all(d[12:18] > 0) and np.all(d[18:24] < 0)
    force = np.zeros(6)
    hydraulic._Implementation.strut_force(p, np.zeros(2), _rest_state(act, p_m + 10 * BAR, p_m), None, None, 0,
                                          hsp.home_lengths, np.zeros(6), force)
    np.testing.assert_allclose(force, 10 * BAR * act.area, rtol=1e-12)  # p_L > 0 pushes out
    h = 1e-6
    q_plus = hydraulic.valve_flows(p, h, p_m, p_m, p.supply)[0]
    q_minus = hydraulic.valve_flows(p, -h, p_m, p_m, p.supply)[0]
    k = act.flow_gain
    assert q_plus / h == pytest.approx(k * np.sqrt(p.supply - p_m), rel=1e-3)
    assert -q_minus / h == pytest.approx(k * np.sqrt(p_m - p.tank), rel=1e-3)
    q_a, q_b = hydraulic.valve_flows(p, 0.5, p_m + 50 * BAR, p_m - 50 * BAR, p.supply)
    assert q_a == pytest.approx(0.5 * k * np.sqrt(p.supply - p_m - 50 * BAR), rel=1e-3)
    assert q_b == pytest.approx(-0.5 * k * np.sqrt(p_m - 50 * BAR - p.tank), rel=1e-3)
    # steady extension at full opening with no load: both chambers at the mean pressure, flows = A v
    v0 = act.speed_at_load(0.0)
    x = _rest_state(act, p_m, p_m)
    x[:6] = 1.0
    d = _derivative(p, x, np.ones(6), hsp.home_lengths, v0 * np.ones(6))
    stiff = act.hydraulic_stiffness(0.0, p_m, p_m)
    # residual pressure rates (Pa/s) tiny against those of 1 % of the speed (K_h v0/100 / A)
    assert np.abs(d[12:24]).max() < 0.01 * stiff * v0 * 0.01 / act.area


def test_the_root_is_smooth_at_zero():
    lin = 1e5
    assert hydraulic.smooth_root(1e-3, lin) / 1e-3 == pytest.approx(1 / np.sqrt(lin), rel=1e-6)  # linear below
    assert hydraulic.smooth_root(1e7, lin) == pytest.approx(np.sqrt(1e7), rel=1e-3)  # a root far above
    assert hydraulic.smooth_root(-4e6, lin) == pytest.approx(-np.sqrt(4e6), rel=1e-3)


def test_bulk_modulus_falls_at_low_pressure(hsp):
    act = hsp.actuator
    assert act.bulk_at(100 * BAR) == pytest.approx(1e9, rel=1e-6)  # the full modulus at working pressure
    assert act.bulk_at(act.vapour_pressure) == 0.0
    assert act.bulk_at(1.5 * BAR) / 1e9 == pytest.approx(1 - np.exp(-(1.5 * BAR - 6.3e3) / 5e5), rel=1e-9)


# ----------------------------------------------------------------------------- against the modal analysis
def _open_loop(hsp, state0, commands, dt):
    act = hsp.actuator
    p = act.kernel_params(hsp.home_lengths)
    out = np.empty((commands.shape[0] + 1, 36))
    kernels = kernel.kernels_for(p)
    stage = np.repeat(commands[:, None, :], 4, axis=1)
    return kernels.open_loop(pack(hsp.truth_model), p, np.array([0.0, p.supply]), 0.0, stage, state0, dt, out)


def test_a_free_heave_oscillation_has_the_modal_frequency(hsp):
    """Valves closed, no friction, no leakage: the platform released 50 um above its equilibrium
    oscillates in heave at the frequency of J^T K_h J against M (the heave mode's), within 0.5 %."""
    quiet = hsp.with_effects({name: False for name in hsp.effects})
    quiet = replace(quiet, actuator=replace(quiet.actuator, viscous=np.zeros(6)))
    modes = modal_frequencies(quiet)
    heave = int(np.argmax(np.abs(modes.shapes[2])))
    y, p_a, p_b = static_pressures(quiet)
    state = np.zeros(36)
    state[:6] = quiet.model.home_pose
    state[2] += 5e-5
    state[24:30], state[30:36] = p_a, p_b
    dt, n = 2e-5, 10000
    states = _open_loop(quiet, state, np.zeros((n, 6)), dt)
    z = states[:, 2] - quiet.model.home_pose[2]
    z -= z.mean()
    crossings = np.flatnonzero((z[:-1] > 0) & (z[1:] <= 0))
    t = crossings * dt + dt * z[crossings] / (z[crossings] - z[crossings + 1])
    measured = (len(t) - 1) / (t[-1] - t[0])
    assert measured == pytest.approx(modes.frequencies[heave], rel=5e-3)
    assert 60 < modes.frequencies[heave] < 90  # the one-axis figure: about 75 Hz


def test_no_chamber_goes_below_vapour_pressure(hsp):
    """The platform moving down at 0.8 m/s when every valve closes, the chambers at 20 bar (supply
    lost): the expanding chambers B fall to the vapour pressure and not below (the bulk modulus
    vanishes there)."""
    quiet = hsp.with_effects({"leakage": False, "coulomb": False})
    y, p_a, p_b = static_pressures(quiet)
    state = np.zeros(36)
    state[:6] = quiet.model.home_pose
    state[8] = -0.8
    offset = 20 * BAR - quiet.actuator.mean_pressure()
    state[24:30], state[30:36] = p_a + offset, p_b + offset
    states = _open_loop(quiet, state, np.zeros((2000, 6)), 1e-5)
    p_min = states[:, 24:].min()
    vapour = quiet.actuator.vapour_pressure
    assert p_min < vapour + 0.3 * BAR  # the case does cavitate
    assert p_min > vapour - 100.0  # and no chamber goes below its vapour pressure by more than 100 Pa
    assert np.all(np.isfinite(states))


# ----------------------------------------------------------------------------- controller
def test_the_controller_applies_its_command_one_sample_late(hsp):
    ref = trajectory_reference(hsp, _sine(hsp, 0.2))
    law = decoupled_axis_law(hsp, ref)
    p_m = hsp.actuator.mean_pressure()
    x = _rest_state(hsp.actuator, p_m, p_m)
    out = np.zeros(6)
    computed = []
    for n in range(4):
        e = np.full(6, 1e-3 * (n + 1))
        _DecoupledAxis.command(law, n, e, np.zeros(6), np.zeros(6), x, out)
        computed.append(out.copy())
    np.testing.assert_allclose(computed[0], 0.0)
    for n in range(1, 4):  # what sample n applies is what the law computed from sample n - 1's error
        np.testing.assert_allclose(computed[n] - law.command_ff[n - 1], law.kx * 1e-3 * n, rtol=1e-9)


def test_the_axis_loop_has_margins(hsp):
    """The preset's gains on the linearised axis: stable (closed-loop poles), every oscillatory pole
    damped above 0.2, |S| below 2.5 and |T| below 2; without the pressure feedback the hydraulic
    resonance's own damping is too small and the same position gain is unstable."""
    loop = axis_loop(hsp)
    assert loop.stable and loop.least_damping > 0.2
    assert 1.0 < loop.sensitivity_peak < 2.5 and loop.closed_loop_peak < 2.0
    assert 40.0 < loop.phase_margin_deg < 90.0
    bare = replace(hsp, controller=replace(hsp.controller, decoupled=replace(hsp.controller.decoupled,
                                                                             pressure_gain=0.0)))
    assert not axis_loop(bare).stable


def _sine(hsp, duration, direction=(0, 0, 1, 0, 0, 0), peak_to_peak=0.025):
    spec = vibration_sine(hsp, direction=direction, peak_to_peak=peak_to_peak, frequency_hz=10.0,
                          periods=int(round(duration * 10)), fade_time=0.1, rest_before=0.05, rest_after=0.02)
    return pkmctl.design_trajectory(hsp, spec).trajectory


@pytest.fixture(scope="module")
def heave(hsp):
    return _sine(hsp, 0.3)


def test_step_halving_of_the_closed_loop(hsp, heave):
    """Every effect on, noise on: the default one RK4 step per 0.2 ms sample against two: the
    piston positions differ by less than 1 um and the pressures by less than 0.05 bar. Halving
    further, the difference falls more than 6-fold per halving (RK4's 16 in the limit; the smoothed
    seal friction keeps one step per sample short of it, and the spool edges' kinks lower it)."""
    runs = [simulate(hsp, heave, RunSettings(seed=3, integrator=IntegratorConfig(substeps=k, adaptive=True)))
            for k in (1, 2, 4, 8)]
    dl = [np.abs(runs[i].true_lengths - runs[i + 1].true_lengths).max() for i in range(3)]
    dp = [np.abs(runs[i].actuator_state[:, 12:] - runs[i + 1].actuator_state[:, 12:]).max() for i in range(3)]
    assert dl[0] < 1e-6 and dp[0] < 0.05 * BAR
    assert dl[1] > 6 * dl[2] and dp[1] > 6 * dp[2]


def test_the_standard_regime_tracks(hsp, heave):
    """10 Hz at 25 mm peak to peak in heave, the nominal specimen, every effect on: the full
    feedforward keeps the strut error below 1 mm RMS, the velocity feedforward alone below 1.5 mm,
    and P alone does far worse (the feedforward is what tracks). Without the safety monitors, which
    would stop P alone (docs/safety.md)."""
    window = (heave.time > 0.2) & (heave.time < 0.4)

    def rms(mode):
        machine = replace(hsp, safety=None, controller=replace(hsp.controller, decoupled=replace(
            hsp.controller.decoupled, feedforward=mode)))
        run = simulate(machine, heave, RunSettings(seed=1))
        e = run.reference_lengths - run.true_lengths
        return float(np.sqrt(np.mean(e[window] ** 2)))

    full, velocity, none = rms("full"), rms("velocity"), rms("none")
    assert full < 1.0e-3 and velocity < 1.5e-3 and none > 3 * velocity


def test_a_run_records_pressures(hsp, heave):
    run = simulate(hsp, heave, RunSettings(seed=2))
    n = len(heave.time)
    assert run.actuator_state.shape == (n, 24) and run.measured_pressures.shape == (n, 12)
    noise = run.measured_pressures - run.actuator_state[:, 12:]
    assert np.std(noise) == pytest.approx(0.1 * BAR, rel=0.05)
    assert np.abs(run.commanded_forces).max() <= 1.0  # the normalised valve command, clipped at 1
    load = run.actuator_state[:, 12:18] - run.actuator_state[:, 18:24]
    np.testing.assert_allclose(run.measured_forces, hsp.actuator.area * load, atol=6 * 10.8)


def test_simulate_writes_the_pressures_with_their_convention(tmp_path):
    """`pkmctl design-trajectory` and `pkmctl simulate` on the HSP configs: the measurement has the
    valve commands (not forces), both chamber pressures in Pa absolute with the sign convention
    stated on each dataset, and the states under truth/."""
    import h5py

    from pkmctl.commands import design_trajectory, simulate as simulate_command

    configs = Path(__file__).resolve().parents[1] / "configs" / "hsp"
    trajectory = design_trajectory.run(configs / "heave_10hz.yaml", tmp_path / "heave.h5", ["test"])[0]
    target, saturated = simulate_command.run(configs / "simulate_heave_10hz.yaml", tmp_path / "run.h5", trajectory,
                                             ["test"], True)
    assert not saturated.any()
    with h5py.File(target) as f:
        assert "measured/commanded_forces" not in f and f["measured/valve_commands"].attrs["units"] == "1"
        assert "p_L = p_A - p_B" in f.attrs["pressure_convention"]
        for name in ("measured/pressure_a", "measured/pressure_b", "truth/pressure_a", "truth/pressure_b"):
            assert f[name].attrs["units"] == "Pa" and "absolute" in f[name].attrs["long_name"]
            assert "positive when it pushes the strut out" in f[name].attrs["long_name"]
        p_a = f["truth/pressure_a"][()]
        assert 50 * BAR < p_a.min() and p_a.max() < 211 * BAR  # absolute, inside [p_T, p_s]
        assert np.abs(f["truth/spool_position"][()]).max() <= 1.05


def test_a_multi_axis_sine_sweep_is_analytic_and_checked(hsp):
    """The sweep's velocities and accelerations are the time derivatives of its poses (central
    differences agree to 1e-4 of their range), its frequency runs from start to stop, and a sweep
    beyond the machine's speed is refused by the limits check."""
    from pkmctl.errors import PkmUserError
    from pkmctl.trajectory import SineSweepSpec, generate

    spec = SineSweepSpec(offset=tuple(hsp.model.home_pose), peak_to_peak=(0.004, 0.0, 0.002, 0.0, 0.004, 0.0),
                         phase_deg=(0, 0, 90, 0, 0, 0), start_hz=2.0, stop_hz=40.0, sweep_time=2.0, fade_time=0.2,
                         sample_time=2e-4, rest_before=0.05, rest_after=0.05)
    fine = spec.model_copy(update={"sample_time": 5e-5})  # the differences' own error, h^2 q'''/6, tiny
    s = generate(fine)
    h = fine.sample_time
    vel = (s.pose[2:] - s.pose[:-2]) / (2 * h)
    acc = (s.pose[2:] - 2 * s.pose[1:-1] + s.pose[:-2]) / h**2
    assert np.abs(vel - s.pose_dot[1:-1]).max() < 1e-4 * np.abs(s.pose_dot).max()
    assert np.abs(acc - s.pose_ddot[1:-1]).max() < 1e-3 * np.abs(s.pose_ddot).max()
    x = s.pose[:, 0] - hsp.model.home_pose[0]
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    cycles = 2.0 * 2.0 * (40 / 2 - 1) / np.log(40 / 2)  # integral of f0 (f1/f0)^(tau/T) over the sweep: 25.4
    assert abs(len(up) - cycles) <= 1
    late = s.time[up[-3:]]
    assert 1 / np.diff(late).mean() == pytest.approx(40.0 * (40 / 2) ** ((late.mean() - 0.05 - 2.0) / 2.0), rel=0.02)
    design = pkmctl.design_trajectory(hsp, spec)
    np.testing.assert_allclose(design.trajectory.pose, s.pose[::4], rtol=0, atol=1e-12)
    with pytest.raises(PkmUserError, match="infeasible"):
        pkmctl.design_trajectory(hsp, spec.model_copy(update={"peak_to_peak": (0.05, 0, 0, 0, 0, 0), "stop_hz": 60.0}))
