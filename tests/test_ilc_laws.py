"""Learning laws on linear plants with known numbers: each test checks a truth that theory states.

Plants (all sampled at T = 1 ms):
- THIRD_ORDER: y = P u with the transfer function 0.012 z^-1 (1 + 0.5 z^-1) / (1 - 2.52 z^-1 + 2.186 z^-2
  - 0.648 z^-3): poles 0.8 and 0.9 e^{+-0.299j}, DC gain 1, peak gain 1.033.
- The double mass: motor mass 2 kg and load mass 1 kg joined by a spring of 4e4 N/m and a damper of
  10 N s/m, PD on the motor position (2e4 N/m, 150 N s/m on the measured velocity), output the motor
  position; zero-order hold at 1 kHz. Closed-loop modes near 12.2 Hz and 39.6 Hz.
"""
from __future__ import annotations

import cmath
import math

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as sps

from pkmctl.control.frequency import (butterworth_sos, contraction_learning, coupled_convergence, lowpass_gain_squared,
                                      phase_lead_design, phase_lead_learning, zero_phase_lowpass)
from pkmctl.control.ilc import (ErrorWeighting, apply_p, apply_pt, contraction_update, e_rms, e_rms_sum,
                                gain_bound, noise_floor, p_norm, phase_lead_update, shift_ahead)
from pkmctl.errors import PkmUserError

T = 1e-3
THIRD_ORDER = (np.array([0.0, 0.012, 0.006]), np.array([1.0, -2.52, 2.186, -0.648]))


def impulse_response(b, a, n):
    return sps.lfilter(b, a, np.r_[1.0, np.zeros(n - 1)])


def toeplitz(h, n):
    """The lifted matrix of eq. 23 (only these tests may form it)."""
    return sla.toeplitz(h[:n], np.zeros(n))


@pytest.fixture(scope="module")
def double_mass():
    m1, m2, k, c, kp, kd = 2.0, 1.0, 4e4, 10.0, 2e4, 150.0
    a = np.array([[0, 1, 0, 0],
                  [-(kp + k) / m1, -(kd + c) / m1, k / m1, c / m1],
                  [0, 0, 0, 1],
                  [k / m2, c / m2, -k / m2, -c / m2]])
    b = np.array([[0.0], [kp / m1], [0.0], [0.0]])
    cm = np.array([[1.0, 0.0, 0.0, 0.0]])
    ad, bd, cd, dd, _ = sps.cont2discrete((a, b, cm, np.zeros((1, 1))), T, method="zoh")
    num, den = sps.ss2tf(ad, bd, cd, dd)
    freqs = np.linspace(0.0, 500.0, 2001)  # 0.25 Hz grid up to Nyquist
    _, g = sps.freqz(num[0], den, worN=freqs, fs=1 / T)
    return num[0], den, freqs, g


def smooth_reference(n, components, ramp=0.5):
    """Sum of sines (amplitude m, frequency Hz, phase rad), faded in and out over `ramp` s (rest to rest)."""
    t = np.arange(n) * T
    s = np.clip(np.minimum(t, t[-1] - t) / ramp, 0, 1)
    window = 0.5 - 0.5 * np.cos(np.pi * s)
    return window * sum(amp * np.sin(2 * np.pi * f * t + ph) for amp, f, ph in components)


# --- contraction mapping ------------------------------------------------------------------------------

@pytest.mark.parametrize("taps", [40, 300])  # lfilter path and FFT path
def test_apply_pt_is_the_adjoint_of_apply_p(taps):
    rng = np.random.default_rng(1)
    n = 500
    h = rng.standard_normal(taps) * np.exp(-np.arange(taps) / 30)
    x, y = rng.standard_normal((n, 3)), rng.standard_normal((n, 3))
    px, pty = apply_p(h, x), apply_pt(h, y)
    lhs, rhs = np.sum(px * y), np.sum(x * pty)
    assert abs(lhs - rhs) <= 1e-10 * max(1.0, abs(lhs))
    big = toeplitz(np.r_[h, np.zeros(n)], n)
    np.testing.assert_allclose(px, big @ x, atol=1e-10)
    np.testing.assert_allclose(pty, big.T @ y, atol=1e-10)


@pytest.mark.parametrize("kind", ["third_order", "random_fir"])
def test_p_norm_is_the_largest_singular_value(kind):
    n = 200
    if kind == "third_order":
        h = impulse_response(*THIRD_ORDER, n)
    else:
        h = np.random.default_rng(2).standard_normal(120)
    sigma = np.linalg.svd(toeplitz(np.r_[h, np.zeros(n)], n), compute_uv=False)[0]
    estimate = p_norm(h, n, iterations=100, seed=3)
    assert abs(estimate - sigma) <= 1e-6 * sigma
    assert p_norm(h, n, seed=3) == estimate  # seeded: the same number every time
    assert gain_bound(estimate) == pytest.approx(2 / sigma**2, rel=1e-6)


def test_contraction_mapping_decays_monotonically_at_the_rate_theory_gives():
    """The plant has one sample of delay, so, as in eq. 23, the lifted system maps u(0..N-1) to
    y(1..N) and h starts at the first Markov parameter g(1) = 0.012 (P non-singular)."""
    n = 200
    h = impulse_response(*THIRD_ORDER, n + 1)[1:]
    big = toeplitz(h, n)
    norm = p_norm(h, n, seed=0)
    phi = 1.0 / norm**2
    iteration = np.eye(n) - phi * big @ big.T
    factor = np.linalg.svd(iteration, compute_uv=False)[0]
    assert factor < 1

    def trial(u):  # the plant itself (its difference equation), not its lifted model
        return sps.lfilter(*THIRD_ORDER, np.vstack([u, np.zeros((1, 1))]), axis=0)[1:]

    y_d = smooth_reference(n, [(0.01, 2.0, 0.0), (0.004, 7.0, 1.0)], ramp=0.05)[:, None]  # y_d(1..N)
    u = np.zeros((n, 1))
    e = e0 = y_d - trial(u)
    norms, expected = [], e0[:, 0].copy()
    for j in range(30):
        norms.append(np.linalg.norm(e))
        np.testing.assert_allclose(e[:, 0], expected, atol=1e-12)  # e_j = (I - Phi P P^T)^j e_0
        assert norms[j] <= factor**j * norms[0] * (1 + 1e-12)
        u = contraction_update(u, e, [h], phi, norms=[norm])
        e = y_d - trial(u)
        expected = iteration @ expected
    assert np.all(np.diff(norms) < 0)
    assert norms[-1] < 0.05 * norms[0]


def test_error_weighting_is_symmetric_positive_definite_with_its_frequency_gain():
    weighting = ErrorWeighting(corner_hz=20.0, high_fraction=0.25, order=2, sample_time=T)
    n = 300
    w = weighting.apply(np.eye(n))  # column i: W e_i (only tests form it)
    np.testing.assert_allclose(w, w.T, atol=1e-12)
    eig = np.linalg.eigvalsh(0.5 * (w + w.T))
    assert eig.min() >= 0.25 - 1e-9 and eig.max() <= 1 + 1e-9
    t = np.arange(6000) * T
    middle = slice(2000, 4000)
    for f in (2.0, 20.0, 80.0):
        x = np.sin(2 * np.pi * f * t + 0.3)
        amp_y, ph_y = sine_fit(weighting.apply(x)[middle], f, t[middle])
        amp_x, ph_x = sine_fit(x[middle], f, t[middle])
        assert amp_y / amp_x == pytest.approx(weighting.gain(np.array([f]))[0], rel=1e-6)
        assert abs(ph_y - ph_x) < 1e-6  # zero phase: H^T undoes the delay of H
    assert weighting.gain(np.array([0.0, 20.0, 450.0])) == pytest.approx([1.0, 0.625, 0.25], abs=1e-6)
    with pytest.raises(PkmUserError, match="high_fraction"):
        ErrorWeighting(20.0, 0.0, 2, T)
    with pytest.raises(PkmUserError, match="cutoff"):
        ErrorWeighting(600.0, 0.5, 2, T)


def test_weighted_contraction_uses_the_weighted_bound_and_decays_in_the_w_norm():
    """L = Phi P^T W: e_{j+1} = (I - Phi P P^T W) e_j, monotonic in ||e||_W = sqrt(e^T W e) for
    Phi < 2 / lambda_max(P^T W P); that bound is above the unweighted 2 / ||P||^2 (W <= I)."""
    n = 200
    h = impulse_response(*THIRD_ORDER, n + 1)[1:]
    big = toeplitz(h, n)
    weighting = ErrorWeighting(corner_hz=15.0, high_fraction=0.2, order=2, sample_time=T)
    w = weighting.apply(np.eye(n))
    weighted_norm = p_norm(h, n, seed=0, weighting=weighting)
    assert weighted_norm**2 == pytest.approx(np.linalg.eigvalsh(big.T @ w @ big).max(), rel=1e-9)
    plain_norm = p_norm(h, n, seed=0)
    assert weighted_norm < plain_norm
    phi = 1.9 / weighted_norm**2
    assert phi > gain_bound(plain_norm)  # beyond the paper's bound, inside the weighted one
    y_d = smooth_reference(n, [(0.01, 2.0, 0.0), (0.004, 31.0, 1.0)], ramp=0.05)[:, None]
    with pytest.raises(PkmUserError, match="2/\\|\\|P\\|\\|"):
        contraction_update(np.zeros((n, 1)), y_d, [h], phi)  # without the weighting: refused
    u, e, expected, norms = np.zeros((n, 1)), y_d, y_d[:, 0].copy(), []
    for _ in range(25):
        norms.append(float(np.sqrt(e[:, 0] @ w @ e[:, 0])))
        np.testing.assert_allclose(e[:, 0], expected, atol=1e-12)
        u = contraction_update(u, e, [h], phi, weighting=weighting)
        e = y_d - apply_p(h, u)
        expected = expected - phi * big @ (big.T @ (w @ expected))
    assert np.all(np.diff(norms) < 0)
    with pytest.raises(PkmUserError, match="2/\\|\\|P\\|\\|"):
        contraction_update(u, e, [h], 2.05 / weighted_norm**2, weighting=weighting)


def test_contraction_gain_beyond_the_bound_is_refused_unless_forced():
    n = 200
    h = impulse_response(*THIRD_ORDER, n)
    norm = p_norm(h, n, seed=0)
    y_d = np.random.default_rng(4).standard_normal((n, 1)) * 1e-3
    u = np.zeros((n, 1))
    with pytest.raises(PkmUserError, match="2/\\|\\|P\\|\\|"):
        contraction_update(u, y_d, [h], 2.05 / norm**2)
    with pytest.raises(PkmUserError):
        contraction_update(u, y_d, [h], -0.1, norms=[norm])
    contraction_update(u, y_d, [h], 1.99 / norm**2)  # inside the bound: accepted (norm computed here)
    e = y_d
    for _ in range(20):
        u = contraction_update(u, e, [h], 2.5 / norm**2, norms=[norm], force=True)
        e = y_d - apply_p(h, u)
    assert np.linalg.norm(e) > 10 * np.linalg.norm(y_d)  # |1 - 2.5| = 1.5 on the top singular direction


def test_contraction_learning_response_is_the_conjugate():
    n = 400
    h = impulse_response(*THIRD_ORDER, n)
    freqs = np.linspace(0, 500, 501)
    _, p = sps.freqz(*THIRD_ORDER, worN=freqs, fs=1 / T)
    phi = 0.7
    conv = coupled_convergence(freqs, p[:, None, None], contraction_learning(freqs, [h], phi, T))
    np.testing.assert_allclose(conv.rho, np.abs(1 - phi * np.abs(p) ** 2), atol=1e-9)


# --- phase lead ---------------------------------------------------------------------------------------

def brute_force_design(freqs, g, gain, leads):
    """The paper's tuning written out point by point: for every lead the frequency where the Nyquist
    plot leaves the circle |z - 1| < 1 (between the last grid point inside and the first outside,
    where |1 - z| - 1 changes sign, interpolated), the lead with the highest one."""
    best = None
    for lead in leads:
        exit_freq = freqs[-1]
        previous = None
        for f, gk in zip(freqs, g):
            distance = abs(1 - gain * cmath.exp(1j * (1 + lead) * 2 * math.pi * f * T) * gk) - 1
            if distance >= 0:
                exit_freq = f if previous is None else previous[0] + (f - previous[0]) * (-previous[1]) / (
                    distance - previous[1])
                break
            previous = (f, distance)
        if best is None or exit_freq > best[1]:
            best = (lead, exit_freq)
    return best


def butterworth_squared(freqs, cutoff, order=10):
    """Gain of the bilinear-transform Butterworth run forward and backward (its magnitude squared):
    |H|^2 = 1 / (1 + (tan(pi f T) / tan(pi f_c T))^(2 n))."""
    with np.errstate(over="ignore"):  # tan -> inf at Nyquist: the gain is 0 there
        return 1.0 / (1.0 + (np.tan(np.pi * freqs * T) / np.tan(np.pi * cutoff * T)) ** (2 * order))


def test_phase_lead_design_matches_brute_force(double_mass):
    _, _, freqs, g = double_mass
    design = phase_lead_design(freqs, g, T)
    assert design.gain == pytest.approx(1 / abs(g[0]))
    lead, w_max = brute_force_design(freqs, g, design.gain, range(31))
    assert design.lead == lead and design.w_max_hz == pytest.approx(w_max, rel=1e-12)
    assert design.lead == 13 and 32.25 < design.w_max_hz <= 32.5  # the figures of this plant (0.25 Hz grid)
    assert design.w_max_hz > 3 * design.w_max_per_lead[0]  # the lead widens the learning band (9.0-9.25 Hz at l = 0)
    assert design.cutoff_hz == pytest.approx(w_max / 2)
    hsq = butterworth_squared(freqs, design.cutoff_hz)
    np.testing.assert_allclose(lowpass_gain_squared(freqs, design.cutoff_hz, sample_time=T), hsq, atol=1e-9)
    values = np.abs(1 - design.gain * np.exp(1j * (1 + lead) * 2 * np.pi * freqs * T) * hsq * g)
    assert design.check == pytest.approx(values[freqs <= design.cutoff_hz].max(), abs=1e-9)
    assert design.check < 1 and design.passes
    np.testing.assert_allclose(design.nyquist,
                               design.gain * np.exp(1j * (1 + lead) * 2 * np.pi * freqs * T) * g)


@pytest.mark.parametrize("form", ["error", "q_filter"])
def test_phase_lead_learning_converges_on_the_double_mass(double_mass, form):
    num, den, freqs, g = double_mass
    design = phase_lead_design(freqs, g, T)
    n = 3000
    y_d = smooth_reference(n, [(0.01, 1.0, 0.3), (0.005, 3.7, 1.0), (0.002, 0.4 * design.cutoff_hz, 2.0)])
    y_d = np.stack([y_d, -0.5 * y_d], axis=1)  # two struts share the design
    u = y_d.copy()
    history = []
    for _ in range(51):
        e = y_d - sps.lfilter(num, den, u, axis=0)
        history.append(e_rms(e))
        u = phase_lead_update(u, e, [design, design], T, form=form)
    assert np.all(history[50] < 0.01 * history[0])


@pytest.mark.parametrize("plant", ["double_mass", "third_order"])
def test_phase_lead_trial_operator_never_grows_an_edge_mode(double_mass, plant):
    """Over a finite trial the error-filter form's map e_j -> e_{j+1} = (I - G L) e_j must not have an
    eigenvalue above 1 (the frequency check does not see the ends of the trial; scipy's default odd
    padding of the zero-phase filter gives 1.0012 on the double mass, and 1.02 on the hexapod: slow
    growth at the start of the trial). The Q-filter form's map of the command must contract."""
    num, den, freqs, g = double_mass
    if plant == "third_order":
        num, den = THIRD_ORDER
        _, g = sps.freqz(num, den, worN=freqs, fs=1 / T)
    design = phase_lead_design(freqs, g, T)
    n = 800
    lifted = toeplitz(impulse_response(num, den, n), n)
    learning = phase_lead_update(np.zeros((n, n)), np.eye(n), design, T, form="error")  # column i: L e_i
    error_map = np.eye(n) - lifted @ learning
    assert np.abs(np.linalg.eigvals(error_map)).max() <= 1 + 1e-6
    command_map = phase_lead_update(np.eye(n), -lifted, design, T, form="q_filter")  # F (I - Phi S G)
    assert np.abs(np.linalg.eigvals(command_map)).max() < 0.96


def test_shift_takes_the_error_ahead_and_zeroes_the_end():
    x = np.arange(10.0)[:, None] * np.array([1.0, 10.0])
    out = shift_ahead(x, [1, 3])
    np.testing.assert_array_equal(out[:, 0], np.r_[np.arange(1.0, 10.0), 0.0])
    np.testing.assert_array_equal(out[:, 1], 10 * np.r_[np.arange(3.0, 10.0), 0.0, 0.0, 0.0])


def test_coupled_check_flags_what_per_channel_checks_pass(double_mass):
    """Two struts, each the double mass, with cross responses 0.5 G: each SISO check passes, the
    eigenvalues of G L are Phi e^{j(1+l)wT} |H|^2 G (1 +- 0.5), and learning diverges."""
    num, den, freqs, g = double_mass
    design = phase_lead_design(freqs, g, T)
    coupling = 0.5
    response = np.zeros((freqs.size, 2, 2), dtype=complex)
    response[:, 0, 0] = response[:, 1, 1] = g
    response[:, 0, 1] = response[:, 1, 0] = coupling * g
    per_channel = [phase_lead_design(freqs, response[:, i, i], T) for i in range(2)]
    assert all(d.passes for d in per_channel)

    learning, q = phase_lead_learning(freqs, per_channel, T)
    decoupled = coupled_convergence(freqs, response * np.eye(2), learning, band_hz=design.cutoff_hz)
    assert decoupled.peak == pytest.approx(design.check)
    coupled = coupled_convergence(freqs, response, learning, q, band_hz=design.cutoff_hz)
    rho, peak, peak_freq = coupled
    assert peak > 1.5 and peak_freq < design.cutoff_hz and not coupled.converges
    modes = 1 + coupling * np.array([[1.0], [-1.0]])  # eigenvalues of [[1, c], [c, 1]]
    expected = np.abs(1 - design.gain * np.exp(1j * design.shift * 2 * np.pi * freqs * T)
                      * lowpass_gain_squared(freqs, design.cutoff_hz, sample_time=T) * g * modes)
    np.testing.assert_allclose(rho, expected.max(axis=0), atol=1e-9)

    n = 3000
    y_d = smooth_reference(n, [(0.01, 1.0, 0.3), (0.005, 3.7, 1.0)])
    y_d = np.stack([y_d, -0.5 * y_d], axis=1)
    u = y_d.copy()
    history = []
    for _ in range(30):
        drive = u + coupling * u[:, ::-1]
        e = y_d - sps.lfilter(num, den, drive, axis=0)
        history.append(e_rms_sum(e))
        u = phase_lead_update(u, e, per_channel, T)
    assert history[-1] > 100 * history[0]


# --- filter and metrics -------------------------------------------------------------------------------

def sine_fit(x, f, t):
    """Amplitude and phase of the sine at f (least squares on sin and cos)."""
    basis = np.stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)], axis=1)
    (s, c), *_ = np.linalg.lstsq(basis, x, rcond=None)
    return math.hypot(s, c), math.atan2(c, s)


def test_zero_phase_lowpass_has_minus_6_db_at_the_cutoff_and_no_delay():
    cutoff = 20.0
    t = np.arange(4000) * T
    middle = slice(1000, 3000)
    for f, gain in [(cutoff, 0.5), (5.0, 1.0)]:
        x = np.sin(2 * np.pi * f * t + 0.4)
        y = zero_phase_lowpass(np.stack([x, 2 * x], axis=1), cutoff, T)
        amp_x, ph_x = sine_fit(x[middle], f, t[middle])
        for col, scale in [(0, 1.0), (1, 2.0)]:
            amp_y, ph_y = sine_fit(y[middle, col], f, t[middle])
            assert amp_y / (scale * amp_x) == pytest.approx(gain, abs=1e-4)
            assert abs(ph_y - ph_x) < 1e-6
    gain_db = 20 * np.log10(lowpass_gain_squared(np.array([cutoff]), cutoff, sample_time=T)[0])
    assert gain_db == pytest.approx(-6.0206, abs=1e-3)
    for bad in (0.0, -1.0, 500.0, 800.0):
        with pytest.raises(PkmUserError, match="cutoff"):
            zero_phase_lowpass(np.zeros(1000), bad, T)


@pytest.mark.parametrize("order", [1, 2, 4, 10])
@pytest.mark.parametrize("cutoff, sample_time", [(20.0, 1e-3), (3.0, 1e-3), (180.0, 1e-3), (700.0, 2e-4)])
def test_lowpass_gain_closed_form_is_the_digital_filters_response(order, cutoff, sample_time):
    """The closed form (bilinear transform, prewarped cutoff) equals the frequency response of the
    second-order sections scipy designs, across the band up to Nyquist and in the stop band."""
    from scipy import signal as sps

    nyquist = 0.5 / sample_time
    freqs = np.r_[0.0, np.geomspace(1e-3, 0.999 * nyquist, 400)]
    _, h = sps.sosfreqz(butterworth_sos(cutoff, sample_time, order), worN=freqs, fs=1.0 / sample_time)
    gain = lowpass_gain_squared(freqs, cutoff, order, sample_time)
    np.testing.assert_allclose(gain, np.abs(h) ** 2, rtol=1e-9, atol=1e-14)
    assert gain[0] == 1.0 and lowpass_gain_squared(np.array([cutoff]), cutoff, order, sample_time)[0] == pytest.approx(0.5)
    assert lowpass_gain_squared(np.array([nyquist, 1.3 * nyquist]), cutoff, order, sample_time).tolist() == [0.0, 0.0]


def test_e_rms_and_noise_floor():
    rng = np.random.default_rng(5)
    t = np.arange(20000) * T
    repeating = 1e-4 * np.sin(2 * np.pi * 1.0 * t)[:, None] * np.ones(6)
    sigma = 1e-5 * np.arange(1, 7)
    e_a = repeating + sigma * rng.standard_normal((t.size, 6))
    e_b = repeating + sigma * rng.standard_normal((t.size, 6))
    np.testing.assert_allclose(e_rms(repeating), 1e-4 / np.sqrt(2), rtol=1e-9)
    assert e_rms_sum(repeating) == pytest.approx(6e-4 / np.sqrt(2), rel=1e-9)
    np.testing.assert_allclose(noise_floor(e_a, e_b), sigma, rtol=0.03)
