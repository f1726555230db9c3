"""The closed loop's dynamics from strut reference to measured strut length, measured on the full
simulated plant around a task's motion (SI units: references and lengths in m).

One strut at a time, a periodic multisine (random phases, flat amplitude up to `top_hz`) is added
to the reference of the running task. The response is the measured lengths of that run minus those
of the same run without excitation, with the same noise seed, so that sensor noise and the task's
own error cancel up to the plant's nonlinearity. Over the whole periods after the first, the 6 x 6
frequency response is G[:, i] = Y / U_i, averaged over periods. Its quality per entry is given as
a coherence-like ratio |G|^2 / (|G|^2 + var), var the variance of the period average estimated
from the period-to-period spread (1 for a noise-free linear response, near 0 where it is noise).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from pkmctl.config import PlantMeasurementConfig
from pkmctl.machine.machine import Machine
from pkmctl.errors import PkmUserError
from pkmctl.plant.simulate import Reference, RunSettings, simulate_closed_loop


@dataclass(frozen=True)
class FrequencyResponse:
    """Measured closed-loop response: freqs (F,) Hz, response (F, 6, 6) complex (output strut,
    input strut), coherence (F, 6, 6) in [0, 1] (see the module docstring); and the raw excitation data per input strut:
    inputs (6, M) m, outputs (6, M, 6) m on the M samples of the whole periods."""

    freqs: np.ndarray
    response: np.ndarray
    coherence: np.ndarray
    inputs: np.ndarray
    outputs: np.ndarray
    sample_time: float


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


def measure_response(machine: Machine, ref: Reference, settings: RunSettings,
                     measurement: PlantMeasurementConfig = PlantMeasurementConfig(),
                     progress: Callable[[str], None] | None = None) -> FrequencyResponse:
    """Measure the 6 x 6 response around the motion of `ref` (see the module docstring) with the
    multisine of `measurement` (period s, top frequency Hz, rms m, seed); the reference must last at
    least two periods."""
    period_s, top_hz, rms = measurement.period_s, measurement.top_hz, measurement.rms
    h = machine.controller.sample_time
    n_period = int(round(period_s / h))
    n = len(ref.time)
    periods = n // n_period
    if periods < 2:
        raise ValueError(f"the task lasts {n * h:.2f} s: at least two periods of {period_s} s are needed")
    rng = np.random.default_rng(np.random.SeedSequence(measurement.seed))
    base = _untripped(simulate_closed_loop(machine, ref, settings)).measured_lengths
    used = slice(n_period, periods * n_period)  # whole periods after the first (transient)
    inputs, outputs = [], []
    spectra_u, spectra_y = [], []
    for strut in range(6):
        if progress:
            progress(f"measuring the response to strut {strut + 1} of 6")
        wave, bins = multisine(n_period, h, top_hz, rms, rng)
        excitation = np.zeros((n, 6))
        excitation[: periods * n_period, strut] = np.tile(wave, periods)
        run = _untripped(simulate_closed_loop(machine, replace(ref, lengths=ref.lengths + excitation), settings))
        response = run.measured_lengths - base
        u = excitation[used, strut]
        y = response[used]
        inputs.append(u)
        outputs.append(y)
        per_u = np.fft.rfft(u.reshape(-1, n_period), axis=1)[:, bins]  # (P, F)
        per_y = np.fft.rfft(y.reshape(-1, n_period, 6), axis=1)[:, bins, :]  # (P, F, 6)
        spectra_u.append(per_u)
        spectra_y.append(per_y)
    freqs = bins / (n_period * h)
    response = np.empty((len(bins), 6, 6), dtype=complex)
    coherence = np.empty((len(bins), 6, 6))
    for i in range(6):
        ratio = spectra_y[i] / spectra_u[i][:, :, None]  # (P, F, 6): per-period estimates of G[:, i]
        mean = ratio.mean(axis=0)
        response[:, :, i] = mean
        spread = np.mean(np.abs(ratio - mean) ** 2, axis=0) / max(ratio.shape[0] - 1, 1)
        coherence[:, :, i] = np.abs(mean) ** 2 / (np.abs(mean) ** 2 + spread + 1e-300)
    return FrequencyResponse(freqs, response, coherence, np.array(inputs), np.array(outputs), h)


def fir_from_multisine(response: FrequencyResponse, taps: int) -> np.ndarray:
    """Channel-to-channel impulse responses h (k outputs, k inputs, taps) by least squares on the
    multisine data: y_j = h_ji * u_i for the run that excites channel i alone."""
    k = len(response.inputs)
    h = np.empty((k, k, taps))
    for i in range(k):
        u = response.inputs[i]
        lagged = np.zeros((len(u), taps))
        for m in range(taps):
            lagged[m:, m] = u[: len(u) - m]
        h[:, i, :] = np.linalg.lstsq(lagged, response.outputs[i], rcond=None)[0].T
    return h


def _untripped(run):
    """A run of the response measurement, refused when a safety monitor stopped it."""
    if run.trip is not None:
        raise PkmUserError(f"measuring the closed loop's response: {run.trip.describe()}")
    return run
