"""Finite Fourier series (the paper's eq. 10) for excitation trajectories and their identification.

Chosen form. With the trajectory's own time t (s, 0 at the first sample), f = fundamental_hz,
omega = 2 pi f and n harmonics, the pure series of coordinate k is

    p_k(t) = offset_k + sum_{l=1..n} [a_kl sin(l omega t) + b_kl cos(l omega t)]

and the excitation trajectory is the offset plus the windowed periodic deviation

    q_k(t) = offset_k + w(t) d_k(t),     d_k(t) = p_k(t) - offset_k,

with the C2 window w of :func:`fade_window`: 0 during ``rest_before``, a quintic step 0 -> 1 over
``fade_time``, 1 over ``periods`` whole periods (the periodic window of :func:`periodic_window`),
a quintic step 1 -> 0 over ``fade_time``, 0 during ``rest_after``. Derivatives are analytic, by the
product rule: q' = w' d + w d', q'' = w'' d + 2 w' d' + w d''. Because w, w' and w'' vanish at
both ends, the motion starts and ends at rest at ``offset``, and on the periodic window q equals
the pure series p exactly, in the same time t (no phase shift): identification fits
``fourier_basis(t, f, n) @ theta`` to measured poses at those samples.

The paper writes the series with mu, nu as x = x0 + sum (mu_l / (l omega) sin - nu_l / (l omega)
cos); here a_kl = mu_kl / (l omega), b_kl = -nu_kl / (l omega).
"""
from __future__ import annotations

import numpy as np

from pkmctl.trajectory.profiles import quintic_step
from pkmctl.trajectory.spec import FourierSpec

__all__ = [
    "fourier_basis",
    "stack_coefficients",
    "split_coefficients",
    "fourier_series",
    "periodic_window",
    "periodic_mask",
    "fade_window",
    "fourier_duration",
    "fourier_motion",
]


def fourier_basis(
    t: np.ndarray, fundamental_hz: float, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Basis of the series and its first and second time derivatives, each (N, 2n+1).

    Columns: [1, sin(omega t), ..., sin(n omega t), cos(omega t), ..., cos(n omega t)] with
    omega = 2 pi fundamental_hz and t in s; the derivatives are in 1/s and 1/s^2. A coefficient
    matrix theta (2n+1, 6) from :func:`stack_coefficients` gives poses ``basis @ theta``.
    """
    if not fundamental_hz > 0:
        raise ValueError(f"fundamental_hz must be > 0 (got {fundamental_hz})")
    if n < 0 or int(n) != n:
        raise ValueError(f"n must be an integer >= 0 (got {n})")
    n = int(n)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1:
        raise ValueError(f"t must be one-dimensional (got shape {t.shape})")
    w = 2.0 * np.pi * fundamental_hz * np.arange(1, n + 1)  # (n,) rad/s
    phase = t[:, None] * w[None, :]
    sin, cos = np.sin(phase), np.cos(phase)
    ones, zeros = np.ones((t.size, 1)), np.zeros((t.size, 1))
    basis = np.hstack([ones, sin, cos])
    basis_dot = np.hstack([zeros, w * cos, -w * sin])
    basis_ddot = np.hstack([zeros, -(w**2) * sin, -(w**2) * cos])
    return basis, basis_dot, basis_ddot


def stack_coefficients(offset: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """theta (2n+1, 6) = [offset; a^T; b^T] for offset (6,), a (6, n), b (6, n)."""
    offset = np.asarray(offset, dtype=float).reshape(1, -1)
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 2 or a.shape[0] != offset.shape[1]:
        raise ValueError(
            f"need offset (m,), a (m, n), b (m, n); got {offset.shape[1:]}, {a.shape}, {b.shape}"
        )
    return np.vstack([offset, a.T, b.T])


def split_coefficients(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`stack_coefficients`: theta (2n+1, m) -> offset (m,), a (m, n), b (m, n)."""
    theta = np.asarray(theta, dtype=float)
    if theta.ndim != 2 or theta.shape[0] % 2 != 1:
        raise ValueError(f"theta must have shape (2n+1, m) (got {theta.shape})")
    n = (theta.shape[0] - 1) // 2
    return theta[0].copy(), theta[1 : n + 1].T.copy(), theta[n + 1 :].T.copy()


def fourier_series(spec: FourierSpec, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pure (unfaded) series p(t) of ``spec`` and its derivatives, each (N, 6)."""
    basis, basis_dot, basis_ddot = fourier_basis(t, spec.fundamental_hz, spec.n_harmonics)
    theta = stack_coefficients(np.asarray(spec.offset), np.asarray(spec.a), np.asarray(spec.b))
    return basis @ theta, basis_dot @ theta, basis_ddot @ theta


def periodic_window(spec: FourierSpec) -> tuple[float, float]:
    """(t_start, t_end) in s of the ``periods`` whole periods at full amplitude after the fade-in.

    t_start = rest_before + fade_time and t_end = t_start + periods / fundamental_hz; on
    [t_start, t_end] the trajectory equals the pure series. For a fit over whole periods use the
    samples in [t_start, t_end) (see :func:`periodic_mask`).
    """
    start = spec.rest_before + spec.fade_time
    return start, start + spec.periods / spec.fundamental_hz


def periodic_mask(spec: FourierSpec, t: np.ndarray, *, tol: float = 1e-9) -> np.ndarray:
    """Boolean mask of the times ``t`` (s) inside the periodic window, [t_start, t_end)."""
    start, end = periodic_window(spec)
    t = np.asarray(t, dtype=float)
    return (t >= start - tol) & (t < end - tol)


def fourier_duration(spec: FourierSpec) -> float:
    """End time in s of the designed motion, before rounding up to the sample grid."""
    return periodic_window(spec)[1] + spec.fade_time + spec.rest_after


def fade_window(spec: FourierSpec, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """C2 window w(t) in [0, 1] and its derivatives (1/s, 1/s^2), each (N,)."""
    t = np.asarray(t, dtype=float)
    start, end = periodic_window(spec)
    tf = spec.fade_time
    up, up_d, up_dd = quintic_step((t - spec.rest_before) / tf)
    down, down_d, down_dd = quintic_step((t - end) / tf)
    return up - down, (up_d - down_d) / tf, (up_dd - down_dd) / tf**2


def fourier_motion(spec: FourierSpec, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose, pose rate and pose second rate (N, 6) of the faded series at times ``t`` (s).

    q = offset + w d with d the periodic deviation; the rates are the time derivatives of the pose
    coordinates (m/s and Euler-angle rates rad/s; not the angular velocity).
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    p, p_dot, p_ddot = fourier_series(spec, t)
    offset = np.asarray(spec.offset, dtype=float)
    d = p - offset
    w, w_d, w_dd = (x[:, None] for x in fade_window(spec, t))
    pose = offset + w * d
    pose_dot = w_d * d + w * p_dot
    pose_ddot = w_dd * d + 2.0 * w_d * p_dot + w * p_ddot
    return pose, pose_dot, pose_ddot
