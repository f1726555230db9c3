"""Task trajectories (circle, square) and sampling of any :data:`TrajectorySpec`.

:func:`generate` samples a spec at its ``sample_time`` from t = 0 to the end inclusive and returns
a :class:`TrajectorySamples`. Positions and their first and second time derivatives are analytic
(no finite differences). Every trajectory starts and ends at rest: pose_dot = pose_ddot = 0 at the
first and last sample. The end time is rounded up to the sample grid by lengthening the final rest
by less than one sample.

Rates are time derivatives of the pose coordinates (x, y, z, roll, pitch, yaw): m/s, m/s^2 and
Euler-angle rates rad/s, rad/s^2, not the angular velocity of the twist. For the level circle and
square the angles are 0 and the two coincide.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pkmctl.trajectory.fourier import fourier_duration, fourier_motion, periodic_window
from pkmctl.trajectory.profiles import quintic_move, speed_ramp
from pkmctl.trajectory.spec import CircleSpec, FourierSpec, RoadSpec, SineSweepSpec, SquareSpec
from pkmctl.trajectory.vibration import road_series, sine_sweep_motion

__all__ = [
    "TrajectorySamples",
    "generate",
    "evaluate",
    "duration",
    "breakpoints",
    "sample_times",
    "describe",
    "square_corners",
    "learning_circle",
    "learning_square",
    "validation_circle",
]

AnySpec = CircleSpec | SquareSpec | FourierSpec | SineSweepSpec | RoadSpec


@dataclass(frozen=True, eq=False)
class TrajectorySamples:
    """A sampled reference trajectory; the arrays are read-only.

    time (N,) s, from 0 in steps of the sample time; pose (N, 6) m and rad; pose_dot (N, 6) m/s and
    rad/s; pose_ddot (N, 6) m/s^2 and rad/s^2 (time derivatives of the pose coordinates);
    description: a one-line human-readable summary.
    """

    time: np.ndarray
    pose: np.ndarray
    pose_dot: np.ndarray
    pose_ddot: np.ndarray
    description: str

    def __post_init__(self) -> None:
        time = np.array(self.time, dtype=float)
        if time.ndim != 1 or time.size < 2:
            raise ValueError(f"time must have shape (N,) with N >= 2 (got {time.shape})")
        if not np.all(np.diff(time) > 0):
            raise ValueError("time must be strictly increasing")
        for name in ("pose", "pose_dot", "pose_ddot"):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.shape != (time.size, 6):
                raise ValueError(f"{name} must have shape ({time.size}, 6) (got {arr.shape})")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        time.setflags(write=False)
        object.__setattr__(self, "time", time)

    @property
    def n_samples(self) -> int:
        """Number N of samples."""
        return int(self.time.size)

    @property
    def sample_time(self) -> float:
        """Sample time in s (the step between the first two samples)."""
        return float(self.time[1] - self.time[0])

    @property
    def duration(self) -> float:
        """Time of the last sample in s."""
        return float(self.time[-1])


# --------------------------------------------------------------------------------------------
# circle


def _circle_layout(spec: CircleSpec) -> tuple[float, float, float]:
    """(start of ramp-up, start of ramp-down, end of ramp-down) in s."""
    t0 = spec.rest_before
    cruise = spec.laps * 2.0 * math.pi * spec.radius / spec.path_speed
    t2 = t0 + spec.ramp_time + cruise
    return t0, t2, t2 + spec.ramp_time


def _circle_motion(spec: CircleSpec, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # Arc length s(t) = R(t - t0) - R(t - t2), R a speed ramp that continues at full speed: the
    # speed rises over [t0, t0 + Tr], holds, and falls over [t2, t2 + Tr] (as 1 - the rise).
    t0, t2, _ = _circle_layout(spec)
    s1, v1, a1 = speed_ramp(t, t0, spec.ramp_time, spec.path_speed)
    s2, v2, a2 = speed_ramp(t, t2, spec.ramp_time, spec.path_speed)
    s, s_dot, s_ddot = s1 - s2, v1 - v2, a1 - a2
    r = spec.radius
    phi = s / r
    c, sn = np.cos(phi), np.sin(phi)
    n = t.size
    pose = np.zeros((n, 6))
    pose_dot = np.zeros((n, 6))
    pose_ddot = np.zeros((n, 6))
    cx, cy, cz = spec.centre
    pose[:, 0] = cx + r * c
    pose[:, 1] = cy + r * sn
    pose[:, 2] = cz
    pose_dot[:, 0] = -s_dot * sn
    pose_dot[:, 1] = s_dot * c
    centripetal = s_dot**2 / r
    pose_ddot[:, 0] = -s_ddot * sn - centripetal * c
    pose_ddot[:, 1] = s_ddot * c - centripetal * sn
    return pose, pose_dot, pose_ddot


# --------------------------------------------------------------------------------------------
# square


def square_corners(spec: SquareSpec) -> np.ndarray:
    """The four corners (4, 3) in m, in the order visited (counter-clockwise from (-h, -h))."""
    h = 0.5 * spec.side
    offsets = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])
    return np.asarray(spec.centre, dtype=float) + offsets


def _square_edge_starts(spec: SquareSpec) -> np.ndarray:
    n_edges = 4 * spec.laps
    return spec.rest_before + np.arange(n_edges) * (spec.edge_time + spec.dwell_time)


def _square_motion(spec: SquareSpec, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # Superposition of the edge moves: pose = corner_0 + sum_i delta_i s_i(t), each s_i a quintic
    # step of edge i (0 before the edge, 1 after it), so the rest phases need no special case.
    corners = square_corners(spec)
    n = t.size
    pos = np.tile(corners[0], (n, 1))
    vel = np.zeros((n, 3))
    acc = np.zeros((n, 3))
    for i, start in enumerate(_square_edge_starts(spec)):
        delta = corners[(i + 1) % 4] - corners[i % 4]
        s, s_dot, s_ddot = quintic_move(t, float(start), spec.edge_time)
        pos += s[:, None] * delta
        vel += s_dot[:, None] * delta
        acc += s_ddot[:, None] * delta
    zeros = np.zeros((n, 3))
    return np.hstack([pos, zeros]), np.hstack([vel, zeros]), np.hstack([acc, zeros])


# --------------------------------------------------------------------------------------------
# any spec


def duration(spec: AnySpec) -> float:
    """End time in s of the designed trajectory (the last rest included), before grid rounding."""
    if isinstance(spec, CircleSpec):
        return _circle_layout(spec)[2] + spec.rest_after
    if isinstance(spec, SquareSpec):  # the last of 4 laps edges starts after 4 laps - 1 edges and dwells
        return spec.rest_before + (4 * spec.laps - 1) * (spec.edge_time + spec.dwell_time) + spec.edge_time \
            + spec.rest_after
    if isinstance(spec, FourierSpec):
        return fourier_duration(spec)
    if isinstance(spec, SineSweepSpec):
        return spec.rest_before + spec.sweep_time + spec.rest_after
    if isinstance(spec, RoadSpec):
        return spec.rest_before + 2 * spec.fade_time + spec.periods * spec.period_s + spec.rest_after
    raise TypeError(f"not a trajectory spec: {type(spec).__name__}")


def breakpoints(spec: AnySpec) -> np.ndarray:
    """Times in s where the motion changes segment (its third derivative may jump there), sorted."""
    if isinstance(spec, RoadSpec):
        spec = road_series(spec)
    if isinstance(spec, CircleSpec):
        t0, t2, t3 = _circle_layout(spec)
        points = [t0, t0 + spec.ramp_time, t2, t3]
    elif isinstance(spec, SquareSpec):
        starts = _square_edge_starts(spec)
        points = np.concatenate([starts, starts + spec.edge_time]).tolist()
    elif isinstance(spec, FourierSpec):
        start, end = periodic_window(spec)
        points = [spec.rest_before, start, end, end + spec.fade_time]
    elif isinstance(spec, SineSweepSpec):
        t0, t1 = spec.rest_before, spec.rest_before + spec.sweep_time
        points = [t0, t0 + spec.fade_time, t1 - spec.fade_time, t1]
    else:
        raise TypeError(f"not a trajectory spec: {type(spec).__name__}")
    return np.unique(np.asarray(points, dtype=float))


def sample_times(spec: AnySpec) -> np.ndarray:
    """Sample times (N,) in s: k * sample_time from 0 to the first grid point at or after the end."""
    dt = spec.sample_time
    steps = math.ceil(duration(spec) / dt - 1e-9)
    return np.arange(steps + 1, dtype=float) * dt


def evaluate(spec: AnySpec, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose, pose_dot, pose_ddot (N, 6) of ``spec`` at arbitrary times ``t`` (s), analytically.

    Before 0 and after the end the trajectory is at rest at its first / last pose.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1:
        raise ValueError(f"t must be one-dimensional (got shape {t.shape})")
    if isinstance(spec, CircleSpec):
        return _circle_motion(spec, t)
    if isinstance(spec, SquareSpec):
        return _square_motion(spec, t)
    if isinstance(spec, FourierSpec):
        return fourier_motion(spec, t)
    if isinstance(spec, SineSweepSpec):
        return sine_sweep_motion(spec, t)
    if isinstance(spec, RoadSpec):
        return fourier_motion(road_series(spec), t)
    raise TypeError(f"not a trajectory spec: {type(spec).__name__}")


def describe(spec: AnySpec) -> str:
    """One-line summary of a spec (units included)."""
    c = getattr(spec, "centre", None)
    centre = f"({c[0]:g}, {c[1]:g}, {c[2]:g}) m" if c is not None else ""
    if isinstance(spec, CircleSpec):
        return (
            f"circle: radius {spec.radius:g} m about {centre}, path speed {spec.path_speed:g} m/s, "
            f"{spec.laps} lap(s), {spec.ramp_time:g} s speed ramps"
        )
    if isinstance(spec, SquareSpec):
        return (
            f"square: side {spec.side:g} m about {centre}, {spec.edge_time:g} s quintic edges, "
            f"{spec.dwell_time:g} s dwell, {spec.laps} lap(s)"
        )
    if isinstance(spec, FourierSpec):
        return (
            f"fourier: {spec.n_harmonics} harmonic(s) of {spec.fundamental_hz:g} Hz, "
            f"{spec.periods} period(s), {spec.fade_time:g} s fades"
        )
    if isinstance(spec, SineSweepSpec):
        return (f"sine_sweep: {spec.law} {spec.start_hz:g} to {spec.stop_hz:g} Hz over {spec.sweep_time:g} s, "
                f"peak to peak {list(spec.peak_to_peak)} (m, rad), {spec.fade_time:g} s fades")
    if isinstance(spec, RoadSpec):
        return (f"road: {spec.quantity} PSD {list(spec.psd)} x (f / {spec.band_hz[0]:g} Hz)^{spec.slope:g} over "
                f"{spec.band_hz[0]:g} to {spec.band_hz[1]:g} Hz, lines every {1 / spec.period_s:g} Hz, seed {spec.seed}, "
                f"{spec.periods} period(s) of {spec.period_s:g} s, {spec.fade_time:g} s fades")
    raise TypeError(f"not a trajectory spec: {type(spec).__name__}")


def generate(spec: AnySpec) -> TrajectorySamples:
    """Sample ``spec`` at ``sample_time`` from 0 to the end inclusive (see :func:`sample_times`).
    Numbers that overflow (a radius or a duration of 1e-320) give NaN or Inf samples, without a
    warning: `pkmctl.trajectory.motion.check_motion` refuses them, naming the first."""
    time = sample_times(spec)
    with np.errstate(all="ignore"):
        pose, pose_dot, pose_ddot = evaluate(spec, time)
    text = f"{describe(spec)}; {time.size} samples at {spec.sample_time:g} s, {time[-1]:g} s"
    return TrajectorySamples(time, pose, pose_dot, pose_ddot, text)


# --------------------------------------------------------------------------------------------
# default tasks (docs/ilc-studies.md and the paper's validation circle)


def learning_circle(*, sample_time: float = 0.001) -> CircleSpec:
    """Learning task: circle of radius 0.2 m at z = 0.65 m, 0.5 m/s, 2 laps, 0.5 s C2 ramps."""
    return CircleSpec(
        centre=(0.0, 0.0, 0.65),
        radius=0.2,
        path_speed=0.5,
        laps=2,
        ramp_time=0.5,
        sample_time=sample_time,
    )


def learning_square(*, sample_time: float = 0.001) -> SquareSpec:
    """Learning task: square of side 0.28 m at z = 0.65 m, 0.6 s quintic edges, 0.15 s dwell, 1 lap."""
    return SquareSpec(
        centre=(0.0, 0.0, 0.65),
        side=0.28,
        edge_time=0.6,
        dwell_time=0.15,
        laps=1,
        sample_time=sample_time,
    )


def validation_circle(*, sample_time: float = 0.001) -> CircleSpec:
    """The paper's validation circle: diameter 0.3 m at z = 0.65 m, 1 m/s, 1 lap, 0.5 s C2 ramps."""
    return CircleSpec(
        centre=(0.0, 0.0, 0.65),
        radius=0.15,
        path_speed=1.0,
        laps=1,
        ramp_time=0.5,
        sample_time=sample_time,
    )
