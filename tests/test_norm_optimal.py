"""Norm-optimal ILC (pkmctl.control.norm_optimal) against the theory it rests on.

Plants (T = 1 ms): `lowpass_plant`, k channels of first-order low-passes (1 - a) z^-d / (1 - a z^-1),
a in [0.7, 0.95] per entry, diagonal gain 1 and off-diagonal gains up to `coupling` (random signs);
`strongly_coupled`, every off-diagonal entry c (1 - 0.9) z^-1 / (1 - 0.9 z^-1) against diagonal
entries (1 - 0.8) z^-1 / (1 - 0.8 z^-1). The plant is simulated here by direct filtering, and the lifted
matrices are formed only on small trials.
"""
from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
import scipy.signal as sps

from pkmctl.control.frequency import coupled_convergence, fir_response
from pkmctl.control.ilc import apply_p, apply_pt
from pkmctl.control.laws.norm_optimal import norm_optimal_learning, norm_optimal_update
from pkmctl.errors import PkmUserError

T = 1e-3


def first_order(a: float, delay: int, m: int) -> np.ndarray:
    """Impulse response (m,) of (1 - a) z^-delay / (1 - a z^-1)."""
    h = np.zeros(m)
    h[delay:] = sps.lfilter([1 - a], [1, -a], np.r_[1.0, np.zeros(m - delay - 1)])
    return h


def lowpass_plant(k: int, m: int, delay: int = 1, coupling: float = 0.2, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    h = np.zeros((k, k, m))
    for j in range(k):
        for i in range(k):
            gain = 1.0 if i == j else coupling * rng.uniform(-1.0, 1.0)
            h[j, i] = gain * first_order(rng.uniform(0.7, 0.95), delay, m)
    return h


def strongly_coupled(k: int, m: int, c: float) -> np.ndarray:
    h = np.empty((k, k, m))
    for j in range(k):
        for i in range(k):
            h[j, i] = first_order(0.8, 1, m) if i == j else c * first_order(0.9, 1, m)
    return h


def simulate(h: np.ndarray, u: np.ndarray) -> np.ndarray:
    """y = P u (N, k) by causal filtering, independent of the module's FFT operator."""
    y = np.zeros_like(u)
    for j in range(h.shape[0]):
        for i in range(h.shape[1]):
            y[:, j] += sps.lfilter(h[j, i], [1.0], u[:, i])
    return y


def lifted(h: np.ndarray, n: int) -> np.ndarray:
    """The (n k) x (n k) lifted matrix, index t k + channel (time first, as (N, k).ravel())."""
    k, _, m = h.shape
    p = np.zeros((n * k, n * k))
    for t in range(n):
        for s in range(max(0, t - m + 1), t + 1):
            p[t * k:(t + 1) * k, s * k:(s + 1) * k] = h[:, :, t - s]
    return p


def reference(n: int, k: int, seed: int = 0) -> np.ndarray:
    """Smooth rest-to-rest multisines (n, k) m: three sines per channel, faded in and out."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * T
    window = np.sin(np.pi * t / t[-1]) ** 2
    out = np.zeros((n, k))
    for i in range(k):
        for f in rng.uniform(0.5, 25.0, 3):
            out[:, i] += 1e-3 * np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi))
    return window[:, None] * out


def q_norm2(e: np.ndarray, q) -> float:
    return float(np.sum(np.broadcast_to(np.asarray(q, dtype=float), e.shape[1:]) * e**2))


def responses(h: np.ndarray, freqs: np.ndarray) -> np.ndarray:
    k = h.shape[0]
    return np.stack([np.stack([fir_response(h[j, i], freqs, T) for i in range(k)], axis=-1) for j in range(k)],
                    axis=1)


# --- the update against a dense solve -----------------------------------------------------------------

@pytest.mark.parametrize("precondition", [True, False])
@pytest.mark.parametrize("k, m, delay, q, r", [
    (1, 8, 0, 1.0, 0.01),
    (2, 8, 1, [1.0, 3.0], [0.02, 0.005]),
    (2, 60, 2, [2.0, 1.0], 0.01),  # taps longer than the trial
    (6, 12, 1, np.linspace(1.0, 2.0, 6), np.linspace(0.01, 0.03, 6)),
])
def test_update_matches_dense_solve(k, m, delay, q, r, precondition):
    n = 40
    h = lowpass_plant(k, m, delay, coupling=0.4, seed=k)
    rng = np.random.default_rng(7)
    u, e = rng.standard_normal((n, k)), rng.standard_normal((n, k))
    p = lifted(h, n)
    qd = np.diag(np.tile(np.broadcast_to(q, (k,)), n))
    rd = np.diag(np.tile(np.broadcast_to(r, (k,)), n))
    du = np.linalg.solve(p.T @ qd @ p + rd, p.T @ qd @ e.ravel()).reshape(n, k)
    u_next, iterations, residual = norm_optimal_update(u, e, h, q, r, tol=1e-12, precondition=precondition)
    assert residual <= 1e-12 and iterations >= 1
    assert np.abs(u_next - u - du).max() <= 1e-9 * np.abs(du).max()


def test_lifted_error_map_eigenvalues():
    """With P the plant and scalar weights, I - P (P^T Q P + R)^{-1} P^T Q has the eigenvalues
    r / (q sigma^2 + r), sigma the singular values of the lifted P: all in (0, 1) for an invertible P."""
    n, k, q, r = 40, 2, 2.0, 0.05
    h = lowpass_plant(k, 10, delay=0, coupling=0.4, seed=3)
    p = lifted(h, n)
    cols = []
    for col in np.eye(n * k):
        e = col.reshape(n, k)
        du = norm_optimal_update(np.zeros((n, k)), e, h, q, r, tol=1e-13)[0]
        cols.append((e - simulate(h, du)).ravel())
    error_map = np.array(cols).T
    assert np.allclose(error_map, error_map.T, atol=1e-11)  # self-adjoint (Q = q I)
    eig = np.sort(np.linalg.eigvalsh(0.5 * (error_map + error_map.T)))
    sigma = np.linalg.svd(p, compute_uv=False)
    expected = np.sort(r / (q * sigma**2 + r))
    assert np.allclose(eig, expected, rtol=0, atol=1e-10)
    assert 0.0 < eig.min() and eig.max() < 1.0


# --- convergence over trials with P the plant ---------------------------------------------------------

@pytest.mark.parametrize("k", [1, 2, 6])
def test_error_decays_monotonically_to_zero(k):
    """P invertible (no delay): J = ||e_{j+1}||_Q^2 + ||du||_R^2 <= ||e_j||_Q^2 every trial, and e -> 0."""
    n, m = 1000, 100
    h = lowpass_plant(k, m, delay=0, coupling=0.3, seed=10 + k)
    q = np.linspace(1.0, 3.0, k)
    r = 0.05 * np.linspace(1.0, 2.0, k)
    yd = reference(n, k, seed=k)
    u = np.zeros((n, k))
    e = yd.copy()
    first = q_norm2(e, q)
    for _ in range(8):
        u_next, _, _ = norm_optimal_update(u, e, h, q, r)
        e_next = yd - simulate(h, u_next)
        cost = q_norm2(e_next, q) + q_norm2(u_next - u, r)
        assert cost <= q_norm2(e, q) * (1 + 1e-9)
        assert q_norm2(e_next, q) < q_norm2(e, q)
        u, e = u_next, e_next
    assert q_norm2(e, q) < 1e-10 * first


def test_euclidean_norm_decays_with_scalar_weights():
    n, k = 800, 2
    h = lowpass_plant(k, 80, delay=1, coupling=0.3, seed=5)
    yd = reference(n, k, seed=5)
    u, e = np.zeros((n, k)), yd.copy()
    norms = [np.linalg.norm(e)]
    for _ in range(8):
        u = norm_optimal_update(u, e, h, 1.0, 1e-2)[0]
        e = yd - simulate(h, u)
        norms.append(np.linalg.norm(e))
    assert np.all(np.diff(norms) < 0)
    assert norms[-1] < 1e-3 * norms[0]


def test_delay_leaves_only_the_unreachable_part():
    """With d samples of delay on every channel the first d samples of the error are out of P's range:
    they stay as they were; the rest of the error goes to zero."""
    n, k, d = 600, 6, 3
    h = lowpass_plant(k, 60, delay=d, coupling=0.3, seed=6)
    rng = np.random.default_rng(6)
    yd = reference(n, k, seed=6)
    yd[:d] = 1e-3 * rng.standard_normal((d, k))
    u, e = np.zeros((n, k)), yd.copy()
    for _ in range(15):
        u = norm_optimal_update(u, e, h, 1.0, 1e-3)[0]
        e = yd - simulate(h, u)
    assert np.allclose(e[:d], yd[:d], rtol=0, atol=1e-15)
    assert np.abs(e[d:]).max() < 1e-9 * np.abs(yd[d:]).max()


# --- the frequency-domain operator --------------------------------------------------------------------

def test_siso_learning_factor():
    """One channel, P = G: 1 - L G = r / (q |P|^2 + r), real in (0, 1)."""
    h = first_order(0.9, 1, 200)[None, None, :]
    freqs = np.linspace(0.0, 500.0, 1001)
    q, r = 2.0, 0.1
    lm = norm_optimal_learning(freqs, h, q, r, T)
    g = responses(h, freqs)
    factor = 1.0 - (lm @ g)[:, 0, 0]
    expected = r / (q * np.abs(g[:, 0, 0]) ** 2 + r)
    assert np.allclose(factor, expected, rtol=1e-12, atol=1e-14)
    assert np.all((expected > 0) & (expected < 1))
    rho, peak, _ = coupled_convergence(freqs, g, lm)
    assert np.allclose(rho, expected, rtol=1e-12) and peak < 1.0


def test_mimo_learning_factor_eigenvalues():
    """k = 6, P = G, scalar weights: the eigenvalues of I - L G are r / (q sigma_i(f)^2 + r)."""
    h = lowpass_plant(6, 120, delay=1, coupling=0.3, seed=8)
    freqs = np.linspace(0.0, 500.0, 201)
    q, r = 1.5, 0.02
    lm = norm_optimal_learning(freqs, h, q, r, T)
    g = responses(h, freqs)
    eig = np.linalg.eigvals(np.eye(6) - lm @ g)
    assert np.abs(eig.imag).max() < 1e-12
    sigma = np.linalg.svd(g, compute_uv=False)
    assert np.allclose(np.sort(eig.real, axis=1), np.sort(r / (q * sigma**2 + r), axis=1), rtol=1e-10)
    assert coupled_convergence(freqs, g, lm).peak < 1.0


def test_long_trial_attenuation_matches_frequency_factor():
    """On a long trial a slowly windowed sine at f0 is scaled by 1 - L G at f0 in one update."""
    n, f0, q, r = 20000, 30.0, 1.0, 0.1
    h = first_order(0.9, 1, 200)[None, None, :]
    t = np.arange(n) * T
    e0 = (np.sin(np.pi * t / t[-1]) ** 2 * np.sin(2 * np.pi * f0 * t))[:, None]
    du = norm_optimal_update(np.zeros((n, 1)), e0, h, q, r)[0]
    e1 = e0 - simulate(h, du)
    expected = r / (q * abs(fir_response(h[0, 0], [f0], T)[0]) ** 2 + r)
    assert 0.2 < expected < 0.5
    assert np.linalg.norm(e1) / np.linalg.norm(e0) == pytest.approx(expected, rel=1e-3)
    assert np.abs(e1 - expected * e0).max() < 1e-3 * np.abs(e0).max()  # the phase too: no lag


def test_coupled_plant_needs_the_full_model():
    """Strong coupling: a diagonal-only model fails the gate and diverges over trials; the full model
    passes and converges."""
    k, m, n = 6, 100, 1000
    h = strongly_coupled(k, m, 0.3)
    diagonal = h * np.eye(k)[:, :, None]
    freqs = np.linspace(0.0, 500.0, 501)
    g = responses(h, freqs)
    q, r = 1.0, 1e-3
    full_gate = coupled_convergence(freqs, g, norm_optimal_learning(freqs, h, q, r, T))
    diag_gate = coupled_convergence(freqs, g, norm_optimal_learning(freqs, diagonal, q, r, T))
    assert full_gate.peak < 0.5 and diag_gate.peak > 1.2
    yd = reference(n, k, seed=9)
    growth = {}
    for name, model, trials in (("full", h, 6), ("diagonal", diagonal, 15)):  # full: 6 trials reach 1e-13
        u, e = np.zeros((n, k)), yd.copy()
        growth[name] = []
        for _ in range(trials):
            u = norm_optimal_update(u, e, model, q, r)[0]
            e = yd - simulate(h, u)
            growth[name].append(np.linalg.norm(e) / np.linalg.norm(yd))
    assert np.all(np.diff(growth["full"]) < 0) and growth["full"][-1] < 1e-10
    assert np.all(np.diff(growth["diagonal"][-5:]) > 0) and growth["diagonal"][-1] > 10.0


# --- scale, the solver's contract, bad arguments ------------------------------------------------------

def test_long_trial_linear_memory():
    """N = 200 000 samples, k = 6, M = 300 taps: the step solves the normal equations (checked with
    ilc.apply_p/apply_pt, independent of the module's FFT grid), with a peak of traced memory linear
    in N: under 1.5 kB per sample (3e8 bytes; 1.1 kB measured), where the lifted matrix would take
    (N k)^2 8 = 1.2e13 bytes."""
    n, k, m = 200_000, 6, 300
    h = lowpass_plant(k, m, delay=1, coupling=0.3, seed=11)
    rng = np.random.default_rng(11)
    e = np.cumsum(rng.standard_normal((n, k)), axis=0) * 1e-6
    u = np.zeros((n, k))
    q, r = 1.0, 1e-3
    tracemalloc.start()
    try:
        u_next, iterations, residual = norm_optimal_update(u, e, h, q, r)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert residual <= 1e-10 and iterations < 60
    assert peak < 1500 * n

    def p_apply(x, transpose):
        out = np.zeros_like(x)
        for j in range(k):
            for i in range(k):
                if transpose:
                    out[:, i] += apply_pt(h[j, i], x[:, j])
                else:
                    out[:, j] += apply_p(h[j, i], x[:, i])
        return out

    du = u_next - u
    b = p_apply(q * e, True)
    normal = p_apply(q * p_apply(du, False), True) + r * du - b
    assert np.linalg.norm(normal) <= 1e-8 * np.linalg.norm(b)


@pytest.mark.parametrize("r", [1.0, 0.1, 1e-3])
def test_preconditioner_cuts_iterations_same_step(r):
    """A 4 s trial at 1 kHz, k = 6, M = 300: the circulant preconditioner (with R in it: without, the
    count at r = 1 rises to over 200) needs under 25 iterations, fewer than half of plain CG's."""
    n, k = 4000, 6
    h = lowpass_plant(k, 300, delay=1, coupling=0.3, seed=12)
    e = reference(n, k, seed=12)
    u = np.zeros((n, k))
    with_pc = norm_optimal_update(u, e, h, 1.0, r, tol=1e-12, precondition=True)
    without = norm_optimal_update(u, e, h, 1.0, r, tol=1e-12, precondition=False, max_iter=2000)
    assert with_pc[1] < 25 and without[1] > 2 * with_pc[1]
    assert np.abs(with_pc[0] - without[0]).max() <= 1e-8 * np.abs(with_pc[0]).max()


def test_warm_start():
    n, k = 500, 2
    h = lowpass_plant(k, 50, delay=1, coupling=0.3, seed=13)
    e = reference(n, k, seed=13)
    u = np.zeros((n, k))
    u1, it1, _ = norm_optimal_update(u, e, h, 1.0, 1e-2, tol=1e-12)
    u2, it2, res2 = norm_optimal_update(u, e, h, 1.0, 1e-2, tol=1e-12, start=u1 - u)
    assert it1 > 0 and it2 == 0 and res2 <= 1e-12
    guess = np.random.default_rng(13).standard_normal((n, k)) * 1e-3
    u3, it3, _ = norm_optimal_update(u, e, h, 1.0, 1e-2, tol=1e-12, start=guess)
    assert it3 > 0
    assert np.abs(u3 - u1).max() <= 1e-9 * np.abs(u1).max()
    assert np.array_equal(u2, u1)


def test_refuses_a_step_cg_did_not_converge():
    n, k = 500, 2
    h = lowpass_plant(k, 50, delay=1, coupling=0.3, seed=14)
    e = reference(n, k, seed=14)
    with pytest.raises(PkmUserError, match="conjugate gradients reached"):
        norm_optimal_update(np.zeros((n, k)), e, h, 1.0, 1e-4, precondition=False, max_iter=3)


def test_zero_error_keeps_the_command():
    h = lowpass_plant(2, 10, seed=15)
    u = np.random.default_rng(15).standard_normal((50, 2))
    u_next, iterations, residual = norm_optimal_update(u, np.zeros((50, 2)), h, 1.0, 0.1)
    assert np.array_equal(u_next, u) and iterations == 0 and residual == 0.0


H2 = lowpass_plant(2, 10, seed=16)
Z = np.zeros((50, 2))
E = np.ones((50, 2))


@pytest.mark.parametrize("kwargs", [
    dict(q=0.0), dict(q=-1.0), dict(r=0.0), dict(r=-1e-3), dict(q=np.nan), dict(r=np.inf),
    dict(q=[1.0, 0.0]), dict(r=[1.0, 2.0, 3.0]), dict(q=np.ones((2, 2))),
    dict(h=H2[0]), dict(h=np.zeros((2, 3, 10))), dict(h=np.zeros((2, 2, 0))), dict(h=np.full((2, 2, 10), np.nan)),
    dict(u=np.zeros(50)), dict(u=np.zeros((50, 3))), dict(e=np.ones((49, 2))), dict(e=np.full((50, 2), np.nan)),
    dict(u=np.zeros((0, 2)), e=np.zeros((0, 2))),
    dict(start=np.zeros((49, 2))), dict(tol=0.0), dict(tol=1.0), dict(tol=np.nan),
    dict(max_iter=0), dict(max_iter=1.5),
])
def test_update_refuses_bad_arguments(kwargs):
    args = dict(u=Z, e=E, h=H2, q=1.0, r=0.1) | kwargs
    extra = {key: args.pop(key) for key in ("tol", "max_iter", "start") if key in args}
    with pytest.raises(PkmUserError):
        norm_optimal_update(args["u"], args["e"], args["h"], args["q"], args["r"], **extra)


@pytest.mark.parametrize("kwargs", [
    dict(q=0.0), dict(r=-0.1), dict(q=[1.0, 2.0, 3.0]), dict(h=H2[:, :1]), dict(freqs=np.ones((3, 2))),
    dict(freqs=np.array([0.0, np.nan])), dict(sample_time=0.0),
])
def test_learning_refuses_bad_arguments(kwargs):
    args = dict(freqs=np.linspace(0, 500, 11), h=H2, q=1.0, r=0.1, sample_time=T) | kwargs
    with pytest.raises(PkmUserError):
        norm_optimal_learning(args["freqs"], args["h"], args["q"], args["r"], args["sample_time"])
