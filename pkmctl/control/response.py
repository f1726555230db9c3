"""The closed loop's k x k frequency response from multisine runs, one input channel at a time,
whoever ran them: the simulated plant (`plant_measurement.measure_response`) or a real machine
(`pkmctl response-excitation`, then `pkmctl response-build` from the imported logs). No plant here.

The excitation of channel i is a periodic random-phase multisine (flat amplitude up to `top_hz`, no
DC) plus a constant offset c, added to its reference for the whole periods that fit in the run. The
response is the output of that run minus that of the same run without excitation. Over the whole
periods after the first (the transient of both), G[:, i] = Y / U_i per DFT bin of one period,
averaged over periods; bin 0 holds the offset alone (the multisine has no DC), so G(0) is the mean
change of the output over a period divided by c, measured rather than extrapolated. c = dc_fraction
rms / sqrt(F), F the number of multisine bins: at dc_fraction 1 bin 0 has the power of one multisine
bin, and the DC that a nonlinear plant (friction) makes of the multisine weighs as much in it as its
distortion does in the other bins; the default 10 makes it a tenth of that (docs/real-machine.md);
at 0 there is no offset and the grid starts at 1 / period. The quality per entry is the
coherence-like ratio |G|^2 / (|G|^2 + var), var the variance of the period average from the
period-to-period spread (1 for a noise-free linear response, near 0 where it is noise). Signals in m,
time first.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pkmctl.config import PlantMeasurementConfig
from pkmctl.errors import PkmUserError


@dataclass(frozen=True)
class FrequencyResponse:
    """Measured closed-loop response: freqs (F,) Hz (from 0 Hz when G(0) was measured, else from the
    first multisine bin), response (F, k, k) complex (output, input),
    coherence (F, k, k) in [0, 1] (see the module docstring); and the raw excitation data per input
    channel: inputs (k, M) m, outputs (k, M, k) m on the M samples of the whole periods (both empty,
    shape (0,), for a response imported without its data)."""

    freqs: np.ndarray
    response: np.ndarray
    coherence: np.ndarray
    inputs: np.ndarray
    outputs: np.ndarray
    sample_time: float

    @property
    def has_data(self) -> bool:
        """Whether the multisine data (time domain) are there, which the FIR-based laws need."""
        return self.inputs.ndim == 2 and self.inputs.size > 0


def multisine(n_period: int, sample_time: float, top_hz: float, rms: float, rng: np.random.Generator
              ) -> tuple[np.ndarray, np.ndarray]:
    """One period (n_period,) of a random-phase multisine with equal amplitudes on every DFT bin
    from the first up to `top_hz`, scaled to `rms`; and the excited bin indices."""
    bins = np.arange(1, int(top_hz * n_period * sample_time) + 1)
    bins = bins[bins < n_period // 2]
    spectrum = np.zeros(n_period // 2 + 1, dtype=complex)
    spectrum[bins] = np.exp(2j * np.pi * rng.uniform(size=bins.size))
    period = np.fft.irfft(spectrum, n_period)
    return period * (rms / np.sqrt(np.mean(period**2))), bins


@dataclass(frozen=True)
class Excitation:
    """The multisine runs of a response measurement on trials of n samples: excitations (k, n, k) m
    (run i excites channel i alone over `periods` whole periods of n_period samples: multisine plus
    offset), the excited DFT bins (0 first when there is an offset), and the sample time s."""

    excitations: np.ndarray
    bins: np.ndarray
    n_period: int
    periods: int
    sample_time: float


def multisine_runs(n: int, k: int, sample_time: float, measurement: PlantMeasurementConfig) -> Excitation:
    """The k multisine runs of `measurement` (period s, top frequency Hz, rms m, dc_fraction, seed) for
    a motion of n samples, each multisine with its offset c = dc_fraction rms / sqrt(F) (module
    docstring); ValueError if fewer than two periods fit."""
    n_period = int(round(measurement.period_s / sample_time))
    periods = n // n_period
    if periods < 2:
        raise ValueError(f"the task lasts {n * sample_time:.2f} s: at least two periods of "
                         f"{measurement.period_s} s are needed")
    rng = np.random.default_rng(np.random.SeedSequence(measurement.seed))
    runs = np.zeros((k, n, k))
    for channel in range(k):
        wave, bins = multisine(n_period, sample_time, measurement.top_hz, measurement.rms, rng)
        offset = measurement.dc_fraction * measurement.rms / np.sqrt(bins.size)
        runs[channel, : periods * n_period, channel] = np.tile(wave, periods) + offset
    if measurement.dc_fraction > 0:
        bins = np.r_[0, bins]
    return Excitation(runs, bins, n_period, periods, sample_time)


def response_from_runs(design: Excitation, base: np.ndarray, outputs: np.ndarray) -> FrequencyResponse:
    """The response from the measured outputs (k, n, k) m of the k excited runs of `design` and the
    output (n, k) m of the run without excitation (module docstring)."""
    k, n_period = design.excitations.shape[0], design.n_period
    used = slice(n_period, design.periods * n_period)  # whole periods after the first (transient)
    inputs = np.array([design.excitations[i, used, i] for i in range(k)])
    responses = np.array([outputs[i, used] - base[used] for i in range(k)])
    bins = design.bins
    response = np.empty((len(bins), k, k), dtype=complex)
    coherence = np.empty((len(bins), k, k))
    for i in range(k):
        per_u = np.fft.rfft(inputs[i].reshape(-1, n_period), axis=1)[:, bins]  # (P, F)
        per_y = np.fft.rfft(responses[i].reshape(-1, n_period, k), axis=1)[:, bins, :]  # (P, F, k)
        ratio = per_y / per_u[:, :, None]  # per-period estimates of G[:, i]
        mean = ratio.mean(axis=0)
        response[:, :, i] = mean
        spread = np.mean(np.abs(ratio - mean) ** 2, axis=0) / max(ratio.shape[0] - 1, 1)
        coherence[:, :, i] = np.abs(mean) ** 2 / (np.abs(mean) ** 2 + spread + 1e-300)
    return FrequencyResponse(bins / (n_period * design.sample_time), response, coherence, inputs, responses,
                             design.sample_time)


def require_data(response: FrequencyResponse, what: str) -> None:
    """Refuse a response without its multisine data (imported as G(f) alone) for `what` needs them."""
    if not response.has_data:
        raise PkmUserError(f"{what} needs the multisine data of the response, which a response imported from CSV "
                           "lacks (it holds G(f) alone): use phase_lead, norm_optimal or the coupled contraction_mapping, "
                           "or measure with response-excitation and response-build")


UNMEASURED_WEIGHT = 0.03  # of a measured bin's, for the zero response asked above the measured band


def fir_from_response(response: FrequencyResponse, taps: int) -> np.ndarray:
    """Channel-to-channel impulse responses h (k outputs, k inputs, taps) whose frequency response is
    closest to the measured one: least squares of sum_m h[m] e^{-j w_f m T} - G(f) over the measured
    bins, real and imaginary parts, every bin weighted alike (the real G(0), when measured, once).
    On periodic data this is the time-domain fit of one period with the lags wrapping round to the
    period before, which is the input the plant was given. The data say nothing above the measured
    band, where taps of a FIR whose response lies almost all there are free (on 300 taps measured up
    to 450 of 500 Hz the fit alone puts 1e10 there): each bin of the same spacing from the top
    measured one to the Nyquist frequency asks for a zero response at UNMEASURED_WEIGHT of a measured
    bin's weight. A response imported as G(f) alone serves as well as a measured one. PkmUserError
    when the measured bins hold fewer real values than `taps`."""
    freqs = np.asarray(response.freqs, dtype=float)
    nyquist = 0.5 / response.sample_time
    spacing = float(np.min(np.diff(freqs))) if len(freqs) > 1 else nyquist
    above = np.arange(np.floor(freqs[-1] / spacing + 1e-9) + 1, np.floor(nyquist / spacing + 1e-9) + 1) * spacing
    values_measured = 2 * np.count_nonzero(freqs > 0) + np.count_nonzero(freqs == 0)
    if values_measured < taps:
        raise PkmUserError(f"a FIR model of {taps} taps needs at least as many real values of the response; its "
                           f"{len(freqs)} bins give {values_measured}: lower law.impulse_length or measure more "
                           "bins (a longer multisine period)")
    lags = np.arange(taps)
    rows, imaginary = [], []
    for grid, weight in ((freqs, 1.0), (above, UNMEASURED_WEIGHT)):
        phase = 2.0 * np.pi * grid[:, None] * response.sample_time * lags[None, :]  # (F, taps)
        has_imaginary = (grid > 0) & (grid < nyquist)  # G is real at 0 Hz and at the Nyquist frequency
        rows += [weight * np.cos(phase), -weight * np.sin(phase[has_imaginary])]
        imaginary.append(has_imaginary)
    g = response.response.reshape(len(freqs), -1)  # (F, k * k): output-major, as (k, k) flattens
    values = np.concatenate([g.real, g.imag[imaginary[0]], np.zeros((len(above) + imaginary[1].sum(), g.shape[1]))])
    fitted = np.linalg.lstsq(np.concatenate(rows), values, rcond=None)[0]  # (taps, k * k)
    k = response.response.shape[1]
    return fitted.T.reshape(k, k, taps)
