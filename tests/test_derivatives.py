"""Velocities and accelerations of measured motion: the Fourier route against zero-phase filtering.

Synthetic: the Fourier motion of configs/examples/fourier.yaml (0.5 Hz, 3 harmonics; here 4
periods) sampled at 1 kHz with white noise of 10 um RMS quantised to 1 um on each coordinate.
The best zero-phase result is searched over a grid of cutoffs, per coordinate and separately for
velocity and acceleration. Measured (seed 0): the Fourier route is about 22x more accurate in
velocity and 180x in acceleration (the factors are printed, `pytest -s`); the cutoff of
`choose_cutoff` is within about 1 % of the grid's best.

Closed loop: the same excitation (2 periods) run on the simulated machine, poses from the forward
kinematics of the measured strut lengths, both routes compared with the simulation's true twist.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from pkmctl.config import DesignTrajectoryConfig
from pkmctl.configio import load_config
from pkmctl.errors import PkmUserError
from pkmctl.identification.derivatives import (choose_cutoff, common_cutoff, fit_residual_rms, fourier_derivatives, fourier_fit,
                                               white_noise_density, zero_phase_derivatives)
from pkmctl.machine.kinematics import forward_kinematics, inverse_kinematics, pose_rates_to_twist
from pkmctl.trajectory.motion import strut_motion
from pkmctl.plant.simulate import (EFFECTS, RunSettings, effective_machine, reference_from_motion,
                                   rigid_body_feedforward, simulate_closed_loop)
from pkmctl.trajectory import FourierSpec, fourier_motion, generate, periodic_window

EXAMPLE = Path(__file__).resolve().parents[1] / "configs" / "examples" / "fourier.yaml"
NOISE, QUANTUM = 1e-5, 1e-6
NOISE_RMS = float(np.hypot(NOISE, QUANTUM / np.sqrt(12)))  # white noise plus quantisation
GRID = np.geomspace(1.0, 60.0, 60)  # Hz


def example_spec(periods: int) -> FourierSpec:
    spec = load_config(EXAMPLE, DesignTrajectoryConfig).trajectory
    assert isinstance(spec, FourierSpec)
    return spec.model_copy(update={"periods": periods})


def rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(e))))


def hall(values: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """White noise of NOISE RMS, then quantised to QUANTUM, like the Hall sensors."""
    return np.round((values + rng.standard_normal(values.shape) * NOISE) / QUANTUM) * QUANTUM


@pytest.fixture(scope="module")
def synthetic():
    spec = example_spec(periods=4)
    samples = generate(spec)
    noisy = hall(samples.pose, np.random.default_rng(0))
    return spec, samples, noisy


def test_exact_motion_is_reproduced():
    spec = example_spec(periods=2)
    t = generate(spec).time
    pose, pose_dot, pose_ddot = fourier_motion(spec, t)
    fit = fourier_fit(t, pose, spec.fundamental_hz, spec.n_harmonics, periodic_window(spec))
    m = fit.mask
    assert fit.periods == 2 and m.sum() == 4000
    assert np.abs(fit.pose - pose[m]).max() < 1e-9
    assert np.abs(fit.pose_dot - pose_dot[m]).max() < 1e-9
    assert np.abs(fit.pose_ddot - pose_ddot[m]).max() < 1e-9
    assert fit.residual_rms.max() < 1e-9
    # the coefficients are those of the spec (theta = [offset; a^T; b^T])
    np.testing.assert_allclose(fit.coefficients, np.vstack([spec.offset, np.transpose(spec.a), np.transpose(spec.b)]),
                               rtol=0, atol=1e-12)
    # the fit evaluates anywhere, e.g. half a sample later
    later = fit.evaluate(fit.time + 5e-4)
    exact = fourier_motion(spec, fit.time + 5e-4)
    for got, want in zip(later, exact):
        assert np.abs(got - want).max() < 1e-9
    # a window longer than whole periods is cut to whole periods; the 3-tuple form gives the same
    start, end = periodic_window(spec)
    pose_fit, dot, ddot = fourier_derivatives(t, pose, spec.fundamental_hz, spec.n_harmonics, (start, end + 0.7))
    assert len(pose_fit) == 4000 and np.abs(dot - pose_dot[m]).max() < 1e-9


def test_fourier_route_beats_the_best_zero_phase_filter(synthetic):
    spec, samples, noisy = synthetic
    fit = fourier_fit(samples.time, noisy, spec.fundamental_hz, spec.n_harmonics, periodic_window(spec))
    m = fit.mask
    fourier_v, fourier_a = rms(fit.pose_dot - samples.pose_dot[m]), rms(fit.pose_ddot - samples.pose_ddot[m])
    # the residual is the sensor noise: the fit holds all of the motion
    np.testing.assert_allclose(fit.residual_rms, NOISE_RMS, rtol=0.05)
    np.testing.assert_allclose(fit_residual_rms(samples.time, noisy, spec.fundamental_hz, spec.n_harmonics,
                                                periodic_window(spec)), fit.residual_rms)
    mse_v, mse_a = np.empty((len(GRID), 6)), np.empty((len(GRID), 6))
    for i, cutoff in enumerate(GRID):
        _, d1, d2 = zero_phase_derivatives(samples.time, noisy, cutoff)
        mse_v[i] = np.mean((d1[m] - samples.pose_dot[m]) ** 2, axis=0)
        mse_a[i] = np.mean((d2[m] - samples.pose_ddot[m]) ** 2, axis=0)
    best_v, best_a = np.sqrt(mse_v.min(axis=0).mean()), np.sqrt(mse_a.min(axis=0).mean())
    assert 0 < mse_v.argmin(axis=0).min() and mse_v.argmin(axis=0).max() < len(GRID) - 1  # optimum inside
    factor_v, factor_a = best_v / fourier_v, best_a / fourier_a
    print(f"\nsynthetic, 4 periods: Fourier route velocity RMS error {fourier_v:.3g}, acceleration {fourier_a:.3g}; "
          f"best zero-phase {best_v:.3g}, {best_a:.3g}: factors {factor_v:.1f} (velocity), {factor_a:.1f} (acceleration)")
    assert factor_v >= 5
    assert factor_a >= 10

    cutoff = choose_cutoff(samples.time, noisy, NOISE_RMS)
    _, d1, d2 = zero_phase_derivatives(samples.time, noisy, cutoff)
    chosen_v, chosen_a = rms(d1[m] - samples.pose_dot[m]), rms(d2[m] - samples.pose_ddot[m])
    print(f"choose_cutoff {np.round(cutoff, 1)} Hz: errors {chosen_v / best_v:.3f} and {chosen_a / best_a:.3f} "
          f"times the grid's best")
    assert chosen_v < 1.1 * best_v
    assert chosen_a < 1.1 * best_a
    # cutoff None: chosen for noise_rms inside zero_phase_derivatives
    _, d1_auto, _ = zero_phase_derivatives(samples.time, noisy, None, noise_rms=NOISE_RMS)
    np.testing.assert_array_equal(d1_auto, d1)


def test_zero_phase_route_on_exact_data():
    """Without noise the zero-phase route has no lag and leaves the central differences' own error
    (order h^2: about 3e-6 and 1e-5 here) on the pure series, 0.1 s inside the periodic window
    (the fades are only C2: the filter spreads their kinks in the acceleration over ~3 / cutoff)."""
    spec = example_spec(periods=2)
    samples = generate(spec)
    start, end = periodic_window(spec)
    inner = (samples.time > start + 0.1) & (samples.time < end - 0.1)
    smooth, d1, d2 = zero_phase_derivatives(samples.time, samples.pose, 50.0)
    assert np.abs(smooth - samples.pose)[inner].max() < 1e-9
    assert np.abs(d1 - samples.pose_dot)[inner].max() < 1e-5
    assert np.abs(d2 - samples.pose_ddot)[inner].max() < 1e-4
    # the chosen cutoff grows as the noise falls
    low, high = (choose_cutoff(samples.time, hall(samples.pose, np.random.default_rng(1)), s)[0]
                 for s in (NOISE_RMS * 100, NOISE_RMS))
    assert low < high


def test_common_cutoff_is_not_set_by_a_coordinate_that_barely_moves(synthetic):
    """Five coordinates follow the excitation, the sixth creeps (a slow 2 mm drift, as the yaw of a
    circle does): alone it asks for a cutoff near 1 Hz, which would smooth away the others' motion.
    The common cutoff minimises the summed error: it stays at the moving coordinates' level; a
    weight 0 takes a coordinate out; bad weights are refused."""
    _, samples, _ = synthetic
    pose = samples.pose.copy()
    pose[:, 5] = 0.002 * np.sin(2 * np.pi * 0.05 * samples.time)
    noisy = hall(pose, np.random.default_rng(3))
    each = choose_cutoff(samples.time, noisy, NOISE_RMS)
    assert each[5] < 0.3 * each[:5].min(), each
    common = common_cutoff(samples.time, noisy, NOISE_RMS)
    assert each[:5].min() * 0.7 < common < each[:5].max() * 1.3, (each, common)
    alone = common_cutoff(samples.time, noisy, NOISE_RMS, [0, 0, 0, 0, 0, 1])
    assert alone == pytest.approx(each[5])
    for bad in ([0] * 6, [1, 1, 1, 1, 1, -1], [np.nan] * 6):
        with pytest.raises(PkmUserError, match="weights"):
            common_cutoff(samples.time, noisy, NOISE_RMS, bad)


def test_white_noise_density():
    x = np.random.default_rng(2).standard_normal(200_000) * 3.0
    _, psd = signal.welch(x, fs=1000.0, nperseg=1000)
    assert abs(np.median(psd[5:-5]) / white_noise_density(3.0, 1e-3) - 1) < 0.05


def test_windows_and_inputs_refused():
    spec = example_spec(periods=2)
    t = generate(spec).time
    pose = fourier_motion(spec, t)[0]
    start, end = periodic_window(spec)
    with pytest.raises(PkmUserError, match="less than one whole period"):
        fourier_fit(t, pose, 0.5, 3, (start, start + 1.9))
    with pytest.raises(PkmUserError, match="not covered by the samples"):
        fourier_fit(t, pose, 0.5, 3, (start, t[-1] + 2.0))
    with pytest.raises(PkmUserError, match="not below the Nyquist"):
        fourier_fit(t, pose, 0.5, 1000, (start, end))
    coarse = np.arange(0, 1.0, 0.1)  # 10 samples of one period at 1 Hz, 4 harmonics: 9 coefficients
    with pytest.raises(PkmUserError, match="holds 10 samples, fewer than 3 x 9"):
        fourier_fit(coarse, np.sin(2 * np.pi * coarse)[:, None], 1.0, 4, (0.0, 1.0))
    with pytest.raises(PkmUserError, match="must increase"):
        fourier_fit(t[::-1], pose, 0.5, 3, (start, end))
    uneven = t.copy()
    uneven[100:] += 3e-4
    with pytest.raises(PkmUserError, match="uniform sampling"):
        zero_phase_derivatives(uneven, pose, 10.0)
    with pytest.raises(PkmUserError, match="Nyquist"):
        zero_phase_derivatives(t, pose, 600.0)
    with pytest.raises(PkmUserError, match="needs a cutoff frequency or the sensor noise"):
        zero_phase_derivatives(t, pose, None)
    with pytest.raises(PkmUserError, match="noise_rms must be > 0"):
        choose_cutoff(t, pose, 0.0)


# --- closed loop -----------------------------------------------------------------------------------


def pose_noise_rms(model, length_noise: float) -> np.ndarray:
    """RMS (6,) of the pose noise that white length noise causes at the home pose (J^-1 of the
    pose-coordinate Jacobian; the example stays near home with small angles)."""
    jinv = np.linalg.inv(inverse_kinematics(model.home_pose[None], model).jacobian[0])
    return np.sqrt(np.sum(jinv**2, axis=1)) * length_noise


def routes(spec: FourierSpec, model, time: np.ndarray, lengths: np.ndarray, guess: np.ndarray, result):
    """RMS errors of twist and twist derivative of both routes against the truth on the periodic
    window, and those of the truth's own best series (the Fourier fit of the true pose)."""
    pose = forward_kinematics(lengths, model, guess)
    window = periodic_window(spec)
    fit = fourier_fit(time, pose, spec.fundamental_hz, spec.n_harmonics, window)
    m = fit.mask
    f_twist, f_twist_dot = pose_rates_to_twist(fit.pose, fit.pose_dot, fit.pose_ddot)
    _, d1, d2 = zero_phase_derivatives(time, pose, None, noise_rms=pose_noise_rms(model, NOISE_RMS))
    z_twist, z_twist_dot = (x[m] for x in pose_rates_to_twist(pose, d1, d2))
    true_fit = fourier_fit(time, result.true_pose, spec.fundamental_hz, spec.n_harmonics, window)
    s_twist, s_twist_dot = pose_rates_to_twist(true_fit.pose, true_fit.pose_dot, true_fit.pose_ddot)
    twist, twist_dot = result.true_twist[m], result.true_twist_dot[m]
    return {"fourier": (rms(f_twist - twist), rms(f_twist_dot - twist_dot)),
            "zero_phase": (rms(z_twist - twist), rms(z_twist_dot - twist_dot)),
            "departure": (rms(s_twist - twist), rms(s_twist_dot - twist_dot))}


def report(label: str, errors: dict) -> None:
    (fv, fa), (zv, za), (sv, sa) = errors["fourier"], errors["zero_phase"], errors["departure"]
    print(f"\n{label}: Fourier route twist RMS error {fv:.3g}, twist derivative {fa:.3g}; zero-phase {zv:.3g}, "
          f"{za:.3g}: factors {zv / fv:.2f}, {za / fa:.2f}; the truth's departure from the series {sv:.3g}, {sa:.3g}")


@pytest.fixture(scope="module")
def excitation(machine):
    spec = example_spec(periods=2)
    record = strut_motion(machine, generate(spec))
    return spec, record, machine.model


def test_closed_loop_machine_following_the_series(machine, excitation):
    """Where the machine follows the designed series (the truth's effects off, so the nominal
    rigid-body feedforward is exact, and the sensor noise outside the loop: the Hall readings are
    the true lengths plus 10 um white noise quantised to 1 um), the Fourier route from the
    measured lengths is closer to the true twist than the zero-phase route. Measured: about 15x
    in the twist, 2x in its derivative (that one is bounded by the truth's departure from the
    series: the force command is held over each sample)."""
    spec, record, model = excitation
    ref = reference_from_motion(model, record.time, record.pose, record.twist, record.twist_dot)
    ref = reference_from_motion(model, record.time, record.pose, record.twist, record.twist_dot,
                                rigid_body_feedforward(model, ref))
    plant = effective_machine(machine, {name: False for name in EFFECTS}, 0.0)
    result = simulate_closed_loop(plant, ref, RunSettings(seed=0))
    lengths = hall(result.true_lengths, np.random.default_rng(4))
    errors = routes(spec, model, record.time, lengths, record.pose, result)
    report("closed loop, machine following the series", errors)
    (fv, fa), (zv, za) = errors["fourier"], errors["zero_phase"]
    assert fv < zv / 5
    assert fa < za


def test_closed_loop_default_machine(machine, excitation):
    """The default machine (every truth effect, the sensor noise inside the PD loop, the nominal
    feedforward of rigid bodies and friction): the true motion departs from the series by a
    broadband, non-periodic motion (mostly the sensor noise fed back through the PD gains, about
    13 N RMS per strut, then the random force and the friction at reversals) well above the noise
    floor up to tens of Hz. The Fourier route cannot hold it by construction: its error is that
    departure, the measurement noise adds almost nothing (asserted). The zero-phase route follows
    part of it and is then closer to the true twist (measured: about 1.7x in the twist, 1.2x in
    its derivative; printed, not asserted)."""
    spec, record, model = excitation
    ref = reference_from_motion(model, record.time, record.pose, record.twist, record.twist_dot,
                                record.nominal_forces)
    result = simulate_closed_loop(machine, ref, RunSettings(seed=0))
    errors = routes(spec, model, record.time, result.measured_lengths, record.pose, result)
    report("closed loop, default machine", errors)
    (fv, fa), (sv, sa) = errors["fourier"], errors["departure"]
    assert fv == pytest.approx(sv, rel=0.02)
    assert fa == pytest.approx(sa, rel=0.02)
