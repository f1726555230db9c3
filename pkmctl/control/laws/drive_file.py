"""Drive-file iteration, a learning law of pkmctl (`law: {kind: drive_file}`): the iteration road
simulators run on their drive files, here on the reference correction of the law seam.

Signals are (N, k) arrays in m, time first, one column per channel; e = reference - measurement. Per
trial

    u_{j+1} = u_j + gain_j F^{-1}[ W(f) G_reg^{-1}(f) E_j(f) ],

E_j the FFT of the error on nfft >= 2 N points (zero-padded, so that the inverse's non-causal part,
a lead, does not wrap into the trial), G the measured k x k closed-loop response (correction to
measured output, m/m) interpolated linearly in its real and imaginary parts onto the FFT bins (held
below its lowest frequency), inverted per bin with Tikhonov regularisation,

    G_reg^{-1} = (G^H G + lambda^2 I)^{-1} G^H,  lambda = regularisation x sigma_max(G(f)),

so that a direction whose singular value sigma is small is learnt with sigma^2 / (sigma^2 + lambda^2)
instead of being amplified by 1 / sigma; W the zero-phase raised cosine, 1 up to cutoff_hz f_c,
(1 + cos(pi (f - f_c) / (taper f_c))) / 2 up to f_c (1 + taper), 0 above. The gain schedule:
gain_j = `gain` while the step at `gain` has an RMS above `settle_fraction` times the correction's,
else `gain_after` (at most `gain`); it depends on u and e alone, so the file route (`ilc-step`, which
designs the law afresh at each step) schedules as `ilc-run` does.

For the gate, L(f) = gain W(f) G_reg^{-1}(f) at the measured frequencies (the larger gain: for each
eigenvalue mu of L G / gain, |1 - g mu| < 1 at g = gain implies it for every smaller g). On the
measured response itself I - G L = I - gain W G G_reg^{-1} has the eigenvalues
1 - gain W sigma^2 / (sigma^2 + lambda^2): below 1 wherever W > 0, whatever G is. So the coupled
gate sees only a law designed on another response than the one it is checked on; what it cannot
see is a response that is wrong, and the design refuses that itself: W must be 0 above the usable
band of the measurement, the frequencies from the lowest up to the first where the diagonal
coherence falls below `min_coherence` or the smallest singular value of G below `min_gain` (the
valve's and the loop's roll-off, where the inverse amplifies the measurement's error and the noise
by more than 1 / min_gain).
No file I/O, no printing.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import fft as sfft

from pkmctl.config import DriveFileLaw
from pkmctl.control.laws.base import Dataset
from pkmctl.control.response import FrequencyResponse
from pkmctl.errors import PkmUserError

KIND = "drive_file"
LABEL = "drive-file iteration"


def raised_cosine(freqs_hz: np.ndarray, cutoff_hz: float, taper: float) -> np.ndarray:
    """W (F,): 1 up to cutoff_hz, a raised cosine to 0 at cutoff_hz (1 + taper), 0 above."""
    x = np.clip((np.asarray(freqs_hz, dtype=float) - cutoff_hz) / (taper * cutoff_hz), 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * x))


def regularised_inverse(g: np.ndarray, regularisation: float) -> np.ndarray:
    """(G^H G + lambda^2 I)^{-1} G^H per frequency (F, k, k), lambda = regularisation x sigma_max(G)."""
    k = g.shape[1]
    lam = regularisation * np.linalg.norm(g, ord=2, axis=(1, 2))
    gh = np.conj(np.swapaxes(g, 1, 2))
    return np.linalg.solve(gh @ g + (lam**2)[:, None, None] * np.eye(k), gh)


def interpolated(freqs: np.ndarray, response: np.ndarray, at_hz: np.ndarray) -> np.ndarray:
    """The response (F, k, k) on its grid `freqs` (F,) Hz at `at_hz` (B,) Hz, linear in its real and
    imaginary parts, held beyond the grid's ends."""
    k = response.shape[1]
    flat = response.reshape(len(freqs), k * k)
    out = np.stack([np.interp(at_hz, freqs, flat[:, i].real) + 1j * np.interp(at_hz, freqs, flat[:, i].imag)
                    for i in range(k * k)], axis=1)
    return out.reshape(len(at_hz), k, k)


def usable_band(response: FrequencyResponse, min_gain: float, min_coherence: float) -> tuple[float, str]:
    """The top (Hz) of the band where the measured response can be inverted (from its lowest
    frequency up to the last before the first that fails), and why it ends there ("" at the grid's top)."""
    k = response.response.shape[1]
    sigma_min = np.linalg.svd(response.response, compute_uv=False)[:, -1]
    coherence = response.coherence[:, np.arange(k), np.arange(k)].min(axis=1)
    bad = (sigma_min < min_gain) | (coherence < min_coherence)
    if not bad.any():
        return float(response.freqs[-1]), ""
    i = int(np.argmax(bad))
    top = float(response.freqs[i - 1]) if i else 0.0
    f = float(response.freqs[i])
    why = (f"at {f:.1f} Hz the smallest singular value of G is {sigma_min[i]:.3g} (min_gain {min_gain:g}: the "
           "valve's and the loop's roll-off)" if sigma_min[i] < min_gain else
           f"at {f:.1f} Hz a diagonal coherence is {coherence[i]:.3f} (min_coherence {min_coherence:g})")
    return top, why


@dataclass(frozen=True, eq=False)
class Design:
    """Drive-file iteration on k channels: the measured response it inverts (freqs (F,) Hz,
    response (F, k, k)), the gains, the cut-off and the regularisation (see the module docstring)."""

    freqs: np.ndarray
    response: np.ndarray
    gain: float
    gain_after: float
    settle_fraction: float
    cutoff_hz: float
    taper: float
    regularisation: float
    usable_hz: float
    sample_time: float
    kind: str = KIND
    _bins: dict = field(default_factory=dict, repr=False)  # nfft -> W G_reg^{-1} on its rfft bins

    @property
    def gains(self) -> np.ndarray:
        return np.full(self.response.shape[1], self.gain)

    @property
    def band_hz(self) -> float:
        return self.cutoff_hz

    def _shaped_inverse(self, freqs_hz: np.ndarray) -> np.ndarray:
        """W G_reg^{-1} (F, k, k) at `freqs_hz`; 0 where W is 0."""
        freqs = np.asarray(freqs_hz, dtype=float)
        w = raised_cosine(freqs, self.cutoff_hz, self.taper)
        out = np.zeros((len(freqs),) + self.response.shape[1:], dtype=complex)
        on = w > 0
        if on.any():
            g = interpolated(self.freqs, self.response, freqs[on])
            out[on] = w[on, None, None] * regularised_inverse(g, self.regularisation)
        return out

    def step(self, e: np.ndarray) -> np.ndarray:
        """F^{-1}[W G_reg^{-1} E] (N, k) m for the error e (N, k) m: the step at gain 1."""
        n = e.shape[0]
        nfft = sfft.next_fast_len(2 * n, real=True)
        if nfft not in self._bins:
            self._bins[nfft] = self._shaped_inverse(sfft.rfftfreq(nfft, self.sample_time))
        spectrum = sfft.rfft(e, nfft, axis=0)
        return sfft.irfft((self._bins[nfft] @ spectrum[:, :, None])[:, :, 0], nfft, axis=0)[:n]

    def update(self, u: np.ndarray, e: np.ndarray) -> np.ndarray:
        u, e = np.asarray(u, dtype=float), np.asarray(e, dtype=float)
        if u.shape != e.shape or u.ndim != 2 or u.shape[1] != self.response.shape[1]:
            raise PkmUserError(f"correction and error must both be (N, {self.response.shape[1]}) "
                               f"(got {u.shape} and {e.shape})")
        d = self.step(e)
        settled = self.gain * np.sqrt(np.mean(d**2)) <= self.settle_fraction * np.sqrt(np.mean(u**2))
        return u + (self.gain_after if settled else self.gain) * d

    def operators(self, freqs_hz: np.ndarray) -> tuple[np.ndarray, None]:
        return self.gain * self._shaped_inverse(freqs_hz), None

    def datasets(self, freqs_hz: np.ndarray) -> dict[str, Dataset]:
        return {"weight": (raised_cosine(freqs_hz, self.cutoff_hz, self.taper), "1",
                           "W: the raised-cosine cut-off at the measured frequencies"),
                "gain_schedule": (np.array([self.gain, self.gain_after, self.settle_fraction]), "1",
                                  "gain, gain_after, settle_fraction"),
                "cutoff_hz": (np.array(self.cutoff_hz), "Hz", "top of W = 1"),
                "usable_hz": (np.array(self.usable_hz), "Hz", "top of the band where the response can be inverted")}

    def describe(self) -> str:
        return (f"drive-file iteration: gain {self.gain:g} then {self.gain_after:g}, cut-off {self.cutoff_hz:g} Hz "
                f"(0 from {self.cutoff_hz * (1 + self.taper):g} Hz; response usable up to {self.usable_hz:g} Hz)")


def design(config: DriveFileLaw, response: FrequencyResponse, n_samples: int) -> Design:
    """The measured response, inverted where it can be: PkmUserError when the cut-off's W reaches
    above the response's usable band (`usable_band`)."""
    stop = config.cutoff_hz * (1 + config.taper)
    usable, why = usable_band(response, config.min_gain, config.min_coherence)
    if stop > usable:
        reason = why or f"the measured response ends at {usable:.1f} Hz"
        raise PkmUserError(
            f"the drive_file design is refused: its cut-off (W = 1 up to cutoff_hz {config.cutoff_hz:g} Hz, 0 from "
            f"{stop:g} Hz) reaches above the band where the measured response can be inverted, up to {usable:.1f} Hz "
            f"({reason}); lower law.cutoff_hz to at most {usable / (1 + config.taper):.1f} Hz")
    return Design(np.asarray(response.freqs, dtype=float), np.asarray(response.response, dtype=complex), config.gain,
                  config.gain_after, config.settle_fraction, config.cutoff_hz, config.taper, config.regularisation,
                  usable, response.sample_time)
