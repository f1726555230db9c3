"""Least-squares estimation of the base parameters from the stacked system (paper eqs. 6-8).

The data come in groups of m rows (m = 6 for the hexapod: one sample time t gives one force per
actuator): the regressor X has shape (N, m, P), the measurements y shape (N, m), and

    y_t = X_t p + e_t,    t = 0 .. N-1,

is stacked into mN equations for the P parameters (eq. 6). The residuals e_t are in general coloured
in time (sensor noise fed back through the PD loop) and correlated across the actuators, so the
covariance of the estimate is a sandwich with a Newey-West long-run covariance of the per-sample
scores (see `fit`), never the classical sigma^2 (X^T X)^-1 unless asked for.

Everything here is pure numerics: arrays in SI units from the caller, no I/O. Memory is linear in N
(a few copies of the regressor); no N x N matrix is ever formed.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import scipy.fft
import scipy.linalg

from pkmctl.errors import PkmUserError

__all__ = [
    "Estimate",
    "UnexcitedParameters",
    "automatic_bandwidth",
    "block_sums",
    "column_scaling",
    "coulomb_exclusion_mask",
    "fit",
    "long_run_covariance",
    "prewhitened_long_run_covariance",
    "MAX_PREWHITENING_ORDER",
]

# The prewhitening VAR is shrunk to this spectral radius (of its companion matrix) if it exceeds it.
# (Andrews and Monahan 1992 clip the singular values of a VAR(1) at 0.97; singular values are wrong
# here: the scores of a modulated regressor give a non-normal A with singular values above 1 and
# eigenvalues well inside the unit circle, and 0.97 would cut a true 0.98 persistence.)
_MAX_VAR_SPECTRAL_RADIUS = 0.999
MAX_PREWHITENING_ORDER = 6

# A parameter is named in the weakest direction when it carries at least this share of the direction's
# squared norm (the direction is a unit vector in scaled coordinates).
_NAMED_SHARE = 0.05
_MAX_NAMED = 8


class UnexcitedParameters(PkmUserError):
    """The data do not determine all parameters: too few samples or a (near) rank-deficient regressor.

    `names` holds the parameters that make up the weakest direction (empty for too few samples),
    `condition_number` that of the column-scaled, weighted regressor (inf if not computed).
    """

    def __init__(self, message: str, names: tuple[str, ...] = (), condition_number: float = np.inf):
        self.names = tuple(names)
        self.condition_number = float(condition_number)
        super().__init__(message)


@dataclass(frozen=True)
class Estimate:
    """The result of `fit`; all arrays are read-only.

    params          (P,)   estimated parameters, in the caller's units.
    covariance      (P, P) their covariance (HAC sandwich, or classical if hac_bandwidth == 0).
    std             (P,)   sqrt of the covariance's diagonal.
    relative_std    (P,)   std / |params|; inf where a parameter is exactly 0.
    residuals       (N, m) y - X params, unweighted, in the units of y.
    condition_number       cond of the column-scaled, weighted regressor (sigma_max / sigma_min).
    error_bound            eq. 8 with the residual for the unknown error (see `fit`).
    actuator_sigma  (m,)   RMS of the residuals of each actuator.
    hac_bandwidth          the Newey-West bandwidth L (lags) used; 0 means the classical covariance.
    prewhitening_order     order q of the VAR that prewhitened the scores (0: plain Newey-West or classical).
    score_block            samples per block of summed scores (1: the scores themselves; see `fit`).
    instrumental           True if solved by instrumental variables (`fit`'s instruments).
    dof                    m N - P.
    names                  the parameters' names.
    weights                "ols" or "wls".
    actuator_weights (m,)  the row weights used per actuator (1 for OLS, 1/sigma_i for WLS).
    """

    params: np.ndarray
    covariance: np.ndarray
    std: np.ndarray
    relative_std: np.ndarray
    residuals: np.ndarray
    condition_number: float
    error_bound: float
    actuator_sigma: np.ndarray
    hac_bandwidth: int
    prewhitening_order: int
    score_block: int
    instrumental: bool
    dof: int
    names: tuple[str, ...]
    weights: str
    actuator_weights: np.ndarray


# ----------------------------------------------------------------------------- scaling and masks
def column_scaling(X: np.ndarray) -> np.ndarray:
    """The RMS of each regressor column over all stacked rows: (P,) from X of shape (N, m, P) or (rows, P).

    The condition number reported by `fit` is that of the column-scaled regressor X diag(1/scale):
    scaling a column is a change of the parameter's unit, which must not change the excitation
    criterion (an unscaled condition number mostly measures the spread of the units).
    A column that is identically zero gets scale 0 (and `fit` rejects it).
    """
    X = np.asarray(X, dtype=float)
    if X.ndim < 2:
        raise ValueError(f"X must have a parameter axis last, got shape {X.shape}")
    rows = X.reshape(-1, X.shape[-1])
    if rows.shape[0] == 0:
        raise ValueError("X has no rows")
    sumsq = np.einsum("ij,ij->j", rows, rows)  # no temporary of the regressor's size
    rms = np.sqrt(sumsq / rows.shape[0])
    peak = np.max(np.abs(rows), axis=0)
    risky = (peak > 0) & ~((rms > 1e-150) & (rms < 1e150))
    if np.any(risky):  # scale by the largest entry first so that squaring cannot overflow or underflow
        cols = rows[:, risky] / peak[risky]
        rms[risky] = np.sqrt(np.einsum("ij,ij->j", cols, cols) / rows.shape[0]) * peak[risky]
    return np.where(peak > 0, rms, 0.0)


def coulomb_exclusion_mask(rates: np.ndarray, jitter: np.ndarray, factor: float = 3.0) -> np.ndarray:
    """Samples fit for a Coulomb-friction fit: (N,) bool, True where every strut speed exceeds factor * jitter.

    rates (N, m) are the strut speeds used in the regressor, jitter (m,) the noise-induced jitter of each
    strut's speed estimate (its standard deviation). Near a velocity reversal the sign of the Coulomb
    force, sign(speed), is uncertain: a speed within a few jitters of zero has the wrong sign with a
    noticeable probability, and the regressor's Coulomb column (+-1) is then wrong by 2 for those rows,
    which biases the Coulomb estimate towards zero. Dropping the whole sample (all m rows) keeps the
    samples' groups of m rows intact, as the covariance of `fit` needs.
    """
    rates = np.asarray(rates, dtype=float)
    jitter = np.asarray(jitter, dtype=float)
    if rates.ndim != 2:
        raise ValueError(f"rates must have shape (N, m), got {rates.shape}")
    if jitter.shape != (rates.shape[1],):
        raise ValueError(f"jitter must have shape ({rates.shape[1]},), got {jitter.shape}")
    if not np.all(np.isfinite(jitter)) or np.any(jitter < 0):
        raise ValueError("jitter must be finite and non-negative")
    if not np.isfinite(factor) or factor < 0:
        raise ValueError(f"factor must be finite and non-negative, got {factor}")
    return np.all(np.abs(rates) > factor * jitter, axis=1)


# ----------------------------------------------------------------------------- long-run covariance
def long_run_covariance(scores: np.ndarray, bandwidth: int) -> np.ndarray:
    """Newey-West (Bartlett) long-run covariance of a (N, P) series, as a sum (not a mean) over time:

        S = sum_{|l| <= L} (1 - |l| / (L + 1)) Gamma_l,    Gamma_l = sum_t s_t s_{t-l}^T,  Gamma_{-l} = Gamma_l^T,

    with L = bandwidth (L = 0 gives Gamma_0). The series is not demeaned (least-squares scores sum to 0).

    Computed exactly in O(N P log N + N P^2) for any L, without a loop over lags: with the series
    zero-padded to a length M >= N + L (so that circular lags up to L do not wrap) and F its DFT,

        S = (1/M) sum_k K_k conj(F_k) F_k^T,   K_k = (1/(L+1)) (sin(pi k (L+1) / M) / sin(pi k / M))^2,

    K being the DFT of the Bartlett weights, a Fejer kernel (K_0 = L + 1). K >= 0, so S is symmetric
    positive semi-definite by construction.
    """
    s = np.asarray(scores, dtype=float)
    if s.ndim != 2:
        raise ValueError(f"scores must have shape (N, P), got {s.shape}")
    if not isinstance(bandwidth, numbers.Integral) or bandwidth < 0:
        raise ValueError(f"bandwidth must be a non-negative integer, got {bandwidth!r}")
    n = s.shape[0]
    lags = min(int(bandwidth), max(n - 1, 0))  # lags >= N have no terms
    if lags == 0:
        return s.T @ s
    L = int(bandwidth)
    # No wrap of the lags up to `lags` (M >= N + lags), and room for the kernel's support -L .. L.
    m = scipy.fft.next_fast_len(max(n + lags, 2 * L + 1), real=True)
    spectrum = scipy.fft.rfft(s, n=m, axis=0)  # (m//2 + 1, P)
    k = np.arange(spectrum.shape[0])
    fejer = np.empty(k.size)
    fejer[0] = L + 1.0
    x = np.pi * k[1:] / m
    fejer[1:] = np.sin((L + 1) * x) ** 2 / (np.sin(x) ** 2 * (L + 1))
    # Real input: bins 1 .. ceil(m/2)-1 stand for two (k and m-k); the Nyquist bin (m even) for one.
    multiplicity = np.full(k.size, 2.0)
    multiplicity[0] = 1.0
    if m % 2 == 0:
        multiplicity[-1] = 1.0
    g = spectrum * np.sqrt(multiplicity * fejer / m)[:, None]
    out = g.real.T @ g.real + g.imag.T @ g.imag
    return 0.5 * (out + out.T)


def block_sums(scores: np.ndarray, block: int) -> np.ndarray:
    """Sums of `scores` (N, P) over consecutive blocks of `block` samples: (ceil(N / block), P), the
    last block holding the remaining samples."""
    n = scores.shape[0]
    if block == 1:
        return scores
    starts = np.arange(0, n, block)
    return np.add.reduceat(scores, starts, axis=0)


def automatic_bandwidth(scores: np.ndarray, rule: Literal["newey-west", "andrews"] = "newey-west", pilot: int | None = None) -> int:
    """Newey-West bandwidth L (lags) for the Bartlett kernel, from the data; clipped to [1, max(1, N // 4)].

    Both rules estimate the MSE-optimal Bartlett bandwidth S_T = 1.1447 (alpha N)^(1/3) (Andrews'
    bandwidth of the kernel 1 - |l| / S_T; the Newey-West lag count is L = round(S_T) - 1), alpha being
    the squared ratio of the spectrum's first "derivative" at frequency 0 to its value there:

    "newey-west" (default; Newey and West 1994, nonparametric): per score component a, with the sample
        autocovariances g_a(j) up to a pilot lag n,
            s0_a = sum_{|j| <= n} g_a(j),   s1_a = sum_{|j| <= n} |j| g_a(j),
            alpha = sum_a s1_a^2 / sum_a s0_a^2   (alpha = inf, hence L = N // 4, if the s0 vanish).
        The pilot is n = 44 (N/100)^(2/9), clipped to [1, N // 8]: Newey and West's 4 (N/100)^(2/9)
        times 11, so that it reaches correlation times of hundreds of samples (n = 99 for N = 4000, 182
        for N = 60 000). Unlike an AR(1) model this sees a spectrum that vanishes at frequency 0 (noise
        fed back through a PD loop reaches the forces differentiated): its s0 is small against s1, and
        the bandwidth becomes long, as such a spectrum needs.
    "andrews" (Andrews 1991, AR(1) plug-in): each component a is fitted an AR(1), rho_a (clipped to
        |rho| <= 0.999) and innovation variance v_a; with unit weights,
            alpha = sum_a 4 rho_a^2 v_a^2 / ((1 - rho_a)^6 (1 + rho_a)^2)  /  sum_a v_a^2 / (1 - rho_a)^4.
        For AR(1) scores with rho = 0.98 and N = 4000, L is about 245.
    """
    s = np.asarray(scores, dtype=float)
    if s.ndim != 2:
        raise ValueError(f"scores must have shape (N, P), got {s.shape}")
    n = s.shape[0]
    upper = max(1, n // 4)
    if n < 3:
        return 1
    if rule == "andrews":
        alpha = _andrews_alpha(s)
    elif rule == "newey-west":
        if pilot is None:
            pilot = int(round(44.0 * (n / 100.0) ** (2.0 / 9.0)))
        pilot = int(min(max(pilot, 1), max(1, n // 8)))
        alpha = _newey_west_alpha(s, pilot)
    else:
        raise ValueError(f"rule must be 'newey-west' or 'andrews', got {rule!r}")
    if not np.isfinite(alpha):
        return upper
    s_t = 1.1447 * (alpha * n) ** (1.0 / 3.0)
    return int(min(max(round(s_t) - 1, 1), upper))


def _andrews_alpha(s: np.ndarray) -> float:
    lead, lag = s[1:], s[:-1]
    denom = np.sum(lag * lag, axis=0)
    live = denom > 0
    if not np.any(live):
        return 0.0
    rho = np.clip(np.sum(lead[:, live] * lag[:, live], axis=0) / denom[live], -0.999, 0.999)
    innovation = lead[:, live] - rho * lag[:, live]
    v = np.mean(innovation**2, axis=0)
    v = v / np.max(v) if np.max(v) > 0 else np.ones_like(v)  # alpha is scale-free; avoid overflow
    num = np.sum(4.0 * rho**2 * v**2 / ((1.0 - rho) ** 6 * (1.0 + rho) ** 2))
    den = np.sum(v**2 / (1.0 - rho) ** 4)
    return float(num / den) if den > 0 else 0.0


def _newey_west_alpha(s: np.ndarray, pilot: int) -> float:
    n = s.shape[0]
    peak = np.max(np.abs(s))
    if not peak > 0:
        return 0.0
    s = s / peak  # alpha is scale-free; avoid overflow
    m = scipy.fft.next_fast_len(n + pilot, real=True)
    spectrum = scipy.fft.rfft(s, n=m, axis=0)
    acov = scipy.fft.irfft(spectrum.real**2 + spectrum.imag**2, n=m, axis=0)[: pilot + 1]  # sums over t
    j = np.arange(1, pilot + 1)[:, None]
    s0 = acov[0] + 2.0 * np.sum(acov[1:], axis=0)
    s1 = 2.0 * np.sum(j * acov[1:], axis=0)
    den = float(np.sum(s0**2))
    num = float(np.sum(s1**2))
    if not den > 1e-300:
        return np.inf if num > 0 else 0.0
    return num / den


def prewhitened_long_run_covariance(
    scores: np.ndarray, bandwidth: int | None = None, max_order: int = MAX_PREWHITENING_ORDER
) -> tuple[np.ndarray, int, int]:
    """Long-run covariance (a sum over time, as `long_run_covariance`) with VAR(q) prewhitening.

    Andrews and Monahan (1992), with the order chosen as in den Haan and Levin's VARHAC:
      1. fit s_t = A_1 s_{t-1} + ... + A_q s_{t-q} + u_t by least squares for q = 0 .. max_order on the
         common sample t = max_order .. N-1 (one Householder QR of the lagged scores serves all orders)
         and keep the q minimising BIC = log det(Sigma_u) + log(T) q P^2 / T;
      2. if the VAR's companion matrix has a spectral radius above 0.999, scale A_k by c^k so that it is
         0.999 (I - sum A_k stays invertible; no direction persists more than ~1000 samples);
      3. take the Newey-West sum S_u of the whitened u_t (t = q .. N-1) with the given bandwidth or, if
         None, `automatic_bandwidth(u)`;
      4. recolour: S = (I - sum_k A_k)^-1 S_u (I - sum_k A_k)^-T, scaled by N / (N - q).
    Returns (S, bandwidth used, order q). q = 0 is the plain Newey-West sum.

    Why: for strongly persistent scores (AR coefficients near 1) a plain Newey-West sum with a feasible
    bandwidth misses a large part of the slowly decaying autocovariance (about 20 % of the variance
    for an AR(1) with rho = 0.98 and N = 4000), and for oscillating ones (a lightly damped loop) the
    Bartlett weights cannot follow the oscillation; the VAR captures both, and the remaining u_t need
    few lags. max_order is lowered so that T >= 4 (q + 1) P.
    """
    s = np.asarray(scores, dtype=float)
    if s.ndim != 2:
        raise ValueError(f"scores must have shape (N, P), got {s.shape}")
    if not isinstance(max_order, numbers.Integral) or max_order < 0:
        raise ValueError(f"max_order must be a non-negative integer, got {max_order!r}")
    n, p = s.shape
    qmax = int(max_order)
    while qmax > 0 and n - qmax < 4 * (qmax + 1) * p:
        qmax -= 1
    order, coef = 0, np.zeros((0, p))
    if qmax > 0:
        t_common = n - qmax
        # Columns: lag 1 .. lag qmax, then the lead; nested regressions share the R factor.
        design = np.empty((t_common, (qmax + 1) * p))
        for k in range(1, qmax + 1):
            design[:, (k - 1) * p : k * p] = s[qmax - k : n - k]
        design[:, qmax * p :] = s[qmax:]
        r = scipy.linalg.qr(design, mode="r", overwrite_a=True, check_finite=False)[0]
        del design
        best = None
        for q in range(qmax + 1):
            r_y = r[q * p : (qmax + 1) * p, qmax * p :]
            sign, logdet = np.linalg.slogdet(r_y.T @ r_y / t_common)
            if sign <= 0:
                continue
            bic = logdet + np.log(t_common) * q * p * p / t_common
            if best is None or bic < best[0]:
                best = (bic, q)
        if best is not None and best[1] > 0:
            order = best[1]
            coef = scipy.linalg.solve_triangular(
                r[: order * p, : order * p], r[: order * p, qmax * p :], check_finite=False
            )  # (order P, P): s_t ~ [s_{t-1} .. s_{t-order}] @ coef
    if order == 0:
        used = automatic_bandwidth(s) if bandwidth is None else int(bandwidth)
        return long_run_covariance(s, used), used, 0
    blocks = [coef[(k - 1) * p : k * p].T for k in range(1, order + 1)]  # A_k
    companion = np.zeros((order * p, order * p))
    companion[:p] = np.hstack(blocks)
    companion[p:, :-p] = np.eye((order - 1) * p)
    radius = float(np.max(np.abs(np.linalg.eigvals(companion))))
    if radius > _MAX_VAR_SPECTRAL_RADIUS:
        c = _MAX_VAR_SPECTRAL_RADIUS / radius
        blocks = [a * c ** (k + 1) for k, a in enumerate(blocks)]
    white = s[order:].copy()
    for k, a in enumerate(blocks, start=1):
        white -= s[order - k : n - k] @ a.T
    used = automatic_bandwidth(white) if bandwidth is None else int(bandwidth)
    s_u = long_run_covariance(white, used)
    recolour = scipy.linalg.inv(np.eye(p) - sum(blocks), check_finite=False)
    out = recolour @ s_u @ recolour.T * (n / (n - order))
    return 0.5 * (out + out.T), used, order


# ----------------------------------------------------------------------------- fit
def fit(
    X: np.ndarray,
    y: np.ndarray,
    *,
    weights: Literal["ols", "wls"] = "ols",
    hac_bandwidth: int | None = None,
    names: list[str] | None = None,
    rank_tol: float = 1e-8,
    prewhiten: bool = True,
    score_block: int = 1,
    instruments: np.ndarray | None = None,
) -> Estimate:
    """Least-squares estimate of p in y = X p + e, with a covariance valid for coloured, cross-correlated e.

    X (N, m, P), y (N, m): N samples of m rows each (m = 6 actuators), rows of one sample kept together.

    Solution. The stacked (mN, P) system, row-weighted and column-scaled, Z = W^(1/2) X diag(1/scale)
    with scale = `column_scaling(W^(1/2) X)`, is solved by a Householder QR of [Z | W^(1/2) y] (the
    normal equations X^T X are not formed for the solution); p = q / scale.
      "ols": W = I.
      "wls": eq. 7 with weights from each actuator's residual variance: an OLS fit first, then every row
             of actuator i is multiplied by 1/sigma_i, sigma_i the RMS of that actuator's OLS residuals,
             and the system is solved again (one step, not iterated). A sigma_i that is 0 is floored at
             1e-12 times the largest (all weights 1 if every sigma_i is 0).

    Covariance. The sandwich B^-1 S B^-1 with B = X^T W X (formed as R^T R from the QR, in scaled
    coordinates) and S the Newey-West long-run covariance (`long_run_covariance`) of the per-sample
    scores s_t = X_t^T W e_t (P,), the m rows of sample t summed, so that correlation across actuators
    within a sample and correlation in time across samples are both accounted for. S is multiplied by
    mN / (mN - P) (the usual degrees-of-freedom correction). With prewhiten (the default) the scores
    are first whitened by a VAR whose order (0 .. 6) BIC chooses, and S is recoloured
    (`prewhitened_long_run_covariance`, Andrews and Monahan 1992), which removes most of the
    Newey-West bias for strongly persistent or oscillating residuals; prewhiten=False gives the plain
    Newey-West S of the scores.
    score_block: the scores are first summed over consecutive blocks of this many samples (the last
      block may be shorter); S is the long-run covariance of the block sums, which has the same
      target (the covariance of the sum of all scores: batch means). For rows low-passed at a cutoff
      fc (parallel filtering) the scores are sampled far above their band (up to 2 fc): nearly
      predictable, they make the prewhitening VAR near a unit root, whose recolouring
      (I - sum A_k)^-1 amplifies round-off and overstates S; blocks of a few samples remove that
      (`pkmctl.identification.motion.score_block` gives the rule). hac_bandwidth then counts blocks.
    instruments (N, m, P), optional: instrumental variables Q, correlated with X but not with the
      error (e.g. the regressor of the controller's reference instead of the measured motion, whose
      noise the closed loop feeds back into y). Then p = (Q^T W X)^-1 Q^T W y (the same row
      weights and column scaling) and the covariance is A^-1 S A^-T with A = Q^T W X and S the
      long-run covariance of the scores Q_t^T W e_t (hac_bandwidth 0 gives S without lags, never
      the classical formula). The condition number is still that of the regressor.
    hac_bandwidth (applied to the whitened scores if prewhitened):
      None: automatic (`automatic_bandwidth`: the Newey-West 1994 plug-in with a pilot reaching
            hundreds of lags, in [1, N/4]);
      0 < L < N: Bartlett weights 1 - l/(L+1) for lags l = 0 .. L;
      0: the classical covariance s^2 B^-1, s^2 = sum(W^(1/2) e)^2 / (mN - P), valid only for
         uncorrelated, homoscedastic stacked (weighted) rows; for comparison.

    Condition number and bound. condition_number = sigma_max(Z) / sigma_min(Z) of the column-scaled,
    weighted regressor. error_bound is eq. 8 with the weighted residual standing in for the unknown
    error eta:  cond(Z) * ||W^(1/2) (y - X p_hat)||_2 / ||W^(1/2) y||_2  (2-norms over all mN rows),
    for the relative error ||diag(scale) (p_hat - p)|| / ||diag(scale) p|| in scaled coordinates.
    With the true eta it is a worst-case bound; the residual is the part of eta orthogonal to the
    columns, not the part that moves the estimate, so this is the paper's excitation indicator, not a
    guaranteed bound. The uncertainty of each parameter is `std`.

    Raises `UnexcitedParameters` if mN <= P, if a column is identically zero, or if a singular value
    of Z is below rank_tol times the largest; the message names the parameters making up the weakest
    direction (largest components of its right singular vector) and gives the condition number.
    """
    X = np.asarray(X, dtype=float)
    y = np.asarray(y, dtype=float)
    if X.ndim != 3:
        raise ValueError(f"X must have shape (N, m, P), got {X.shape}")
    n, m, p = X.shape
    if y.shape != (n, m):
        raise ValueError(f"y must have shape ({n}, {m}) to match X {X.shape}, got {y.shape}")
    if weights not in ("ols", "wls"):
        raise ValueError(f"weights must be 'ols' or 'wls', got {weights!r}")
    if hac_bandwidth is not None and (
        isinstance(hac_bandwidth, bool) or not isinstance(hac_bandwidth, numbers.Integral) or hac_bandwidth < 0
    ):
        raise ValueError(f"hac_bandwidth must be None or a non-negative integer, got {hac_bandwidth!r}")
    if isinstance(score_block, bool) or not isinstance(score_block, numbers.Integral) or score_block < 1:
        raise ValueError(f"score_block must be a positive integer, got {score_block!r}")
    blocks = -(-n // int(score_block))
    if hac_bandwidth is not None and hac_bandwidth >= blocks:
        raise ValueError(f"hac_bandwidth must be below the number of score blocks {blocks}, got {hac_bandwidth}")
    if not (np.isfinite(rank_tol) and 0 < rank_tol < 1):
        raise ValueError(f"rank_tol must be in (0, 1), got {rank_tol}")
    if names is None:
        names_t = tuple(f"p[{j}]" for j in range(p))
    else:
        names_t = tuple(str(name) for name in names)
        if len(names_t) != p:
            raise ValueError(f"{len(names_t)} names for {p} parameters")
    if p == 0:
        raise ValueError("X has no parameter columns")
    if m * n <= p:
        raise UnexcitedParameters(f"too few samples: {n} samples give {m * n} equations for {p} parameters")
    for label, arr in (("X", X), ("y", y)):
        bad = ~np.isfinite(arr.reshape(n, -1)).all(axis=1)
        if np.any(bad):
            first = np.flatnonzero(bad)[:5].tolist()
            raise PkmUserError(f"{label} has NaN or inf in {int(bad.sum())} samples (first: {first})")

    if instruments is not None:
        instruments = np.asarray(instruments, dtype=float)
        if instruments.shape != X.shape:
            raise ValueError(f"instruments must have the shape of X {X.shape}, got {instruments.shape}")
        if not np.isfinite(instruments).all():
            raise PkmUserError("the instruments have NaN or inf")
    row_w = np.ones(m)
    sol = _solve(X, y, row_w, names_t, rank_tol)
    if weights == "wls":
        sigma = _rms(sol.residuals)
        top = np.max(sigma)
        row_w = 1.0 / np.maximum(sigma, 1e-12 * top) if top > 0 else np.ones(m)
        sol = _solve(X, y, row_w, names_t, rank_tol)

    r_inv = scipy.linalg.solve_triangular(sol.r, np.eye(p), check_finite=False)  # (Z^T Z)^-1 = R^-1 R^-T
    score_rows, a_inv = X, None
    if instruments is not None:
        score_rows = instruments
        sol, a_inv = _instrumental(X, y, instruments, row_w, sol)
    dof = m * n - p
    wres = sol.residuals * row_w  # W^(1/2) e
    if hac_bandwidth == 0 and instruments is None:
        s2 = float(np.sum(wres**2)) / dof
        cov_q = s2 * (r_inv @ r_inv.T)
        used = 0
        order = 0
    else:
        # Scores in scaled coordinates: Z_t^T W^(1/2) e_t = diag(1/scale) X_t^T (w^2 * e_t).
        scores = block_sums(np.einsum("tip,ti->tp", score_rows, sol.residuals * row_w**2) / sol.scale, int(score_block))
        if prewhiten:
            meat, used, order = prewhitened_long_run_covariance(scores, hac_bandwidth)
        else:
            order = 0
            used = automatic_bandwidth(scores) if hac_bandwidth is None else int(hac_bandwidth)
            meat = long_run_covariance(scores, used)
        meat = meat * (m * n / dof)
        if a_inv is None:
            half = r_inv.T @ meat @ r_inv
            cov_q = r_inv @ (0.5 * (half + half.T)) @ r_inv.T
        else:  # instrumental variables: A^-1 S A^-T, A = Q^T X in scaled coordinates
            cov_q = a_inv @ meat @ a_inv.T
    cov = cov_q / np.outer(sol.scale, sol.scale)
    cov = 0.5 * (cov + cov.T)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    absp = np.abs(sol.params)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(absp > 0, std / np.where(absp > 0, absp, 1.0), np.inf)
    wy = np.linalg.norm(y * row_w)
    error_bound = sol.cond * np.linalg.norm(wres) / wy if wy > 0 else np.inf

    return Estimate(
        params=_frozen(sol.params),
        covariance=_frozen(cov),
        std=_frozen(std),
        relative_std=_frozen(rel),
        residuals=_frozen(sol.residuals),
        condition_number=float(sol.cond),
        error_bound=float(error_bound),
        actuator_sigma=_frozen(_rms(sol.residuals)),
        hac_bandwidth=used,
        prewhitening_order=order,
        score_block=int(score_block),
        instrumental=instruments is not None,
        dof=dof,
        names=names_t,
        weights=weights,
        actuator_weights=_frozen(row_w),
    )


# ----------------------------------------------------------------------------- internals
def _instrumental(X: np.ndarray, y: np.ndarray, instruments: np.ndarray, row_w: np.ndarray, sol: "_Solution"
                  ) -> tuple["_Solution", np.ndarray]:
    """The instrumental-variable solution p = (Q^T X)^-1 Q^T y, rows weighted and columns scaled as
    in `sol` (its residuals y - X p), and A^-1 = (Q^T X)^-1 in scaled coordinates for the sandwich
    A^-1 S A^-T, S the long-run covariance of the scores Q_t^T W e_t."""
    p = X.shape[2]
    xs = (X * row_w[None, :, None]).reshape(-1, p) / sol.scale
    qs = (instruments * row_w[None, :, None]).reshape(-1, p) / sol.scale
    a = qs.T @ xs
    singular = np.linalg.svd(a, compute_uv=False)
    if not singular[-1] > 1e-10 * singular[0]:
        raise UnexcitedParameters(f"the instruments are uncorrelated with a combination of the parameters "
                                  f"(Q^T X has condition {singular[0] / max(singular[-1], 1e-300):.3g})")
    q = np.linalg.solve(a, qs.T @ (y * row_w).reshape(-1))
    params = q / sol.scale
    residuals = y - np.einsum("tip,p->ti", X, params)
    return replace(sol, params=params, residuals=residuals), np.linalg.inv(a)


@dataclass(frozen=True)
class _Solution:
    params: np.ndarray  # (P,) in the caller's units
    residuals: np.ndarray  # (N, m) unweighted
    r: np.ndarray  # (P, P) triangular factor of the scaled, weighted regressor Z
    scale: np.ndarray  # (P,) column scales of the weighted regressor
    cond: float


def _solve(X: np.ndarray, y: np.ndarray, row_w: np.ndarray, names: tuple[str, ...], rank_tol: float) -> _Solution:
    """Row-weight, column-scale, check the rank and solve by QR of the augmented matrix [Z | b]."""
    n, m, p = X.shape
    aug = np.empty((n * m, p + 1))
    np.multiply(X.reshape(n * m, p), np.tile(row_w, n)[:, None], out=aug[:, :p])
    scale = column_scaling(aug[:, :p])
    zero = np.flatnonzero(scale == 0)
    if zero.size:
        listed = ", ".join(names[j] for j in zero)
        raise UnexcitedParameters(
            f"parameters not excited: the regressor column of {listed} is identically zero "
            f"(condition number inf)",
            names=tuple(names[j] for j in zero),
        )
    aug[:, :p] /= scale
    aug[:, p] = (y * row_w).reshape(n * m)
    # Householder QR without forming Q: R_aug[:p, :p] = R of Z, R_aug[:p, p] = Q^T b.
    r_aug = scipy.linalg.qr(aug, mode="r", overwrite_a=True, check_finite=False)[0]
    del aug
    r = np.triu(r_aug[:p, :p])
    qtb = r_aug[:p, p]
    _, sv, vt = np.linalg.svd(r)
    cond = sv[0] / sv[-1] if sv[-1] > 0 else np.inf
    if not sv[-1] >= rank_tol * sv[0]:
        deficient = int(np.sum(~(sv >= rank_tol * sv[0])))
        direction = vt[-1]
        direction = direction * np.sign(direction[np.argmax(np.abs(direction))])
        # Share of each parameter in the undetermined subspace (basis-free if several directions).
        share = np.sum(vt[-deficient:] ** 2, axis=0)
        order = np.argsort(-share)
        named = [int(j) for j in order if share[j] >= _NAMED_SHARE][: max(_MAX_NAMED, deficient + 1)]
        named = named or [int(order[0])]
        top = [int(j) for j in np.argsort(-np.abs(direction)) if direction[j] ** 2 >= _NAMED_SHARE][:_MAX_NAMED]
        terms = " ".join(f"{'+' if direction[j] >= 0 else '-'} {abs(direction[j]):.3g}*{names[j]}" for j in top)
        terms = terms[2:] if terms.startswith("+ ") else terms
        what = (
            f"the direction {terms} (column-scaled) is not determined by the data"
            if deficient == 1
            else f"{deficient} directions are not determined by the data, the weakest {terms} (column-scaled)"
        )
        raise UnexcitedParameters(
            f"parameters not excited independently: {', '.join(names[j] for j in named)}; {what}; "
            f"condition number {cond:.3g} > 1/rank_tol = {1.0 / rank_tol:.3g}. "
            f"Excite them better or merge them into base parameters.",
            names=tuple(names[j] for j in named),
            condition_number=cond,
        )
    q = scipy.linalg.solve_triangular(r, qtb, check_finite=False)
    params = q / scale
    residuals = y - np.einsum("tip,p->ti", X, params)
    return _Solution(params=params, residuals=residuals, r=r, scale=scale, cond=float(cond))


def _rms(residuals: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(residuals**2, axis=0))


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.flags.writeable = False
    return a
