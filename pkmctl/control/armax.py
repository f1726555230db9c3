"""ARMAX identification of one strut's closed loop, for contraction-mapping ILC (docs/ilc-studies.md).

Model (q^-1 the backward shift, one sample of the sample time T):

    A(q) y(t) = q^-d B(q) u(t) + C(q) e(t)
    A = 1 + a1 q^-1 + ... + a_na q^-na
    B = b0 + b1 q^-1 + ... + b_(nb-1) q^-(nb-1)
    C = 1 + c1 q^-1 + ... + c_nc q^-nc

u is the strut reference correction (m), y the measured strut length deviation (m), e white noise, d >= 1
the delay in samples. The model has no offset: pass deviations from the operating point (this module
does not remove means).

Estimation (`fit_armax`):

1. Extended least squares (pseudo-linear regression). Rows t = t0 .. N-1 with
   t0 = max(na, d + nb - 1, nc) (or a later `first_sample`, so that several structures can be compared on
   the same samples); the regressor phi(t) = [-y(t-1..t-na), u(t-d..t-d-nb+1), eps(t-1..t-nc)], where
   eps are the posterior residuals y - phi^T theta of the previous iteration (zero before t0; the first
   iteration is the ARX least-squares fit). Iterate until the parameter change is below `tol` relative
   to the parameters (|d theta| <= tol (1 + |theta|)), at most `iterations` times.
2. C made minimum phase: roots of z^nc C(z^-1) outside the unit circle are reflected to 1/conj(r)
   (the same spectrum of the noise), and any root still closer to the circle than 1e-3 is pulled in to
   radius 0.999 so that 1/C stays a stable filter.
3. Gauss-Newton prediction-error refinement (`pem_iterations`, 0 to skip): the prediction errors
   eps = (A y - q^-d B u) / C (zero initial conditions at t0), their gradient psi = phi / C, the step
   the least-squares solution of psi delta = eps, halved until the loss sum(eps^2) decreases (at most
   10 halvings), C kept minimum phase as in 2. Stops when the relative loss decrease is below
   `pem_tol`, or no halving decreases the loss. (ELS alone is biased when C != 1 and converges
   slowly; the prediction-error step gives the asymptotically efficient estimate.)

Reported (`ArmaxModel`), with N_eff = N - t0 rows and p = na + nb + nc parameters (the delay is a
structure choice, not counted):

- `noise_variance` = sum(eps^2) / (N_eff - p);
- `covariance` = noise_variance (psi^T psi)^-1 of theta = [a, b, c] (the asymptotic covariance of the
  prediction-error estimate), `standard_errors` its diagonal's square root;
- `one_step_fit`, `simulation_fit` = 100 (1 - ||y - yhat|| / ||y - mean(y)||) %, over rows t >= t0,
  yhat the one-step prediction y - eps or the free-run simulation B q^-d / A u from rest (e = 0, zero
  initial conditions at sample 0);
- `aic` = N_eff ln(sigma2) + 2 p, `bic` = N_eff ln(sigma2) + p ln(N_eff), sigma2 = sum(eps^2) / N_eff.

Checks: A must be stable (every root of z^na A(z^-1) of modulus < 1), else `PkmUserError`; the
simulation fit must reach `min_simulation_fit` percent, else `PkmUserError`.

Responses: `impulse_response` gives the Markov parameters h(k), k = 0 .. n-1, of B q^-d / A (h(0..d-1) = 0);
`unit_height_impulse_response` divides them by max |h| (so the largest |value| is 1 and the signs are
kept) and returns that factor as well; `frequency_response` evaluates B e^{-j w d T} / A at z = e^{j w T}.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from pkmctl.errors import PkmUserError

CRITERIA = ("aic", "bic")
_MIN_C_ROOT_MARGIN = 1e-3  # roots of C kept at modulus <= 1 - this
_MAX_HALVINGS = 10


@dataclass(frozen=True, eq=False)
class ArmaxModel:
    """An identified ARMAX model; a, b, c are read-only arrays (A's and C's leading 1 not stored)."""

    a: np.ndarray  # (na,) a1 .. a_na
    b: np.ndarray  # (nb,) b0 .. b_(nb-1)
    c: np.ndarray  # (nc,) c1 .. c_nc
    delay: int  # d >= 1 samples
    noise_variance: float  # sum(eps^2) / (N_eff - p)
    one_step_fit: float  # percent
    simulation_fit: float  # percent
    aic: float
    bic: float
    covariance: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # (p, p) of [a, b, c]
    n_samples: int = 0  # N_eff, the rows of the regression

    @property
    def na(self) -> int:
        return len(self.a)

    @property
    def nb(self) -> int:
        return len(self.b)

    @property
    def nc(self) -> int:
        return len(self.c)

    @property
    def orders(self) -> tuple[int, int, int, int]:
        """(na, nb, nc, delay)."""
        return self.na, self.nb, self.nc, self.delay

    @property
    def parameters(self) -> np.ndarray:
        """theta = [a, b, c], the order of `covariance`."""
        return np.concatenate([self.a, self.b, self.c])

    @property
    def standard_errors(self) -> np.ndarray:
        """(p,) square roots of the covariance's diagonal, in the order of `parameters`."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    @property
    def a_polynomial(self) -> np.ndarray:
        """[1, a1, .., a_na]."""
        return np.concatenate([[1.0], self.a])

    @property
    def b_polynomial(self) -> np.ndarray:
        """[0]*d + [b0, .., b_(nb-1)]: the numerator of B q^-d in powers of q^-1."""
        return np.concatenate([np.zeros(self.delay), self.b])

    @property
    def c_polynomial(self) -> np.ndarray:
        """[1, c1, .., c_nc]."""
        return np.concatenate([[1.0], self.c])

    def poles(self) -> np.ndarray:
        """Roots of z^na A(z^-1)."""
        return np.roots(self.a_polynomial) if self.na else np.zeros(0, dtype=complex)

    def is_stable(self) -> bool:
        return bool(np.all(np.abs(self.poles()) < 1.0))

    def gain(self) -> float:
        """Steady-state gain B(1) / A(1)."""
        return float(np.sum(self.b) / np.sum(self.a_polynomial))

    def describe(self) -> str:
        return f"ARMAX(na={self.na}, nb={self.nb}, nc={self.nc}, delay={self.delay})"


def _readonly(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.flags.writeable = False
    return array


def _check_orders(na: int, nb: int, nc: int, delay: int) -> tuple[int, int, int, int]:
    values = []
    for name, value, low in (("na", na, 0), ("nb", nb, 1), ("nc", nc, 0), ("delay", delay, 1)):
        if isinstance(value, bool) or int(value) != value or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
        values.append(int(value))
    return tuple(values)


def _check_data(u, y) -> tuple[np.ndarray, np.ndarray]:
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.ndim != 1 or y.shape != u.shape:
        raise PkmUserError(f"ARMAX identification needs input and output of the same length (N,), "
                           f"got {u.shape} and {y.shape}")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
        raise PkmUserError("ARMAX identification: the input or output has non-finite samples")
    return u, y


def first_row(na: int, nb: int, nc: int, delay: int) -> int:
    """The first row t0 whose regressor needs no sample before 0."""
    return max(na, delay + nb - 1, nc)


def _regressor(y: np.ndarray, u: np.ndarray, eps: np.ndarray | None, na: int, nb: int, nc: int, delay: int,
               t0: int) -> np.ndarray:
    """(N - t0, na + nb + nc): rows phi(t)^T, t = t0 .. N-1; eps full length (zeros before t0) or None
    for zero columns."""
    n = len(y)
    columns = [-y[t0 - k:n - k] for k in range(1, na + 1)]
    columns += [u[t0 - delay - k:n - delay - k] for k in range(nb)]
    if eps is None:
        columns += [np.zeros(n - t0)] * nc
    else:
        columns += [eps[t0 - k:n - k] for k in range(1, nc + 1)]
    return np.column_stack(columns) if columns else np.zeros((n - t0, 0))


def _lstsq(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Least squares by the normal equations with the columns scaled to unit norm, solved through the
    eigen-decomposition of the scaled Gram matrix with eigenvalues below 1e-12 of the largest dropped
    (a minimum-norm solution for the near-singular regressions of over-parametrised structures; zero
    columns get the value 0). For the p <= ~20 columns here this is several times faster than an SVD
    of the N x p matrix, and the squared condition number of a scaled ARMAX regressor costs no
    accuracy that matters."""
    gram = matrix.T @ matrix
    scale = np.sqrt(np.diag(gram))
    used = scale > 0
    solution = np.zeros(matrix.shape[1])
    if not np.any(used):
        return solution
    s = scale[used]
    values, vectors = np.linalg.eigh(gram[np.ix_(used, used)] / np.outer(s, s))
    keep = values > 1e-12 * values[-1]
    rhs_scaled = (matrix[:, used].T @ rhs) / s
    solution[used] = (vectors[:, keep] @ ((vectors[:, keep].T @ rhs_scaled) / values[keep])) / s
    return solution


def minimum_phase(c: np.ndarray) -> np.ndarray:
    """c1 .. c_nc of the minimum-phase C with the same noise spectrum: roots of z^nc C(z^-1) outside the
    unit circle reflected to 1/conj(r); roots within 1e-3 of the circle pulled in to radius 0.999."""
    c = np.asarray(c, dtype=float)
    if len(c) == 0:
        return c
    roots = np.roots(np.concatenate([[1.0], c]))
    moduli = np.abs(roots)
    if np.all(moduli <= 1.0 - _MIN_C_ROOT_MARGIN):
        return c
    outside = moduli > 1.0
    roots[outside] = 1.0 / np.conj(roots[outside])
    moduli = np.abs(roots)
    near = moduli > 1.0 - _MIN_C_ROOT_MARGIN
    roots[near] *= (1.0 - _MIN_C_ROOT_MARGIN) / moduli[near]
    return np.real(np.poly(roots))[1:]


def _prediction_errors(y: np.ndarray, phi_ab: np.ndarray, theta: np.ndarray, na: int, nb: int,
                       t0: int) -> np.ndarray:
    """eps(t), t >= t0, = (A y - q^-d B u)(t) / C, zero initial conditions at t0."""
    from scipy.signal import lfilter
    v = y[t0:] - phi_ab @ theta[:na + nb]
    return lfilter([1.0], np.concatenate([[1.0], theta[na + nb:]]), v)


def _full(values: np.ndarray, t0: int) -> np.ndarray:
    return np.concatenate([np.zeros(t0), values])


def _fit_percent(y: np.ndarray, yhat: np.ndarray) -> float:
    spread = np.linalg.norm(y - np.mean(y))
    if spread == 0.0:
        raise PkmUserError("ARMAX identification: the output is constant, there is nothing to fit")
    return float(100.0 * (1.0 - np.linalg.norm(y - yhat) / spread))


def simulate(model: ArmaxModel, u: np.ndarray, e: np.ndarray | None = None) -> np.ndarray:
    """y of the model driven by u (and the noise e, default none) from rest: A y = q^-d B u + C e."""
    from scipy.signal import lfilter
    u = np.asarray(u, dtype=float)
    y = lfilter(model.b_polynomial, model.a_polynomial, u)
    if e is not None:
        y = y + lfilter(model.c_polynomial, model.a_polynomial, np.asarray(e, dtype=float))
    return y


def _estimate(u, y, na, nb, nc, delay, iterations, pem_iterations, tol, pem_tol, start):
    """ELS then Gauss-Newton PEM; returns (theta, eps, psi, t0)."""
    from scipy.signal import lfilter
    n = len(y)
    t0 = first_row(na, nb, nc, delay) if start is None else int(start)
    if t0 < first_row(na, nb, nc, delay):
        raise ValueError(f"first_sample {t0} is before the first full regressor "
                         f"{first_row(na, nb, nc, delay)}")
    p = na + nb + nc
    if n - t0 <= 2 * p:
        raise PkmUserError(f"ARMAX identification: {n} samples are too few for {p} parameters "
                           f"(first row {t0})")
    rows_y = y[t0:]
    phi = _regressor(y, u, None, na, nb, nc, delay, t0)
    phi_ab = phi[:, :na + nb]

    # 1. Extended least squares on posterior residuals.
    theta = _lstsq(phi, rows_y)
    if nc:
        for _ in range(max(int(iterations), 0)):
            residual = rows_y - phi @ theta
            phi = _regressor(y, u, _full(residual, t0), na, nb, nc, delay, t0)
            new = _lstsq(phi, rows_y)
            change = np.linalg.norm(new - theta)
            theta = new
            if change <= tol * (1.0 + np.linalg.norm(theta)):
                break
        theta[na + nb:] = minimum_phase(theta[na + nb:])

    # 2. Gauss-Newton prediction-error refinement.
    eps = _prediction_errors(y, phi_ab, theta, na, nb, t0)
    loss = float(eps @ eps)
    for _ in range(max(int(pem_iterations), 0) if nc else 0):
        psi = lfilter([1.0], np.concatenate([[1.0], theta[na + nb:]]),
                      _regressor(y, u, _full(eps, t0), na, nb, nc, delay, t0), axis=0)
        step = _lstsq(psi, eps)
        mu, improved = 1.0, False
        for _ in range(_MAX_HALVINGS + 1):
            candidate = theta + mu * step
            candidate[na + nb:] = minimum_phase(candidate[na + nb:])
            eps_new = _prediction_errors(y, phi_ab, candidate, na, nb, t0)
            loss_new = float(eps_new @ eps_new)
            if np.isfinite(loss_new) and loss_new < loss:
                improved = True
                break
            mu *= 0.5
        if not improved:
            break
        decrease = (loss - loss_new) / max(loss, np.finfo(float).tiny)
        theta, eps, loss = candidate, eps_new, loss_new
        if decrease < pem_tol:
            break
    psi = lfilter([1.0], np.concatenate([[1.0], theta[na + nb:]]),
                  _regressor(y, u, _full(eps, t0), na, nb, nc, delay, t0), axis=0)
    return theta, eps, psi, t0


def fit_armax(u, y, na: int, nb: int, nc: int, delay: int, iterations: int = 20, *,
              pem_iterations: int = 20, tol: float = 1e-6, pem_tol: float = 1e-10,
              min_simulation_fit: float = 50.0,
              first_sample: int | None = None) -> ArmaxModel:
    """Identify A y = q^-d B u + C e from input u (N,) and output y (N,) (see the module docstring).

    Raises `PkmUserError` if the data are unusable, the estimated A is unstable, or the free-run
    simulation fit is below `min_simulation_fit` percent (pass -inf to accept any fit).
    """
    na, nb, nc, delay = _check_orders(na, nb, nc, delay)
    u, y = _check_data(u, y)
    theta, eps, psi, t0 = _estimate(u, y, na, nb, nc, delay, iterations, pem_iterations, tol, pem_tol,
                                    first_sample)
    n_eff = len(y) - t0
    p = na + nb + nc
    loss = float(eps @ eps)
    sigma2_ml = loss / n_eff
    noise_variance = loss / (n_eff - p)
    information = psi.T @ psi
    covariance = noise_variance * np.linalg.pinv(information) if p else np.zeros((0, 0))
    log_sigma2 = math.log(sigma2_ml) if sigma2_ml > 0 else -math.inf
    rows_y = y[t0:]
    model = ArmaxModel(
        a=_readonly(theta[:na]), b=_readonly(theta[na:na + nb]), c=_readonly(theta[na + nb:]), delay=delay,
        noise_variance=float(noise_variance), one_step_fit=_fit_percent(rows_y, rows_y - eps),
        simulation_fit=math.nan, aic=n_eff * log_sigma2 + 2 * p, bic=n_eff * log_sigma2 + p * math.log(n_eff),
        covariance=_readonly(covariance), n_samples=n_eff)
    if not model.is_stable():
        radius = float(np.max(np.abs(model.poles())))
        raise PkmUserError(f"{model.describe()}: the estimated A is unstable (largest pole modulus "
                           f"{radius:.4g} >= 1); the closed loop or the excitation data are unsuitable")
    with np.errstate(over="ignore", invalid="ignore"):
        simulated = simulate(model, u)
    simulation_fit = _fit_percent(rows_y, simulated[t0:])
    model = replace(model, simulation_fit=simulation_fit)
    if not simulation_fit >= min_simulation_fit:
        raise PkmUserError(f"{model.describe()}: simulation fit {simulation_fit:.1f} % is below the required "
                           f"{min_simulation_fit:g} %; the output is not explained by the input")
    return model


def select_orders(u, y, na_range, nb_range, nc_range, delay_range, criterion: str = "bic", *,
                  iterations: int = 20, pem_iterations: int = 20, tol: float = 1e-6,
                  pem_tol: float = 1e-10, min_simulation_fit: float = 50.0) -> ArmaxModel:
    """The structure with the lowest information criterion ("aic" or "bic") over the product of the
    ranges (iterables of integers). All candidates are fitted on the same rows (from the largest first
    row of any candidate), so their criteria are comparable. Candidates with an unstable A are skipped.
    Ties (equal criterion) go to fewer parameters, then to the smaller (na, nb, nc, delay). The chosen
    model must reach `min_simulation_fit` percent, else `PkmUserError`.
    """
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
    u, y = _check_data(u, y)
    candidates = sorted(set(itertools.product(*(sorted({int(v) for v in r})
                                                 for r in (na_range, nb_range, nc_range, delay_range)))))
    if not candidates:
        raise ValueError("select_orders needs non-empty order ranges")
    for orders in candidates:
        _check_orders(*orders)
    start = max(first_row(*orders) for orders in candidates)
    best, best_key, rejected = None, None, []
    for na, nb, nc, delay in candidates:
        try:
            model = fit_armax(u, y, na, nb, nc, delay, iterations, pem_iterations=pem_iterations, tol=tol,
                              pem_tol=pem_tol, min_simulation_fit=-math.inf, first_sample=start)
        except PkmUserError as error:
            rejected.append(str(error))
            continue
        key = (getattr(model, criterion), na + nb + nc, (na, nb, nc, delay))
        if best_key is None or key < best_key:
            best, best_key = model, key
    if best is None:
        raise PkmUserError(f"ARMAX order selection: no candidate structure is usable ({rejected[0]})")
    if not best.simulation_fit >= min_simulation_fit:
        raise PkmUserError(f"{best.describe()} (best by {criterion}): simulation fit {best.simulation_fit:.1f} % "
                           f"is below the required {min_simulation_fit:g} %")
    return best


def impulse_response(model: ArmaxModel, n: int) -> np.ndarray:
    """(n,) Markov parameters h(0) .. h(n-1) of B q^-d / A; h(0..d-1) = 0."""
    from scipy.signal import lfilter
    impulse = np.zeros(int(n))
    if n > 0:
        impulse[0] = 1.0
    return lfilter(model.b_polynomial, model.a_polynomial, impulse)


def unit_height_impulse_response(model: ArmaxModel, n: int) -> tuple[np.ndarray, float]:
    """(h / s, s) with s = max |h(k)| over the n Markov parameters: the normalised response has its
    largest absolute value 1 (signs kept), and h = s * normalised. Raises `PkmUserError` if h is zero."""
    h = impulse_response(model, n)
    scale = float(np.max(np.abs(h))) if len(h) else 0.0
    if not scale > 0.0:
        raise PkmUserError(f"{model.describe()}: the impulse response over {n} samples is zero")
    return h / scale, scale


def frequency_response(model: ArmaxModel, freqs_hz, sample_time: float) -> np.ndarray:
    """(F,) complex B(e^{-jwT}) e^{-jwdT} / A(e^{-jwT}) at w = 2 pi f."""
    freqs = np.atleast_1d(np.asarray(freqs_hz, dtype=float))
    z_inv = np.exp(-2j * np.pi * freqs * float(sample_time))
    numerator = np.polyval(model.b_polynomial[::-1], z_inv)
    denominator = np.polyval(model.a_polynomial[::-1], z_inv)
    return numerator / denominator
