"""Frequency-domain numerics of learning control: the zero-phase low-pass, the phase-lead tuning with
the Nyquist plot (paper eqs. 20-22), and the coupled convergence check of a MIMO learning law.

Conventions (SI units; frequencies in Hz, sample time in s):
- A frequency response G(e^{jwT}) is the complex gain from the command u(k) to the output y(k) of the
  sampled closed loop, including its delays; the tracking error is e = y_d - y, so u + L e learns.
- The learning law of the error-filtering phase-lead form (eq. 20) is u_{j+1}(k) = u_j(k) +
  Phi F(e_j)(k + 1 + l); in frequency it is L(e^{jwT}) = Phi e^{j(1+l)wT} |H(e^{jwT})|^2, with |H|^2 the
  gain of the forward-backward Butterworth (zero phase, -6 dB at the cutoff).
- The Q-filter form u_{j+1} = F(u_j + Phi e_j(k + 1 + l)) has the error recursion
  E_{j+1} = Q (I - G L0) E_j with L0 = Phi e^{j(1+l)wT} and Q = |H|^2 (plus a term in the reference that
  does not grow over trials); the error form has E_{j+1} = (I - G L) E_j.
- The lifted matrix P^T of a causal FIR h (contraction mapping, eqs. 23-28) is the anti-causal filter
  with the frequency response conj(P(e^{jwT})), P(e^{jwT}) = sum_m h[m] e^{-jwTm}.

No file I/O, no printing: results are frozen dataclasses.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from pkmctl.errors import PkmUserError

DEFAULT_ORDER = 10
DEFAULT_LEADS = range(0, 31)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


def _check_sample_time(sample_time: float) -> float:
    sample_time = float(sample_time)
    if not np.isfinite(sample_time) or sample_time <= 0:
        raise PkmUserError(f"sample time must be a positive number of seconds (got {sample_time})")
    return sample_time


def _check_order(order: int) -> int:
    if int(order) != order or order < 1:
        raise PkmUserError(f"filter order must be a positive integer (got {order})")
    return int(order)


def butterworth_sos(cutoff_hz: float, sample_time: float, order: int = DEFAULT_ORDER) -> np.ndarray:
    """Second-order sections of the digital Butterworth low-pass (-3 dB at `cutoff_hz` one way)."""
    from scipy import signal as sps
    cutoff_hz, sample_time = _check_cutoff(cutoff_hz, sample_time)
    return sps.butter(_check_order(order), cutoff_hz, btype="low", output="sos", fs=1.0 / sample_time)


def _check_cutoff(cutoff_hz: float, sample_time: float) -> tuple[float, float]:
    sample_time = _check_sample_time(sample_time)
    nyquist = 0.5 / sample_time
    cutoff_hz = float(cutoff_hz)
    if not (0.0 < cutoff_hz < nyquist):
        raise PkmUserError(f"low-pass cutoff must lie in (0, {nyquist:g}) Hz, the Nyquist frequency of the "
                           f"sample time {sample_time:g} s (got {cutoff_hz:g} Hz)")
    return cutoff_hz, sample_time


def zero_phase_lowpass(signal: np.ndarray, cutoff_hz: float, sample_time: float,
                       order: int = DEFAULT_ORDER) -> np.ndarray:
    """Zero-phase low-pass of `signal` (N,) or (N, k) along time (axis 0): the Butterworth of `order`
    as second-order sections, applied forward and backward (`scipy.signal.sosfiltfilt`). Its gain is
    |H|^2: -6 dB at the cutoff, no phase. PkmUserError for a cutoff outside (0, Nyquist) or a signal
    too short to pad.

    Each end is padded with its own first/last value (`padtype="constant"`), not with scipy's default
    odd extension 2 x(0) - x(k): inside phase-lead learning the odd extension feeds the error of the
    first samples back with the wrong sign, and the trial-length operator I - G L of the error-filter
    form then has an eigenvalue of about 1.02 (strut errors growing at the start of the trial after
    ~100 trials); with constant padding its spectral radius is 1 (tests/test_ilc_laws.py)."""
    from scipy import signal as sps
    sos = butterworth_sos(cutoff_hz, sample_time, order)
    x = np.asarray(signal, dtype=float)
    if x.ndim not in (1, 2):
        raise PkmUserError(f"signal must be (N,) or (N, k) with time first (got shape {x.shape})")
    padlen = 3 * (2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum()))
    if x.shape[0] <= padlen:
        raise PkmUserError(f"signal of {x.shape[0]} samples is too short for the order-{order} zero-phase "
                           f"filter (needs more than {padlen})")
    return sps.sosfiltfilt(sos, x, axis=0, padtype="constant", padlen=padlen)


def lowpass_gain_squared(freqs_hz: np.ndarray, cutoff_hz: float, order: int = DEFAULT_ORDER,
                         sample_time: float | None = None) -> np.ndarray:
    """|H(e^{jwT})|^2 at `freqs_hz` of the filter `zero_phase_lowpass` applies (0.5 at the cutoff).

    With `sample_time`, the digital filter's: the bilinear transform with the cutoff prewarped maps
    the analogue Butterworth's 1 / (1 + (W / W_c)^(2 order)) onto the unit circle exactly, so
    |H|^2 = 1 / (1 + (tan(pi f T) / tan(pi f_c T))^(2 order)) (0 at and above the Nyquist
    frequency). Without it, the analogue one, 1 / (1 + (f / f_c)^(2 order)). At 1 kHz and order 10
    they differ by at most 4e-4 for a 16 Hz cutoff, 4e-3 for 50 Hz and 1.6e-2 for 100 Hz."""
    freqs = np.abs(np.asarray(freqs_hz, dtype=float))
    order = _check_order(order)
    if sample_time is None:
        cutoff_hz = float(cutoff_hz)
        if not (cutoff_hz > 0 and np.isfinite(cutoff_hz)):
            raise PkmUserError(f"low-pass cutoff must be a positive frequency (got {cutoff_hz:g} Hz)")
        return 1.0 / (1.0 + (freqs / cutoff_hz) ** (2 * order))
    cutoff_hz, sample_time = _check_cutoff(cutoff_hz, sample_time)
    below = freqs < 0.5 / sample_time
    ratio = np.tan(np.pi * np.where(below, freqs, 0.0) * sample_time) / np.tan(np.pi * cutoff_hz * sample_time)
    with np.errstate(over="ignore"):
        return np.where(below, 1.0 / (1.0 + ratio ** (2 * order)), 0.0)


def fir_response(h: np.ndarray, freqs_hz: np.ndarray, sample_time: float) -> np.ndarray:
    """P(e^{jwT}) = sum_m h[m] e^{-jwTm} of a causal impulse response h (M,) at `freqs_hz`."""
    from scipy import signal as sps
    sample_time = _check_sample_time(sample_time)
    h = np.asarray(h, dtype=float).ravel()
    freqs = np.atleast_1d(np.asarray(freqs_hz, dtype=float)).ravel()
    _, p = sps.freqz(h, [1.0], worN=freqs, fs=1.0 / sample_time)
    return p


def _check_grid(freqs_hz: np.ndarray, sample_time: float) -> np.ndarray:
    freqs = np.asarray(freqs_hz, dtype=float)
    nyquist = 0.5 / sample_time
    if freqs.ndim != 1 or freqs.size < 2:
        raise PkmUserError(f"frequencies must be a 1-D grid of at least 2 values (got shape {freqs.shape})")
    if not np.all(np.isfinite(freqs)) or np.any(np.diff(freqs) <= 0):
        raise PkmUserError("frequencies must be finite and strictly increasing")
    if freqs[0] < 0 or freqs[-1] > nyquist * (1 + 1e-12):
        raise PkmUserError(f"frequencies must lie in [0, {nyquist:g}] Hz (got {freqs[0]:g} to {freqs[-1]:g})")
    return freqs


def _lead_factor(freqs: np.ndarray, shift: np.ndarray | int, sample_time: float) -> np.ndarray:
    """e^{j shift w T} for every shift (rows) and frequency (columns)."""
    return np.exp(1j * 2 * np.pi * np.multiply.outer(np.asarray(shift, dtype=float), freqs) * sample_time)


@dataclass(frozen=True, eq=False)
class PhaseLeadDesign:
    """A tuned phase-lead learning law for one channel (paper eqs. 20-22).

    gain: Phi; lead: l (the error is taken 1 + l samples ahead); w_max_hz: first frequency where the
    Nyquist plot of Phi e^{j(1+l)wT} G leaves the unit circle centred at +1 (the last grid frequency when
    it never does, `leaves_circle` False); cutoff_hz: the low-pass cutoff (w_max / 2 unless retuned);
    check: the largest |1 - Phi e^{j(1+l)wT} |H|^2 G| at frequencies up to the cutoff (must be < 1).
    The arrays keep the data of the Nyquist plots for a report: `nyquist_per_lead` (L, F) holds
    Phi e^{j(1+l)wT} G for every lead tried, `w_max_per_lead` (L,) their exit frequencies,
    `check_values` (F,) the final check over the whole grid."""

    gain: float
    lead: int
    w_max_hz: float
    cutoff_hz: float
    check: float
    order: int
    sample_time: float
    leaves_circle: bool
    check_above_cutoff: float  # largest check value above the cutoff (> 1 there lets noise grow slowly)
    freqs_hz: np.ndarray = field(repr=False)
    response: np.ndarray = field(repr=False)
    leads: np.ndarray = field(repr=False)
    w_max_per_lead: np.ndarray = field(repr=False)
    nyquist_per_lead: np.ndarray = field(repr=False)
    check_values: np.ndarray = field(repr=False)

    @property
    def shift(self) -> int:
        """Samples the error is taken ahead: 1 + lead."""
        return 1 + self.lead

    @property
    def passes(self) -> bool:
        """The final SISO check (eq. 22 with |H|^2) holds up to the cutoff."""
        return bool(self.check < 1.0)

    @property
    def nyquist(self) -> np.ndarray:
        """Phi e^{j(1+l)wT} G(e^{jwT}) (F,) of the chosen lead."""
        return self.nyquist_per_lead[int(np.flatnonzero(self.leads == self.lead)[0])]

    def with_cutoff(self, cutoff_hz: float) -> PhaseLeadDesign:
        """The same gain and lead with another cutoff (e.g. one shared by all struts from the coupled
        check), its final check recomputed."""
        return self._rechecked(self.gain, cutoff_hz)

    def with_gain(self, gain: float) -> PhaseLeadDesign:
        """The same lead and cutoff with another learning gain (e.g. a fraction of the tuned one), its
        final check recomputed; the Nyquist data stay those of the tuning gain."""
        return self._rechecked(gain, self.cutoff_hz)

    def _rechecked(self, gain: float, cutoff_hz: float) -> PhaseLeadDesign:
        check_values, check, above = _final_check(self.freqs_hz, self.response, gain, self.lead,
                                                  cutoff_hz, self.sample_time, self.order)
        return replace(self, gain=float(gain), cutoff_hz=float(cutoff_hz), check=check, check_above_cutoff=above,
                       check_values=_readonly(check_values))


def _final_check(freqs, response, gain, lead, cutoff_hz, sample_time, order):
    hsq = lowpass_gain_squared(freqs, cutoff_hz, order, sample_time)
    values = np.abs(1.0 - gain * _lead_factor(freqs, 1 + lead, sample_time) * hsq * response)
    below = freqs <= cutoff_hz
    check = float(values[below].max()) if below.any() else float("nan")
    above = float(values[~below].max()) if (~below).any() else float("nan")
    return values, check, above


def default_gain(response_at_lowest: complex) -> float:
    """Phi = 1/|G| at the grid's lowest frequency, signed as Re G (1/G(0) for a grid that starts at 0)."""
    g0 = complex(response_at_lowest)
    if abs(g0) == 0 or g0.real == 0 or not np.isfinite(abs(g0)):
        raise PkmUserError(f"cannot take the default learning gain 1/G(0): G at the lowest frequency is {g0}")
    return float(np.sign(g0.real) / abs(g0))


def _exit_frequencies(freqs: np.ndarray, distance: np.ndarray, first: np.ndarray, leaves: np.ndarray) -> np.ndarray:
    """Per lead, where |1 - Phi e^{j(1+l)wT} G| - 1 (`distance`, (L, F)) first reaches 0: linear
    interpolation between the last grid point inside and the first outside (the last grid frequency
    where it never leaves; the first where it starts outside)."""
    rows = np.arange(len(first))
    before = np.maximum(first - 1, 0)
    d0, d1 = distance[rows, before], distance[rows, first]
    fraction = np.where(first > 0, -d0 / np.where(d1 - d0 > 0, d1 - d0, 1.0), 0.0)
    crossing = freqs[before] + np.clip(fraction, 0.0, 1.0) * (freqs[first] - freqs[before])
    return np.where(leaves, crossing, freqs[-1])


def phase_lead_design(freqs_hz: np.ndarray, response: np.ndarray, sample_time: float,
                      leads: Iterable[int] = DEFAULT_LEADS, gain: float | None = None,
                      order: int = DEFAULT_ORDER) -> PhaseLeadDesign:
    """Tune the phase-lead law of one channel as the paper does (eqs. 20-22 and its Nyquist plot).

    freqs_hz (F,): increasing grid in [0, Nyquist]; response (F,): G(e^{jwT}) of the channel.
    Phi = 1/|G| at the lowest grid frequency unless given (`default_gain`): 1/G(0) on a grid from 0 Hz,
    as a measured response with its offset has (`control.response`). For every lead l
    the exit frequency is where |1 - Phi e^{j(1+l)wT} G| first reaches 1, interpolated between the
    grid points around it; the lead with the highest one wins (the smallest lead on a tie);
    cutoff = w_max / 2; then the final check with |H|^2 of the order-`order` zero-phase Butterworth.
    PkmUserError when no lead keeps the plot inside the circle even at the lowest frequency."""
    sample_time = _check_sample_time(sample_time)
    order = _check_order(order)
    freqs = _check_grid(freqs_hz, sample_time)
    g = np.asarray(response, dtype=complex)
    if g.shape != freqs.shape or not np.all(np.isfinite(g)):
        raise PkmUserError(f"response must be finite complex values of shape {freqs.shape} (got {g.shape})")
    lead_arr = np.array(sorted(set(int(v) for v in leads)), dtype=int)
    if lead_arr.size == 0 or lead_arr[0] < 0:
        raise PkmUserError("leads must be a non-empty set of non-negative integers")
    phi = default_gain(g[0]) if gain is None else float(gain)
    if not np.isfinite(phi) or phi == 0:
        raise PkmUserError(f"learning gain must be finite and non-zero (got {phi})")

    nyq = phi * _lead_factor(freqs, 1 + lead_arr, sample_time) * g  # (L, F)
    distance = np.abs(1.0 - nyq) - 1.0
    outside = distance >= 0.0
    leaves = outside.any(axis=1)
    first = np.where(leaves, outside.argmax(axis=1), freqs.size - 1)
    w_max_per_lead = _exit_frequencies(freqs, distance, first, leaves)
    inside_somewhere = first > 0
    if not inside_somewhere.any():
        raise PkmUserError(f"with gain {phi:g} the Nyquist plot lies outside the unit circle at +1 already at "
                           f"{freqs[0]:g} Hz for every lead tried: learning cannot converge")
    score = np.where(inside_somewhere, w_max_per_lead, -np.inf)
    best = int(np.argmax(score))  # first maximum: the smallest lead on a tie
    w_max = float(w_max_per_lead[best])
    cutoff = 0.5 * w_max
    values, check, above = _final_check(freqs, g, phi, int(lead_arr[best]), cutoff, sample_time, order)
    return PhaseLeadDesign(
        gain=phi, lead=int(lead_arr[best]), w_max_hz=w_max, cutoff_hz=cutoff, check=check, order=order,
        sample_time=sample_time, leaves_circle=bool(leaves[best]), check_above_cutoff=above,
        freqs_hz=_readonly(freqs), response=_readonly(g), leads=_readonly(lead_arr),
        w_max_per_lead=_readonly(w_max_per_lead), nyquist_per_lead=_readonly(nyq),
        check_values=_readonly(values))


def _designs_for(designs: PhaseLeadDesign | Sequence[PhaseLeadDesign], k: int) -> list[PhaseLeadDesign]:
    if isinstance(designs, PhaseLeadDesign):
        designs = [designs]
    designs = list(designs)
    if len(designs) == 1:
        designs = designs * k
    if len(designs) != k:
        raise PkmUserError(f"need one phase-lead design per channel ({k}) or one shared (got {len(designs)})")
    return designs


def phase_lead_learning(freqs_hz: np.ndarray, designs: PhaseLeadDesign | Sequence[PhaseLeadDesign],
                        sample_time: float, n_channels: int | None = None,
                        form: str = "error") -> tuple[np.ndarray, np.ndarray | None]:
    """(learning, q_filter) frequency responses (F, k, k) of per-channel phase-lead laws, for
    `coupled_convergence`. form "error": L = diag(Phi_i e^{j(1+l_i)wT} |H_i|^2), no Q filter;
    form "q_filter": L0 = diag(Phi_i e^{j(1+l_i)wT}) and Q = diag(|H_i|^2)."""
    sample_time = _check_sample_time(sample_time)
    freqs = np.atleast_1d(np.asarray(freqs_hz, dtype=float))
    k = n_channels if n_channels is not None else (1 if isinstance(designs, PhaseLeadDesign) else len(designs))
    designs = _designs_for(designs, k)
    if form not in ("error", "q_filter"):
        raise PkmUserError(f"form must be 'error' or 'q_filter' (got {form!r})")
    lead = np.stack([d.gain * _lead_factor(freqs, d.shift, sample_time) for d in designs], axis=-1)  # (F, k)
    hsq = np.stack([lowpass_gain_squared(freqs, d.cutoff_hz, d.order, sample_time) for d in designs], axis=-1)
    if form == "error":
        return _diag(lead * hsq), None
    return _diag(lead), _diag(hsq.astype(complex))


def contraction_learning(freqs_hz: np.ndarray, h_per_strut: Sequence[np.ndarray], phi_per_strut,
                         sample_time: float) -> np.ndarray:
    """Learning response (F, k, k) of per-strut contraction mapping, L = diag(Phi_i conj(P_i(e^{jwT})))
    (the adjoint P^T of a causal filter is its conjugate response)."""
    h_list = [np.asarray(h, dtype=float) for h in h_per_strut]
    phi = np.broadcast_to(np.asarray(phi_per_strut, dtype=float), (len(h_list),))
    cols = [phi[i] * np.conj(fir_response(h, freqs_hz, sample_time)) for i, h in enumerate(h_list)]
    return _diag(np.stack(cols, axis=-1))


def _diag(values: np.ndarray) -> np.ndarray:
    """(F, k) -> (F, k, k) diagonal matrices."""
    out = np.zeros(values.shape + values.shape[-1:], dtype=complex)
    idx = np.arange(values.shape[-1])
    out[:, idx, idx] = values
    return out


@dataclass(frozen=True, eq=False)
class CoupledConvergence:
    """Spectral radius rho (F,) of the trial-to-trial error map at every frequency, and its peak over
    the band considered (all frequencies, or those up to `band_hz`). Unpacks as (rho, peak, peak_freq_hz)."""

    freqs_hz: np.ndarray = field(repr=False)
    rho: np.ndarray = field(repr=False)
    peak: float
    peak_freq_hz: float
    band_hz: float | None

    @property
    def converges(self) -> bool:
        return bool(self.peak < 1.0)

    def __iter__(self):
        return iter((self.rho, self.peak, self.peak_freq_hz))


def coupled_convergence(freqs_hz: np.ndarray, response: np.ndarray, learning: np.ndarray,
                        q_filter: np.ndarray | None = None, band_hz: float | None = None) -> CoupledConvergence:
    """Coupled convergence factor of a MIMO learning law: rho(w) = spectral radius of
    I - G(e^{jwT}) L(e^{jwT}) (or of Q (I - G L) for the Q-filter form), with response G (F, k, k) the
    measured closed loop (output i, command j) and learning L (F, k, k). The peak is taken over the
    frequencies up to `band_hz` (the learning band) or over all of them."""
    freqs = np.asarray(freqs_hz, dtype=float)
    g = np.asarray(response, dtype=complex)
    lm = np.asarray(learning, dtype=complex)
    if g.ndim != 3 or g.shape[1] != g.shape[2] or g.shape[0] != freqs.shape[0] or lm.shape != g.shape:
        raise PkmUserError(f"response and learning must both be (F, k, k) with F = {freqs.shape[0]} "
                           f"(got {g.shape} and {lm.shape})")
    k = g.shape[1]
    m = np.eye(k) - g @ lm
    if q_filter is not None:
        q = np.asarray(q_filter, dtype=complex)
        if q.shape != g.shape:
            raise PkmUserError(f"q_filter must be (F, k, k) like the response (got {q.shape})")
        m = q @ m
    rho = np.abs(np.linalg.eigvals(m)).max(axis=1)
    band = np.ones(freqs.shape, dtype=bool) if band_hz is None else freqs <= band_hz
    if not band.any():
        raise PkmUserError(f"no frequency of the grid lies at or below the band edge {band_hz} Hz")
    i = int(np.flatnonzero(band)[np.argmax(rho[band])])
    return CoupledConvergence(freqs_hz=_readonly(freqs), rho=_readonly(rho), peak=float(rho[i]),
                              peak_freq_hz=float(freqs[i]), band_hz=None if band_hz is None else float(band_hz))
