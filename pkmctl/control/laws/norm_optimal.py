"""Norm-optimal ILC (Amann, Owens and Rogers 1996) on k-channel sampled trials, a learning
law of pkmctl (`law: {kind: norm_optimal}`), its model P the channel-to-channel FIR of the measured
multisine data.

Signals are (N, k) arrays in m, time first, one column per channel (k = 6 struts on the hexapod); the
error is e = reference - measurement. The plant model is a causal MIMO FIR h (k outputs, k inputs,
M taps), dimensionless (m/m: strut reference correction to measured strut length); on a trial of N
samples it is the lower-block-triangular lifted operator (P u)(n) = sum_{m=0}^{min(n, M-1)} h[:, :, m] u(n - m).

Each trial's change of command minimises J = ||e_{j+1}||_Q^2 + ||u_{j+1} - u_j||_R^2 for the model
e_{j+1} = e_j - P (u_{j+1} - u_j), with Q = diag(q) and R = diag(r) at every sample:

    u_{j+1} = u_j + (P^T Q P + R)^{-1} P^T Q e_j.

q, r > 0 (one per channel, or one shared; scaling both by one factor changes nothing; units 1/m^2 for a
dimensionless J). When P is the plant,
||e_{j+1}||_Q^2 + ||u_{j+1} - u_j||_R^2 <= ||e_j||_Q^2 (keeping u_j is a candidate), so the Q-norm of the
error never grows; with scalar weights the error map I - P (P^T Q P + R)^{-1} P^T Q has the eigenvalues
r / (q sigma^2 + r) in (0, 1], sigma the singular values of P: the error tends to zero for an invertible P
(h[:, :, 0] invertible), otherwise to its part Q-orthogonal to the range of P. A delay of d samples
needs no time alignment (unlike contraction mapping in ilc.py): with d leading zero taps P is singular,
R keeps the system definite, and the first d samples of the error are the part that never learns.
In frequency (the long-trial limit) the learning operator is L(f) = (P(f)^H Q P(f) + R)^{-1} P(f)^H Q
(`norm_optimal_learning`), for the gate `frequency.coupled_convergence(freqs, G, L)` (the spectral
radius of I - G L per frequency, G the measured response).

Numerics (`norm_optimal_update`): conjugate gradients on the operator P^T Q P + R, applied by FFT
convolution on one grid of nfft >= N + M - 1 points (so P is exactly the truncated convolution, and
P^T the time-reversed correlation), preconditioned by the circulant approximation of the same operator,
(H^H Q H + R)^{-1} per FFT bin. No matrix of the trial's size is formed: the signals take O(N k) memory,
the per-bin k x k response and preconditioner O(N k^2) (about 600 bytes per sample at k = 6; the peak
of one update is about 1.1 kB per sample).
No file I/O, no printing.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import fft as sfft

from pkmctl.config import NormOptimalLaw
from pkmctl.control.frequency import fir_response
from pkmctl.control.laws.base import Dataset
from pkmctl.control.response import FrequencyResponse, fir_from_response
from pkmctl.errors import PkmUserError

KIND = "norm_optimal"
LABEL = "norm-optimal"

DEFAULT_TOL = 1e-10
DEFAULT_MAX_ITER = 500


def _impulse(h: np.ndarray) -> np.ndarray:
    h = np.asarray(h, dtype=float)
    if h.ndim != 3 or h.shape[0] != h.shape[1] or h.shape[0] < 1 or h.shape[2] < 1:
        raise PkmUserError(f"MIMO impulse response must be (k outputs, k inputs, M taps) (got shape {h.shape})")
    if not np.all(np.isfinite(h)):
        raise PkmUserError("MIMO impulse response must be finite")
    return h


def _weights(w, k: int, name: str) -> np.ndarray:
    """One positive finite weight per channel (k,), from a scalar or a (k,) array."""
    a = np.asarray(w, dtype=float)
    if a.ndim > 1 or (a.ndim == 1 and a.size != k):
        raise PkmUserError(f"{name} must be a scalar or one weight per channel ({k},) (got shape {a.shape})")
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise PkmUserError(f"{name} must be positive and finite (got {a.tolist()})")
    return np.broadcast_to(a, (k,)).copy()


def _signal(x: np.ndarray, name: str, k: int) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 2 or a.shape[1] != k or a.shape[0] < 1:
        raise PkmUserError(f"{name} must be (N, {k}) with time first (got shape {a.shape})")
    if not np.all(np.isfinite(a)):
        raise PkmUserError(f"{name} must be finite")
    return a


class _Operator:
    """P^T, A = P^T Q P + R and the circulant preconditioner on trials of n samples, by FFT on nfft
    points: the response H (F, out, in) per bin and, when preconditioning, (H^H Q H + R)^{-1}."""

    CHUNK = 8192  # FFT bins per batch of small inversions (bounds the temporaries)

    def __init__(self, h: np.ndarray, q: np.ndarray, r: np.ndarray, n: int, precondition: bool):
        h = h[:, :, :n]  # taps beyond the trial's length never act inside it
        self.n, self.q, self.r = n, q, r
        self.nfft = sfft.next_fast_len(n + h.shape[2] - 1, real=True)
        self.spectrum = np.ascontiguousarray(np.moveaxis(sfft.rfft(h, self.nfft, axis=-1), -1, 0))
        self.inverse = None
        if precondition:
            self.inverse = np.empty_like(self.spectrum)
            diag = np.arange(len(r))
            for s in range(0, len(self.spectrum), self.CHUNK):
                hs = self.spectrum[s: s + self.CHUNK]
                c = np.conj(np.swapaxes(hs, 1, 2)) @ (q[:, None] * hs)
                c[:, diag, diag] += r
                self.inverse[s: s + self.CHUNK] = np.linalg.inv(c)

    def _filter(self, x: np.ndarray, blocks: np.ndarray, adjoint: bool = False) -> np.ndarray:
        """x (n, k) through the per-bin matrices `blocks` (F, k, k) (their conjugate transposes if
        `adjoint`: H^H X = conj(H^T conj(X))), truncated to n samples."""
        spec = sfft.rfft(x, self.nfft, axis=0)[:, :, None]
        if adjoint:
            out = np.conj(np.swapaxes(blocks, 1, 2) @ np.conj(spec))
        else:
            out = blocks @ spec
        return sfft.irfft(out[:, :, 0], self.nfft, axis=0)[: self.n]

    def apply_a(self, x: np.ndarray) -> np.ndarray:
        return self.apply_pt(self.q * self._filter(x, self.spectrum)) + self.r * x

    def apply_pt(self, x: np.ndarray) -> np.ndarray:
        return self._filter(x, self.spectrum, adjoint=True)

    def precondition(self, x: np.ndarray) -> np.ndarray:
        return x if self.inverse is None else self._filter(x, self.inverse)


def _conjugate_gradients(op: _Operator, b: np.ndarray, x: np.ndarray, tol: float,
                         max_iter: int) -> tuple[np.ndarray, int, float]:
    """Solve A x = b from the start x, stopping when the recursive residual falls to `tol` ||b|| or
    after `max_iter` iterations; (x, iterations, ||b - A x|| / ||b||), that residual recomputed from x."""
    b_norm = float(np.linalg.norm(b))
    res = b - op.apply_a(x) if np.any(x) else b.copy()
    z = op.precondition(res)
    p = z.copy()
    rz = float(np.vdot(res, z))
    iterations = 0
    while np.linalg.norm(res) > tol * b_norm and iterations < max_iter:
        ap = op.apply_a(p)
        alpha = rz / float(np.vdot(p, ap))
        x = x + alpha * p
        res = res - alpha * ap
        z = op.precondition(res)
        rz, rz_old = float(np.vdot(res, z)), rz
        p = z + (rz / rz_old) * p
        iterations += 1
    return x, iterations, float(np.linalg.norm(b - op.apply_a(x))) / b_norm


def norm_optimal_update(u: np.ndarray, e: np.ndarray, h: np.ndarray, q, r, *, tol: float = DEFAULT_TOL,
                        max_iter: int = DEFAULT_MAX_ITER, precondition: bool = True,
                        start: np.ndarray | None = None) -> tuple[np.ndarray, int, float]:
    """The next trial's command of norm-optimal ILC, u + (P^T Q P + R)^{-1} P^T Q e.

    u, e (N, k) in m: this trial's command correction and error; h (k, k, M) the dimensionless FIR
    model (output, input, tap); q, r > 0 the weights of the error and of the change of command
    (scalars or (k,)). The system is solved by (preconditioned, unless `precondition` is False)
    conjugate gradients from `start` (N, k) m, a guess of the change (e.g. the previous trial's;
    zero if None), to the relative residual `tol` in at most `max_iter` iterations.
    Returns (u_next (N, k) m, iterations, relative residual ||b - A du|| / ||b||). PkmUserError for
    bad arguments and when CG does not reach `tol` within `max_iter`."""
    h = _impulse(h)
    k = h.shape[0]
    u2 = _signal(u, "u", k)
    e2 = _signal(e, "e", k)
    if u2.shape != e2.shape:
        raise PkmUserError(f"command and error must have the same shape (got {u2.shape} and {e2.shape})")
    qw, rw = _weights(q, k, "q"), _weights(r, k, "r")
    if not (np.isfinite(tol) and 0.0 < tol < 1.0):
        raise PkmUserError(f"tol must lie in (0, 1) (got {tol})")
    if int(max_iter) != max_iter or max_iter < 1:
        raise PkmUserError(f"max_iter must be a positive integer (got {max_iter})")
    x0 = np.zeros_like(u2) if start is None else _signal(start, "start", k)
    if x0.shape != u2.shape:
        raise PkmUserError(f"start must have the shape of u {u2.shape} (got {x0.shape})")
    op = _Operator(h, qw, rw, u2.shape[0], precondition)
    b = op.apply_pt(qw * e2)
    if not np.any(b):
        return u2.copy(), 0, 0.0
    du, iterations, residual = _conjugate_gradients(op, b, x0.copy(), float(tol), int(max_iter))
    if not residual <= tol:
        raise PkmUserError(f"norm-optimal update: conjugate gradients reached the relative residual {residual:.3g} "
                           f"after {iterations} iterations, not the tolerance {tol:.3g}; raise max_iter "
                           "(or r: the system is ill-conditioned when r is tiny against q ||P||^2)")
    return u2 + du, iterations, residual


def norm_optimal_learning(freqs_hz: np.ndarray, h: np.ndarray, q, r, sample_time: float) -> np.ndarray:
    """Learning response (F, k, k) of norm-optimal ILC in the long-trial (circulant) limit,
    L(f) = (P(f)^H Q P(f) + R)^{-1} P(f)^H Q with P(f) (F, k, k) the response of the FIR h (k, k, M)
    (output, input), for `frequency.coupled_convergence(freqs_hz, G, L)`; freqs_hz (F,) in Hz,
    sample_time in s. With P = G the eigenvalues of I - L G are those of (P^H Q P + R)^{-1} R, real in
    (0, 1): r / (q |P|^2 + r) on one channel."""
    h = _impulse(h)
    k = h.shape[0]
    qw, rw = _weights(q, k, "q"), _weights(r, k, "r")
    freqs = np.asarray(freqs_hz, dtype=float)
    if freqs.ndim != 1 or freqs.size < 1 or not np.all(np.isfinite(freqs)):
        raise PkmUserError(f"frequencies must be a finite 1-D grid (got shape {freqs.shape})")
    p = np.stack([np.stack([fir_response(h[j, i], freqs, sample_time) for i in range(k)], axis=-1)
                  for j in range(k)], axis=1)  # (F, out, in)
    ph_q = np.conj(np.swapaxes(p, 1, 2)) * qw[None, None, :]
    c = ph_q @ p
    c[:, np.arange(k), np.arange(k)] += rw
    return np.linalg.solve(c, ph_q)


@dataclass(frozen=True, eq=False)
class Design:
    """Norm-optimal ILC on k channels: the FIR model h (k, k, M) from the measured multisine data,
    the weights q of the error and r of the change of command (k,) each, the band of the gate (Hz)
    and the sample time (s)."""

    impulse: np.ndarray
    q: np.ndarray
    r: np.ndarray
    band_hz: float
    sample_time: float
    tolerance: float
    max_iterations: int
    kind: str = KIND

    @property
    def gains(self) -> np.ndarray:
        """The learning gain at low frequency per channel: q |P(0)|^2 / (q |P(0)|^2 + r) of its diagonal."""
        low = self.q * np.diagonal(self.impulse.sum(axis=-1)) ** 2
        return low / (low + self.r)

    def update(self, u: np.ndarray, e: np.ndarray) -> np.ndarray:
        return norm_optimal_update(u, e, self.impulse, self.q, self.r, tol=self.tolerance,
                                   max_iter=self.max_iterations)[0]

    def operators(self, freqs_hz: np.ndarray) -> tuple[np.ndarray, None]:
        return norm_optimal_learning(freqs_hz, self.impulse, self.q, self.r, self.sample_time), None

    def datasets(self, freqs_hz: np.ndarray) -> dict[str, Dataset]:
        return {"impulse": (self.impulse, "1", "P: channel-to-channel FIR (k, k, M) from the multisine data"),
                "error_weight": (self.q, "1", "q: weight of the error per channel"),
                "change_weight": (self.r, "1", "r: weight of the change of command per channel")}

    def describe(self) -> str:
        return (f"norm-optimal (FIR model, {self.impulse.shape[-1]} taps): r / q = "
                f"{float(self.r[0] / self.q[0]):.3g}")


def design(config: NormOptimalLaw, response: FrequencyResponse, n_samples: int) -> Design:
    """The FIR model of the measured response and the config's weights (q = 1, r = change_weight)."""
    h = fir_from_response(response, config.impulse_length)
    k = h.shape[0]
    return Design(h, np.ones(k), np.full(k, config.change_weight), min(config.band_hz, float(response.freqs.max())),
                  response.sample_time, config.tolerance, config.max_iterations)
