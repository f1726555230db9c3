"""Learning laws of iterative learning control (paper eqs. 15-29): u_{j+1} = u_j + L e_j.

Signals are (N, k) arrays, time on the first axis, one column per strut (k = 6 on the hexapod); the
error is e = y_d - y (reference minus measurement), so a positive gain learns. SI units.

- Phase lead (eq. 20): L e = Phi shift_{1+l}(F e), F the zero-phase Butterworth of the design, the
  shift taking the error 1 + l samples ahead (zeros at the end of the trial). The Q-filter form filters
  the whole update instead: u_{j+1} = F(u_j + Phi shift_{1+l}(e_j)).
- Contraction mapping (eqs. 23-28): L = Phi P^T, P the lower-triangular Toeplitz matrix of a causal
  SISO impulse response h per strut (h[0] on the diagonal; the caller normalises and shifts h). P and
  P^T are applied by (time-reversed) filtering and ||P||_2 by a Krylov iteration on P^T P, so no N x N
  matrix is ever formed. Monotonic decay of ||e||_2 needs 0 < Phi < 2 / ||P||_2^2 (eq. 28).
  Time alignment is the caller's: for a plant with d samples of delay pass h from its first non-zero
  Markov parameter (h[0] = g(d), the paper's CB) and the error of y(k + d) against u(k); with leading
  zeros in h, P is singular and the last d samples of a trial never learn.
- Frequency-weighted contraction mapping (an option, not the paper's): L = Phi P^T W with the
  symmetric positive-definite weighting W = w I + (1 - w) H^T H (H a causal Butterworth low-pass,
  H^T its time-reversed application), so per frequency Phi W(f) |P(f)|^2 can be flattened where
  |P| peaks. The iteration e -> (I - Phi P P^T W) e is self-adjoint in the W inner product, so the
  W-norm of the error decays monotonically for 0 < Phi < 2 / lambda_max(P^T W P).
- Metrics: e_RMS per strut (eq. 29) and the noise floor of two runs that differ only in noise.

No file I/O, no printing.
"""
from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import linalg as sla

from pkmctl.control.frequency import PhaseLeadDesign, _designs_for, butterworth_sos, zero_phase_lowpass
from pkmctl.errors import PkmUserError

FORMS = ("error", "q_filter")
FFT_MIN_TAPS = 64  # impulse responses longer than this are applied by FFT convolution


def _as_2d(x: np.ndarray, name: str) -> tuple[np.ndarray, bool]:
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        return a[:, None], True
    if a.ndim != 2:
        raise PkmUserError(f"{name} must be (N,) or (N, k) with time first (got shape {a.shape})")
    return a, False


def _same_shape(u: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    u2, was_1d = _as_2d(u, "u")
    e2, _ = _as_2d(e, "e")
    if u2.shape != e2.shape:
        raise PkmUserError(f"command and error must have the same shape (got {np.shape(u)} and {np.shape(e)})")
    return u2, e2, was_1d


def shift_ahead(x: np.ndarray, shifts: Sequence[int] | int) -> np.ndarray:
    """x(k + s) per column (N, k), zero for the last s samples of column i (s = shifts[i])."""
    x2, was_1d = _as_2d(x, "x")
    n, k = x2.shape
    s = np.broadcast_to(np.asarray(shifts, dtype=int), (k,))
    if np.any(s < 0):
        raise PkmUserError(f"shifts must be non-negative (got {s.tolist()})")
    idx = np.arange(n)[:, None] + s[None, :]
    out = np.where(idx < n, x2[np.minimum(idx, n - 1), np.arange(k)[None, :]], 0.0)
    return out[:, 0] if was_1d else out


def _lowpass_columns(x: np.ndarray, designs: list[PhaseLeadDesign], sample_time: float) -> np.ndarray:
    """Each column through its design's zero-phase low-pass, one filter call per distinct filter."""
    out = np.empty_like(x)
    groups: dict[tuple[float, int], list[int]] = {}
    for i, d in enumerate(designs):
        groups.setdefault((d.cutoff_hz, d.order), []).append(i)
    for (cutoff, order), cols in groups.items():
        out[:, cols] = zero_phase_lowpass(x[:, cols], cutoff, sample_time, order)
    return out


def phase_lead_update(u: np.ndarray, e: np.ndarray, designs: PhaseLeadDesign | Sequence[PhaseLeadDesign],
                      sample_time: float, form: str = "error") -> np.ndarray:
    """The next trial's command of phase-lead ILC (eq. 20), each strut with its own gain, lead and cutoff.

    form "error" (the paper's): u + Phi shift_{1+l}(F(e)); form "q_filter": F(u + Phi shift_{1+l}(e)).
    `designs`: one per column of u, or one shared; their sample time must be `sample_time`."""
    if form not in FORMS:
        raise PkmUserError(f"form must be one of {FORMS} (got {form!r})")
    u2, e2, was_1d = _same_shape(u, e)
    designs = _designs_for(designs, u2.shape[1])
    for d in designs:
        if not np.isclose(d.sample_time, sample_time, rtol=1e-9, atol=0.0):
            raise PkmUserError(f"a design tuned for sample time {d.sample_time:g} s cannot run at {sample_time:g} s")
    gains = np.array([d.gain for d in designs])
    shifts = np.array([d.shift for d in designs])
    if form == "error":
        out = u2 + gains * shift_ahead(_lowpass_columns(e2, designs, sample_time), shifts)
    else:
        out = _lowpass_columns(u2 + gains * shift_ahead(e2, shifts), designs, sample_time)
    return out[:, 0] if was_1d else out


# --- contraction mapping ------------------------------------------------------------------------------

def _impulse(h: np.ndarray) -> np.ndarray:
    h = np.asarray(h, dtype=float)
    if h.ndim != 1 or h.size == 0 or not np.all(np.isfinite(h)):
        raise PkmUserError(f"impulse response must be a finite non-empty 1-D array (got shape {h.shape})")
    return h


@dataclass(frozen=True)
class ErrorWeighting:
    """W = high_fraction I + (1 - high_fraction) H^T H on (N,) or (N, k) signals (time first): 1 at
    low frequency, `high_fraction` well above `corner_hz`; H the causal Butterworth low-pass of
    `order` (zero initial state, so H is exactly the lower-triangular Toeplitz matrix of its impulse
    response and W is symmetric positive definite on every trial length)."""

    corner_hz: float
    high_fraction: float
    order: int
    sample_time: float

    def __post_init__(self) -> None:
        if not 0.0 < self.high_fraction <= 1.0:
            raise PkmUserError(f"weighting high_fraction must lie in (0, 1] (got {self.high_fraction})")
        butterworth_sos(self.corner_hz, self.sample_time, self.order)  # checks the corner against Nyquist

    def apply(self, x: np.ndarray) -> np.ndarray:
        from scipy import signal as sps
        sos = butterworth_sos(self.corner_hz, self.sample_time, self.order)
        x = np.asarray(x, dtype=float)
        hx = sps.sosfilt(sos, x, axis=0)
        hthx = sps.sosfilt(sos, hx[::-1], axis=0)[::-1]
        return self.high_fraction * x + (1.0 - self.high_fraction) * hthx

    def gain(self, freqs_hz: np.ndarray) -> np.ndarray:
        """W(e^{jwT}) (F,), real and positive: w + (1 - w) |H|^2."""
        from scipy import signal as sps
        sos = butterworth_sos(self.corner_hz, self.sample_time, self.order)
        _, hf = sps.sosfreqz(sos, worN=np.asarray(freqs_hz, dtype=float), fs=1.0 / self.sample_time)
        return self.high_fraction + (1.0 - self.high_fraction) * np.abs(hf) ** 2


def apply_p(h: np.ndarray, x: np.ndarray) -> np.ndarray:
    """y = P x: causal convolution of x (N,) or (N, k) with the impulse response h (M,), truncated to
    N samples (P the lower-triangular Toeplitz matrix with h[0] on its diagonal, eq. 23)."""
    from scipy import signal as sps
    h = _impulse(h)
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    h = h[:n]
    if h.size <= FFT_MIN_TAPS:
        return sps.lfilter(h, [1.0], x, axis=0)
    hh = h if x.ndim == 1 else h.reshape((-1,) + (1,) * (x.ndim - 1))
    return sps.fftconvolve(x, hh, mode="full", axes=0)[:n]


def apply_pt(h: np.ndarray, x: np.ndarray) -> np.ndarray:
    """y = P^T x: the anti-causal filter, by reversing time, filtering causally and reversing back."""
    x = np.asarray(x, dtype=float)
    return apply_p(h, x[::-1])[::-1]


def p_norm(h: np.ndarray, n: int, iterations: int = 100, seed: int | np.random.SeedSequence | None = 0,
           rtol: float = 1e-12, weighting: ErrorWeighting | None = None) -> float:
    """||P||_2 of the n x n lifted matrix of h, without forming it (with `weighting` W:
    ||W^{1/2} P||_2 = sqrt(lambda_max(P^T W P)), the norm its gain bound needs).

    Krylov (Lanczos) iteration on the operator P^T P, applied as `apply_pt(h, apply_p(h, .))`, from a
    random start drawn with a seeded numpy Generator, fully reorthogonalised; at most `iterations`
    products, stopping early when the Ritz residual of the top eigenvalue falls below `rtol` times it.
    (Plain power iteration converges like (sigma_2/sigma_1)^(2k); the top singular values of a long
    Toeplitz matrix cluster, and 100 power steps leave errors of 1e-3; Lanczos on the same products
    reaches 1e-12 in a few dozen.) The value is a lower bound that converges to the norm from below.
    The default seed is fixed: the same inputs give the same number."""
    h = _impulse(h)
    n = int(n)
    if n < 1 or int(iterations) < 1:
        raise PkmUserError(f"need n >= 1 and iterations >= 1 (got n={n}, iterations={iterations})")
    m = min(int(iterations), n)
    rng = np.random.default_rng(seed)
    basis = np.zeros((m + 1, n))
    alpha = np.zeros(m)
    beta = np.zeros(m)
    q = rng.standard_normal(n)
    basis[0] = q / np.linalg.norm(q)
    top = 0.0
    for j in range(m):
        ph = apply_p(h, basis[j])
        w = apply_pt(h, ph if weighting is None else weighting.apply(ph))
        alpha[j] = basis[j] @ w
        for _ in range(2):  # full reorthogonalisation, twice is enough
            w -= basis[: j + 1].T @ (basis[: j + 1] @ w)
        beta[j] = np.linalg.norm(w)
        if j == 0:
            theta, last = alpha[0], 1.0
        else:
            vals, vecs = sla.eigh_tridiagonal(alpha[: j + 1], beta[:j], select="i", select_range=(j, j))
            theta, last = vals[0], vecs[-1, 0]
        top = max(theta, 0.0)
        if beta[j] * abs(last) <= rtol * max(top, np.finfo(float).tiny) or beta[j] <= 1e-300:
            break
        basis[j + 1] = w / beta[j]
    return float(np.sqrt(top))


_NORM_CACHE: dict[tuple, float] = {}
_NORM_CACHE_SIZE = 64


def _cached_p_norm(h: np.ndarray, n: int, seed, weighting: ErrorWeighting | None = None) -> float:
    """p_norm of (h, n) remembered across trials: the update of every trial checks the same gains."""
    h = np.ascontiguousarray(_impulse(h)[:n])
    key = (hashlib.sha256(h.tobytes()).hexdigest(), h.size, n, repr(seed), weighting)  # a frozen dataclass
    if key not in _NORM_CACHE:
        if len(_NORM_CACHE) >= _NORM_CACHE_SIZE:
            _NORM_CACHE.pop(next(iter(_NORM_CACHE)))
        _NORM_CACHE[key] = p_norm(h, n, seed=seed, weighting=weighting)
    return _NORM_CACHE[key]


def gain_bound(norm: float) -> float:
    """The contraction bound on the learning gain, 2 / ||P||_2^2 (eq. 28)."""
    norm = float(norm)
    if not np.isfinite(norm) or norm <= 0:
        raise PkmUserError(f"||P||_2 must be positive and finite (got {norm})")
    return 2.0 / norm**2


def check_contraction_gain(phi: float, norm: float, force: bool = False, strut: int | None = None) -> None:
    """Refuse a gain outside (0, 2/||P||^2) with PkmUserError, unless `force`."""
    bound = gain_bound(norm)
    if force:
        return
    where = "" if strut is None else f" (strut {strut + 1})"
    if not (0.0 < phi < bound):
        raise PkmUserError(f"contraction-mapping gain {phi:.6g}{where} is outside (0, 2/||P||^2) = (0, {bound:.6g}) "
                           "where the error norm decays monotonically; pass force=True to use it anyway")


def contraction_update(u: np.ndarray, e: np.ndarray, h_per_strut: Sequence[np.ndarray] | np.ndarray,
                       phi_per_strut, norms: Sequence[float] | None = None, force: bool = False,
                       seed: int | None = 0, weighting: ErrorWeighting | None = None) -> np.ndarray:
    """The next trial's command of contraction-mapping ILC: u_i + Phi_i P_i^T e_i per strut i
    (u_i + Phi_i P_i^T W e_i with `weighting`, the norms then those of W^{1/2} P_i).

    h_per_strut: one impulse response per column (a list, or a single 1-D array shared by all);
    phi_per_strut: a gain per column (or one shared). Every gain is checked against 2/||P_i||^2 (the
    norms of the lifted matrices of this trial's length; computed with `p_norm` once per impulse
    response and length unless given) and
    refused with PkmUserError beyond it, unless `force`."""
    u2, e2, was_1d = _same_shape(u, e)
    n, k = u2.shape
    if isinstance(h_per_strut, np.ndarray) and h_per_strut.ndim == 1:
        h_list = [h_per_strut] * k
    else:
        h_list = list(h_per_strut)
        if len(h_list) == 1:
            h_list = h_list * k
    if len(h_list) != k:
        raise PkmUserError(f"need one impulse response per strut ({k}) or one shared (got {len(h_list)})")
    phi = np.asarray(phi_per_strut, dtype=float)
    if phi.ndim > 1 or phi.size not in (1, k):
        raise PkmUserError(f"need one gain per strut ({k}) or one shared (got shape {phi.shape})")
    phi = np.broadcast_to(phi.ravel() if phi.ndim else phi, (k,))
    if norms is None:
        norms = [_cached_p_norm(h, n, seed, weighting) for h in h_list]
    norms = np.broadcast_to(np.asarray(norms, dtype=float), (k,))
    for i in range(k):
        check_contraction_gain(float(phi[i]), float(norms[i]), force=force, strut=i)
    weighted = e2 if weighting is None else weighting.apply(e2)
    out = u2.copy()
    for i in range(k):
        out[:, i] += phi[i] * apply_pt(h_list[i], weighted[:, i])
    return out[:, 0] if was_1d else out


# --- metrics ------------------------------------------------------------------------------------------

def e_rms(e: np.ndarray) -> np.ndarray:
    """RMS error per strut (k,) of e (N, k): sqrt(mean(e^2)) over time, the summand of eq. 29."""
    e2, was_1d = _as_2d(e, "e")
    out = np.sqrt(np.mean(np.square(e2), axis=0))
    return out[0] if was_1d else out


def e_rms_sum(e: np.ndarray) -> float:
    """The paper's e_RMS of eq. 29: the per-strut RMS errors summed over the struts."""
    return float(np.sum(e_rms(e)))


def noise_floor(e_a: np.ndarray, e_b: np.ndarray) -> np.ndarray:
    """The non-repeating part of the error per strut: e_rms((e_a - e_b) / sqrt(2)) for two runs without
    learning that differ only in their noise seeds."""
    a, b, _ = _same_shape(e_a, e_b)
    out = e_rms((a - b) / np.sqrt(2.0))
    return out[0] if np.ndim(e_a) == 1 else out
