"""The identification model in parameter-linear form, Q_a = A(x, theta_dot, theta_ddot) p
(docs/machine-model.md, Standard parameters).

Standard parameters of a rigid body (about a body-fixed origin O, in the body frame):
    m, m c_x, m c_y, m c_z, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz        (kg, kg m, kg m^2)
with the Newton-Euler wrench in the body frame, linear in them:
    f = m a + alpha x mc + omega x (omega x mc),   n_O = I_O alpha + omega x (I_O omega) + mc x a,
a = R^T (a_O - g). Bodies and origins: the platform about its joint-circle centre (platform frame);
each stator about its cardan centre and each slider about its ball-joint centre, both in the leg
frame [x1 y1 u] of `pkmctl.machine.dynamics`. A leg body's wrench reaches the platform joint as the
force q = K^T f + W^T n (K = 0 for the stator, whose origin is fixed; K = I for the slider), and the
twist coordinates as (q, r x q); the strut forces follow from J^T F = Q.

Columns, in this order: platform (10); legs as one symmetric group, stator (10) then slider (10),
or per leg (stator_i, slider_i for i = 1..6); viscous friction per strut (6, N s/m) and Coulomb
friction per strut (6, N) (docs/machine-model.md, Drive and friction); optionally viscous cardan
friction shared by all hinges (1, N m s/rad; docs/machine-model.md, Cardan friction) and, with
`strut_stiffness`, a stiffness per strut about its length in the home pose (6, N/m): the force
k_i (l_i - l_home,i) of cables, hoses or springs. The truth plant's cable
drag is such a force; left out of the model it biases the gravity parameters (docs/feedforward.md).
A constant offset per strut as well is not identifiable enough from the campaign's excitation.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from pkmctl.machine.small_linalg import lu_factor, lu_solve_columns
from pkmctl.machine.dynamics import _axpy, _cross, _dot, _matvec, _row, _scale, _vec, leg_kinematics, pack, rotation
from pkmctl.machine.kinematics import inverse_kinematics
from pkmctl.machine.model import MachineModel

_JIT = dict(cache=True, nogil=True, error_model="numpy")

BODY_PARAMETERS = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")
BODY_UNITS = ("kg", "kg m", "kg m", "kg m") + ("kg m^2",) * 6


@dataclass(frozen=True)
class ModelStructure:
    """Which columns the identification model has."""

    per_leg: bool = False
    cardan_friction: bool = False
    strut_stiffness: bool = False

    @property
    def n_rigid(self) -> int:
        return 10 + (120 if self.per_leg else 20)

    def names(self) -> list[str]:
        """Names of the standard parameters, in column order."""
        body = lambda suffix: [f"{p}_{suffix}" for p in BODY_PARAMETERS]  # noqa: E731
        legs = (sum((body(f"stat{i}") + body(f"slid{i}") for i in range(1, 7)), [])
                if self.per_leg else body("stat") + body("slid"))
        names = body("plat") + legs + [f"fv_{i}" for i in range(1, 7)] + [f"fc_{i}" for i in range(1, 7)]
        if self.cardan_friction:
            names.append("fv_cardan")
        if self.strut_stiffness:
            names += [f"k_{i}" for i in range(1, 7)]
        return names

    def units(self) -> list[str]:
        rigid = list(BODY_UNITS) * (self.n_rigid // 10)
        return (rigid + ["N s/m"] * 6 + ["N"] * 6 + (["N m s/rad"] if self.cardan_friction else [])
                + (["N/m"] * 6 if self.strut_stiffness else []))

    def describe(self) -> str:
        return (("per-leg" if self.per_leg else "symmetric legs") + ", viscous + Coulomb per strut"
                + (", cardan viscous" if self.cardan_friction else "") + (", strut stiffness" if self.strut_stiffness else ""))


def _body_inertia_about(inertia_com: np.ndarray, mass: float, com: np.ndarray) -> np.ndarray:
    """Inertia (3, 3) about a point at -com from the COM (parallel-axis theorem)."""
    return inertia_com + mass * (np.dot(com, com) * np.eye(3) - np.outer(com, com))


def _body_vector(mass: float, com: np.ndarray, inertia_o: np.ndarray) -> list[float]:
    mc = mass * com
    return [mass, *mc, inertia_o[0, 0], inertia_o[0, 1], inertia_o[0, 2], inertia_o[1, 1], inertia_o[1, 2],
            inertia_o[2, 2]]


def standard_parameters(model: MachineModel, structure: ModelStructure, cardan_viscous: float = 0.0) -> np.ndarray:
    """The standard parameter vector of `model`. With symmetric legs the legs of `model` must be
    identical (take the nominal model, or the mean leg)."""
    plat = _body_vector(model.platform_mass, model.platform_com,
                        _body_inertia_about(model.platform_inertia, model.platform_mass, model.platform_com))

    def leg(i: int) -> list[float]:
        stat_com = np.array([0.0, 0.0, model.stator_com[i]])
        slid_com = np.array([0.0, 0.0, -model.slider_com[i]])
        return (_body_vector(model.stator_mass[i], stat_com,
                             _body_inertia_about(model.stator_inertia[i], model.stator_mass[i], stat_com))
                + _body_vector(model.slider_mass[i], slid_com,
                               _body_inertia_about(model.slider_inertia[i], model.slider_mass[i], slid_com)))

    if structure.per_leg:
        legs = sum((leg(i) for i in range(6)), [])
    else:
        legs = leg(0)
        spread = max(abs(np.array(leg(i)) - np.array(legs)).max() for i in range(6))
        if spread > 1e-12 * max(1.0, np.abs(legs).max()):
            raise ValueError("symmetric-leg parameters need identical legs")
    values = plat + legs + list(model.viscous) + list(model.coulomb)
    if structure.cardan_friction:
        values.append(cardan_viscous)
    if structure.strut_stiffness:
        values += [0.0] * 6
    return np.array(values)


@nb.njit(inline="always")
def _unit_symmetric(a, b, v):
    """E v for the unit symmetric matrix E with E_ab = E_ba = 1."""
    out0 = (v[b] if a == 0 else 0.0) + (v[a] if b == 0 and a != b else 0.0)
    out1 = (v[b] if a == 1 else 0.0) + (v[a] if b == 1 and a != b else 0.0)
    out2 = (v[b] if a == 2 else 0.0) + (v[a] if b == 2 and a != b else 0.0)
    return (out0, out1, out2)


@nb.njit(**_JIT)
def _body_columns(acc, omega, alpha, out_f, out_n):
    """Body-frame wrench (f, n) per unit standard parameter: out_f, out_n (10, 3)."""
    for k in range(10):
        for j in range(3):
            out_f[k, j] = 0.0
            out_n[k, j] = 0.0
    for j in range(3):
        out_f[0, j] = acc[j]
    for k in range(3):
        e = (1.0 if k == 0 else 0.0, 1.0 if k == 1 else 0.0, 1.0 if k == 2 else 0.0)
        f = _axpy(_cross(alpha, e), 1.0, _cross(omega, _cross(omega, e)))
        n = _cross(e, acc)
        for j in range(3):
            out_f[1 + k, j] = f[j]
            out_n[1 + k, j] = n[j]
    # I_ab columns: n = E alpha + omega x (E omega), E the unit symmetric matrix of (a, b).
    pairs = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
    for c in range(6):
        a, b = pairs[c]
        n = _axpy(_unit_symmetric(a, b, alpha), 1.0, _cross(omega, _unit_symmetric(a, b, omega)))
        for j in range(3):
            out_n[4 + c, j] = n[j]


@nb.njit(inline="always")
def _to_body(frame, v):
    return (frame[0, 0] * v[0] + frame[1, 0] * v[1] + frame[2, 0] * v[2],
            frame[0, 1] * v[0] + frame[1, 1] * v[1] + frame[2, 1] * v[2],
            frame[0, 2] * v[0] + frame[1, 2] * v[1] + frame[2, 2] * v[2])


@nb.njit(**_JIT)
def _regressor_kernel(params, pose, twist, twist_dot, per_leg, cardan, out):
    """out (N, 6, P): strut forces per unit standard parameter (see the module docstring)."""
    base, plat_pts, x0s, grav = params.base_points, params.platform_points, params.cardan_axes, _vec(params.gravity)
    n_rigid = 130 if per_leg else 30
    n_q = n_rigid + (1 if cardan else 0)
    q_cols = np.zeros((6, n_q))
    rot = np.empty((3, 3))
    frame = np.empty((3, 3))
    jac_t = np.empty((6, 6))
    piv = np.empty(6, dtype=np.int64)
    ldots = np.empty(6)
    bf = np.empty((10, 3))
    bn = np.empty((10, 3))
    for s in range(pose.shape[0]):
        for r in range(6):
            for c in range(n_q):
                q_cols[r, c] = 0.0
        rotation(pose[s, 3], pose[s, 4], pose[s, 5], rot)
        pos = (pose[s, 0], pose[s, 1], pose[s, 2])
        v = (twist[s, 0], twist[s, 1], twist[s, 2])
        omega = (twist[s, 3], twist[s, 4], twist[s, 5])
        vdot = (twist_dot[s, 0], twist_dot[s, 1], twist_dot[s, 2])
        alpha = (twist_dot[s, 3], twist_dot[s, 4], twist_dot[s, 5])
        # Platform, about its origin.
        _body_columns(_to_body(rot, _axpy(vdot, -1.0, grav)), _to_body(rot, omega), _to_body(rot, alpha), bf, bn)
        for k in range(10):
            f = _matvec(rot, (bf[k, 0], bf[k, 1], bf[k, 2]))
            n = _matvec(rot, (bn[k, 0], bn[k, 1], bn[k, 2]))
            for j in range(3):
                q_cols[j, k] += f[j]
                q_cols[3 + j, k] += n[j]
        for i in range(6):
            r_vec = _matvec(rot, _row(plat_pts, i))
            w_r = _cross(omega, r_vec)
            p = (pos[0] + r_vec[0], pos[1] + r_vec[1], pos[2] + r_vec[2])
            pdot = (v[0] + w_r[0], v[1] + w_r[1], v[2] + w_r[2])
            pddot = _axpy(_axpy(vdot, 1.0, _cross(alpha, r_vec)), 1.0, _cross(omega, w_r))
            (length, inv_l, u, ldot, udot, lddot, uddot, c, den, kk, w_leg, a_leg, x1, y1,
             x0u) = leg_kinematics(_row(base, i), _row(x0s, i), p, pdot, pddot)
            ldots[i] = ldot
            for k in range(3):
                frame[k, 0], frame[k, 1], frame[k, 2] = x1[k], y1[k], u[k]
            wb, ab = _to_body(frame, w_leg), _to_body(frame, a_leg)
            for body in range(2):  # 0: stator about the cardan centre, 1: slider about the tip
                acc = _axpy(pddot, -1.0, grav) if body == 1 else _scale(-1.0, grav)
                _body_columns(_to_body(frame, acc), wb, ab, bf, bn)
                col0 = 10 + (20 * i if per_leg else 0) + 10 * body
                for k in range(10):
                    nw = _matvec(frame, (bn[k, 0], bn[k, 1], bn[k, 2]))
                    # W^T n = (n x u + c/(1-c^2) (u . n) (x0 x u)) / l
                    q = _scale(inv_l, _axpy(_cross(nw, u), c / den * _dot(u, nw), x0u))
                    if body == 1:
                        q = _axpy(q, 1.0, _matvec(frame, (bf[k, 0], bf[k, 1], bf[k, 2])))
                    rq = _cross(r_vec, q)
                    for j in range(3):
                        q_cols[j, col0 + k] += q[j]
                        q_cols[3 + j, col0 + k] += rq[j]
            if cardan:
                q = _scale(inv_l, _axpy(_scale(kk / den / den, x0u), _dot(pdot, x1) * inv_l, x1))
                rq = _cross(r_vec, q)
                for j in range(3):
                    q_cols[j, n_rigid] += q[j]
                    q_cols[3 + j, n_rigid] += rq[j]
            for j in range(3):
                jac_t[j, i] = u[j]
            ru = _cross(r_vec, u)
            for j in range(3):
                jac_t[3 + j, i] = ru[j]
        lu_factor(jac_t, piv)
        lu_solve_columns(jac_t, piv, q_cols)
        for r in range(6):
            for c in range(out.shape[2]):
                out[s, r, c] = 0.0
            for c in range(n_rigid):
                out[s, r, c] = q_cols[r, c]
            out[s, r, n_rigid + r] = ldots[r]
            out[s, r, n_rigid + 6 + r] = np.sign(ldots[r])
            if cardan:
                out[s, r, n_rigid + 12] = q_cols[r, n_rigid]


def regressor(model: MachineModel, structure: ModelStructure, pose: np.ndarray, twist: np.ndarray,
              twist_dot: np.ndarray) -> np.ndarray:
    """The standard regressor A (N, 6, P) of strut forces (N) per unit standard parameter, for
    poses, twists and twist derivatives (N, 6). Only the geometry of `model` is used."""
    pose, twist, twist_dot = (np.ascontiguousarray(a, dtype=np.float64) for a in (pose, twist, twist_dot))
    out = np.empty((len(pose), 6, len(structure.names())))
    _regressor_kernel(pack(model), pose, twist, twist_dot, structure.per_leg, structure.cardan_friction, out)
    if structure.strut_stiffness:
        extension = (inverse_kinematics(pose, model).lengths
                     - inverse_kinematics(model.home_pose[None], model).lengths)  # (N, 6) m
        first = len(structure.names()) - 6
        out[:, np.arange(6), first + np.arange(6)] = extension
    return out
