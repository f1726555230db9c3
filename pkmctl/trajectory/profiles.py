"""Smooth rest-to-rest scalar profiles with analytic first and second derivatives (vectorised).

Every function takes an array (or scalar) of times or normalised times and returns a triple
``(value, first_derivative, second_derivative)`` of float arrays with the same shape.

- :func:`quintic_step` is the minimum-jerk polynomial s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 on
  [0, 1], held at 0 before and at 1 after: s, s' and s'' are continuous (C2), s'(0) = s'(1) =
  s''(0) = s''(1) = 0. Its third derivative jumps at tau = 0 and tau = 1 (60 and 60).
- :func:`quintic_move` is the same in time: a move from 0 to 1 that starts at ``start`` s and lasts
  ``duration`` s.
- :func:`speed_ramp` is the C2 speed ramp of the circle: the speed rises from 0 to ``speed`` as the
  quintic step over ``duration`` s and then stays there, so the distance is C3 and the
  acceleration starts and ends at zero. The distance covered by the ramp itself is
  ``speed * duration / 2``.
"""
from __future__ import annotations

import numpy as np

__all__ = ["quintic_step", "quintic_move", "ramp_distance", "speed_ramp", "RAMP_DISTANCE_FRACTION"]

#: Distance covered during a full :func:`speed_ramp`, as a fraction of ``speed * duration``.
RAMP_DISTANCE_FRACTION = 0.5


def quintic_step(tau: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 on [0, 1], 0 before, 1 after; returns (s, s', s'').

    Derivatives are with respect to tau (dimensionless).
    """
    tau = np.asarray(tau, dtype=float)
    u = np.clip(tau, 0.0, 1.0)
    inside = (tau > 0.0) & (tau < 1.0)
    u2 = u * u
    s = u2 * u * (10.0 + u * (-15.0 + 6.0 * u))
    ds = np.where(inside, 30.0 * u2 * (1.0 - u) ** 2, 0.0)
    dds = np.where(inside, 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u), 0.0)
    return s, ds, dds


def quintic_move(
    t: np.ndarray | float, start: float, duration: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest-to-rest move from 0 to 1 over [start, start + duration] (s); returns (s, s_dot, s_ddot).

    ``s_dot`` is in 1/s and ``s_ddot`` in 1/s^2; before ``start`` the value is 0, after the end 1.
    """
    if not duration > 0:
        raise ValueError(f"duration must be > 0 (got {duration})")
    s, ds, dds = quintic_step((np.asarray(t, dtype=float) - start) / duration)
    return s, ds / duration, dds / duration**2


def ramp_distance(tau: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalised speed ramp: returns (D, g, g') with g = :func:`quintic_step` the speed fraction.

    D(tau) = integral_0^tau g = 2.5 tau^4 - 3 tau^5 + tau^6 on [0, 1] (D(1) = 1/2), 0 before and
    tau - 1/2 after (the ramp continues at full speed). Derivatives are with respect to tau.
    """
    tau = np.asarray(tau, dtype=float)
    u = np.clip(tau, 0.0, 1.0)
    u4 = u**4
    dist = u4 * (2.5 + u * (-3.0 + u)) + np.maximum(tau - 1.0, 0.0)
    g, dg, _ = quintic_step(tau)
    return dist, g, dg


def speed_ramp(
    t: np.ndarray | float, start: float, duration: float, speed: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance (m), speed (m/s) and acceleration (m/s^2) of a C2 ramp from rest to ``speed``.

    The speed is ``speed * quintic_step((t - start) / duration)``: zero before ``start``, ``speed``
    from ``start + duration`` on, where the distance grows linearly. Units follow ``speed``.
    """
    if not duration > 0:
        raise ValueError(f"duration must be > 0 (got {duration})")
    dist, g, dg = ramp_distance((np.asarray(t, dtype=float) - start) / duration)
    return speed * duration * dist, speed * g, speed * dg / duration
