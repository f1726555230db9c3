"""Error periodograms and the attenuation of the task's harmonics (paper Figures 12 and 14; SI units).

Signals are (N, k) arrays, time on the first axis, one column per strut, in m; sample time in s.

- `periodogram`: one-sided power spectral density over the whole trial, rectangular window (none),
  no detrending. With X = rfft(x) (unnormalised DFT) and T the sample time,
      P[m] = c_m |X[m]|^2 T / N   [m^2/Hz],   c_m = 2 except c_0 = 1 and, for even N, c_{N/2} = 1,
  at f[m] = m / (N T). Parseval: sum_m P[m] df = mean(x^2) with df = 1 / (N T), exactly. A sine of
  amplitude A at a bin frequency puts A^2 / 2 into that one bin (P = A^2 N T / 2); white noise of
  variance s^2 has an expected density 2 s^2 T. The trials start and end at rest, so the error is
  near zero at both ends and no window is needed to limit leakage.
- `harmonic_power` / `harmonic_attenuation`: the power at each harmonic k f0 (k >= 1) of the task's
  fundamental f0 inside a band, taken from the bin nearest to k f0 plus `half_width_bins` bins on
  either side (power x df, in m^2), and the attenuation 10 log10(before / after) in dB between two
  periodograms of the same length. A harmonic that does not fall on a bin leaks into its neighbours;
  the same bins are compared before and after, so ratios stay meaningful.
- `band_attenuation`: the same ratio for the power integrated over frequency bands.

No file I/O, no printing.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pkmctl.errors import PkmUserError


def _columns(signal: np.ndarray) -> np.ndarray:
    x = np.asarray(signal, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] < 2:
        raise PkmUserError(f"signal must be (N,) or (N, k) with N >= 2, time first (got shape {np.shape(signal)})")
    if not np.all(np.isfinite(x)):
        raise PkmUserError("signal must be finite")
    return x


def periodogram(signal: np.ndarray, sample_time: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided periodogram of `signal` (N, k) [m] sampled every `sample_time` [s] over the whole
    record: frequencies (N // 2 + 1,) [Hz] and power spectral density (N // 2 + 1, k) [m^2/Hz]
    (normalisation in the module docstring; a 1-D signal gives a (F, 1) result)."""
    x = _columns(signal)
    if not (np.isfinite(sample_time) and sample_time > 0):
        raise PkmUserError(f"sample_time must be positive and finite (got {sample_time})")
    n = x.shape[0]
    spectrum = np.fft.rfft(x, axis=0)
    power = np.abs(spectrum) ** 2 * sample_time / n
    power[1:] *= 2.0
    if n % 2 == 0:
        power[-1] /= 2.0
    return np.fft.rfftfreq(n, sample_time), power


def _check_pair(freqs: np.ndarray, before: np.ndarray, after: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    f = np.asarray(freqs, dtype=float)
    b, a = np.asarray(before, dtype=float), np.asarray(after, dtype=float)
    if f.ndim != 1 or f.size < 2 or np.any(np.diff(f) <= 0):
        raise PkmUserError("freqs must be a rising 1-D array of at least two frequencies")
    if b.shape != a.shape or b.shape[0] != f.size:
        raise PkmUserError(f"the periodograms must have the same shape with one row per frequency "
                           f"(got {b.shape} and {a.shape} for {f.size} frequencies)")
    return f, b, a


def harmonic_power(freqs: np.ndarray, power: np.ndarray, fundamental_hz: float, band_hz: tuple[float, float],
                   half_width_bins: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The harmonics k f0 (k >= 1) of `fundamental_hz` inside `band_hz` = (low, high] [Hz] and their
    power (H, k) [m^2]: the periodogram `power` (F, k) [m^2/Hz] summed over the bin nearest to each
    harmonic and `half_width_bins` bins either side, times the bin width."""
    f, p, _ = _check_pair(freqs, power, power)
    low, high = (float(v) for v in band_hz)
    if not (fundamental_hz > 0 and np.isfinite(fundamental_hz)):
        raise PkmUserError(f"fundamental_hz must be positive and finite (got {fundamental_hz})")
    if not (0 <= low < high):
        raise PkmUserError(f"band_hz must be (low, high) with 0 <= low < high (got {band_hz})")
    if half_width_bins < 0:
        raise PkmUserError(f"half_width_bins must be non-negative (got {half_width_bins})")
    df = f[1] - f[0]
    k = np.arange(max(1, int(np.floor(low / fundamental_hz))), int(np.floor(min(high, f[-1]) / fundamental_hz)) + 1)
    harmonics = k * fundamental_hz
    harmonics = harmonics[(harmonics > low) & (harmonics <= high)]
    centre = np.clip(np.rint((harmonics - f[0]) / df).astype(int), 0, f.size - 1)
    p2 = p if p.ndim == 2 else p[:, None]
    rows = [p2[max(0, c - half_width_bins): c + half_width_bins + 1].sum(axis=0) * df for c in centre]
    return harmonics, np.array(rows).reshape(len(harmonics), p2.shape[1])


@dataclass(frozen=True)
class HarmonicAttenuation:
    """Per harmonic (H,) [Hz] and strut: power before and after (H, k) [m^2], attenuation (H, k) [dB]
    (positive when the error fell)."""

    freqs_hz: np.ndarray
    before: np.ndarray
    after: np.ndarray
    attenuation_db: np.ndarray


def _db(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    tiny = np.finfo(float).tiny
    return 10.0 * np.log10(np.maximum(num, tiny) / np.maximum(den, tiny))


def harmonic_attenuation(freqs: np.ndarray, before: np.ndarray, after: np.ndarray, fundamental_hz: float,
                         band_hz: tuple[float, float], half_width_bins: int = 0) -> HarmonicAttenuation:
    """Attenuation 10 log10(P_before / P_after) [dB] at each task harmonic inside `band_hz` (Hz),
    from two periodograms (F, k) [m^2/Hz] on the same frequencies `freqs` (F,) [Hz]."""
    f, b, a = _check_pair(freqs, before, after)
    harmonics, pb = harmonic_power(f, b, fundamental_hz, band_hz, half_width_bins)
    _, pa = harmonic_power(f, a, fundamental_hz, band_hz, half_width_bins)
    return HarmonicAttenuation(harmonics, pb, pa, _db(pb, pa))


def band_attenuation(freqs: np.ndarray, before: np.ndarray, after: np.ndarray,
                     edges_hz: np.ndarray) -> np.ndarray:
    """Attenuation [dB] of the power integrated over each band (edges[i], edges[i + 1]] [Hz]:
    (B, k) for B = len(edges) - 1 bands, from two periodograms (F, k) [m^2/Hz]."""
    f, b, a = _check_pair(freqs, before, after)
    edges = np.asarray(edges_hz, dtype=float)
    if edges.ndim != 1 or edges.size < 2 or np.any(np.diff(edges) <= 0):
        raise PkmUserError("edges_hz must be a rising 1-D array of at least two frequencies")
    b2, a2 = (v if v.ndim == 2 else v[:, None] for v in (b, a))
    rows = []
    for low, high in zip(edges[:-1], edges[1:]):
        inside = (f > low) & (f <= high)
        if not inside.any():
            raise PkmUserError(f"the band ({low:g}, {high:g}] Hz holds no frequency of the periodogram")
        rows.append(_db(b2[inside].sum(axis=0), a2[inside].sum(axis=0)))
    return np.array(rows)


@dataclass(frozen=True)
class LearningBandwidth:
    """The learning bandwidth (Hz; 0 if the first measurable band is not attenuated enough) and per
    band (edges (B + 1,) Hz): the attenuation of the error power summed over the struts (B,) dB and
    whether the band is measurable (B,): its power before learning at least `measurable_factor` x
    the noise floor's power in it."""

    bandwidth_hz: float
    edges_hz: np.ndarray
    attenuation_db: np.ndarray
    measurable: np.ndarray


def learning_bandwidth(freqs: np.ndarray, before: np.ndarray, after: np.ndarray, floor: np.ndarray,
                       edges_hz: np.ndarray, attenuation_db: float = 6.0,
                       measurable_factor: float = 4.0) -> LearningBandwidth:
    """The highest frequency up to which learning attenuated the error by `attenuation_db`: the top edge
    of the highest band such that every measurable band (see `LearningBandwidth`) at or below it is
    attenuated by at least that much, from the periodograms (F, k) m^2/Hz of the error before and after
    learning and of the noise floor's error (the non-repeating part), on the frequencies `freqs` (F,) Hz,
    power summed over the struts and over each band (edges[i], edges[i + 1]]."""
    f, b, a = _check_pair(freqs, before, after)
    _, n, _ = _check_pair(freqs, floor, floor)
    edges = np.asarray(edges_hz, dtype=float)
    total = [v.sum(axis=1) if v.ndim == 2 else v for v in (b, a, n)]
    att = band_attenuation(f, total[0], total[1], edges)[:, 0]
    floor_db = band_attenuation(f, total[0], total[2], edges)[:, 0]
    measurable = floor_db >= 10.0 * np.log10(measurable_factor)
    failed = np.flatnonzero(measurable & (att < attenuation_db))
    good = measurable & (att >= attenuation_db)
    below = good if failed.size == 0 else good & (np.arange(len(att)) < failed[0])
    top = float(edges[1:][below].max()) if below.any() else 0.0
    return LearningBandwidth(top, edges, att, measurable)
