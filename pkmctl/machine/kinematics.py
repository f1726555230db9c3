"""Hexapod kinematics, vectorised over samples (numpy).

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

import numpy as np

from pkmctl.errors import PkmUserError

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
    tips, offsets = platform_joints(pose, model.platform_points)
    d = tips - model.base_points[None]
    lengths = np.linalg.norm(d, axis=2)
    units = d / lengths[..., None]
    jacobian = np.concatenate([units, np.cross(offsets, units)], axis=2)
    # u in the home stator frame (x0, y0 = u_home x x0, u_home) is (sin b, -sin a cos b, cos a cos b).
    x0, z0 = model.cardan_axes, model.home_directions
    y0 = np.cross(z0, x0)
    ux = np.einsum("nkj,kj->nk", units, x0)
    uy = np.einsum("nkj,kj->nk", units, y0)
    uz = np.einsum("nkj,kj->nk", units, z0)
    beta = np.arcsin(np.clip(ux, -1.0, 1.0))
    alpha = np.arctan2(-uy, uz)
    normal = rotation_matrix(pose[:, 3:])[:, :, 2]
    ball = np.arccos(np.clip(np.einsum("nkj,nj->nk", units, normal), -1.0, 1.0))
    return StrutKinematics(lengths, units, offsets, jacobian, np.stack([alpha, beta], axis=2), ball)


def strut_accelerations(kin: StrutKinematics, twist: np.ndarray, twist_dot: np.ndarray) -> np.ndarray:
    """Strut accelerations (N, 6) m/s^2: J twist_dot + Jdot twist."""
    return kin.rates(twist_dot) + np.einsum("nij,nj->ni", jacobian_dot(kin, twist), twist)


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
    """One limit violated at one sample and strut (strut numbers 1-6; 0 for the platform)."""

    sample: int
    strut: int
    limit: str
    value: float
    bound: float
    unit: str

    def describe(self, time: np.ndarray | None = None) -> str:
        when = f"sample {self.sample}" + (f" (t = {time[self.sample]:.4f} s)" if time is not None else "")
        where = f"strut {self.strut}" if self.strut else "platform"
        return f"{when}, {where}: {self.limit}: {self.value:.6g} {self.unit} (limit {self.bound:.6g} {self.unit})"


def workspace_violations(kin: StrutKinematics, limits: "Limits", lengths_dot: np.ndarray | None = None,
                         lengths_ddot: np.ndarray | None = None, margin: float = 0.0) -> list[Violation]:
    """Every limit crossed: stroke, cardan hinges, ball joint, Jacobian conditioning, strut speed and
    acceleration. Returns the first crossing per (limit, strut), in sample order.

    `margin` shrinks the stroke by that many metres at both ends.
    """
    lo, hi = limits.stroke[0] + margin, limits.stroke[1] - margin
    checks: list[tuple[str, np.ndarray, float, str, bool]] = [
        ("strut length below stroke minimum", lo - kin.lengths, 0.0, "m", True),
        ("strut length above stroke maximum", kin.lengths - hi, 0.0, "m", True),
        ("cardan angle (first hinge)", np.abs(kin.cardan_angles[..., 0]), np.radians(limits.cardan_max_deg), "rad", False),
        ("cardan angle (second hinge)", np.abs(kin.cardan_angles[..., 1]), np.radians(limits.cardan_max_deg), "rad", False),
        ("ball-joint angle", kin.ball_angles, np.radians(limits.ball_max_deg), "rad", False),
    ]
    if lengths_dot is not None:
        checks.append(("strut speed", np.abs(lengths_dot), limits.velocity_max, "m/s", False))
    if lengths_ddot is not None:
        checks.append(("strut acceleration", np.abs(lengths_ddot), limits.acceleration_max, "m/s^2", False))
    found: list[Violation] = []
    for name, value, bound, unit, is_excess in checks:
        bad = value > bound
        for strut in np.flatnonzero(bad.any(axis=0)):
            n = int(np.argmax(bad[:, strut]))
            shown = kin.lengths[n, strut] if is_excess else value[n, strut]
            limit_value = (lo if "minimum" in name else hi) if is_excess else bound
            found.append(Violation(n, int(strut) + 1, name, float(shown), float(limit_value), unit))
    cond = np.linalg.cond(kin.jacobian)
    bad = ~(cond <= limits.jacobian_condition_max)
    if bad.any():
        n = int(np.argmax(bad))
        found.append(Violation(n, 0, "condition number of the strut Jacobian", float(cond[n]),
                               limits.jacobian_condition_max, "1"))
    return sorted(found, key=lambda v: (v.sample, v.strut))
