"""Bugs of the learning designs, each pinned by a test that failed before its fix:
- the phase-lead tuning read its exit frequency on the measurement grid (up to a grid step off);
- the phase-lead gate checked the error-filter operator I - L G for a Q-filter design, which runs
  Q (I - L0 G);
- the norm of the channel-to-channel FIR operator (the contraction bound) came from 60 plain power
  steps, 0.997094 where the norm is 0.998382, so a gain past the true bound passed; it is now a
  bound from above;
- the phase-lead gain came from the lowest measured frequency (1 Hz, where friction scatters the
  response by +-15 %), not from G(0): the excitation now carries an offset, and bin 0 measures G(0);
  the FIR fit of the two other laws takes the offset in its data."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from scipy import signal as sps

from pkmctl.config import PhaseLeadLaw, PlantMeasurementConfig
from pkmctl.control import frequency
from pkmctl.control.laws.base import coupled_factors
from pkmctl.control.laws.contraction_mapping import mimo_norm
from pkmctl.control.laws.phase_lead import design as design_phase_lead
from pkmctl.control.response import (Excitation, FrequencyResponse, fir_from_response, multisine_runs,
                                     response_from_runs)
from pkmctl.errors import PkmUserError

T = 1e-3


def low_pass_response(k: int = 2) -> FrequencyResponse:
    """A decoupled second-order plant with a resonance near 40 Hz, measured exactly on a 1 Hz grid."""
    freqs = np.arange(1, 500) * 1.0
    b, a = sps.cheby1(2, 3, 40.0, fs=1 / T)
    _, g = sps.freqz(b, a, worN=freqs, fs=1 / T)
    response = np.zeros((len(freqs), k, k), dtype=complex)
    response[:, np.arange(k), np.arange(k)] = g[:, None]
    empty = np.zeros((k, 10))
    return FrequencyResponse(freqs, response, np.ones(response.shape), empty, np.zeros((k, 10, k)), T)


def test_a_q_filter_design_is_gated_on_the_operator_it_runs():
    fr = low_pass_response()
    law = design_phase_lead(PhaseLeadLaw(form="q_filter", design="per_strut"), fr, 4000)
    g = fr.response[:, 0, 0]
    d = law.channels[0]
    lead = d.gain * np.exp(2j * np.pi * fr.freqs * d.shift * T)
    hsq = frequency.lowpass_gain_squared(fr.freqs, d.cutoff_hz, d.order, T)
    q_filter = np.abs(hsq * (1 - lead * g))  # |Q (1 - L0 G)|, the map the Q-filter form iterates
    error_form = np.abs(1 - hsq * lead * g)  # |1 - Q L0 G|, what was checked before
    gated = coupled_factors(fr, law, band_hz=fr.freqs[-1])  # over the whole grid: above the cutoff they differ
    assert gated.factor == pytest.approx(q_filter.max(), rel=1e-9)
    assert error_form.max() - q_filter.max() > 0.01  # I - Q L0 G is 1 above the cutoff, Q (I - L0 G) below it
    np.testing.assert_allclose(gated.rho, q_filter, rtol=1e-9)


def test_the_fir_operator_norm_is_exact():
    """A 6 x 6 diagonal FIR operator of a known plant: its norm is the largest per-channel norm, the
    top singular value of that channel's lifted Toeplitz matrix (built densely here, on a short
    trial); the bound is at or above it, and within 1e-6 of it."""
    n, taps = 1500, 300
    b, a = sps.butter(2, 30.0, fs=1 / T)
    h = np.zeros((6, 6, taps))
    for i in range(6):
        h[i, i] = sps.lfilter(b, a, np.r_[1.0, np.zeros(taps - 1)]) * (1.0 - 0.01 * i)
    exact = max(sla.svdvals(sla.toeplitz(np.r_[h[i, i], np.zeros(n - taps)], np.zeros(n)))[0] for i in (0, 1))
    bound = mimo_norm(h, n)
    assert exact <= bound <= exact * (1 + 1e-6), (bound, exact)


def first_order(freqs: np.ndarray, corner_hz: float = 30.0) -> np.ndarray:
    """G = 1 / (1 + j f / corner) sampled (a unit-gain low-pass: G(0) = 1)."""
    return 1.0 / (1.0 + 1j * freqs / corner_hz)


def test_the_exit_frequency_is_interpolated_between_the_grid_points():
    """On a 1 Hz grid the exit frequency was a grid point (up to 1 Hz off); it is the crossing."""
    from scipy.optimize import brentq
    freqs = np.arange(0.0, 500.0, 1.0)
    design = frequency.phase_lead_design(freqs, first_order(freqs), T, leads=[0], gain=1.0)

    def distance(f: float) -> float:
        return abs(1 - np.exp(2j * np.pi * f * T) * first_order(np.array([f]))[0]) - 1

    exact = brentq(distance, 1.0, 499.0)
    assert design.w_max_hz == pytest.approx(exact, abs=0.02)
    assert abs(exact - round(exact)) > 0.1  # the crossing lies between grid points: the grid value would miss it


def periodic_plant(design: Excitation, response_at) -> np.ndarray:
    """The outputs (k, n, k) m of a linear plant in periodic steady state (the excited periods fill
    the run) whose response at f Hz is `response_at(f)` (F, k, k): Y(f) = G(f) U(f) on the DFT of a run."""
    n = design.excitations.shape[1]
    assert n == design.periods * design.n_period
    g = response_at(np.fft.rfftfreq(n, design.sample_time))
    return np.array([np.fft.irfft(np.einsum("foi,fi->fo", g, np.fft.rfft(run, axis=0)), n, axis=0)
                     for run in design.excitations])


def scattered(f: np.ndarray) -> np.ndarray:
    """A coupled 2 x 2 low-pass with G(0) = [[0.8, 0.1], [-0.05, 1.2]] whose 1 Hz values are 15 % high
    (as friction scatters the measured diagonal of the hexapod at 1-8 Hz)."""
    low = (1.0 / (1.0 + 1j * f / 30.0))[:, None, None]
    g = low * np.array([[0.8, 0.1], [-0.05, 1.2]])
    g[np.isclose(f, 1.0)] *= 1.15
    return g


def test_the_measured_response_starts_with_g0():
    """The offset of each excited run makes bin 0 of the per-period DFT the measured G(0), exactly on a
    linear plant; the multisine bins are those of a run without the offset (the two separate exactly);
    and the phase-lead gain is 1/G(0), not the 1/G(1 Hz) it was (15 % off here)."""
    design = multisine_runs(3000, 2, T, PlantMeasurementConfig())
    measured = response_from_runs(design, np.zeros((3000, 2)), periodic_plant(design, scattered))
    assert measured.freqs[0] == 0.0 and measured.freqs[1] == pytest.approx(1.0)
    np.testing.assert_allclose(measured.response[0], scattered(np.zeros(1))[0], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(measured.coherence[0], 1.0, rtol=1e-9)
    plain = multisine_runs(3000, 2, T, PlantMeasurementConfig(dc_fraction=0.0))
    without = response_from_runs(plain, np.zeros((3000, 2)), periodic_plant(plain, scattered))
    assert without.freqs[0] == pytest.approx(1.0)
    np.testing.assert_allclose(measured.response[1:], without.response, rtol=1e-10, atol=1e-13)
    offset = design.excitations[0, :, 0] - plain.excitations[0, :, 0]
    assert np.allclose(offset, 10 * 2e-5 / np.sqrt(len(plain.bins)))  # dc_fraction rms / sqrt(F), default 10

    law = design_phase_lead(PhaseLeadLaw(design="per_strut"), measured, 3000)
    np.testing.assert_allclose(law.gains, [1 / 0.8, 1 / 1.2], rtol=1e-9)
    assert not np.allclose(design_phase_lead(PhaseLeadLaw(design="per_strut"), without, 3000).gains, law.gains,
                           rtol=0.1)  # without G(0): 1/G(1 Hz), 15 % low


def test_the_fir_fitted_to_the_measured_response_is_the_plants():
    """A 2 x 2 FIR plant (40 white taps under an 8-tap decay: DC gains up to 3.5, |G| up to 3 above
    the multisine's 450 Hz) in periodic steady state: the FIR fitted to the measured response, with
    or without the measured G(0), has the plant's taps within 0.05 (0.041 seen: the zero response
    asked above the measured band) and its DC gain within 0.2 % (0.08 % seen; the fit of the time
    series with the first samples' lags taken as zero was 0.03 off a smoother plant's taps at the
    default offset); more taps than the bins hold real values are refused."""
    taps = 40
    rng = np.random.default_rng(7)
    h = rng.normal(size=(2, 2, taps)) * np.exp(-np.arange(taps) / 8.0)

    def fir(f: np.ndarray) -> np.ndarray:
        return np.stack([np.stack([frequency.fir_response(h[o, i], f, T) for i in range(2)], axis=-1)
                         for o in range(2)], axis=1)

    for dc_fraction in (10.0, 0.0):
        design = multisine_runs(3000, 2, T, PlantMeasurementConfig(dc_fraction=dc_fraction))
        measured = response_from_runs(design, np.zeros((3000, 2)), periodic_plant(design, fir))
        if dc_fraction:
            np.testing.assert_allclose(measured.response[0], h.sum(axis=-1), rtol=1e-10, atol=1e-12)
        fitted = fir_from_response(measured, taps)
        assert np.abs(fitted - h).max() < 0.05
        assert np.abs(fitted.sum(axis=-1) - h.sum(axis=-1)).max() <= 2e-3 * np.abs(h.sum(axis=-1)).max()
    with pytest.raises(PkmUserError, match="real values"):
        fir_from_response(measured, 2 * len(measured.freqs) + 1)


def test_the_fir_stays_bounded_above_the_measured_band():
    """300 taps from a response measured up to 450 Hz of a 500 Hz Nyquist frequency: the least-squares
    fit alone leaves the taps whose response lies above 450 Hz free (1e10 there on the golden
    campaign's response); with the zero asked there the FIR of a plant rolling off as a closed loop
    does (a second-order low-pass at 60 Hz, damping 0.7) stays below 0.05 above the band, and within
    1e-3 of the plant in it."""
    from scipy import signal as sps

    b, a = sps.cont2discrete(([(2 * np.pi * 60) ** 2], [1, 2 * 0.7 * 2 * np.pi * 60, (2 * np.pi * 60) ** 2]), T)[:2]
    freqs = np.arange(451.0)
    g = sps.freqz(b.ravel(), a, worN=freqs, fs=1 / T)[1]
    response = FrequencyResponse(freqs, g[:, None, None], np.ones((451, 1, 1)), np.empty((0, 0)),
                                 np.empty((0, 0, 0)), T)
    fitted = fir_from_response(response, 300)[0, 0]
    fitted_at = frequency.fir_response(fitted, np.arange(501.0), T)
    assert np.abs(fitted_at[451:]).max() < 0.05
    np.testing.assert_allclose(fitted_at[:451], g, rtol=0, atol=1e-3)


def test_the_simulator_measures_g0_of_its_loop(machine):
    """With every effect off but the sensor noise, the PD loop at rest has a unit static gain and no
    static coupling: G(0) = I. Every run has the same noise seed, so the noise cancels in the
    difference up to the mechanics' nonlinearity: within 5e-3 (the offset is 9.4 um, the sensor
    noise 10 um rms)."""
    from pkmctl.control.plant_measurement import measure_response
    from pkmctl.plant.simulate import RunSettings, reference_from_motion

    quiet = machine.with_effects({name: False for name in machine.effects})
    time = np.arange(3000) * machine.controller.sample_time
    pose = np.tile(machine.model.home_pose, (len(time), 1))
    ref = reference_from_motion(machine.model, time, pose, np.zeros_like(pose), np.zeros_like(pose))
    measured = measure_response(quiet, ref, RunSettings(seed=3), PlantMeasurementConfig())
    assert measured.freqs[0] == 0.0
    np.testing.assert_array_equal(measured.response[0].imag, 0.0)
    np.testing.assert_allclose(measured.response[0].real, np.eye(6), atol=5e-3)


def test_friction_leaves_the_measured_g0_within_two_per_cent_at_the_default_offset(machine):
    """Every effect on, PD around the golden campaign's circle: friction distorts the multisine into
    every bin, DC included, so bin 0 holds that DC divided by the offset. At the default dc_fraction
    10 the diagonal G(0) lies within 2 % of 1 (0.984-1.007 seen); at dc_fraction 1 it spans
    0.86-1.07, as widely as G(1 Hz) does."""
    from pathlib import Path

    from pkmctl.config import FeedbackConfig
    from pkmctl.control.plant_measurement import measure_response
    from pkmctl.layouts.trajectory import read_trajectory
    from pkmctl.plant.simulate import RunSettings, trajectory_reference

    circle = read_trajectory(Path(__file__).parents[1] / "data/golden/campaign/circle.h5", machine)
    settings = RunSettings(FeedbackConfig(law="pd"), seed=200)
    measured = measure_response(machine, trajectory_reference(machine, circle), settings, PlantMeasurementConfig())
    g0 = np.diagonal(measured.response[0]).real
    assert np.abs(g0 - 1).max() < 0.02, g0
    low = np.abs(np.diagonal(measured.response[1]))
    assert np.abs(low - 1).max() > 0.05, low  # the 1 Hz bin the gain came from is off by more
