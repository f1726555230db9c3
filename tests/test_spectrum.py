"""Periodograms and harmonic attenuation on analytic signals (pkmctl.control.spectrum)."""
from __future__ import annotations

import numpy as np
import pytest

from pkmctl.control import spectrum
from pkmctl.errors import PkmUserError

T = 1e-3  # s
N = 4000  # 4 s: bins every 0.25 Hz


@pytest.mark.parametrize("n", [N, N + 1])
def test_parseval(n):
    x = np.random.default_rng(1).standard_normal((n, 3)) * [1e-5, 2e-6, 3e-4]
    f, p = spectrum.periodogram(x, T)
    assert f.shape == (n // 2 + 1,) and p.shape == (n // 2 + 1, 3)
    assert np.isclose(f[1] - f[0], 1 / (n * T))
    np.testing.assert_allclose(p.sum(axis=0) * (f[1] - f[0]), np.mean(x**2, axis=0), rtol=1e-12)


def test_sine_power_and_white_noise_density():
    rng = np.random.default_rng(2)
    t = np.arange(N) * T
    amp, freq, sigma = 3e-5, 12.5, 1e-7  # m, Hz (a bin), m
    x = amp * np.sin(2 * np.pi * freq * t) + sigma * rng.standard_normal(N)
    f, p = spectrum.periodogram(x, T)
    k = int(np.argmax(p[:, 0]))
    assert f[k] == pytest.approx(freq)
    assert p[k, 0] * (f[1] - f[0]) == pytest.approx(amp**2 / 2, rel=1e-3)
    noise = np.delete(p[1:-1, 0], k - 1)
    assert noise.mean() == pytest.approx(2 * sigma**2 * T, rel=0.05)  # 2000 bins: 2 % standard error


def _task(amps, f0, rng, sigma):
    t = np.arange(N) * T
    return sum(a * np.cos(2 * np.pi * (i + 1) * f0 * t + 0.3 * i) for i, a in enumerate(amps)) \
        + sigma * rng.standard_normal(N)


def test_harmonic_attenuation_matches_the_amplitude_ratios():
    rng = np.random.default_rng(3)
    f0 = 0.5  # Hz: every harmonic on a bin
    before_amps = np.array([1e-4, 5e-5, 2e-5, 1e-5, 4e-6, 2e-6])
    after_amps = before_amps * 10.0 ** (-np.array([40, 30, 20, 10, 6, 0]) / 20)
    sigma = 1e-9
    _, pb = spectrum.periodogram(_task(before_amps, f0, rng, sigma), T)
    f, pa = spectrum.periodogram(_task(after_amps, f0, rng, sigma), T)
    result = spectrum.harmonic_attenuation(f, pb, pa, f0, (0.0, 2.6))
    np.testing.assert_allclose(result.freqs_hz, [0.5, 1.0, 1.5, 2.0, 2.5])
    np.testing.assert_allclose(result.before[:, 0], before_amps[:5] ** 2 / 2, rtol=1e-3)
    np.testing.assert_allclose(result.attenuation_db[:, 0], [40, 30, 20, 10, 6], atol=0.05)
    upper = spectrum.harmonic_attenuation(f, pb, pa, f0, (1.0, 3.0))  # (low, high]: 1.0 Hz is out
    np.testing.assert_allclose(upper.freqs_hz, [1.5, 2.0, 2.5, 3.0])
    np.testing.assert_allclose(upper.attenuation_db[:, 0], [20, 10, 6, 0], atol=0.05)


def test_harmonic_between_bins_keeps_its_power_with_neighbours():
    t = np.arange(N) * T
    f0 = 0.4  # Hz, not a multiple of the 0.25 Hz bins
    x = 1e-4 * np.sin(2 * np.pi * 3 * f0 * t)
    f, p = spectrum.periodogram(x, T)
    _, narrow = spectrum.harmonic_power(f, p, f0, (1.0, 1.3))
    _, wide = spectrum.harmonic_power(f, p, f0, (1.0, 1.3), half_width_bins=3)
    assert narrow[0, 0] < 0.9 * 1e-8 / 2 < wide[0, 0] < 1.01 * 1e-8 / 2


def test_band_attenuation():
    rng = np.random.default_rng(4)
    _, pb = spectrum.periodogram(_task([1e-4, 1e-4], 5.0, rng, 0.0), T)
    f, pa = spectrum.periodogram(_task([1e-5, 1e-6], 5.0, rng, 0.0), T)
    np.testing.assert_allclose(spectrum.band_attenuation(f, pb, pa, [0, 7, 20])[:, 0], [20, 40], atol=1e-6)


def test_bad_input():
    f, p = spectrum.periodogram(np.ones(10), T)
    with pytest.raises(PkmUserError, match="sample_time"):
        spectrum.periodogram(np.ones(10), 0.0)
    with pytest.raises(PkmUserError, match="same shape"):
        spectrum.harmonic_attenuation(f, p, p[:-1], 100.0, (0, 400))
    with pytest.raises(PkmUserError, match="band_hz"):
        spectrum.harmonic_power(f, p, 100.0, (300, 200))
    with pytest.raises(PkmUserError, match="no frequency"):
        spectrum.band_attenuation(f, p, p, [1.0, 2.0])


def test_learning_bandwidth_is_the_top_of_the_attenuated_measurable_bands():
    """Bands (0, 10], (10, 20], (20, 30], (30, 40] Hz: attenuated 10, 8, 3 dB and unmeasurable (at the
    floor): the bandwidth is 20 Hz; with the third band at the floor (not measurable) and the fourth
    measurable and attenuated 7 dB, it is 40 Hz."""
    from pkmctl.control.spectrum import learning_bandwidth

    freqs = np.arange(0.5, 40.0, 1.0)
    band = np.minimum((freqs // 10).astype(int), 3)
    before = np.ones((freqs.size, 2))
    after = before * 10 ** (-np.array([10.0, 8.0, 3.0, 0.0])[band] / 10)[:, None]
    floor = np.full_like(before, 0.01)
    floor[band == 3] = 1.0
    result = learning_bandwidth(freqs, before, after, floor, np.arange(0.0, 41.0, 10.0))
    np.testing.assert_allclose(result.attenuation_db, [10, 8, 3, 0], atol=1e-9)
    assert result.measurable.tolist() == [True, True, True, False] and result.bandwidth_hz == 20.0
    floor[band == 2], floor[band == 3] = 1.0, 0.01
    after[band == 3] = 10 ** -0.7
    assert learning_bandwidth(freqs, before, after, floor, np.arange(0.0, 41.0, 10.0)).bandwidth_hz == 40.0
