"""The HSP's safety functions (docs/safety.md): the workspace checked before a run (joint cones, leg
clearance, the platform's box), the monitors in the compiled loop, each fault tripping its monitor
as soon as its threshold is crossed and ending in a completed controlled stop within the time
limit, no trip on the standard regime and a road-like profile, the artefact and exit code of a
tripped `pkmctl simulate`, and a learning run ending at a stopped trial. SI units.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import h5py
import numpy as np
import pytest

import pkmctl
from helpers import check_clean_failure, dump_yaml, hsp_road_spec, pkmctl as run_pkmctl
from pkmctl.config import FaultsConfig, PlantMeasurementConfig
from pkmctl.control.learning import Schedule, TrialOutput, run_trials
from pkmctl.control.plant_measurement import measure_response
from pkmctl.errors import PkmUserError
from pkmctl.machine.kinematics import LEG_PAIRS, leg_clearances, platform_joints, pose_violations
from pkmctl.plant.simulate import (RunSettings, reference_from_motion, simulate, simulate_closed_loop,
                                   trajectory_reference)
from pkmctl.trajectory import FourierSpec
from pkmctl.trajectory.vibration import vibration_sine

ROOT = Path(__file__).resolve().parents[1]
FAULT_TIME = 0.2  # s, inside the standard regime's full amplitude


@pytest.fixture(scope="module")
def hsp():
    return pkmctl.build_machine(pkmctl.load_preset("hsp"))


@pytest.fixture(scope="module")
def heave(hsp):
    """The standard regime in heave (10 Hz, 25 mm peak to peak), 3 periods."""
    spec = vibration_sine(hsp, direction=(0, 0, 1, 0, 0, 0), peak_to_peak=0.025, frequency_hz=10.0, periods=3,
                          fade_time=0.1, rest_before=0.05, rest_after=0.02)
    return pkmctl.design_trajectory(hsp, spec).trajectory


# ----------------------------------------------------------------------------- before a run
def test_leg_clearance_is_the_distance_of_the_leg_segments(hsp):
    """Against 2001 points along one leg, each at its exact distance from the other leg (the point
    projected onto it, clamped to its ends), at random poses about home."""
    rng = np.random.default_rng(5)
    pose = hsp.model.home_pose + rng.uniform(-1, 1, (4, 6)) * [0.05, 0.05, 0.05, 0.3, 0.3, 0.6]
    exact = leg_clearances(pose, hsp.model)
    tips, _ = platform_joints(pose, hsp.model.platform_points)
    a, s = hsp.model.base_points, np.linspace(0.0, 1.0, 2001)[:, None]
    for n in range(len(pose)):
        for k, (i, j) in enumerate(LEG_PAIRS):
            points, d = a[i] + s * (tips[n, i] - a[i]), tips[n, j] - a[j]
            t = np.clip((points - a[j]) @ d / (d @ d), 0.0, 1.0)
            brute = np.linalg.norm(points - (a[j] + t[:, None] * d), axis=1).min()
            assert exact[n, k] <= brute + 1e-12 and brute - exact[n, k] < 1e-6


def test_a_reference_outside_the_workspace_is_refused_before_the_run(hsp, heave):
    """Beyond the platform's box (design-trajectory and simulate both refuse it), legs closer than
    their clearance, a joint beyond its cone: each refused naming the sample, the leg and the limit."""
    high = FourierSpec(fundamental_hz=10.0, a=[[0], [0], [0.0125], [0], [0], [0]], b=[[0]] * 6,
                       offset=[0, 0, 0.68, 0, 0, 0], periods=2, fade_time=0.1, sample_time=2e-4)
    with pytest.raises(PkmUserError, match=r"platform: platform z beyond the box maximum: 0\.69\d* m \(limit 0\.69 m\)"):
        pkmctl.design_trajectory(hsp, high)
    pose = heave.pose + [0, 0, 0.08, 0, 0, 0]  # its top 0.6975 m, inside the stroke
    ref = reference_from_motion(hsp.model, heave.time, pose, heave.twist, heave.twist_dot)
    n_first = int(np.argmax(pose[:, 2] > 0.69))
    with pytest.raises(PkmUserError, match=rf"refused before the run\): sample {n_first} \(t = .*platform z beyond"):
        simulate_closed_loop(hsp, ref, RunSettings())
    wide = replace(hsp, limits=replace(hsp.limits, leg_clearance=0.14))  # the platform pairs are 0.139 m apart
    with pytest.raises(PkmUserError, match=r"sample 0 \(t = 0\.0000 s\), struts \d and \d: clearance between legs: "
                                           r"0\.1389\d* m \(limit 0\.14 m\)"):
        simulate_closed_loop(wide, reference_from_motion(hsp.model, heave.time, heave.pose, heave.twist,
                                                                heave.twist_dot), RunSettings())
    tilted = heave.pose + [0, 0, 0, 0.35, 0, 0]
    found = pose_violations(tilted[:1], hsp.model, hsp.limits)
    assert found and all("angle" in v.limit for v in found) and found[0].value > np.radians(50)


def test_a_fault_the_machine_cannot_have_is_refused():
    palida = pkmctl.build_machine(pkmctl.load_preset("palida"))
    circle = pkmctl.design_trajectory(palida, pkmctl.CircleSpec(centre=[0, 0, 0.65], radius=0.02, path_speed=0.1,
                                                                ramp_time=0.1)).trajectory
    with pytest.raises(PkmUserError, match=r"faults\.stuck_valve: the direct_drive actuators .* cannot have it"):
        simulate(palida, circle, RunSettings(faults=FaultsConfig(stuck_valve={"strut": 1, "time": 0.1})))


# ----------------------------------------------------------------------------- faults
FAULTS = {  # fault: (its config, the monitor it must trip)
    "stuck_valve": ({"stuck_valve": {"strut": 2, "time": FAULT_TIME, "opening": 0.5}}, "strut_path_error"),
    "supply_drop": ({"supply_drop": {"time": FAULT_TIME, "pressure": 8e6, "ramp_time": 0.01}}, "supply_pressure"),
    "sensor_dropout": ({"sensor": {"strut": 3, "time": FAULT_TIME, "mode": "dropout"}}, "strut_path_error"),
    "frozen_sensor": ({"sensor": {"strut": 3, "time": FAULT_TIME, "mode": "frozen", "duration": 0.02}},
                      "strut_path_error"),
    "broken_hose": ({"broken_hose": {"strut": 4, "time": FAULT_TIME, "chamber": "B"}}, "chamber_pressure"),
}


@pytest.mark.parametrize("fault", FAULTS)
def test_a_fault_trips_its_monitor_and_ends_in_a_controlled_stop(hsp, heave, fault):
    """The fault in the standard regime: its monitor trips at the first sample beyond its threshold
    (the monitored signal within it at every sample before), the stop runs from there to rest at
    home within the time limit, and every signal is finite to its last sample."""
    config, monitor = FAULTS[fault]
    run = simulate(hsp, heave, RunSettings(seed=4, faults=FaultsConfig(**config)))
    trip, safety = run.trip, hsp.safety
    assert trip is not None and trip.monitor == monitor, trip
    assert FAULT_TIME <= trip.time < FAULT_TIME + 0.03
    k = trip.sample
    if monitor == "strut_path_error":
        error = np.abs(run.reference_lengths - run.measured_lengths)
        assert error[:k].max() <= safety.strut_path_error < trip.value == pytest.approx(error[k].max())
    elif monitor == "chamber_pressure":
        low, high = safety.chamber_pressure
        assert low <= run.measured_pressures[:k].min() and run.measured_pressures[:k].max() <= high
        assert trip.value == pytest.approx(run.measured_pressures[k].min()) and trip.value < low
    else:  # the supply falls linearly, 2 bar of ripple on it: it crosses the threshold when the ramp says
        drop = config["supply_drop"]
        crossing = drop["time"] + drop["ramp_time"] * (hsp.actuator.supply_pressure - safety.supply_pressure_min) / (
            hsp.actuator.supply_pressure - drop["pressure"])
        assert trip.time == pytest.approx(crossing, abs=4e-4) and trip.value < safety.supply_pressure_min
    assert trip.stop_complete and trip.end_time - trip.time <= safety.time_limit
    assert run.time[-1] == trip.end_time and len(run.time) == len(run.true_lengths)
    assert np.abs(run.measured_lengths[-1] - hsp.home_lengths).max() <= safety.home_tolerance
    assert np.abs(run.true_rates[-1]).max() < 0.05
    assert all(np.isfinite(getattr(run, name)).all() for name in
               ("true_pose", "true_lengths", "measured_lengths", "reference_lengths", "actuator_state", "commanded_forces"))
    # the stop's reference: from the reference at the trip, within the stop's deceleration, ending at home
    stop_ref = run.reference_lengths[k:]
    np.testing.assert_allclose(stop_ref[0], heave.lengths[k], atol=1e-12)
    accel = np.diff(stop_ref, 2, axis=0) / (run.time[1] - run.time[0]) ** 2
    assert np.abs(accel).max() <= safety.deceleration * 1.01
    np.testing.assert_allclose(stop_ref[-1], hsp.home_lengths, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_no_trip_without_faults(hsp, heave, seed):
    """The standard regime in heave and the road profile (1-50 Hz in heave, roll and pitch), every
    effect and the noise on: no monitor trips, the strut error stays below half its threshold
    (benchmarks/bench_hsp_safety.py runs 10 seeds of the full regime)."""
    road = pkmctl.design_trajectory(hsp, hsp_road_spec(seed)).trajectory
    for trajectory in (heave, road):
        run = simulate(hsp, trajectory, RunSettings(seed=seed))
        assert run.trip is None and len(run.time) == len(trajectory.time)
        assert np.abs(run.reference_lengths - run.measured_lengths).max() < 0.5 * hsp.safety.strut_path_error


def test_the_other_monitors_trip(hsp, heave):
    """With the monitors before it switched off: a valve stuck fully open trips the strut speed; half
    open, with the speed off too, the platform's path error; a supply drop, the valves' saturation."""
    safety = hsp.safety
    for opening, duration, off, monitor in ((1.0, 0.02, {"strut_path_error": None}, "strut_speed"),
                                            (0.5, 0.05, {"strut_path_error": None, "strut_speed": None},
                                             "platform_position_error")):
        stuck = FaultsConfig(stuck_valve={"strut": 2, "time": FAULT_TIME, "opening": opening, "duration": duration})
        run = simulate(replace(hsp, safety=replace(safety, **off)), heave, RunSettings(seed=2, faults=stuck))
        assert run.trip.monitor == monitor and run.trip.stop_complete, run.trip
    quiet = replace(safety, supply_pressure_min=None, strut_path_error=None, platform_position_error=None,
                    platform_angle_error=None)
    run = simulate(replace(hsp, safety=quiet), heave,
                   RunSettings(seed=2, faults=FaultsConfig(supply_drop={"time": FAULT_TIME, "pressure": 4e6})))
    assert run.trip.monitor == "valve_saturation" and run.trip.value > safety.valve_saturation_time, run.trip
    assert run.saturated[run.trip.sample - int(round(safety.valve_saturation_time / 2e-4)):run.trip.sample].all(axis=0).any()


# ----------------------------------------------------------------------------- the command and learning
def test_simulate_writes_the_stop_and_exits_1(tmp_path):
    """`pkmctl simulate` with a broken hose: one line on stderr naming the monitor and the time,
    exit 1, and the measurement written with the trip, the state at the trip and the whole stop."""
    from pkmctl.commands import design_trajectory

    trajectory = design_trajectory.run(ROOT / "configs" / "hsp" / "heave_10hz.yaml", tmp_path / "heave.h5",
                                       ["test"])[0]
    config = dump_yaml(tmp_path / "run.yaml", {
        "machine": str(ROOT / "configs" / "machines" / "hsp.yaml"), "trajectory": "heave.h5", "seed": 1,
        "faults": {"broken_hose": {"strut": 4, "time": 0.3, "chamber": "B"}}})
    result = run_pkmctl(tmp_path, "simulate", str(config), "-o", "run.h5", "-q")
    check_clean_failure(result, 1, ("safety monitor chamber_pressure tripped at t = 0.3", "controlled stop complete",
                                    "run.h5"))
    with h5py.File(tmp_path / "run.h5") as f:
        assert f["safety"].attrs["monitor"] == "chamber_pressure" and f["safety"].attrs["stop_complete"] == 1
        trip, end = f["safety/trip_time"][()], f["safety/stop_end_time"][()]
        time = f["time"][()]
        assert 0.3 < trip < end <= trip + 1.0 and time[-1] == end
        stopping = f["diagnostics/stopping"][()]
        assert stopping.sum() == np.sum(time >= trip) and stopping[-1] == 1
        k = int(np.argmax(stopping))
        np.testing.assert_array_equal(f["safety/at_trip/truth/pressure_b"][()], f["truth/pressure_b"][k])
        assert f["safety/value"].attrs["units"] == "Pa" and f["safety/value"][()] < f["safety/threshold"][()]
        assert len(f["measured/lengths"]) == len(time) == len(f["truth/pressure_a"])
    assert trajectory.exists()


def test_a_stopped_trial_ends_the_learning(hsp, heave):
    """A plant whose trial 2 is stopped by a safety monitor: the iteration ends with trials 0 and 1
    and says why; a stopped trial 0 leaves nothing to learn from, nor does a stopped run of the
    response measurement."""
    reference = np.zeros((50, 6))

    class Plant:
        def __init__(self, stops_at):
            self.reference, self.stops_at = reference, stops_at

        def run(self, correction, trial):
            return TrialOutput(reference + 1e-4, stopped="monitor tripped" if trial == self.stops_at else "")

        def limit(self, correction):
            return correction

    law = SimpleNamespace(update=lambda u, e: u + 0.5 * e)
    record = run_trials(Plant(2), law, Schedule(5))
    assert len(record.e_rms_true) == 2 and "trial 2 was stopped" in record.stopped and "monitor tripped" in record.stopped
    with pytest.raises(PkmUserError, match="trial 0 was stopped, nothing to learn from"):
        run_trials(Plant(0), law, Schedule(5))
    ref = trajectory_reference(hsp, heave)
    dropout = RunSettings(faults=FaultsConfig(sensor={"strut": 1, "time": FAULT_TIME}))
    with pytest.raises(PkmUserError, match="measuring the closed loop's response: safety monitor strut_path_error"):
        measure_response(hsp, ref, dropout, PlantMeasurementConfig(period_s=0.1, top_hz=100.0))


def test_a_stop_that_cannot_complete_says_so(hsp, heave):
    """A valve stuck for good runs its strut to the stroke's end: the run ends there, the stop
    incomplete, every signal finite to that sample. A home tolerance no strut can meet: the run ends
    at the stop's time limit, beyond the trajectory's end."""
    stuck = FaultsConfig(stuck_valve={"strut": 2, "time": FAULT_TIME, "opening": 1.0, "duration": 10.0})
    run = simulate(hsp, heave, RunSettings(seed=3, faults=stuck))
    lo, hi = hsp.limits.stroke
    assert not run.trip.stop_complete and run.time[-1] == run.trip.end_time
    assert np.isfinite(run.true_lengths).all() and lo <= run.true_lengths.min() and run.true_lengths.max() <= hi
    assert abs(run.true_lengths[-1, 1] - hi) < 0.01 or abs(run.true_lengths[-1, 1] - lo) < 0.01  # at its end
    strict = replace(hsp, safety=replace(hsp.safety, home_tolerance=1e-9))
    run = simulate(strict, heave, RunSettings(seed=3, faults=FaultsConfig(sensor={"strut": 3, "time": 0.5})))
    h, limit = hsp.controller.sample_time, hsp.safety.time_limit
    assert not run.trip.stop_complete and run.trip.end_time > heave.time[-1]
    assert run.trip.end_time - run.trip.time == pytest.approx(limit - h, abs=1e-9)
    assert "controlled stop NOT complete" in run.trip.describe()
