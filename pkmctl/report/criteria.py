"""The measures the claims table judges, as functions of arrays (SI units; e_RMS curves (J,) m,
one value per trial, eq. 29 summed over the six struts).

- `final_level`: the mean of the last `final_count(J)` trials (5 of 20 or of 200: one trial's
  noise is a few per cent of e_RMS, the mean of five is steadier; the last trial when J < 8).
- `trials_to_within`: the first trial from which e_RMS stays within `factor` x the final level.
- `half_life`: the first trial from which the excess over the final level stays at most half
  the excess of trial 0 (the rate of learning, free of the level the noise sets).
- `drift_after_convergence`: the 200-trial block criterion of the learning studies (blocks of 5
  trials; converged at the first block whose successor improves on it by 5 % or less; the largest
  later block over that one).
- `coupling_ratio`: the off-diagonal row sum of the measured 6 x 6 response over its diagonal
  entry, worst strut per frequency, median over the frequencies up to a limit (Gershgorin: below 1
  every strut's own response dominates what the others feed into it; the median, because a single
  frequency bin near a notch of a diagonal entry would decide a maximum).
- `per_strut_phase_lead_gate`: the paper's per-strut phase-lead design (lead and cutoff per strut
  from its own response G_ii) tuned on a measured response, and its coupled convergence factor
  on the whole 6 x 6 response beside the factor a per-strut check sees.
- `learnable_attenuation`: periodogram bins below a frequency that start `start_db` above the
  smoothed floor periodogram, and their attenuation from trial 0 to the last trial [dB]."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pkmctl.config import PhaseLeadLaw
from pkmctl.control.laws import design_law
from pkmctl.control.laws.base import GatedDesign, coupled_factors
from pkmctl.control.response import FrequencyResponse
from pkmctl.control.spectrum import periodogram

BLOCK = 5
BLOCK_TOLERANCE = 0.05
FLOOR_SMOOTH_BINS = 10  # the floor periodogram averaged over 21 bins (docs/ilc-studies.md, section 3)


def final_count(trials: int) -> int:
    return max(1, min(BLOCK, trials // 4))


def final_level(e_rms: np.ndarray) -> float:
    """Mean e_RMS [m] of the last `final_count` trials of `e_rms` (J,) m."""
    e = np.asarray(e_rms, dtype=float)
    return float(e[-final_count(len(e)):].mean())


def _stays_from(ok: np.ndarray) -> int | None:
    """The first index from which `ok` (J,) bool is True to the end (None if the last is False)."""
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return int(bad[-1] + 1) if bad.size else 0


def trials_to_within(e_rms: np.ndarray, factor: float) -> int | None:
    """The first trial from which e_RMS (J,) m stays at or below `factor` x the final level."""
    e = np.asarray(e_rms, dtype=float)
    return _stays_from(e <= factor * final_level(e))


def half_life(e_rms: np.ndarray) -> int | None:
    """The first trial from which e_RMS - final level stays at or below half of trial 0's excess
    (None when trial 0 is not above the final level)."""
    e = np.asarray(e_rms, dtype=float)
    final = final_level(e)
    if e[0] <= final:
        return None
    return _stays_from(e - final <= 0.5 * (e[0] - final))


@dataclass(frozen=True)
class Drift:
    """The block criterion: converged block index (None if learning still improves by more than
    the tolerance per block at the end), its mean [m], the largest later block over it [1]."""

    converged_block: int | None
    converged_mean: float
    worst_ratio: float

    @property
    def holds(self) -> bool:
        return self.converged_block is not None and self.worst_ratio <= 1 + BLOCK_TOLERANCE


def drift_after_convergence(e_rms: np.ndarray) -> Drift:
    e = np.asarray(e_rms, dtype=float)
    n = len(e) // BLOCK
    blocks = e[: n * BLOCK].reshape(n, BLOCK).mean(axis=1)
    for k in range(n - 1):
        if blocks[k + 1] > (1 - BLOCK_TOLERANCE) * blocks[k]:
            return Drift(k, float(blocks[k]), float((blocks[k:] / blocks[k]).max()))
    return Drift(None, float("nan"), float("nan"))


def smoothed(power: np.ndarray, half_width: int = FLOOR_SMOOTH_BINS) -> np.ndarray:
    """Moving average of a periodogram (F, k) over 2 half_width + 1 bins (shorter at the ends)."""
    kernel = np.ones(2 * half_width + 1)
    counts = np.convolve(np.ones(power.shape[0]), kernel, mode="same")
    return np.stack([np.convolve(power[:, i], kernel, mode="same") for i in range(power.shape[1])], axis=1) \
        / counts[:, None]


@dataclass(frozen=True)
class Attenuation:
    """Bins (0, below_hz] that start `start_db` above the floor: how many (of `bins` x struts), the
    least attenuation among them [dB] (NaN if none), and the attenuation of the power integrated
    over the whole band [dB]."""

    selected: int
    bins: int
    least_db: float
    band_db: float


def floor_psd(floor_error: np.ndarray, sample_time: float) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (F,) Hz and smoothed periodogram (F, 6) m^2/Hz of the non-repeating error (N, 6) m."""
    freqs, power = periodogram(floor_error, sample_time)
    return freqs, smoothed(power)


def learnable_attenuation(first: np.ndarray, last: np.ndarray, floor_error: np.ndarray, sample_time: float,
                          below_hz: float, start_db: float) -> Attenuation:
    """Attenuation trial 0 -> last trial (errors (N, 6) m) of the bins in (0, below_hz] that start at
    least `start_db` above the smoothed floor periodogram of `floor_error` (N, 6) m."""
    freqs, before = periodogram(first, sample_time)
    _, after = periodogram(last, sample_time)
    _, floor = floor_psd(floor_error, sample_time)
    band = (freqs > 0) & (freqs <= below_hz)
    tiny = np.finfo(float).tiny
    start = 10 * np.log10(np.maximum(before[band], tiny) / np.maximum(floor[band], tiny))
    attenuation = 10 * np.log10(np.maximum(before[band], tiny) / np.maximum(after[band], tiny))
    chosen = start >= start_db
    band_db = float(10 * np.log10(max(before[band].sum(), tiny) / max(after[band].sum(), tiny)))
    return Attenuation(int(chosen.sum()), int(chosen.size), float(attenuation[chosen].min()) if chosen.any()
                       else float("nan"), band_db)


def band_attenuation_db(first: np.ndarray, last: np.ndarray, sample_time: float, low_hz: float,
                        high_hz: float) -> float:
    """Attenuation [dB] trial 0 -> last of the error power (errors (N, 6) m) in (low_hz, high_hz]."""
    freqs, before = periodogram(first, sample_time)
    _, after = periodogram(last, sample_time)
    band = (freqs > low_hz) & (freqs <= high_hz)
    tiny = np.finfo(float).tiny
    return float(10 * np.log10(max(before[band].sum(), tiny) / max(after[band].sum(), tiny)))


def coupling_ratio(freqs: np.ndarray, response: np.ndarray, below_hz: float) -> float:
    """median over f in (0, below_hz] of max over strut i of sum_{j != i} |G_ij(f)| / |G_ii(f)|, from
    the response (F, 6, 6) 1 (output, input) at `freqs` (F,) Hz (NaN without such a frequency)."""
    inside = (freqs > 0) & (freqs <= below_hz)
    g = np.abs(response[inside])
    if g.size == 0:
        return float("nan")
    diagonal = np.maximum(np.einsum("fii->fi", g), np.finfo(float).tiny)
    return float(np.median(((g.sum(axis=2) - diagonal) / diagonal).max(axis=1)))


def per_strut_phase_lead_gate(freqs: np.ndarray, response: np.ndarray, coherence: np.ndarray, sample_time: float,
                              n_samples: int) -> GatedDesign:
    """The paper's per-strut phase-lead design (`design: per_strut`, default tuning) on the measured
    response (F, 6, 6) 1 with its coherence (F, 6, 6) at `freqs` (F,) Hz, for trials of `n_samples`
    samples of `sample_time` s, and its coupled factors (`factor`: whole response, `per_channel_factor`:
    the diagonal alone)."""
    measured = FrequencyResponse(freqs, response, coherence, np.zeros((6, 0)), np.zeros((6, 0, 6)), sample_time)
    return coupled_factors(measured, design_law(PhaseLeadLaw(design="per_strut"), measured, n_samples))
