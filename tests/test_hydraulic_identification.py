"""Identification of the HSP's hydraulic actuators (pkmctl.identify_actuators): the chamber
regression against the simulated truth with every effect and the noise off (a known-truth test),
then with every effect on and nominal noise; the leakage unidentifiable from motion and identified
by the blocked-piston test; bad input refused. SI units; pressures absolute in Pa.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pkmctl
from pkmctl.commands.common import load_stage
from pkmctl.config import BlockedPistonTestConfig, DesignTrajectoryConfig, truth_effect_names
from pkmctl.errors import PkmUserError
from pkmctl.identification.hydraulic import chamber_regressor, identify_actuators
from pkmctl.layouts.measurement import HydraulicRecord
from pkmctl.plant.simulate import RunSettings, simulate

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "hsp"
ALL_OFF = {name: False for name in truth_effect_names()}


@pytest.fixture(scope="module")
def hsp():
    return pkmctl.build_machine(pkmctl.load_preset("hsp"))


@pytest.fixture(scope="module")
def multisine(hsp):
    """One period (1 s) of the identification multisine."""
    config, _, _ = load_stage(CONFIGS / "identification_multisine.yaml", DesignTrajectoryConfig)
    return pkmctl.design_trajectory(hsp, config.trajectory.model_copy(update={"periods": 1})).trajectory


@pytest.fixture(scope="module")
def ideal_run(hsp, multisine):
    return simulate(hsp, multisine, RunSettings(seed=1), effects=ALL_OFF, noise_level=0.0)


@pytest.fixture(scope="module")
def nominal_run(hsp, multisine):
    return simulate(hsp, multisine, RunSettings(seed=2))


@pytest.fixture(scope="module")
def nominal_identification(hsp, nominal_run):
    return identify_actuators(hsp, [HydraulicRecord.from_simulation(nominal_run)])


def _truth(act):
    return act.flow_gain, act.bulk_modulus * (1.0 + act.bulk_spread), act.valve_frequency_hz * (1 + act.valve_frequency_error)


def test_the_chamber_regression_holds_on_the_truth(hsp, ideal_run):
    """With the true spool, pressures and piston rate of a run without effects, X theta = y to the
    accuracy of the central differences of the pressures (sampled at 5 kHz)."""
    act, h = hsp.actuator, hsp.controller.sample_time
    state = ideal_run.actuator_state
    i = 2
    p_a, p_b = state[:, 12 + i], state[:, 18 + i]
    x, y = chamber_regressor(act, ideal_run.true_lengths[:, i] - hsp.home_lengths[i], ideal_run.true_rates[:, i],
                             p_a, p_b, np.gradient(p_a, h), np.gradient(p_b, h), state[:, i])
    theta = np.array([act.flow_gain, 0.0, 1.0 / act.bulk_modulus, 0.0])
    inner = slice(10, -10)
    residual = (y - x @ theta)[inner]
    assert np.sqrt(np.mean(residual**2)) < 2e-3 * np.sqrt(np.mean(y[inner] ** 2))
    wrong = np.array([1.01 * act.flow_gain, 0.0, 1.0 / act.bulk_modulus, 0.0])  # the check can fail
    assert np.sqrt(np.mean((y - x @ wrong)[inner] ** 2)) > 3 * np.sqrt(np.mean(residual**2))


def test_the_known_truth_is_identified_exactly(hsp, ideal_run):
    result = identify_actuators(hsp, [HydraulicRecord.from_simulation(ideal_run)])
    act = hsp.actuator
    np.testing.assert_allclose(result.flow_gain, act.flow_gain, rtol=1e-5)  # measured 1e-7
    np.testing.assert_allclose(result.bulk_modulus, act.bulk_modulus, rtol=1e-4)  # 2e-6
    np.testing.assert_allclose(result.valve_frequency_hz, act.valve_frequency_hz, rtol=1e-4)  # 3e-6
    flow = act.area * np.sqrt(np.mean(ideal_run.true_rates**2))
    for est in result.estimates:  # the residual is that of the differences, not of the model (2e-6)
        assert np.sqrt(np.mean(est.residuals**2)) < 1e-4 * flow


def test_every_effect_on_and_nominal_noise(hsp, nominal_identification):
    result = nominal_identification
    k, beta, f_v = _truth(hsp.actuator)
    for estimate, std, truth in ((result.flow_gain, result.flow_gain_std, k),
                                 (result.bulk_modulus, result.bulk_modulus_std, beta),
                                 (result.valve_frequency_hz, result.valve_frequency_std, f_v)):
        np.testing.assert_allclose(estimate, truth, rtol=0.02)
        assert np.all(np.abs(estimate - truth) < 5 * std)  # honest, not only close
    # leakage from normal motion: reported unidentifiable, not estimated
    assert np.all(np.isnan(result.null_leakage)) and np.all(np.isnan(result.internal_leakage))
    assert sum("not identifiable" in line for line in result.warnings) == 12


def test_the_identified_model_predicts_other_motion(hsp, nominal_identification):
    """On the standard regime's 10 Hz heave (half a second, another seed) the chamber equations'
    residual with the identified parameters is a fraction of the nominal parameters' (whose valve is
    5 % slow and bulk modulus without its spread) and small against the flow."""
    from pkmctl.identification.hydraulic import validate_actuators
    from pkmctl.trajectory.vibration import vibration_sine

    sine = pkmctl.design_trajectory(hsp, vibration_sine(hsp, direction=(0, 0, 1, 0, 0, 0), peak_to_peak=0.025,
                                                        frequency_hz=10.0, periods=5)).trajectory
    run = HydraulicRecord.from_simulation(simulate(hsp, sine, RunSettings(seed=5)))
    for row in validate_actuators(hsp, nominal_identification, [run]):
        assert row["rms_residual_identified_m3_s"] < 0.2 * row["rms_residual_nominal_m3_s"]
        assert row["rms_residual_identified_m3_s"] < 1e-3 * row["rms_flow_m3_s"]


def test_the_identified_model_feeds_forward(hsp, nominal_identification):
    """The identified chamber equations and valve inverted along the standard regime's heave (half
    a second) track it better than the controller's own feedforward from the nominal numbers."""
    from pkmctl.control.hydraulic_feedforward import actuator_feedforward
    from pkmctl.plant.simulate import decoupled_axis_law, simulate_closed_loop, trajectory_reference
    from pkmctl.trajectory.vibration import vibration_sine

    sine = pkmctl.design_trajectory(hsp, vibration_sine(hsp, direction=(0, 0, 1, 0, 0, 0), peak_to_peak=0.025,
                                                        frequency_hz=10.0, periods=5)).trajectory
    ref = trajectory_reference(hsp, sine)
    command = actuator_feedforward(hsp, nominal_identification, ref)
    assert np.sqrt(np.mean(command**2)) < 0.5  # well within the valve's range (the kernel clips at 1)
    window = (sine.time >= sine.excitation.window[0] + 0.2) & (sine.time < sine.excitation.window[1])

    def rms_error(excitation):
        run = simulate_closed_loop(hsp, ref, RunSettings(seed=4), command_excitation=excitation)
        return np.sqrt(np.mean((run.reference_lengths - run.true_lengths)[window] ** 2))

    own = rms_error(None)
    assert rms_error(command - decoupled_axis_law(hsp, ref).command_ff) < 0.4 * own  # measured 0.14 x over 8 periods


def test_the_blocked_piston_test_identifies_the_leakage(hsp, nominal_run):
    config, _, _ = load_stage(CONFIGS / "blocked_piston.yaml", BlockedPistonTestConfig)
    blocked = pkmctl.blocked_piston_test(hsp, config.test)
    assert blocked.blocked and np.ptp(blocked.lengths, axis=0).max() < 1e-5  # the pistons do not move
    result = identify_actuators(hsp, [HydraulicRecord.from_simulation(nominal_run), blocked])
    act = hsp.actuator
    np.testing.assert_allclose(result.null_leakage, act.null_leakage, rtol=0.2)
    np.testing.assert_allclose(result.internal_leakage, act.internal_leakage, rtol=0.2)
    assert not result.warnings


def test_the_force_equation_gives_friction_and_moving_mass(hsp, nominal_run):
    """Seal friction within 25 % and the moving mass (platform and specimen) within 2 %, honestly,
    from the one-second multisine, the legs' bodies nominal."""
    from pkmctl.identification.hydraulic import identify_force_equation
    from pkmctl.layouts.measurement import MeasurementRecord

    record = MeasurementRecord(nominal_run.time, nominal_run.measured_lengths, nominal_run.measured_forces)
    force = identify_force_equation(hsp, [pkmctl.LoggedRun("multisine", record)])
    mass, std = force.value("m_plat")
    assert abs(mass - hsp.truth_model.platform_mass) < min(0.02 * mass, 4 * std)
    for i in range(1, 7):
        for name, truth in ((f"fv_{i}", hsp.actuator.viscous[i - 1]), (f"fc_{i}", hsp.actuator.coulomb[i - 1])):
            value, std = force.value(name)
            assert abs(value - truth) < min(0.25 * truth, 4 * std), (name, value, std)


def test_bad_input_is_refused(hsp, nominal_run):
    palida = pkmctl.build_machine(pkmctl.load_preset("palida"))
    record = HydraulicRecord.from_simulation(nominal_run)
    with pytest.raises(PkmUserError, match="no hydraulic actuators"):
        identify_actuators(palida, [record])
    bad = record.pressure_a.copy()
    bad[100, 3] = np.nan
    with pytest.raises(PkmUserError, match="cylinder 4: the run has NaN"):
        identify_actuators(hsp, [HydraulicRecord(record.time, record.lengths, record.valve_commands, bad,
                                                 record.pressure_b, record.forces)])
    with pytest.raises(PkmUserError, match=r"pressure_b \(7500, 6\)"):
        identify_actuators(hsp, [HydraulicRecord(record.time, record.lengths, record.valve_commands, record.pressure_a,
                                                 record.pressure_b[1:], record.forces)])
    narrow = identify_actuators(hsp, [record], options=pkmctl.ChamberFitConfig(valve_frequency_range=0.02))
    assert sum("end of its search range" in line for line in narrow.warnings) == 6  # the truth is 5 % off
    with pytest.raises(PkmUserError, match="too few"):
        identify_actuators(hsp, [HydraulicRecord(*(a[:50] for a in (record.time, record.lengths, record.valve_commands,
                                                                    record.pressure_a, record.pressure_b,
                                                                    record.forces)))])


# ----------------------------------------------------------------------------- the command
@pytest.fixture(scope="module")
def campaign(tmp_path_factory, hsp, nominal_run):
    """A folder with the HSP preset and the nominal run as a measurement artefact."""
    from pkmctl.artefacts import Provenance, atomic_h5
    from pkmctl.config import SimulateConfig
    from pkmctl.layouts.measurement import write_measurement

    folder = tmp_path_factory.mktemp("hsp")
    machine_path = folder / "hsp.yaml"
    machine_path.write_text((CONFIGS.parent / "machines" / "hsp.yaml").read_text())
    provenance = Provenance.from_config(SimulateConfig(machine="hsp.yaml", trajectory="t.h5", seed=2))
    with atomic_h5(folder / "multisine.h5", "measurement", "test", provenance) as out:
        write_measurement(out, nominal_run, hsp)
    return folder


def test_the_commands_test_the_blocked_piston_and_write_the_table(campaign):
    from helpers import dump_yaml, pkmctl as run_pkmctl
    import pandas as pd

    dump_yaml(campaign / "blocked.yaml", {"machine": "hsp.yaml", "test": {"seed": 3}})
    result = run_pkmctl(campaign, "blocked-piston-test", "blocked.yaml", "-o", "blocked.h5", "-q")
    assert result.returncode == 0, result.stderr
    dump_yaml(campaign / "ida.yaml", {"machine": "hsp.yaml", "measurements": [
        {"measurement": "multisine.h5"}, {"measurement": "blocked.h5"}]})
    result = run_pkmctl(campaign, "identify-actuators", "ida.yaml", "-o", "actuators.csv", "-q")
    assert result.returncode == 0, result.stderr
    table = pd.read_csv(campaign / "actuators.csv")
    assert list(table.cylinder) == [1, 2, 3, 4, 5, 6]
    np.testing.assert_allclose(table.internal_leakage_m3_per_s_Pa, 2e-13, rtol=0.2)  # the blocked flag read back
    assert (table.bulk_modulus_Pa_std > 0).all()


def test_the_command_refuses_bad_input_cleanly(campaign):
    from helpers import check_clean_failure, dump_yaml, pkmctl as run_pkmctl

    old = campaign / "old.csv"
    old.write_text("kept\n")
    dump_yaml(campaign / "bad.yaml", {"machine": "hsp.yaml", "measurements": [{"measurement": "absent.h5"}]})
    check_clean_failure(run_pkmctl(campaign, "identify-actuators", "bad.yaml", "-o", "old.csv"), 2,
                        ("absent.h5",))
    assert old.read_text() == "kept\n"
