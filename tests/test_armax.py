"""ARMAX identification: a known ARMAX(2, 2, 1) with delay 2 is recovered, its orders are selected, its
responses match, and unusable data (an unstable plant, pure noise) are refused.

The true system, a strut closed loop of unit-ish DC gain (B(1)/A(1) = 1), poles 0.84 at +-0.47 rad:

    (1 - 1.5 q^-1 + 0.7 q^-2) y = q^-2 (0.12 + 0.08 q^-1) u + (1 + 0.5 q^-1) e,

u white with standard deviation 0.1 mm, e white with 5 um (a simulation fit of about 65 %). The data are
generated with scipy's lfilter here, independently of the module's own simulation.

Accuracy criterion for the recovery: every coefficient within 3 of its estimated standard errors, and
the estimate jointly inside the 99.9 % ellipsoid of its covariance, and also within 2 % of each true
coefficient. The standard-error bound is the primary one: a 2 % relative bound alone would be
meaningless for coefficients near zero and says nothing about whether the reported uncertainty is
right, whereas the 3-SE bound checks both the estimate and its covariance; a separate Monte-Carlo test
checks that the standard errors are calibrated (normalised errors of unit spread), which is what makes
the 3-SE bound a real test. The 2 % bound (and standard errors below 2 % of each coefficient) keeps the
3-SE bound from being vacuous at this signal-to-noise ratio; all coefficients here are well away from
zero, so it is meaningful for them.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter
from scipy.stats import chi2

from pkmctl.control.armax import (ArmaxModel, fit_armax, frequency_response, impulse_response, minimum_phase,
                                  select_orders, simulate, unit_height_impulse_response)
from pkmctl.errors import PkmUserError

A_TRUE = np.array([1.0, -1.5, 0.7])
B_TRUE = np.array([0.12, 0.08])
C_TRUE = np.array([1.0, 0.5])
DELAY = 2
THETA_TRUE = np.concatenate([A_TRUE[1:], B_TRUE, C_TRUE[1:]])
SAMPLE_TIME = 1e-3
U_STD, E_STD = 1e-4, 5e-6


def true_data(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    u = U_STD * rng.standard_normal(n)
    e = E_STD * rng.standard_normal(n)
    numerator = np.concatenate([np.zeros(DELAY), B_TRUE])
    return u, lfilter(numerator, A_TRUE, u) + lfilter(C_TRUE, A_TRUE, e)


def true_model() -> ArmaxModel:
    return ArmaxModel(a=A_TRUE[1:], b=B_TRUE, c=C_TRUE[1:], delay=DELAY, noise_variance=E_STD ** 2,
                      one_step_fit=np.nan, simulation_fit=np.nan, aic=np.nan, bic=np.nan)


@pytest.fixture(scope="module")
def estimate() -> ArmaxModel:
    u, y = true_data(seed=0, n=20_000)
    return fit_armax(u, y, na=2, nb=2, nc=1, delay=DELAY)


def test_recovers_known_armax(estimate):
    errors = estimate.parameters - THETA_TRUE
    se = estimate.standard_errors
    assert estimate.orders == (2, 2, 1, DELAY)
    assert np.all(np.abs(errors) < 3 * se), (errors, se)
    assert np.all(np.abs(errors) < 0.02 * np.abs(THETA_TRUE)), errors / THETA_TRUE
    assert np.all(se < 0.02 * np.abs(THETA_TRUE)), se
    mahalanobis = errors @ np.linalg.solve(estimate.covariance, errors)
    assert mahalanobis < chi2.ppf(0.999, len(THETA_TRUE))
    assert estimate.noise_variance == pytest.approx(E_STD ** 2, rel=0.03)
    assert estimate.is_stable()
    assert np.all(np.abs(np.roots(estimate.c_polynomial)) < 1)
    # The fits of the true model on these data: one-step about 92 %, free-run about 65 %.
    assert 85 < estimate.one_step_fit < 97
    assert 55 < estimate.simulation_fit < 75
    assert estimate.simulation_fit < estimate.one_step_fit
    assert estimate.aic < estimate.bic  # p ln(N) > 2 p
    assert not estimate.a.flags.writeable


def test_standard_errors_are_calibrated():
    """Over 40 noise seeds the errors divided by the reported standard errors have unit spread."""
    z = []
    for seed in range(40):
        u, y = true_data(seed=1000 + seed, n=3000)
        model = fit_armax(u, y, 2, 2, 1, DELAY)
        z.append((model.parameters - THETA_TRUE) / model.standard_errors)
    z = np.array(z)
    spread = np.sqrt(np.mean(z ** 2))
    assert 0.7 < spread < 1.3, z.std(axis=0)
    assert np.all(np.abs(z.mean(axis=0)) < 0.6), z.mean(axis=0)


def test_prediction_error_step_improves_on_extended_least_squares():
    u, y = true_data(seed=3, n=5000)
    els = fit_armax(u, y, 2, 2, 1, DELAY, pem_iterations=0)
    pem = fit_armax(u, y, 2, 2, 1, DELAY)
    assert pem.bic <= els.bic
    assert np.linalg.norm(els.parameters - THETA_TRUE) < 20 * np.linalg.norm(pem.standard_errors)


def test_bic_order_selection_picks_true_orders():
    u, y = true_data(seed=1, n=4000)
    orders = range(1, 5)
    chosen = select_orders(u, y, orders, orders, orders, orders)
    assert chosen.orders == (2, 2, 1, DELAY)


def test_order_selection_is_the_criterion_minimum_and_deterministic():
    """AIC (not consistent: it may over-fit, here it picks nb = 3) is the minimum over the candidates
    fitted on the common rows; the same call twice gives the same model."""
    u, y = true_data(seed=1, n=4000)
    ranges = ([1, 2, 3], [1, 2, 3], [1, 2], [1, 2, 3])
    chosen = select_orders(u, y, *ranges, criterion="aic")
    fits = [fit_armax(u, y, na, nb, nc, d, min_simulation_fit=-np.inf, first_sample=5)
            for na in ranges[0] for nb in ranges[1] for nc in ranges[2] for d in ranges[3]]
    assert chosen.aic == min(model.aic for model in fits)
    again = select_orders(u, y, *ranges, criterion="aic")
    assert again.orders == chosen.orders
    np.testing.assert_array_equal(chosen.parameters, again.parameters)


def test_order_selection_compares_on_common_rows():
    u, y = true_data(seed=2, n=3000)
    chosen = select_orders(u, y, [1, 2, 3], [2], [1], [1, 2, 3])
    assert chosen.orders == (2, 2, 1, DELAY)
    assert chosen.n_samples == 3000 - 4  # the largest first row: delay 3 + nb 2 - 1


def test_impulse_response_matches_truth(estimate):
    n = 200
    h_true = impulse_response(true_model(), n)
    impulse = np.zeros(n)
    impulse[0] = 1.0
    np.testing.assert_allclose(h_true, lfilter(np.r_[0.0, 0.0, B_TRUE], A_TRUE, impulse))
    h = impulse_response(estimate, n)
    assert np.all(h[:DELAY] == 0) and h[DELAY] != 0
    assert np.max(np.abs(h - h_true)) < 0.02 * np.max(np.abs(h_true))

    unit, scale = unit_height_impulse_response(estimate, n)
    assert np.max(np.abs(unit)) == pytest.approx(1.0)
    np.testing.assert_allclose(unit * scale, h)
    assert scale == pytest.approx(np.max(np.abs(h_true)), rel=0.02)


def test_frequency_response_matches_truth(estimate):
    freqs = np.linspace(0.0, 0.5 / SAMPLE_TIME, 101)
    g_true = frequency_response(true_model(), freqs, SAMPLE_TIME)
    z_inv = np.exp(-2j * np.pi * freqs * SAMPLE_TIME)
    direct = z_inv ** DELAY * (B_TRUE[0] + B_TRUE[1] * z_inv) / (1 + A_TRUE[1] * z_inv + A_TRUE[2] * z_inv ** 2)
    np.testing.assert_allclose(g_true, direct, rtol=1e-12)
    assert g_true[0] == pytest.approx(true_model().gain())

    g = frequency_response(estimate, freqs, SAMPLE_TIME)
    assert np.max(np.abs(g - g_true) / np.abs(g_true)) < 0.03
    # The same as the DFT of the (decayed) impulse response.
    h = impulse_response(estimate, 4096)
    dft = np.array([np.sum(h * np.exp(-2j * np.pi * f * SAMPLE_TIME * np.arange(len(h)))) for f in freqs[:10]])
    np.testing.assert_allclose(g[:10], dft, rtol=1e-9)


def test_unstable_a_raises():
    rng = np.random.default_rng(7)
    u = U_STD * rng.standard_normal(400)
    y = lfilter([0.0, 0.1], [1.0, -1.05], u) + lfilter([1.0], [1.0, -1.05], 1e-6 * rng.standard_normal(400))
    with pytest.raises(PkmUserError, match="unstable"):
        fit_armax(u, y, 1, 1, 1, 1)


def test_pure_noise_has_low_simulation_fit_and_raises():
    rng = np.random.default_rng(11)
    u = U_STD * rng.standard_normal(5000)
    y = 1e-5 * rng.standard_normal(5000)
    model = fit_armax(u, y, 2, 2, 1, DELAY, min_simulation_fit=-np.inf)
    assert model.simulation_fit < 5.0
    with pytest.raises(PkmUserError, match="simulation fit"):
        fit_armax(u, y, 2, 2, 1, DELAY)
    with pytest.raises(PkmUserError, match="simulation fit"):
        select_orders(u, y, [1, 2], [1, 2], [1], [1, 2])


def test_minimum_phase_reflects_noise_roots():
    np.testing.assert_allclose(minimum_phase(np.array([2.0])), [0.5])
    c = minimum_phase(np.poly([1.5, 0.4])[1:])
    np.testing.assert_allclose(np.sort(np.roots(np.r_[1.0, c])), [0.4, 1 / 1.5])
    np.testing.assert_array_equal(minimum_phase(np.array([0.5])), [0.5])


def test_simulate_matches_generator():
    u, y = true_data(seed=5, n=500)
    rng = np.random.default_rng(5)
    rng.standard_normal(500)
    e = E_STD * rng.standard_normal(500)
    np.testing.assert_allclose(simulate(true_model(), u, e), y, rtol=1e-10, atol=1e-16)


def test_bad_data_and_arguments():
    u, y = true_data(seed=4, n=100)
    with pytest.raises(PkmUserError, match="same length"):
        fit_armax(u, y[:-1], 2, 2, 1, 2)
    with pytest.raises(PkmUserError, match="non-finite"):
        fit_armax(np.r_[u[:-1], np.nan], y, 2, 2, 1, 2)
    with pytest.raises(PkmUserError, match="too few"):
        fit_armax(u[:8], y[:8], 2, 2, 1, 2)
    with pytest.raises(PkmUserError, match="constant"):
        fit_armax(u, np.zeros_like(y), 2, 2, 1, 2)
    with pytest.raises(ValueError, match="delay"):
        fit_armax(u, y, 2, 2, 1, 0)
    with pytest.raises(ValueError, match="criterion"):
        select_orders(u, y, [1], [1], [1], [1], criterion="fpe")
    with pytest.raises(PkmUserError, match="zero"):
        unit_height_impulse_response(true_model(), 2)  # h(0) = h(1) = 0 with delay 2
