"""Least-squares estimation (pkmctl.identification.estimation): exact recovery, named rank deficiency,
unit invariance of the condition number, the FFT Newey-West sum against a lag loop, coverage of the
HAC standard errors on coloured, cross-correlated residuals, and WLS against OLS.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.signal

from pkmctl.errors import PkmUserError
from pkmctl.identification.estimation import (
    Estimate,
    UnexcitedParameters,
    automatic_bandwidth,
    block_sums,
    column_scaling,
    coulomb_exclusion_mask,
    fit,
    long_run_covariance,
    prewhitened_long_run_covariance,
)

M = 6  # rows per sample (actuators)


# ----------------------------------------------------------------------------- helpers
def _random_regressor(rng: np.random.Generator, n: int, p: int, units: np.ndarray | None = None) -> np.ndarray:
    """(n, 6, p) smooth-ish regressor with columns in very different units."""
    t = np.arange(n)[:, None, None]
    freq = rng.uniform(0.5, 8.0, (1, M, p)) / n
    phase = rng.uniform(0, 2 * np.pi, (1, M, p))
    x = np.sin(2 * np.pi * freq * t + phase) + 0.3 * rng.standard_normal((n, M, p))
    if units is None:
        units = 10.0 ** rng.uniform(-4, 4, p)
    return x * units


def _smooth_design(n: int, p: int, seed: int = 7) -> np.ndarray:
    """Fixed smooth regressor: mixed sines of 1, 2, 3, 5, 7 cycles per record, columns in units 1e-3 .. 1e3."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None, None]
    cycles = np.array([1.0, 2.0, 3.0, 5.0, 7.0])[:p]
    phase = rng.uniform(0, 2 * np.pi, (1, M, p))
    sines = np.sin(2 * np.pi * cycles * t / n + phase)
    mix = np.eye(p) + 0.5 * rng.standard_normal((p, p))
    units = np.array([1e-3, 1.0, 1e2, 10.0, 1e3])[:p]
    return (sines @ mix) * units


def _lag_loop(s: np.ndarray, bandwidth: int) -> np.ndarray:
    """Direct Newey-West sum: sum_{|l| <= L} (1 - |l|/(L+1)) sum_t s_t s_{t-l}^T."""
    out = s.T @ s
    for lag in range(1, min(bandwidth, len(s) - 1) + 1):
        gamma = s[lag:].T @ s[:-lag]
        out = out + (1.0 - lag / (bandwidth + 1.0)) * (gamma + gamma.T)
    return out


def _ar_noise(rng: np.random.Generator, shape: tuple[int, ...], phi: float, cov: np.ndarray) -> np.ndarray:
    """Stationary AR(1) series along axis -2 with innovations of covariance `cov` across the last axis."""
    chol = np.linalg.cholesky(cov)
    innovation = rng.standard_normal(shape) @ chol.T
    start = rng.standard_normal(shape[:-2] + (1, shape[-1])) @ chol.T / np.sqrt(1 - phi**2)
    return scipy.signal.lfilter([1.0], [1.0, -phi], innovation, axis=-2, zi=phi * start)[0]


# ----------------------------------------------------------------------------- exact recovery
def test_exact_recovery_noise_free():
    rng = np.random.default_rng(1)
    n, p = 400, 7
    X = _random_regressor(rng, n, p)
    truth = rng.uniform(-2, 2, p) / column_scaling(X)
    truth[3] = 0.0
    y = X @ truth
    est = fit(X, y, names=[f"c{j}" for j in range(p)])
    assert isinstance(est, Estimate)
    nz = truth != 0
    np.testing.assert_allclose(est.params[nz], truth[nz], rtol=1e-10)
    assert abs(est.params[3]) * column_scaling(X)[3] < 1e-12
    assert np.max(np.abs(est.residuals)) < 1e-11 * np.max(np.abs(y))
    assert est.error_bound < 1e-10
    assert est.dof == M * n - p
    assert est.residuals.shape == (n, M) and est.actuator_sigma.shape == (M,)
    assert est.covariance.shape == (p, p) and est.std.shape == (p,)
    assert np.all(est.relative_std[nz] < 1e-8)
    # A parameter that is exactly 0 has an infinite relative std (unless its estimate is exactly 0 too).
    est0 = fit(X, X @ np.where(nz, truth, 0.0) + 0.0)
    zero = est0.params == 0
    assert np.all(np.isinf(est0.relative_std[zero]))
    # Frozen result with read-only arrays.
    with pytest.raises(dataclasses.FrozenInstanceError):
        est.params = est.params  # type: ignore[misc]
    with pytest.raises(ValueError):
        est.params[0] = 1.0


def test_error_bound_and_actuator_sigma_formulas():
    rng = np.random.default_rng(2)
    n, p = 300, 4
    X = _random_regressor(rng, n, p)
    y = X @ (1.0 / column_scaling(X)) + rng.standard_normal((n, M)) * np.arange(1, M + 1)
    est = fit(X, y)
    Z = X.reshape(-1, p) / column_scaling(X)
    sv = np.linalg.svd(Z, compute_uv=False)
    assert est.condition_number == pytest.approx(sv[0] / sv[-1], rel=1e-10)
    r = y - X @ est.params
    np.testing.assert_allclose(est.residuals, r, rtol=1e-12, atol=1e-12 * np.abs(y).max())
    assert est.error_bound == pytest.approx(est.condition_number * np.linalg.norm(r) / np.linalg.norm(y), rel=1e-10)
    np.testing.assert_allclose(est.actuator_sigma, np.sqrt(np.mean(r**2, axis=0)), rtol=1e-12)
    # The solution is the least-squares one.
    ref = np.linalg.lstsq(X.reshape(-1, p), y.reshape(-1), rcond=None)[0]
    np.testing.assert_allclose(est.params, ref, rtol=1e-9)


# ----------------------------------------------------------------------------- excitation errors
def test_rank_deficient_names_both_columns():
    rng = np.random.default_rng(3)
    n, p = 200, 5
    X = _random_regressor(rng, n, p)
    X[:, :, 3] = X[:, :, 1] * 1e3  # the same column in other units: still one direction
    names = ["m_platform", "I_xx", "f_visc", "I_xx_copy", "f_coul"]
    with pytest.raises(UnexcitedParameters) as info:
        fit(X, X @ np.ones(p), names=names)
    err = info.value
    assert isinstance(err, PkmUserError)
    assert set(err.names) == {"I_xx", "I_xx_copy"}
    message = str(err)
    assert "I_xx," in message or "I_xx;" in message
    assert "I_xx_copy" in message and "m_platform" not in message and "f_coul" not in message
    assert "condition number" in message
    assert err.condition_number > 1e8


def test_two_undetermined_directions_name_all_four():
    rng = np.random.default_rng(13)
    X = _random_regressor(rng, 150, 5)
    X[:, :, 2] = 3e4 * X[:, :, 0]
    X[:, :, 3] = X[:, :, 1]
    names = ["m_p", "I_zz", "m_leg", "f_c", "f_v"]
    with pytest.raises(UnexcitedParameters, match="2 directions are not determined") as info:
        fit(X, X @ np.ones(5), names=names)
    assert set(info.value.names) == {"m_p", "I_zz", "m_leg", "f_c"}


def test_identically_zero_column_is_named():
    rng = np.random.default_rng(4)
    X = _random_regressor(rng, 100, 3)
    X[:, :, 2] = 0.0
    with pytest.raises(UnexcitedParameters, match="f_coul") as info:
        fit(X, X[:, :, 0], names=["a", "b", "f_coul"])
    assert info.value.names == ("f_coul",)


def test_too_few_samples():
    rng = np.random.default_rng(5)
    X = rng.standard_normal((1, M, 6))
    with pytest.raises(UnexcitedParameters, match=r"too few samples: 1 samples give 6 equations for 6 parameters"):
        fit(X, rng.standard_normal((1, M)))
    # One equation more is enough (and exact).
    X = rng.standard_normal((2, M, 11))
    est = fit(X, X @ np.arange(11.0), hac_bandwidth=0)
    np.testing.assert_allclose(est.params, np.arange(11.0), atol=1e-9)


def test_bad_input():
    rng = np.random.default_rng(6)
    X = rng.standard_normal((50, M, 3))
    y = rng.standard_normal((50, M))
    with pytest.raises(ValueError):
        fit(X, y[:, :5])
    with pytest.raises(ValueError):
        fit(X, y, names=["a", "b"])
    with pytest.raises(ValueError):
        fit(X, y, weights="gls")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        fit(X, y, hac_bandwidth=-1)
    y[7, 2] = np.nan
    with pytest.raises(PkmUserError, match=r"y has NaN or inf in 1 samples \(first: \[7\]\)"):
        fit(X, y)


# ----------------------------------------------------------------------------- condition number
def test_condition_number_invariant_to_column_units():
    rng = np.random.default_rng(8)
    n, p = 500, 6
    X = _random_regressor(rng, n, p, units=np.ones(p))
    truth = rng.uniform(-1, 1, p)
    y = X @ truth + 0.1 * rng.standard_normal((n, M))
    base = fit(X, y)
    X2 = X.copy()
    X2[:, :, 2] *= 1e6
    scaled = fit(X2, y)
    assert scaled.condition_number == pytest.approx(base.condition_number, rel=1e-10)
    assert scaled.error_bound == pytest.approx(base.error_bound, rel=1e-9)
    assert scaled.params[2] == pytest.approx(base.params[2] * 1e-6, rel=1e-9)
    assert scaled.std[2] == pytest.approx(base.std[2] * 1e-6, rel=1e-8)
    np.testing.assert_allclose(scaled.relative_std, base.relative_std, rtol=1e-8)
    # ... whereas the unscaled condition number is dominated by the unit.
    assert np.linalg.cond(X2.reshape(-1, p)) > 1e4 * np.linalg.cond(X.reshape(-1, p))
    # column_scaling is the RMS over all rows.
    np.testing.assert_allclose(column_scaling(X2), np.sqrt(np.mean(X2.reshape(-1, p) ** 2, axis=0)), rtol=1e-14)


# ----------------------------------------------------------------------------- HAC
@pytest.mark.parametrize("bandwidth", [0, 1, 2, 17, 124, 499, 800])
def test_fft_newey_west_equals_lag_loop(bandwidth):
    rng = np.random.default_rng(9)
    n, p = 500, 3
    s = _ar_noise(rng, (n, p), 0.9, np.array([[1.0, 0.5, 0.0], [0.5, 2.0, 0.3], [0.0, 0.3, 0.5]])) * [1.0, 1e3, 1e-3]
    fast = long_run_covariance(s, bandwidth)
    slow = _lag_loop(s, bandwidth)
    scale = np.sqrt(np.outer(np.diag(slow), np.diag(slow)))
    np.testing.assert_allclose(fast / scale, slow / scale, rtol=0, atol=1e-10)
    assert np.allclose(fast, fast.T, rtol=0, atol=1e-12 * np.max(np.abs(fast)))
    assert np.min(np.linalg.eigvalsh(fast / scale)) > -1e-12  # PSD: the Fejer kernel is non-negative


def test_fit_sandwich_equals_direct_formula():
    """fit's covariance (prewhiten=False, given L) against the textbook sandwich with a lag loop."""
    rng = np.random.default_rng(10)
    n, p, bandwidth = 500, 3, 40
    X = _random_regressor(rng, n, p)
    e = _ar_noise(rng, (n, M), 0.9, 0.5 * np.eye(M) + 0.5)
    y = X @ rng.uniform(-1, 1, p) + e
    est = fit(X, y, hac_bandwidth=bandwidth, prewhiten=False)
    assert est.hac_bandwidth == bandwidth and est.prewhitening_order == 0
    A = X.reshape(-1, p)
    bread = np.linalg.inv(A.T @ A)
    scores = np.einsum("tip,ti->tp", X, y - X @ est.params)
    direct = bread @ _lag_loop(scores, bandwidth) @ bread * (M * n / (M * n - p))
    np.testing.assert_allclose(est.covariance, direct, rtol=1e-9, atol=1e-12 * np.max(np.abs(direct)))
    # Classical: s^2 (X^T X)^-1 with s^2 = RSS / (6N - P).
    iid = fit(X, y, hac_bandwidth=0)
    rss = np.sum((y - X @ iid.params) ** 2)
    np.testing.assert_allclose(iid.covariance, rss / (M * n - p) * bread, rtol=1e-9)
    assert iid.hac_bandwidth == 0


def test_prewhitened_equals_direct_formula():
    """VAR prewhitening picks the order of an AR(2) and matches a direct recolouring with a lag loop."""
    rng = np.random.default_rng(11)
    n, p, bandwidth = 3000, 2, 5
    w = rng.standard_normal((n + 500, p))
    s = scipy.signal.lfilter([1.0], [1.0, -1.6, 0.8], w, axis=0)[500:]
    s[:, 1] += 0.5 * s[:, 0]
    S, used, order = prewhitened_long_run_covariance(s, bandwidth)
    assert used == bandwidth and order == 2
    qmax = 6  # MAX_PREWHITENING_ORDER: the coefficients come from the common sample t >= qmax
    lags = np.hstack([s[qmax - k : n - k] for k in range(1, order + 1)])
    coef = np.linalg.lstsq(lags, s[qmax:], rcond=None)[0]
    a = [coef[(k - 1) * p : k * p].T for k in range(1, order + 1)]
    u = s[order:] - sum(s[order - k : n - k] @ a[k - 1].T for k in range(1, order + 1))
    recolour = np.linalg.inv(np.eye(p) - sum(a))
    direct = recolour @ _lag_loop(u, bandwidth) @ recolour.T * n / (n - order)
    np.testing.assert_allclose(S, direct, rtol=1e-9)
    # The true long-run covariance sum of an AR(2) with unit innovations: N (1 - 1.6 + 0.8)^-2 per unit.
    true = n / (1 - 1.6 + 0.8) ** 2 * np.array([[1.0, 0.5], [0.5, 1.25]])
    np.testing.assert_allclose(S, true, rtol=0.35)


def test_automatic_bandwidth_follows_correlation():
    rng = np.random.default_rng(12)
    n = 4000
    white = rng.standard_normal((n, 3))
    ar = _ar_noise(rng, (n, 3), 0.98, np.eye(3))
    diff = np.diff(rng.standard_normal((n + 1, 3)), axis=0)  # spectrum vanishing at frequency 0
    # Andrews' AR(1) plug-in: about 245 for rho = 0.98, but short (about 22) for differenced noise (rho = -1/2).
    assert automatic_bandwidth(white, rule="andrews") <= 3
    assert 180 <= automatic_bandwidth(ar, rule="andrews") <= 320
    assert automatic_bandwidth(diff, rule="andrews") <= 30
    # Newey-West 1994 with a long pilot: noisy for white scores (harmless: L << N), long for both others.
    assert automatic_bandwidth(white) <= n // 16
    assert automatic_bandwidth(ar) >= 150
    assert automatic_bandwidth(diff) >= 150
    assert automatic_bandwidth(diff, pilot=1000) == n // 4  # the full truncated sum is ~0: L = N/4
    assert 1 <= automatic_bandwidth(rng.standard_normal((10, 2))) <= 2


def test_hac_coverage_on_ar1_cross_correlated_residuals():
    """200 datasets, AR(1) residuals with phi = 0.98, correlated across the 6 actuators, fixed smooth X.

    The HAC standard errors cover the 3-sigma interval at least 97 % of the time and their z-scores
    have an RMS in [0.75, 1.33]; the classical i.i.d. standard errors are more than 2 times too small.
    """
    n, p, draws, phi = 4000, 5, 200, 0.98
    X = _smooth_design(n, p)
    truth = np.array([2.0, -1.0, 0.5, 3.0, -0.2]) / column_scaling(X)
    sd = np.array([1.0, 1.5, 2.0, 1.0, 0.7, 1.2])
    cov = (0.5 * np.eye(M) + 0.5) * np.outer(sd, sd)
    rng = np.random.default_rng(20260101)
    noise = _ar_noise(rng, (draws, n, M), phi, cov)
    est, hac, iid = np.empty((3, draws, p))
    for k in range(draws):
        y = X @ truth + noise[k]
        a = fit(X, y)
        est[k], hac[k] = a.params, a.std
        iid[k] = fit(X, y, hac_bandwidth=0).std
    z = (est - truth) / hac
    coverage = np.mean(np.abs(z) < 3.0)
    rms = np.sqrt(np.mean(z**2, axis=0))
    assert coverage >= 0.97, coverage
    assert np.all((0.75 <= rms) & (rms <= 1.33)), rms
    # The spread of the estimates is what the HAC std says ...
    spread = np.std(est - truth, axis=0)
    ratio_hac = spread / np.sqrt(np.mean(hac**2, axis=0))
    assert np.all((0.7 < ratio_hac) & (ratio_hac < 1.4)), ratio_hac
    # ... and far more than the classical std says.
    ratio_iid = spread / np.sqrt(np.mean(iid**2, axis=0))
    assert np.all(ratio_iid >= 2.0), ratio_iid
    z_iid = (est - truth) / iid
    assert np.mean(np.abs(z_iid) < 3.0) < 0.6


# ----------------------------------------------------------------------------- block-summed scores
def test_block_sums_keep_the_total_and_the_remainder():
    s = np.arange(20.0).reshape(10, 2)
    b = block_sums(s, 3)
    assert b.shape == (4, 2)
    assert np.array_equal(b[-1], s[9])  # the short last block
    assert np.array_equal(b.sum(axis=0), s.sum(axis=0))
    assert block_sums(s, 1) is s


def _lowpassed_regressor(rng: np.random.Generator, n: int, p: int, sos: np.ndarray) -> np.ndarray:
    """A regressor (n, 6, p) low-passed by `sos` forward and backward, as parallel filtering does."""
    return scipy.signal.sosfiltfilt(sos, _smooth_design(n, p) + 0.3 * rng.standard_normal((n, M, p)), axis=0)


def test_low_passed_rows_covariance_is_calibrated_and_stable_with_blocks():
    """Rows low-passed at 20 Hz (1 kHz samples), as on the zero-phase route: with blocks of 3 summed
    scores the HAC standard errors are calibrated over 150 datasets (RMS z in [0.8, 1.25], 3-sigma
    coverage >= 97 %), and a relative perturbation of 1e-13 of the data (another BLAS or SIMD path
    does less) moves them by less than 1e-6."""
    n, p, draws = 4000, 5, 150
    sos = scipy.signal.butter(4, 20.0, fs=1000.0, output="sos")
    rng = np.random.default_rng(17)
    X = _lowpassed_regressor(rng, n, p, sos)
    truth = np.array([2.0, -1.0, 0.5, 3.0, -0.2]) / column_scaling(X)
    z = np.empty((draws, p))
    for k in range(draws):
        e = scipy.signal.sosfiltfilt(sos, rng.standard_normal((n, M)), axis=0)
        a = fit(X, X @ truth + e, score_block=3)
        z[k] = (a.params - truth) / a.std
    rms = np.sqrt(np.mean(z**2, axis=0))
    assert np.all((0.8 <= rms) & (rms <= 1.25)), rms
    assert np.mean(np.abs(z) <= 3.0) >= 0.97
    y = X @ truth + e
    a = fit(X, y, score_block=3)
    b = fit(X * (1 + 1e-13 * rng.standard_normal(X.shape)), y * (1 + 1e-13 * rng.standard_normal(y.shape)),
            score_block=3)
    assert (a.hac_bandwidth, a.prewhitening_order, a.score_block) == (b.hac_bandwidth, b.prewhitening_order, 3)
    np.testing.assert_allclose(b.std, a.std, rtol=1e-6)


def test_score_block_is_checked_and_bounds_the_bandwidth():
    X, y = _smooth_design(40, 2), np.zeros((40, M))
    for bad in (0, -1, 2.0, True):
        with pytest.raises(ValueError, match="score_block"):
            fit(X, y, score_block=bad)
    with pytest.raises(ValueError, match="below the number of score blocks 4"):
        fit(X, y, score_block=10, hac_bandwidth=4)


# ----------------------------------------------------------------------------- instrumental variables
def test_instruments_remove_the_errors_in_variables_bias_with_calibrated_sigmas():
    """y = X0 p + e, but the regressor is measured with noise (X = X0 + N) that also drives y, as
    sensor noise fed back through a control loop does: least squares is biased by many sigma;
    with the noise-free X0 as instruments the estimate is centred and its HAC sigmas calibrated
    over 150 datasets."""
    n, p, draws = 3000, 3, 150
    rng = np.random.default_rng(5)
    X0 = _smooth_design(n, p)
    truth = np.array([1.0, -2.0, 0.5]) / column_scaling(X0)
    z_ls, z_iv = np.empty((2, draws, p))
    for k in range(draws):
        noise = 0.3 * rng.standard_normal((n, M, p)) * column_scaling(X0)
        X = X0 + noise
        y = X0 @ truth + 0.5 * (noise @ truth) + 0.2 * rng.standard_normal((n, M))
        ls, iv = fit(X, y), fit(X, y, instruments=X0)
        assert iv.instrumental and not ls.instrumental
        z_ls[k], z_iv[k] = (ls.params - truth) / ls.std, (iv.params - truth) / iv.std
    assert np.abs(z_ls.mean(axis=0)).max() > 5
    assert np.abs(z_iv.mean(axis=0)).max() < 0.35, z_iv.mean(axis=0)
    rms = np.sqrt(np.mean(z_iv**2, axis=0))
    assert np.all((0.8 <= rms) & (rms <= 1.25)), rms


def test_instruments_are_checked():
    X = _smooth_design(100, 2)
    y = X @ np.ones(2)
    with pytest.raises(ValueError, match="instruments must have the shape"):
        fit(X, y, instruments=X[:, :, :1])
    with pytest.raises(PkmUserError, match="NaN"):
        fit(X, y, instruments=np.full_like(X, np.nan))
    with pytest.raises(UnexcitedParameters, match="instruments are uncorrelated"):
        fit(X, y, instruments=np.zeros_like(X))
    assert fit(X, y, instruments=X).params == pytest.approx(np.ones(2))


# ----------------------------------------------------------------------------- WLS
def test_wls_beats_ols_with_one_noisy_actuator():
    n, p, draws = 600, 4, 50
    rng = np.random.default_rng(30)
    X = _random_regressor(rng, n, p, units=np.array([1.0, 10.0, 0.1, 1.0]))
    truth = np.array([1.0, -0.2, 5.0, 0.7])
    sigma = np.ones(M)
    sigma[4] = 10.0
    sq_ols, sq_wls, std_wls = np.zeros(p), np.zeros(p), np.zeros(p)
    for _ in range(draws):
        y = X @ truth + rng.standard_normal((n, M)) * sigma
        ols = fit(X, y, hac_bandwidth=0)
        wls = fit(X, y, weights="wls", hac_bandwidth=0)
        sq_ols += (ols.params - truth) ** 2 / draws
        sq_wls += (wls.params - truth) ** 2 / draws
        std_wls += wls.std**2 / draws
    assert np.all(sq_wls < 0.5 * sq_ols), (sq_wls, sq_ols)
    # The WLS std is right for the WLS estimate (within the Monte Carlo error of 50 draws).
    np.testing.assert_allclose(np.sqrt(sq_wls), np.sqrt(std_wls), rtol=0.35)
    # Weights are 1/sigma_i of the OLS residuals: actuator 4 is weighted about 10x less.
    w = wls.actuator_weights
    assert wls.weights == "wls" and 8.0 < np.median(np.delete(w, 4)) / w[4] < 12.0
    assert ols.weights == "ols" and np.all(ols.actuator_weights == 1.0)
    assert 8.0 < wls.actuator_sigma[4] / np.median(np.delete(wls.actuator_sigma, 4)) < 12.0


def test_wls_noise_free_and_hac():
    rng = np.random.default_rng(31)
    X = _random_regressor(rng, 300, 3)
    truth = 1.0 / column_scaling(X)
    est = fit(X, X @ truth, weights="wls")
    np.testing.assert_allclose(est.params, truth, rtol=1e-10)
    noisy = fit(X, X @ truth + rng.standard_normal((300, M)) * np.arange(1, M + 1), weights="wls")
    assert noisy.hac_bandwidth >= 1 and np.all(np.isfinite(noisy.std)) and np.all(noisy.std > 0)


# ----------------------------------------------------------------------------- Coulomb mask
def test_coulomb_exclusion_mask():
    jitter = np.array([0.01, 0.02, 0.01, 0.01, 0.01, 0.05])
    rates = np.full((4, M), 1.0)
    rates[1, 5] = -0.14  # |v| < 3 * 0.05: near a reversal of strut 5
    rates[2, 0] = 0.031  # just above 3 * 0.01
    rates[3, 1] = -0.06  # exactly 3 * 0.02: not above
    np.testing.assert_array_equal(coulomb_exclusion_mask(rates, jitter), [True, False, True, False])
    np.testing.assert_array_equal(coulomb_exclusion_mask(rates, jitter, factor=1.0), [True, True, True, True])
    with pytest.raises(ValueError):
        coulomb_exclusion_mask(rates, jitter[:5])
    with pytest.raises(ValueError):
        coulomb_exclusion_mask(rates, -jitter)
