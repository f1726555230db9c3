"""The trial step of learning through files, without any simulator: a scripted linear plant fed to
`ilc_step`, every update checked against the law's own formula on the lifted (dense) operator; the
controller CSV's digits and resampling; the response CSV import."""
from __future__ import annotations


import numpy as np
import pytest
from scipy import signal

import pkmctl
import pkmctl.errors
from pkmctl.config import ContractionLaw, NormOptimalLaw, PhaseLeadLaw, PlantMeasurementConfig
from pkmctl.control.learning_step import Schedule, TrialHistory, ilc_design, ilc_step
from pkmctl.control.response import multisine_runs, response_from_runs
from pkmctl.controller_csv import controller_text, read_controller_csv, write_controller_csv
from pkmctl.machine.kinematics import inverse_kinematics

N, K, TAPS, H = 200, 6, 30, 1e-3


def scripted_plant() -> np.ndarray:
    """h (6, 6, TAPS): each strut a first-order lag of unit DC gain behind 2 samples of delay, and a
    weaker, one sample later coupling to the others."""
    m = np.arange(TAPS)
    lag = np.where(m >= 2, 0.2 * 0.8 ** np.maximum(m - 2, 0), 0.0)
    coupled = np.where(m >= 3, 0.2 * 0.8 ** np.maximum(m - 3, 0), 0.0)
    h = np.empty((K, K, TAPS))
    for j in range(K):
        for i in range(K):
            h[j, i] = lag if i == j else 0.08 / (1 + abs(i - j)) * coupled
    return h


def lifted(h: np.ndarray, n: int) -> np.ndarray:
    """The dense lifted operator (k n, k n) of the FIR h on trials of n samples, channel-major."""
    k, _, taps = h.shape
    p = np.zeros((k * n, k * n))
    for j in range(k):
        for i in range(k):
            for m in range(min(taps, n)):
                idx = np.arange(m, n)
                p[j * n + idx, i * n + idx - m] = h[j, i, m]
    return p


def apply(p: np.ndarray, x: np.ndarray) -> np.ndarray:
    return (p @ x.T.reshape(-1)).reshape(K, -1).T


@pytest.fixture(scope="module")
def setting():
    machine = pkmctl.build_machine(pkmctl.load_preset("palida"))
    h = scripted_plant()
    runs = multisine_runs(3 * 200, K, H, PlantMeasurementConfig(period_s=0.2, rms=2e-5, seed=3))
    p_runs = lifted(h, runs.excitations.shape[1])
    response = response_from_runs(runs, np.zeros((runs.excitations.shape[1], K)),
                                  np.array([apply(p_runs, x) for x in runs.excitations]))
    home = np.tile([0.0, 0.0, 0.65, 0.0, 0.0, 0.0], (N, 1))
    reference = inverse_kinematics(home, machine.model).lengths
    t = np.arange(N) * H
    disturbance = 5e-5 * np.sin(2 * np.pi * 4 * t[:, None] + np.arange(K)) * np.sin(np.pi * t / t[-1])[:, None] ** 2
    return machine, h, response, home, reference, disturbance


@pytest.mark.parametrize("law", [ContractionLaw(design="coupled", impulse_length=TAPS, gain_fraction=0.5),
                                 NormOptimalLaw(change_weight=0.5, impulse_length=TAPS),
                                 PhaseLeadLaw(design="coupled", gain_fraction=0.5)], ids=lambda law: law.kind)
def test_every_update_of_a_scripted_linear_plant_is_the_laws_formula(setting, law):
    machine, h, response, home, reference, d = setting
    design = ilc_design(response, law, N, min_coherence=0.9)
    if law.kind != "phase_lead":  # the FIR model: the plant's, but for the estimator's input taken as 0 before its window
        np.testing.assert_allclose(design.law.impulse, h, rtol=0, atol=0.01)
        p = lifted(design.law.impulse, N)
    plant = lifted(h, N)
    u, history, worst = np.zeros((N, K)), TrialHistory.empty(N, K), []
    for trial in range(4):
        e = d - apply(plant, u)  # e = desired - measured, the disturbance less what the correction undoes
        result = ilc_step(machine, design, reference, reference - e, reference + u, u, history,
                          time=np.arange(N) * H, rates=np.zeros((N, K)), accelerations=np.zeros((N, K)), pose=home, twist=np.zeros((N, K)), forces=np.zeros((N, K)),
                          schedule=Schedule(10**9))
        flat = e.T.reshape(-1)
        if law.kind == "contraction_mapping":  # u + Phi P^T e
            du = (design.law.gains[0] * p.T @ flat).reshape(K, N).T
        elif law.kind == "norm_optimal":  # u + (P^T P + r I)^{-1} P^T e
            du = np.linalg.solve(p.T @ p + law.change_weight * np.eye(K * N), p.T @ flat).reshape(K, N).T
        else:  # u + Phi shift_{1+l}(F e), F the zero-phase Butterworth (ends padded with their own value)
            du = np.zeros((N, K))
            for i, channel in enumerate(design.law.channels):
                sos = signal.butter(law.order, channel.cutoff_hz, fs=1 / H, output="sos")
                filtered = signal.sosfiltfilt(sos, e[:, i], padtype="constant")
                du[: N - channel.shift, i] = channel.gain * filtered[channel.shift:]  # the last 1 + l samples: 0
        expected = u + du
        np.testing.assert_allclose(result.correction, expected, rtol=0, atol=1e-8 * np.abs(du).max())
        np.testing.assert_allclose(result.history.e_rms[-1], np.sqrt(np.mean(e**2, axis=0)), rtol=0, atol=1e-15)  # round-off of 0.7 m lengths
        assert result.offset == 0 and len(result.history.e_rms) == trial + 1
        worst.append(result.history.e_rms[-1].max())
        u, history = result.correction, result.history
    assert all(b < a for a, b in zip(worst, worst[1:])), worst  # the model is the plant: the error decays


def test_the_controller_csv_holds_every_bit_and_says_when_it_was_resampled(tmp_path):
    t = np.arange(400) * H
    rng = np.random.default_rng(5)
    correction = 1e-4 * np.sin(2 * np.pi * 3 * t[:, None] + np.arange(K)) + 1e-9 * rng.standard_normal((400, K))
    text = controller_text(t, {"correction": correction}, ["test"])
    assert "resampled" not in text and "correction_6_m" in text.splitlines()[2]
    path = tmp_path / "controller.csv"
    path.write_text(text)
    time, signals = read_controller_csv(path)
    np.testing.assert_array_equal(time, t)
    np.testing.assert_array_equal(signals["correction"], correction)  # 17 significant digits: the same doubles
    smooth = 1e-4 * np.sin(2 * np.pi * 3 * t[:, None] + np.arange(K))
    path.write_text(controller_text(t, {"correction": smooth, "feedforward": np.ones((400, K))}, ["test"],
                                    sample_time=0.25e-3))
    assert "# resampled from the design's sample time 0.001 s to 0.00025 s" in path.read_text()
    time, signals = read_controller_csv(path)
    assert len(time) == 4 * 399 + 1 and np.allclose(np.diff(time), 0.25e-3, rtol=1e-9, atol=0)
    np.testing.assert_allclose(signals["correction"][::4], smooth, rtol=0, atol=1e-18)  # through the samples
    exact = 1e-4 * np.sin(2 * np.pi * 3 * time[:, None] + np.arange(K))
    np.testing.assert_allclose(signals["correction"], exact, rtol=0, atol=1e-10)  # 1e-6 of the amplitude
    np.testing.assert_allclose(signals["feedforward"], 1.0, rtol=0, atol=1e-12)


def test_a_controller_csv_of_non_numbers_is_refused_naming_the_file(tmp_path):
    bad = np.zeros((10, K))
    bad[4, 2] = np.nan
    with pytest.raises(pkmctl.errors.PkmUserError, match=r"nan.csv: refusing .* NaN or Inf values \(first at sample 4, "
                       r"correction_3_m: nan\)"):
        write_controller_csv(tmp_path / "nan.csv", np.arange(10) * H, {"correction": bad}, ["test"])
    assert not (tmp_path / "nan.csv").exists()


def test_a_slower_controller_gets_the_signal_low_pass_filtered_not_aliased(tmp_path):
    t = np.arange(800) * H
    slow = 1e-4 * np.sin(2 * np.pi * 3 * t[:, None] + np.arange(K))
    fast = 1e-4 * np.sin(2 * np.pi * 200 * t[:, None])  # above the 125 Hz Nyquist frequency of 4 ms: would fold to 50 Hz
    path = tmp_path / "slow.csv"
    path.write_text(controller_text(t, {"correction": slow + fast}, ["test"], sample_time=4e-3))
    assert "# resampled from the design's sample time 0.001 s to 0.004 s (low-pass filtered first: zero-phase " \
           "Butterworth of order 4 at 100 Hz" in path.read_text()
    time, signals = read_controller_csv(path)
    exact = 1e-4 * np.sin(2 * np.pi * 3 * time[:, None] + np.arange(K))
    np.testing.assert_allclose(signals["correction"][3:-3], exact[3:-3], rtol=0, atol=2e-6)  # 200 Hz filtered out
    np.testing.assert_allclose(signals["correction"], exact, rtol=0, atol=1e-5)  # but for the filter's ends


def test_an_error_that_grows_trial_after_trial_stops_the_iteration(setting):
    machine, _, response, home, reference, d = setting
    design = ilc_design(response, NormOptimalLaw(change_weight=0.5, impulse_length=TAPS), N)
    scale = np.array([1.0, 0.9, 1.0, 1.1, 1.2])  # the worst e_RMS falls, then grows three times
    history = TrialHistory(np.zeros((4, N, K)), scale[:4, None, None] * d, scale[:4, None] * np.sqrt(np.mean(d**2, axis=0)),
                           np.zeros(4, dtype=int))
    common = dict(time=np.arange(N) * H, rates=np.zeros((N, K)), accelerations=np.zeros((N, K)), pose=home, twist=np.zeros((N, K)), forces=np.zeros((N, K)),
                  schedule=Schedule(10**9))
    with pytest.raises(pkmctl.errors.PkmUserError, match=r"grew by more than 5 % in each of the last 3 trials \(.* um\).*lowest error was in "
                       r"trial 1"):
        ilc_step(machine, design, reference, reference - 1.2 * d, reference, np.zeros((N, K)), history, **common)
    noisy = np.array([1.0, 0.9, 0.91, 0.92, 0.93])  # 1 % a trial, no floor known: noise, not divergence
    at_noise = TrialHistory(np.zeros((4, N, K)), noisy[:4, None, None] * d,
                            noisy[:4, None] * np.sqrt(np.mean(d**2, axis=0)), np.zeros(4, dtype=int))
    ilc_step(machine, design, reference, reference - 0.93 * d, reference, np.zeros((N, K)), at_noise, **common)
    with pytest.raises(pkmctl.errors.PkmUserError, match=r"grew by more than 0.5 % in each"):
        ilc_step(machine, design, reference, reference - 0.93 * d, reference, np.zeros((N, K)), at_noise,
                 growth_margin=0.005, **common)
    floor = 2 * np.sqrt(np.mean(d**2, axis=0))  # all of it noise: growing at the floor is not a reason to stop
    assert ilc_step(machine, design, reference, reference - 1.2 * d, reference, np.zeros((N, K)), history,
                    floor=floor, **common).at_floor
    uneven = floor.copy()  # strut 1's floor high, the others' below their error: not at the floor, strut by strut
    uneven[0], uneven[1:] = 10 * floor[0], 0.1 * floor[1:]
    assert not ilc_step(machine, design, reference, reference - 0.5 * d, reference, np.zeros((N, K)), TrialHistory.empty(N, K),
                        floor=uneven, **common).at_floor


def test_a_correction_beyond_the_acceleration_limit_is_refused(setting):
    from dataclasses import replace

    machine, _, response, home, reference, d = setting
    design = ilc_design(response, PhaseLeadLaw(design="coupled", gain_fraction=0.5), N)
    common = dict(time=np.arange(N) * H, rates=np.zeros((N, K)), accelerations=np.zeros((N, K)), pose=home,
                  twist=np.zeros((N, K)), forces=np.zeros((N, K)), schedule=Schedule(10**9))
    args = (machine, design, reference, reference - d, reference, np.zeros((N, K)), TrialHistory.empty(N, K))
    ilc_step(*args, **common)  # 50 um at 4 Hz: well inside every limit of the machine
    slow = replace(machine, limits=replace(machine.limits, acceleration_max=1e-3))
    with pytest.raises(pkmctl.errors.PkmUserError, match=r"strut acceleration: .* m/s\^2 \(limit 0.001 m/s\^2\)"):
        ilc_step(slow, *args[1:], **common)
