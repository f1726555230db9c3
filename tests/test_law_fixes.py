"""Bugs of the learning designs, each pinned by a test that failed before its fix:
- the phase-lead tuning read its exit frequency on the measurement grid (up to a grid step off);
- the phase-lead gate checked the error-filter operator I - L G for a Q-filter design, which runs
  Q (I - L0 G);
- the norm of the channel-to-channel FIR operator (the contraction bound) came from 60 plain power
  steps, 0.997094 where the norm is 0.998382, so a gain past the true bound passed; it is now a
  bound from above."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from scipy import signal as sps

from pkmctl.config import PhaseLeadLaw
from pkmctl.control import frequency
from pkmctl.control.laws.base import coupled_factors
from pkmctl.control.laws.contraction_mapping import mimo_norm
from pkmctl.control.laws.phase_lead import design as design_phase_lead
from pkmctl.control.response import FrequencyResponse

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
