"""Rigid-body dynamics of the hexapod: compiled (numba) kernels per sample, vectorised wrappers.

Formulation (Jourdain / virtual power, SI units). Every leg body moves with the platform joint
p_i only, so a leg is reduced to a force q_i (3,) at p_i whose power is q_i . p_i_dot; the
platform joint maps it to the twist coordinates as (q_i, r_i x q_i), r_i = R b_i. With the
platform's Newton-Euler wrench, the generalised force in twist coordinates is

    Q(x, theta_dot, theta_ddot) = M(x) theta_ddot + h(x, theta_dot) = J(x)^T F,

F the strut forces (N) and J the strut Jacobian (l_dot = J theta_dot). Leg kinematics from p, with
d = p - a, l = |d|, u = d / l, P = I - u u^T:

    u_dot = P p_dot / l,   omega_leg = u x u_dot + s u,   s = c k / (1 - c^2),
    c = x0 . u,  k = x0 . (u x u_dot)   (spin imposed by the cardan, x0 the base-fixed hinge),

and the cardan rates alpha_dot = k / (1 - c^2), beta_dot = p_dot . x1 / l. The acceleration maps
are the velocity maps plus velocity products; the mass matrix uses the linear parts only, so M is
assembled directly, never by differencing the inverse dynamics. Written out, with the bodies of a leg
and the symbols mapped to the code: docs/machine-model.md, Rigid-body dynamics (Platform, Legs,
Cardan friction).
"""
from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from pkmctl.machine.model import MachineModel
from pkmctl.machine.small_linalg import lu_factor, lu_solve_columns

_JIT = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")
_INLINE = dict(_JIT, inline="always")  # inlined at every call: the calls cost more than their arithmetic


class BodyParams(NamedTuple):
    """The model's arrays for the compiled kernels (float64, C-contiguous), read by name:
    joint points (6, 3) m, first-hinge axes (6, 3), gravity (3,) m/s^2, and per body its mass kg,
    COM (platform (3,) m in its frame; stator and slider (6,) m along the strut) and inertia
    kg m^2 about the COM ((3, 3); legs (6, 3, 3))."""

    base_points: np.ndarray
    platform_points: np.ndarray
    cardan_axes: np.ndarray
    gravity: np.ndarray
    platform_mass: float
    platform_com: np.ndarray
    platform_inertia: np.ndarray
    stator_mass: np.ndarray
    stator_com: np.ndarray
    stator_inertia: np.ndarray
    slider_mass: np.ndarray
    slider_com: np.ndarray
    slider_inertia: np.ndarray


def pack(model: MachineModel) -> BodyParams:
    """The model as `BodyParams`."""
    f = lambda a: np.ascontiguousarray(a, dtype=np.float64)  # noqa: E731
    return BodyParams(*(float(model.platform_mass) if n == "platform_mass" else f(getattr(model, n))
                        for n in BodyParams._fields))


@nb.njit(**_JIT)
def scratch():
    """Work arrays of generalised_force: 3 x 3 blocks, (6, 3, 3); after a call, blk[5, 0] holds the
    cosines and blk[5, 1] the sines of the pose's roll, pitch and yaw (the kernels reuse them)."""
    return np.empty((6, 3, 3))


# 3-vectors are tuples (stack values, no allocation or reference counting in the kernels). The
# helpers of tuples alone are left to LLVM to inline (numba's own inlining of hundreds of calls
# costs seconds of compile time); those that read arrays, and the per-leg functions, are inlined
# by numba, so that no call passes (and reference-counts) arrays.
@nb.njit(cache=True)
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@nb.njit(cache=True)
def _axpy(a, s, b):
    """a + s b."""
    return (a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2])


@nb.njit(cache=True)
def _scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@nb.njit(cache=True)
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@nb.njit(cache=True)
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@nb.njit(inline="always")
def _row(arr, i):
    return (arr[i, 0], arr[i, 1], arr[i, 2])


@nb.njit(inline="always")
def _vec(arr):
    return (arr[0], arr[1], arr[2])


@nb.njit(inline="always")
def _matvec(m, v):
    """m (3, 3) array times tuple v."""
    return (m[0, 0] * v[0] + m[0, 1] * v[1] + m[0, 2] * v[2],
            m[1, 0] * v[0] + m[1, 1] * v[1] + m[1, 2] * v[2],
            m[2, 0] * v[0] + m[2, 1] * v[1] + m[2, 2] * v[2])


@nb.njit(**_INLINE)
def rotation(roll, pitch, yaw, rot):
    """Fill rot (3, 3) with Rz(yaw) Ry(pitch) Rx(roll); returns the cosines (3,) and sines (3,)
    of roll, pitch and yaw."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    rot[0, 0] = cy * cp
    rot[0, 1] = cy * sp * sr - sy * cr
    rot[0, 2] = cy * sp * cr + sy * sr
    rot[1, 0] = sy * cp
    rot[1, 1] = sy * sp * sr + cy * cr
    rot[1, 2] = sy * sp * cr - cy * sr
    rot[2, 0] = -sp
    rot[2, 1] = cp * sr
    rot[2, 2] = cp * cr
    return (cr, cp, cy), (sr, sp, sy)


@nb.njit(**_INLINE)
def _euler_wrench(inertia_w, omega, alpha):
    """I alpha + omega x (I omega)."""
    return _add(_matvec(inertia_w, alpha), _cross(omega, _matvec(inertia_w, omega)))


@nb.njit(**_INLINE)
def leg_kinematics(a, x0, p, pdot, pddot):
    """Kinematics of the leg from cardan centre a to platform joint p (3-tuples; x0 the first hinge
    axis) for the joint's motion p, pdot, pddot: (length, 1/length, u, l_dot, u_dot, l_ddot,
    u_ddot, c = x0 . u, 1 - c^2, k = x0 . (u x u_dot), omega_leg, alpha_leg, x1, y1, x0 x u), the
    leg's angular velocity and acceleration including the spin the cardan imposes, and its frame
    [x1 y1 u] (see the module docstring and docs/machine-model.md, Legs)."""
    d = (p[0] - a[0], p[1] - a[1], p[2] - a[2])
    length = np.sqrt(_dot(d, d))
    inv_l = 1.0 / length
    u = _scale(inv_l, d)
    ldot = _dot(u, pdot)
    udot = _scale(inv_l, _axpy(pdot, -ldot, u))
    lddot = _dot(udot, pdot) + _dot(u, pddot)
    uddot = _scale(inv_l, _axpy(_axpy(pddot, -lddot, u), -2.0 * ldot, udot))
    c = _dot(x0, u)
    den = 1.0 - c * c
    w_perp = _cross(u, udot)
    kk = _dot(x0, w_perp)
    s = c * kk / den
    a_perp = _cross(u, uddot)
    cdot = _dot(x0, udot)
    sdot = (cdot * kk + c * _dot(x0, a_perp)) / den + 2.0 * c * c * cdot * kk / (den * den)
    omega = _axpy(w_perp, s, u)
    alpha = _axpy(_axpy(a_perp, sdot, u), s, udot)
    y1 = _cross(u, x0)
    y1 = _scale(1.0 / np.sqrt(_dot(y1, y1)), y1)
    x1 = _cross(y1, u)
    return length, inv_l, u, ldot, udot, lddot, uddot, c, den, kk, omega, alpha, x1, y1, _cross(x0, u)


@nb.njit(**_INLINE)
def leg_tip_force(params, i, p, pdot, pddot, cardan_viscous, want_mass, mass3, blk):
    """Force q at the platform joint of leg i that the leg's bodies demand (inertia, gravity,
    cardan viscous friction) for the tip motion p, pdot, pddot (3-tuples, m, m/s, m/s^2); its power
    is q . pdot. If want_mass, mass3 (3, 3) receives the leg's mass matrix with respect to pddot.
    blk (2, 3, 3): scratch. Returns (q, strut length m). See docs/machine-model.md, Legs and Cardan
    friction."""
    grav = _vec(params.gravity)
    m_s, e_s, inr_s = params.stator_mass[i], params.stator_com[i], params.stator_inertia
    m_l, e_l, inr_l = params.slider_mass[i], params.slider_com[i], params.slider_inertia
    (length, inv_l, u, ldot, udot, lddot, uddot, c, den, kk, omega, alpha, x1, y1,
     x0u) = leg_kinematics(_row(params.base_points, i), _row(params.cardan_axes, i), p, pdot, pddot)
    # Body frame [x1 y1 u] and world inertia of stator + slider (they share omega and alpha).
    frame, inertia_w = blk[0], blk[1]
    for k in range(3):
        frame[k, 0], frame[k, 1], frame[k, 2] = x1[k], y1[k], u[k]
    for r in range(3):
        for col in range(3):
            inertia_w[r, col] = inr_s[i, r, col] + inr_l[i, r, col]
    body = (inertia_w[0, 0], inertia_w[0, 1], inertia_w[0, 2], inertia_w[1, 1], inertia_w[1, 2], inertia_w[2, 2])
    _world_inertia_sym(frame, body, inertia_w)
    n_tot = _euler_wrench(inertia_w, omega, alpha)
    # COM accelerations minus gravity, times mass.
    rho = (length - e_l) * inv_l
    f_s = _scale(m_s, _axpy(_scale(e_s, uddot), -1.0, grav))
    acc_l = _axpy(_axpy(_scale(lddot, u), 2.0 * ldot, udot), length - e_l, uddot)
    f_l = _scale(m_l, _axpy(acc_l, -1.0, grav))
    # q = K_s^T f_s + K_l^T f_l + W^T n, with K_s = (e_s/l) P, K_l = u u^T + rho P,
    # W^T n = (n x u + c/(1-c^2) (u . n) (x0 x u)) / l.
    fs_u, fl_u, nu = _dot(f_s, u), _dot(f_l, u), _dot(n_tot, u)
    wtn = _scale(inv_l, _axpy(_cross(n_tot, u), c / den * nu, x0u))
    q = _add(_add(_scale(e_s * inv_l, _axpy(f_s, -fs_u, u)), _axpy(_scale(fl_u, u), rho, _axpy(f_l, -fl_u, u))), wtn)
    if cardan_viscous != 0.0:
        alpha_dot = kk / den
        beta_dot = _dot(pdot, x1) * inv_l
        q = _add(q, _scale(cardan_viscous * inv_l, _axpy(_scale(alpha_dot / den, x0u), beta_dot, x1)))
    if want_mass:
        # W = ([u]x + g u (x0 x u)^T) / l with g = c / (1 - c^2);
        # M = m_s (e_s/l)^2 P + m_l (u u^T + rho^2 P) + W^T I W.
        g = c / den
        ps = m_s * (e_s * inv_l) ** 2 + m_l * rho * rho
        for col in range(3):
            ecol = (1.0 if col == 0 else 0.0, 1.0 if col == 1 else 0.0, 1.0 if col == 2 else 0.0)
            w_col = _scale(inv_l, _axpy(_cross(u, ecol), g * x0u[col], u))  # W e_col
            iw = _matvec(inertia_w, w_col)
            wt_iw = _scale(inv_l, _axpy(_cross(iw, u), g * _dot(u, iw), x0u))  # W^T (I W e_col)
            for r in range(3):
                uu = u[r] * u[col]
                mass3[r, col] = ps * ((1.0 if r == col else 0.0) - uu) + m_l * uu + wt_iw[r]
    return q, length


@nb.njit(**_INLINE)
def _world_inertia_sym(frame, body, out):
    """out = frame @ B @ frame.T with B symmetric given as (xx, xy, xz, yy, yz, zz)."""
    bxx, bxy, bxz, byy, byz, bzz = body
    for i in range(3):
        t0 = frame[i, 0] * bxx + frame[i, 1] * bxy + frame[i, 2] * bxz
        t1 = frame[i, 0] * bxy + frame[i, 1] * byy + frame[i, 2] * byz
        t2 = frame[i, 0] * bxz + frame[i, 1] * byz + frame[i, 2] * bzz
        for j in range(i, 3):
            out[i, j] = t0 * frame[j, 0] + t1 * frame[j, 1] + t2 * frame[j, 2]
            out[j, i] = out[i, j]


@nb.njit(**_JIT)
def generalised_force(params, pose, twist, twist_dot, cardan_viscous, want_mass, mass, bias, jac, lengths, blk):
    """Q = M twist_dot + h (6,) in twist coordinates into bias; jac (6, 6) receives J and lengths (6,)
    the strut lengths. If want_mass, mass (6, 6) receives M (then pass twist_dot = 0 to get h alone).
    blk (6, 3, 3): scratch, and the pose's cosines and sines (see `scratch`)."""
    m_p, grav = params.platform_mass, _vec(params.gravity)
    rot, inertia_w, mass3 = blk[2], blk[3], blk[4]
    cosines, sines = rotation(pose[3], pose[4], pose[5], rot)
    for k in range(3):
        blk[5, 0, k], blk[5, 1, k] = cosines[k], sines[k]
    pos = (pose[0], pose[1], pose[2])
    v, omega = (twist[0], twist[1], twist[2]), (twist[3], twist[4], twist[5])
    vdot, alpha = (twist_dot[0], twist_dot[1], twist_dot[2]), (twist_dot[3], twist_dot[4], twist_dot[5])
    # Platform: Newton-Euler about its COM, moved to the origin.
    c_p = _matvec(rot, _vec(params.platform_com))
    ip = params.platform_inertia
    _world_inertia_sym(rot, (ip[0, 0], ip[0, 1], ip[0, 2], ip[1, 1], ip[1, 2], ip[2, 2]), inertia_w)
    acc_c = _add(_add(vdot, _cross(alpha, c_p)), _cross(omega, _cross(omega, c_p)))
    f = _scale(m_p, _axpy(acc_c, -1.0, grav))
    n = _add(_euler_wrench(inertia_w, omega, alpha), _cross(c_p, f))
    for k in range(3):
        bias[k] = f[k]
        bias[3 + k] = n[k]
    if want_mass:
        # [[m I, -m [c]x], [m [c]x, I_w - m [c]x^2]]
        cc = _dot(c_p, c_p)
        for r in range(3):
            for col in range(3):
                mass[r, col] = m_p if r == col else 0.0
                mass[3 + r, 3 + col] = inertia_w[r, col] + m_p * ((cc if r == col else 0.0) - c_p[r] * c_p[col])
        sk = ((0.0, -c_p[2], c_p[1]), (c_p[2], 0.0, -c_p[0]), (-c_p[1], c_p[0], 0.0))
        for r in range(3):
            for col in range(3):
                mass[r, 3 + col] = -m_p * sk[r][col]
                mass[3 + r, col] = m_p * sk[r][col]
    for i in range(6):
        r_vec = _matvec(rot, _row(params.platform_points, i))
        w_r = _cross(omega, r_vec)
        p = _add(pos, r_vec)
        pdot = _add(v, w_r)
        pddot = _add(_add(vdot, _cross(alpha, r_vec)), _cross(omega, w_r))
        q, length = leg_tip_force(params, i, p, pdot, pddot, cardan_viscous, want_mass, mass3, blk)
        lengths[i] = length
        t = _cross(r_vec, q)
        for k in range(3):
            bias[k] += q[k]
            bias[3 + k] += t[k]
        # Jacobian row: (u, r x u); u = (p - a) / l.
        a = params.base_points
        u = _scale(1.0 / length, (p[0] - a[i, 0], p[1] - a[i, 1], p[2] - a[i, 2]))
        ru = _cross(r_vec, u)
        for k in range(3):
            jac[i, k] = u[k]
            jac[i, 3 + k] = ru[k]
        if want_mass:
            _add_projected(mass3, r_vec, mass)


@nb.njit(**_INLINE)
def _add_projected(m3, r, mass):
    """mass += G^T m3 G with G = [I, -[r]x] (3, 6): blocks m3, -m3 [r]x, [r]x m3, -[r]x m3 [r]x."""
    a = ((m3[0, 1] * r[2] - m3[0, 2] * r[1], m3[0, 2] * r[0] - m3[0, 0] * r[2], m3[0, 0] * r[1] - m3[0, 1] * r[0]),
         (m3[1, 1] * r[2] - m3[1, 2] * r[1], m3[1, 2] * r[0] - m3[1, 0] * r[2], m3[1, 0] * r[1] - m3[1, 1] * r[0]),
         (m3[2, 1] * r[2] - m3[2, 2] * r[1], m3[2, 2] * r[0] - m3[2, 0] * r[2], m3[2, 0] * r[1] - m3[2, 1] * r[0]))
    for i in range(3):
        for j in range(3):
            mass[i, j] += m3[i, j]
            mass[i, 3 + j] -= a[i][j]
            mass[3 + j, i] -= a[i][j]  # [r]x m3 = -(m3 [r]x)^T for symmetric m3
    for j in range(3):  # -[r]x a, column j
        mass[3, 3 + j] -= r[1] * a[2][j] - r[2] * a[1][j]
        mass[4, 3 + j] -= r[2] * a[0][j] - r[0] * a[2][j]
        mass[5, 3 + j] -= r[0] * a[1][j] - r[1] * a[0][j]


@nb.njit(**_JIT)
def _inverse_dynamics_kernel(params, pose, twist, twist_dot, cardan_viscous, forces):
    blk = scratch()
    q = np.empty(6)
    jac, jac_t, dummy = np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6))
    lengths = np.empty(6)
    piv = np.empty(6, dtype=np.int64)
    column = np.empty((6, 1))
    for n in range(pose.shape[0]):
        generalised_force(params, pose[n], twist[n], twist_dot[n], cardan_viscous, False, dummy, q, jac, lengths, blk)
        for i in range(6):
            column[i, 0] = q[i]
            for k in range(6):
                jac_t[i, k] = jac[k, i]
        lu_factor(jac_t, piv)
        lu_solve_columns(jac_t, piv, column)
        for i in range(6):
            forces[n, i] = column[i, 0]


@nb.njit(**_JIT)
def _mass_bias_kernel(params, pose, twist, cardan_viscous, mass, bias, jac):
    blk = scratch()
    zero = np.zeros(6)
    lengths = np.empty(6)
    for n in range(pose.shape[0]):
        generalised_force(params, pose[n], twist[n], zero, cardan_viscous, True, mass[n], bias[n], jac[n], lengths, blk)


def inverse_dynamics(model: MachineModel, pose: np.ndarray, twist: np.ndarray, twist_dot: np.ndarray,
                     cardan_viscous: float = 0.0) -> np.ndarray:
    """Strut forces (N, 6) N that produce the motion: rigid bodies, gravity, viscous cardan friction
    (N m s/rad per hinge); no actuator friction. Inputs (N, 6): pose, twist, twist derivative."""
    pose, twist, twist_dot = (np.ascontiguousarray(a, dtype=np.float64) for a in (pose, twist, twist_dot))
    forces = np.empty_like(pose)
    _inverse_dynamics_kernel(pack(model), pose, twist, twist_dot, float(cardan_viscous), forces)
    return forces


def mass_matrix_and_bias(model: MachineModel, pose: np.ndarray, twist: np.ndarray,
                         cardan_viscous: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Task-space mass matrix M (N, 6, 6), bias h (N, 6) and strut Jacobian J (N, 6, 6) with
    M twist_dot + h = J^T F (h: gravity, velocity products, cardan friction)."""
    pose, twist = (np.ascontiguousarray(a, dtype=np.float64) for a in (pose, twist))
    n = len(pose)
    mass, bias, jac = np.empty((n, 6, 6)), np.empty((n, 6)), np.empty((n, 6, 6))
    _mass_bias_kernel(pack(model), pose, twist, float(cardan_viscous), mass, bias, jac)
    return mass, bias, jac
