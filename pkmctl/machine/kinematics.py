"""Hexapod kinematics, vectorised over samples (numpy; the inverse kinematics, the strut
accelerations and the joint-limit scan compiled per sample with numba).

Pose x = (x, y, z, roll, pitch, yaw) in m and rad, R = Rz(yaw) Ry(pitch) Rx(roll); the platform
origin is the centre of its joint circle. Twist = (v, omega) of the platform origin in the world
frame, m/s and rad/s. Strut i runs from base point a_i to the platform joint p_i = o + r_i, o the
platform origin and r_i = R b_i its offset (`StrutKinematics.offsets`).
The equations: docs/machine-model.md, sections Pose and rotation, Inverse kinematics, Jacobian,
Forward kinematics and Limits.
"""
from __future__ import annotations

from dataclasses import dataclass

from typing import TYPE_CHECKING

import numba as nb
import numpy as np

from pkmctl.errors import PkmUserError
from pkmctl.machine.small_linalg import condition_numbers

_JIT = dict(cache=True, nogil=True, error_model="numpy")

if TYPE_CHECKING:
    from pkmctl.machine.machine import Limits
    from pkmctl.machine.model import MachineModel


def rotation_matrix(rpy: np.ndarray) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) for angles (N, 3) rad -> (N, 3, 3)."""
    cr, cp, cy = np.cos(rpy[:, 0]), np.cos(rpy[:, 1]), np.cos(rpy[:, 2])
    sr, sp, sy = np.sin(rpy[:, 0]), np.sin(rpy[:, 1]), np.sin(rpy[:, 2])
    rot = np.empty(rpy.shape[:1] + (3, 3))
    rot[:, 0, 0] = cy * cp
    rot[:, 0, 1] = cy * sp * sr - sy * cr
    rot[:, 0, 2] = cy * sp * cr + sy * sr
    rot[:, 1, 0] = sy * cp
    rot[:, 1, 1] = sy * sp * sr + cy * cr
    rot[:, 1, 2] = sy * sp * cr - cy * sr
    rot[:, 2, 0] = -sp
    rot[:, 2, 1] = cp * sr
    rot[:, 2, 2] = cp * cr
    return rot


def euler_rate_matrix(rpy: np.ndarray) -> np.ndarray:
    """E (N, 3, 3) with omega = E @ (roll_dot, pitch_dot, yaw_dot), world frame."""
    cp, cy = np.cos(rpy[:, 1]), np.cos(rpy[:, 2])
    sp, sy = np.sin(rpy[:, 1]), np.sin(rpy[:, 2])
    e = np.zeros(rpy.shape[:1] + (3, 3))
    e[:, 0, 0], e[:, 1, 0], e[:, 2, 0] = cy * cp, sy * cp, -sp
    e[:, 0, 1], e[:, 1, 1] = -sy, cy
    e[:, 2, 2] = 1.0
    return e


def euler_rate_matrix_dot(rpy: np.ndarray, rpy_dot: np.ndarray) -> np.ndarray:
    """Time derivative of E (N, 3, 3) along the angle rates (N, 3) rad/s."""
    cp, cy = np.cos(rpy[:, 1]), np.cos(rpy[:, 2])
    sp, sy = np.sin(rpy[:, 1]), np.sin(rpy[:, 2])
    pd, yd = rpy_dot[:, 1], rpy_dot[:, 2]
    e = np.zeros(rpy.shape[:1] + (3, 3))
    e[:, 0, 0] = -sy * yd * cp - cy * sp * pd
    e[:, 1, 0] = cy * yd * cp - sy * sp * pd
    e[:, 2, 0] = -cp * pd
    e[:, 0, 1] = -cy * yd
    e[:, 1, 1] = -sy * yd
    return e


def pose_rates_to_twist(pose: np.ndarray, pose_dot: np.ndarray, pose_ddot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Twist (N, 6) and its time derivative (N, 6) from pose derivatives (N, 6)."""
    e = euler_rate_matrix(pose[:, 3:])
    e_dot = euler_rate_matrix_dot(pose[:, 3:], pose_dot[:, 3:])
    twist = np.concatenate([pose_dot[:, :3], np.einsum("nij,nj->ni", e, pose_dot[:, 3:])], axis=1)
    omega_dot = np.einsum("nij,nj->ni", e, pose_ddot[:, 3:]) + np.einsum("nij,nj->ni", e_dot, pose_dot[:, 3:])
    return twist, np.concatenate([pose_ddot[:, :3], omega_dot], axis=1)


def platform_joints(pose: np.ndarray, platform_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint centres p (N, 6, 3) in the world and their offsets r = R b (N, 6, 3), m."""
    rot = rotation_matrix(pose[:, 3:])
    offsets = np.einsum("nij,kj->nki", rot, platform_points)
    return pose[:, None, :3] + offsets, offsets


def strut_lengths(pose: np.ndarray, base_points: np.ndarray, platform_points: np.ndarray) -> np.ndarray:
    """Strut lengths (N, 6) in m for poses (N, 6)."""
    tips, _ = platform_joints(pose, platform_points)
    return np.linalg.norm(tips - base_points[None], axis=2)


@dataclass(frozen=True)
class StrutKinematics:
    """Inverse kinematics of N poses: everything per strut, world frame, SI units."""

    lengths: np.ndarray  # (N, 6) m
    units: np.ndarray  # (N, 6, 3) strut directions u, from base to platform
    offsets: np.ndarray  # (N, 6, 3) r = R b, m
    jacobian: np.ndarray  # (N, 6, 6): lengths_dot = J @ twist
    cardan_angles: np.ndarray  # (N, 6, 2) rad: first hinge (about x0), second hinge (about stator y)
    ball_angles: np.ndarray  # (N, 6) rad between the strut and the platform normal

    def rates(self, twist: np.ndarray) -> np.ndarray:
        """Strut velocities (N, 6) m/s."""
        return np.einsum("nij,nj->ni", self.jacobian, twist)


def inverse_kinematics(pose: np.ndarray, model: "MachineModel") -> StrutKinematics:
    """Strut lengths, directions, Jacobian, cardan and ball-joint angles for poses (N, 6)."""
    pose = np.ascontiguousarray(pose, dtype=np.float64)
    n = pose.shape[0]
    x0 = np.ascontiguousarray(model.cardan_axes, dtype=np.float64)
    z0 = np.ascontiguousarray(model.home_directions, dtype=np.float64)
    kin = StrutKinematics(lengths=np.empty((n, 6)), units=np.empty((n, 6, 3)), offsets=np.empty((n, 6, 3)),
                          jacobian=np.empty((n, 6, 6)), cardan_angles=np.empty((n, 6, 2)),
                          ball_angles=np.empty((n, 6)))
    _inverse_kinematics_kernel(pose, np.ascontiguousarray(model.base_points, dtype=np.float64),
                               np.ascontiguousarray(model.platform_points, dtype=np.float64), x0, z0,
                               np.ascontiguousarray(np.cross(z0, x0)), kin.lengths, kin.units, kin.offsets,
                               kin.jacobian, kin.cardan_angles, kin.ball_angles)
    return kin


@nb.njit(**_JIT)
def _inverse_kinematics_kernel(pose, base, platform, x0, z0, y0, lengths, units, offsets, jacobian, cardan, ball):
    """Per sample: r = R b, d = o + r - a, l = |d|, u = d / l, J row (u, r x u); u in the home stator
    frame (x0, y0 = u_home x x0, u_home) is (sin b, -sin a cos b, cos a cos b); the ball angle is
    the one between u and the platform normal R e_z."""
    rot = np.empty((3, 3))
    for n in range(pose.shape[0]):
        cr, cp, cy = np.cos(pose[n, 3]), np.cos(pose[n, 4]), np.cos(pose[n, 5])
        sr, sp, sy = np.sin(pose[n, 3]), np.sin(pose[n, 4]), np.sin(pose[n, 5])
        rot[0, 0], rot[0, 1], rot[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
        rot[1, 0], rot[1, 1], rot[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
        rot[2, 0], rot[2, 1], rot[2, 2] = -sp, cp * sr, cp * cr
        for i in range(6):
            b0, b1, b2 = platform[i, 0], platform[i, 1], platform[i, 2]
            r0 = rot[0, 0] * b0 + rot[0, 1] * b1 + rot[0, 2] * b2
            r1 = rot[1, 0] * b0 + rot[1, 1] * b1 + rot[1, 2] * b2
            r2 = rot[2, 0] * b0 + rot[2, 1] * b1 + rot[2, 2] * b2
            offsets[n, i, 0], offsets[n, i, 1], offsets[n, i, 2] = r0, r1, r2
            d0, d1, d2 = pose[n, 0] + r0 - base[i, 0], pose[n, 1] + r1 - base[i, 1], pose[n, 2] + r2 - base[i, 2]
            length = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            lengths[n, i] = length
            u0, u1, u2 = d0 / length, d1 / length, d2 / length
            units[n, i, 0], units[n, i, 1], units[n, i, 2] = u0, u1, u2
            jacobian[n, i, 0], jacobian[n, i, 1], jacobian[n, i, 2] = u0, u1, u2
            jacobian[n, i, 3] = r1 * u2 - r2 * u1
            jacobian[n, i, 4] = r2 * u0 - r0 * u2
            jacobian[n, i, 5] = r0 * u1 - r1 * u0
            ux = u0 * x0[i, 0] + u1 * x0[i, 1] + u2 * x0[i, 2]
            uy = u0 * y0[i, 0] + u1 * y0[i, 1] + u2 * y0[i, 2]
            uz = u0 * z0[i, 0] + u1 * z0[i, 1] + u2 * z0[i, 2]
            cardan[n, i, 0] = np.arctan2(-uy, uz)
            cardan[n, i, 1] = np.arcsin(min(max(ux, -1.0), 1.0))
            un = u0 * rot[0, 2] + u1 * rot[1, 2] + u2 * rot[2, 2]
            ball[n, i] = np.arccos(min(max(un, -1.0), 1.0))


def strut_accelerations(kin: StrutKinematics, twist: np.ndarray, twist_dot: np.ndarray) -> np.ndarray:
    """Strut accelerations (N, 6) m/s^2: l_ddot = u . p_ddot + (|p_dot|^2 - l_dot^2) / l, with the
    joint's velocity p_dot = v + omega x r and acceleration p_ddot = v_dot + alpha x r +
    omega x (omega x r) (the same as J twist_dot + Jdot twist, `jacobian_dot`)."""
    out = np.empty(kin.lengths.shape)
    _strut_acceleration_kernel(kin.lengths, kin.units, kin.offsets, np.ascontiguousarray(twist, dtype=np.float64),
                               np.ascontiguousarray(twist_dot, dtype=np.float64), out)
    return out


@nb.njit(**_JIT)
def _strut_acceleration_kernel(lengths, units, offsets, twist, twist_dot, out):
    for n in range(lengths.shape[0]):
        v0, v1, v2, w0, w1, w2 = twist[n, 0], twist[n, 1], twist[n, 2], twist[n, 3], twist[n, 4], twist[n, 5]
        a0, a1, a2 = twist_dot[n, 0], twist_dot[n, 1], twist_dot[n, 2]
        al0, al1, al2 = twist_dot[n, 3], twist_dot[n, 4], twist_dot[n, 5]
        for i in range(6):
            r0, r1, r2 = offsets[n, i, 0], offsets[n, i, 1], offsets[n, i, 2]
            c0, c1, c2 = w1 * r2 - w2 * r1, w2 * r0 - w0 * r2, w0 * r1 - w1 * r0  # omega x r
            p0, p1, p2 = v0 + c0, v1 + c1, v2 + c2
            q0 = a0 + al1 * r2 - al2 * r1 + w1 * c2 - w2 * c1
            q1 = a1 + al2 * r0 - al0 * r2 + w2 * c0 - w0 * c2
            q2 = a2 + al0 * r1 - al1 * r0 + w0 * c1 - w1 * c0
            u0, u1, u2 = units[n, i, 0], units[n, i, 1], units[n, i, 2]
            ldot = u0 * p0 + u1 * p1 + u2 * p2
            out[n, i] = u0 * q0 + u1 * q1 + u2 * q2 + (p0 * p0 + p1 * p1 + p2 * p2 - ldot * ldot) / lengths[n, i]


def jacobian_dot(kin: StrutKinematics, twist: np.ndarray) -> np.ndarray:
    """Time derivative of the strut Jacobian (N, 6, 6) along the twist (N, 6)."""
    v, omega = twist[:, None, :3], twist[:, None, 3:]
    tip_vel = v + np.cross(omega, kin.offsets)
    l_dot = np.einsum("nkj,nkj->nk", kin.units, tip_vel)
    u_dot = (tip_vel - l_dot[..., None] * kin.units) / kin.lengths[..., None]
    r_dot = np.cross(omega, kin.offsets)
    return np.concatenate([u_dot, np.cross(r_dot, kin.units) + np.cross(kin.offsets, u_dot)], axis=2)


def forward_kinematics(lengths: np.ndarray, model: "MachineModel", guess: np.ndarray,
                       tol: float = 1e-12, max_iter: int = 30) -> np.ndarray:
    """Poses (N, 6) whose strut lengths are `lengths` (N, 6), by Newton from `guess` (N, 6) or (6,).

    Converged when every length residual is below `tol` m. Raises PkmUserError naming the first
    sample that does not converge (singular Jacobian or no convergence in `max_iter` steps).
    """
    pose = np.array(np.broadcast_to(guess, lengths.shape), dtype=float)
    active = np.arange(len(lengths))
    for _ in range(max_iter):
        kin = inverse_kinematics(pose[active], model)
        residual = lengths[active] - kin.lengths
        done = np.abs(residual).max(axis=1) < tol
        active_next = active[~done]
        if active_next.size == 0:
            return pose
        sub = ~done
        # dl/dpose = J diag(I, E)
        jac = kin.jacobian[sub].copy()
        jac[:, :, 3:] = np.einsum("nij,njk->nik", jac[:, :, 3:], euler_rate_matrix(pose[active_next, 3:]))
        try:
            step = np.linalg.solve(jac, residual[sub][..., None])[..., 0]
        except np.linalg.LinAlgError:
            raise PkmUserError(
                f"forward kinematics failed: singular Jacobian near sample {int(active_next[0])}") from None
        pose[active_next] += step
        active = active_next
    raise PkmUserError(
        f"forward kinematics did not converge for {active.size} samples (first: sample {int(active[0])}, "
        f"length residual {np.abs(lengths[active[0]] - inverse_kinematics(pose[active[:1]], model).lengths[0]).max():.3g} m)")


@dataclass(frozen=True)
class Violation:
    """One limit violated at one sample and strut (strut numbers 1-6; 0 for the platform), or
    between two struts (`other`, the second strut's number; 0 for one strut)."""

    sample: int
    strut: int
    limit: str
    value: float
    bound: float
    unit: str
    other: int = 0

    def describe(self, time: np.ndarray | None = None) -> str:
        when = f"sample {self.sample}" + (f" (t = {time[self.sample]:.4f} s)" if time is not None else "")
        where = (f"struts {self.strut} and {self.other}" if self.other else
                 f"strut {self.strut}" if self.strut else "platform")
        return f"{when}, {where}: {self.limit}: {self.value:.6g} {self.unit} (limit {self.bound:.6g} {self.unit})"


CARDAN_FIRST, CARDAN_SECOND, BALL = "cardan angle (first hinge)", "cardan angle (second hinge)", "ball-joint angle"


def _stroke_checks(limits: "Limits", margin: float) -> tuple[list, float, float]:
    lo, hi = limits.stroke[0] + margin, limits.stroke[1] - margin
    return [("strut length below stroke minimum", lambda lengths: lo - lengths, 0.0, "m", True),
            ("strut length above stroke maximum", lambda lengths: lengths - hi, 0.0, "m", True)], lo, hi


def _rate_checks(limits: "Limits", lengths_dot: np.ndarray | None, lengths_ddot: np.ndarray | None) -> list:
    checks = []
    if lengths_dot is not None:
        checks.append(("strut speed", np.abs(lengths_dot), limits.velocity_max, "m/s", False))
    if lengths_ddot is not None:
        checks.append(("strut acceleration", np.abs(lengths_ddot), limits.acceleration_max, "m/s^2", False))
    return checks


def _first_crossings(checks: list, lengths: np.ndarray, lo: float, hi: float) -> list[Violation]:
    """The first crossing per (check, strut) of checks (name, value (N, 6) or a function of the
    lengths, bound, unit, whether the value is an excess of a stroke end)."""
    found: list[Violation] = []
    for name, value, bound, unit, is_excess in checks:
        value = value(lengths) if callable(value) else value
        bad = value > bound
        for strut in np.flatnonzero(bad.any(axis=0)):
            n = int(np.argmax(bad[:, strut]))
            shown = lengths[n, strut] if is_excess else value[n, strut]
            limit_value = (lo if "minimum" in name else hi) if is_excess else bound
            found.append(Violation(n, int(strut) + 1, name, float(shown), float(limit_value), unit))
    return found


def strut_violations(lengths: np.ndarray, limits: "Limits", lengths_dot: np.ndarray | None = None,
                     lengths_ddot: np.ndarray | None = None, margin: float = 0.0) -> list[Violation]:
    """The strut-space part of `workspace_violations`: stroke (shrunk by `margin` m at both ends), strut
    speed and acceleration of lengths (N, 6) m, their rates (N, 6) m/s and accelerations (N, 6) m/s^2;
    the first crossing per (limit, strut), in sample order."""
    stroke, lo, hi = _stroke_checks(limits, margin)
    return sorted(_first_crossings(stroke + _rate_checks(limits, lengths_dot, lengths_ddot), lengths, lo, hi),
                  key=lambda v: (v.sample, v.strut))


def workspace_violations(kin: StrutKinematics, limits: "Limits", lengths_dot: np.ndarray | None = None,
                         lengths_ddot: np.ndarray | None = None, margin: float = 0.0,
                         conditioning: bool = True) -> list[Violation]:
    """Every limit crossed: stroke, cardan hinges, ball joint, Jacobian conditioning (unless
    `conditioning` is False), strut speed and acceleration. Returns the first crossing per (limit,
    strut), in sample order.

    `margin` shrinks the stroke by that many metres at both ends.
    """
    stroke, lo, hi = _stroke_checks(limits, margin)
    joints = [
        (CARDAN_FIRST, np.abs(kin.cardan_angles[..., 0]), np.radians(limits.cardan_max_deg), "rad", False),
        (CARDAN_SECOND, np.abs(kin.cardan_angles[..., 1]), np.radians(limits.cardan_max_deg), "rad", False),
        (BALL, kin.ball_angles, np.radians(limits.ball_max_deg), "rad", False),
    ]
    found = _first_crossings(stroke + joints + _rate_checks(limits, lengths_dot, lengths_ddot), kin.lengths, lo, hi)
    cond = condition_numbers(kin.jacobian) if conditioning else np.ones(len(kin.lengths))
    bad = ~(cond <= limits.jacobian_condition_max)
    if bad.any():
        n = int(np.argmax(bad))
        found.append(Violation(n, 0, "condition number of the strut Jacobian", float(cond[n]),
                               limits.jacobian_condition_max, "1"))
    return sorted(found, key=lambda v: (v.sample, v.strut))


def joint_limit_violations(pose: np.ndarray, model: "MachineModel", limits: "Limits") -> list[Violation]:
    """The first crossing per strut of the cardan and ball-joint limits along poses (N, 6), as
    `workspace_violations` finds them, without every angle: a compiled scan compares the strut
    directions with the limits' sines and cosines; the angles are computed at the crossings only."""
    pose = np.require(pose, np.float64, ["C", "W"])  # writeable: one compiled version for every caller
    x0 = np.ascontiguousarray(model.cardan_axes, dtype=np.float64)
    z0 = np.ascontiguousarray(model.home_directions, dtype=np.float64)
    cardan, ball = np.radians(limits.cardan_max_deg), np.radians(limits.ball_max_deg)
    first = np.full((6, 3), -1, dtype=np.int64)
    _joint_limit_scan(pose, np.ascontiguousarray(model.base_points, dtype=np.float64),
                      np.ascontiguousarray(model.platform_points, dtype=np.float64), x0, z0,
                      np.ascontiguousarray(np.cross(z0, x0)), np.cos(cardan), np.sin(cardan), np.cos(ball), first)
    found = []
    for strut, which in zip(*np.nonzero(first >= 0)):
        n = int(first[strut, which])
        kin = inverse_kinematics(pose[n:n + 1], model)
        name, value, bound = ((CARDAN_FIRST, abs(kin.cardan_angles[0, strut, 0]), cardan),
                              (CARDAN_SECOND, abs(kin.cardan_angles[0, strut, 1]), cardan),
                              (BALL, kin.ball_angles[0, strut], ball))[which]
        found.append(Violation(n, int(strut) + 1, name, float(value), float(bound), "rad"))
    return sorted(found, key=lambda v: (v.sample, v.strut))


@nb.njit(**dict(_JIT, inline="always"))
def _rotation_rows(pose, n):
    """The rotation matrix of pose n's roll, pitch and yaw (pose (N, 6): x, y, z m, then rad), as
    three rows of tuples, for the compiled per-sample scans."""
    cr, cp, cy = np.cos(pose[n, 3]), np.cos(pose[n, 4]), np.cos(pose[n, 5])
    sr, sp, sy = np.sin(pose[n, 3]), np.sin(pose[n, 4]), np.sin(pose[n, 5])
    return ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
            (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
            (-sp, cp * sr, cp * cr))


@nb.njit(**_JIT)
def _joint_limit_scan(pose, base, platform, x0, z0, y0, cos_cardan, sin_cardan, cos_ball, first):
    """first (6, 3): the first sample where strut i crosses its first hinge's, second hinge's or
    ball joint's limit (-1: never). |arctan2(-u_y, u_z)| > a  <=>  u_z < cos a |(u_y, u_z)|;
    |arcsin u_x| > a  <=>  |u_x| > sin a;  arccos(u . n) > b  <=>  u . n < cos b; each side times
    the strut length l > 0, so that d = l u is compared and never divided."""
    for n in range(pose.shape[0]):
        rot = _rotation_rows(pose, n)
        for i in range(6):
            b0, b1, b2 = platform[i, 0], platform[i, 1], platform[i, 2]
            d0 = pose[n, 0] + rot[0][0] * b0 + rot[0][1] * b1 + rot[0][2] * b2 - base[i, 0]
            d1 = pose[n, 1] + rot[1][0] * b0 + rot[1][1] * b1 + rot[1][2] * b2 - base[i, 1]
            d2 = pose[n, 2] + rot[2][0] * b0 + rot[2][1] * b1 + rot[2][2] * b2 - base[i, 2]
            length = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            dx = d0 * x0[i, 0] + d1 * x0[i, 1] + d2 * x0[i, 2]
            dy = d0 * y0[i, 0] + d1 * y0[i, 1] + d2 * y0[i, 2]
            dz = d0 * z0[i, 0] + d1 * z0[i, 1] + d2 * z0[i, 2]
            dn = d0 * rot[0][2] + d1 * rot[1][2] + d2 * rot[2][2]
            crossed = (dz < cos_cardan * np.sqrt(dy * dy + dz * dz), abs(dx) > sin_cardan * length,
                       dn < cos_ball * length)
            for k in range(3):
                if crossed[k] and first[i, k] < 0:
                    first[i, k] = n


LEG_PAIRS = tuple((i, j) for i in range(6) for j in range(i + 1, 6))  # the 15 pairs of legs, 0-based
BOX_AXES = ("x", "y", "z")


def leg_clearances(pose: np.ndarray, model: "MachineModel") -> np.ndarray:
    """(N, 15) m: the distance between the axes of every pair of legs (`LEG_PAIRS`), each the
    segment from its cardan centre a_i to its ball joint p_i, along poses (N, 6)."""
    pose = np.require(pose, np.float64, ["C", "W"])  # writeable: one compiled version for every caller
    out = np.empty((pose.shape[0], len(LEG_PAIRS)))
    _leg_clearance_scan(pose, np.ascontiguousarray(model.base_points, dtype=np.float64),
                        np.ascontiguousarray(model.platform_points, dtype=np.float64),
                        np.array(LEG_PAIRS, dtype=np.int64), out)
    return out


def clearance_violations(pose: np.ndarray, model: "MachineModel", limits: "Limits") -> list[Violation]:
    """The first crossing along poses (N, 6) of the clearance between legs (`limits.leg_clearance`,
    per pair) and of the platform origin's box (`limits.platform_box`, per coordinate and side),
    where the machine states them."""
    found = []
    if limits.leg_clearance is not None:
        clear = leg_clearances(pose, model)
        bad = clear < limits.leg_clearance
        for k in np.flatnonzero(bad.any(axis=0)):
            n = int(np.argmax(bad[:, k]))
            i, j = LEG_PAIRS[k]
            found.append(Violation(n, i + 1, "clearance between legs", float(clear[n, k]), limits.leg_clearance,
                                   "m", other=j + 1))
    if limits.platform_box is not None:
        for axis, (lo, hi) in enumerate(limits.platform_box):
            for side, bad, bound in (("minimum", pose[:, axis] < lo, lo), ("maximum", pose[:, axis] > hi, hi)):
                if bad.any():
                    n = int(np.argmax(bad))
                    found.append(Violation(n, 0, f"platform {BOX_AXES[axis]} beyond the box {side}",
                                           float(pose[n, axis]), float(bound), "m"))
    return sorted(found, key=lambda v: (v.sample, v.strut, v.other))


def pose_violations(pose: np.ndarray, model: "MachineModel", limits: "Limits") -> list[Violation]:
    """Every limit a pose alone decides beyond the stroke, first crossing each along poses (N, 6):
    the joint cones (`joint_limit_violations`) and `clearance_violations`."""
    found = joint_limit_violations(pose, model, limits) + clearance_violations(pose, model, limits)
    return sorted(found, key=lambda v: (v.sample, v.strut, v.other))


@nb.njit(**_JIT)
def _leg_clearance_scan(pose, base, platform, pairs, out):
    """out[n, k]: the distance between the segments a_i p_i and a_j p_j of pair k (closest points
    of two segments, clamped to both: Ericson, Real-Time Collision Detection, 5.1.9)."""
    tips = np.empty((6, 3))
    for n in range(pose.shape[0]):
        rot = _rotation_rows(pose, n)
        for i in range(6):
            for r in range(3):
                tips[i, r] = pose[n, r] + rot[r][0] * platform[i, 0] + rot[r][1] * platform[i, 1] \
                    + rot[r][2] * platform[i, 2]
        for k in range(pairs.shape[0]):
            i, j = pairs[k, 0], pairs[k, 1]
            d1 = (tips[i, 0] - base[i, 0], tips[i, 1] - base[i, 1], tips[i, 2] - base[i, 2])
            d2 = (tips[j, 0] - base[j, 0], tips[j, 1] - base[j, 1], tips[j, 2] - base[j, 2])
            r0 = (base[i, 0] - base[j, 0], base[i, 1] - base[j, 1], base[i, 2] - base[j, 2])
            a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
            e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]
            f = d2[0] * r0[0] + d2[1] * r0[1] + d2[2] * r0[2]
            c = d1[0] * r0[0] + d1[1] * r0[1] + d1[2] * r0[2]
            b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2]
            denom = a * e - b * b
            s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-300 else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t, s = 0.0, min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t, s = 1.0, min(max((b - c) / a, 0.0), 1.0)
            dist2 = 0.0
            for r in range(3):
                g = r0[r] + s * d1[r] - t * d2[r]
                dist2 += g * g
            out[n, k] = np.sqrt(dist2)
