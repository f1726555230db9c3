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
assembled directly, never by differencing the inverse dynamics.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from pkmctl.machine.model import MachineModel

_JIT = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")


def pack(model: MachineModel) -> tuple:
    """The model's arrays as a tuple for the compiled kernels (all float64, C-contiguous)."""
    f = lambda a: np.ascontiguousarray(a, dtype=np.float64)  # noqa: E731
    return (
        f(model.base_points), f(model.platform_points), f(model.cardan_axes), f(model.gravity),
        float(model.platform_mass), f(model.platform_com), f(model.platform_inertia),
        f(model.stator_mass), f(model.stator_com), f(model.stator_inertia),
        f(model.slider_mass), f(model.slider_com), f(model.slider_inertia),
    )


@nb.njit(**_JIT)
def scratch():
    """Work arrays of generalised_force: vectors (32, 3) and matrices (10, 3, 3)."""
    return np.empty((32, 3)), np.empty((10, 3, 3))


@nb.njit(**_JIT)
def rotation(roll, pitch, yaw, rot):
    """Fill rot (3, 3) with Rz(yaw) Ry(pitch) Rx(roll)."""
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


@nb.njit(**_JIT)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@nb.njit(**_JIT)
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@nb.njit(**_JIT)
def _world_inertia(frame, inertia_body, out):
    """out = frame @ inertia_body @ frame.T (3, 3)."""
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for a in range(3):
                fa = frame[i, a]
                if fa != 0.0:
                    for b in range(3):
                        acc += fa * inertia_body[a, b] * frame[j, b]
            out[i, j] = acc


@nb.njit(**_JIT)
def _euler_wrench(inertia_w, omega, alpha, out, iw):
    """out = I alpha + omega x (I omega); iw (3,) scratch."""
    for i in range(3):
        iw[i] = inertia_w[i, 0] * omega[0] + inertia_w[i, 1] * omega[1] + inertia_w[i, 2] * omega[2]
    _cross(omega, iw, out)
    for i in range(3):
        out[i] += inertia_w[i, 0] * alpha[0] + inertia_w[i, 1] * alpha[1] + inertia_w[i, 2] * alpha[2]


@nb.njit(**_JIT)
def leg_tip_force(params, i, p, pdot, pddot, cardan_viscous, q, want_mass, mass3, ws, wm):
    """Force q (3,) at the platform joint of leg i that the leg's bodies demand (inertia, gravity,
    cardan viscous friction) for the tip motion p, pdot, pddot (3,) each; its power is q . pdot.
    If want_mass, mass3 (3, 3) receives the leg's mass matrix with respect to pddot.
    ws (32, 3) and wm (10, 3, 3): scratch. Returns the strut length (m)."""
    base, x0s, grav = params[0], params[2], params[3]
    m_s, e_s, inr_s = params[7][i], params[8][i], params[9][i]
    m_l, e_l, inr_l = params[10][i], params[11][i], params[12][i]
    a = base[i]
    x0 = x0s[i]
    u, udot, uddot, t1, t2, omega, alpha = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5], ws[6]
    y1, x1, f_s, f_l, n_tot, n_tmp, wtn = ws[7], ws[8], ws[9], ws[10], ws[11], ws[12], ws[13]
    for k in range(3):
        u[k] = p[k] - a[k]
    length = np.sqrt(_dot(u, u))
    for k in range(3):
        u[k] /= length
    ldot = _dot(u, pdot)
    for k in range(3):
        udot[k] = (pdot[k] - ldot * u[k]) / length
    lddot = _dot(udot, pdot) + _dot(u, pddot)
    for k in range(3):
        uddot[k] = (pddot[k] - lddot * u[k] - 2.0 * ldot * udot[k]) / length
    # Leg angular velocity and acceleration, with the spin imposed by the cardan.
    c = _dot(x0, u)
    den = 1.0 - c * c
    _cross(u, udot, t1)  # omega_perp
    kk = _dot(x0, t1)
    s = c * kk / den
    _cross(u, uddot, t2)
    cdot = _dot(x0, udot)
    kdot = _dot(x0, t2)
    sdot = (cdot * kk + c * kdot) / den + 2.0 * c * c * cdot * kk / (den * den)
    for k in range(3):
        omega[k] = t1[k] + s * u[k]
        alpha[k] = t2[k] + sdot * u[k] + s * udot[k]
    # Body frame [x1 y1 u] and world inertia of stator + slider (they share omega and alpha).
    _cross(u, x0, y1)
    ny = np.sqrt(_dot(y1, y1))
    for k in range(3):
        y1[k] /= ny
    _cross(y1, u, x1)
    frame = wm[4]
    for k in range(3):
        frame[k, 0], frame[k, 1], frame[k, 2] = x1[k], y1[k], u[k]
    inr_sum = wm[8]
    for r in range(3):
        for col in range(3):
            inr_sum[r, col] = inr_s[r, col] + inr_l[r, col]
    inertia_w = wm[5]
    _world_inertia(frame, inr_sum, inertia_w)
    _euler_wrench(inertia_w, omega, alpha, n_tot, ws[14])
    # COM accelerations minus gravity, times mass.
    rho = (length - e_l) / length
    for k in range(3):
        f_s[k] = m_s * (e_s * uddot[k] - grav[k])
        f_l[k] = m_l * (lddot * u[k] + 2.0 * ldot * udot[k] + (length - e_l) * uddot[k] - grav[k])
    # q = K_s^T f_s + K_l^T f_l + W^T n, with K_s = (e_s/l) P, K_l = u u^T + rho P,
    # W^T n = (n x u + c/(1-c^2) (u . n) (x0 x u)) / l.
    fs_u = _dot(f_s, u)
    fl_u = _dot(f_l, u)
    _cross(x0, u, t2)  # x0 x u
    _cross(n_tot, u, n_tmp)
    nu = _dot(n_tot, u)
    for k in range(3):
        wtn[k] = (n_tmp[k] + c / den * nu * t2[k]) / length
        q[k] = (e_s / length) * (f_s[k] - fs_u * u[k]) + fl_u * u[k] + rho * (f_l[k] - fl_u * u[k]) + wtn[k]
    if cardan_viscous != 0.0:
        alpha_dot = kk / den
        beta_dot = _dot(pdot, x1) / length
        for k in range(3):
            q[k] += cardan_viscous * (alpha_dot * t2[k] / (length * den) + beta_dot * x1[k] / length)
    if want_mass:
        # W = ([u]x + c/(1-c^2) u (x0 x u)^T) / l; M = m_s (e_s/l)^2 P + m_l (u u^T + rho^2 P) + W^T I W.
        wmat = wm[6]
        g = c / den
        wmat[0, 0], wmat[0, 1], wmat[0, 2] = 0.0, -u[2], u[1]
        wmat[1, 0], wmat[1, 1], wmat[1, 2] = u[2], 0.0, -u[0]
        wmat[2, 0], wmat[2, 1], wmat[2, 2] = -u[1], u[0], 0.0
        for r in range(3):
            for col in range(3):
                wmat[r, col] = (wmat[r, col] + g * u[r] * t2[col]) / length
        iw = wm[7]
        for r in range(3):
            for col in range(3):
                iw[r, col] = inertia_w[r, 0] * wmat[0, col] + inertia_w[r, 1] * wmat[1, col] + inertia_w[r, 2] * wmat[2, col]
        ps = m_s * (e_s / length) ** 2 + m_l * rho * rho
        for r in range(3):
            for col in range(3):
                uu = u[r] * u[col]
                mass3[r, col] = (ps * ((1.0 if r == col else 0.0) - uu) + m_l * uu + wmat[0, r] * iw[0, col]
                                 + wmat[1, r] * iw[1, col] + wmat[2, r] * iw[2, col])
    return length


@nb.njit(**_JIT)
def generalised_force(params, pose, twist, twist_dot, cardan_viscous, want_mass, mass, bias, jac, lengths, ws, wm):
    """Q = M twist_dot + h (6,) in twist coordinates into bias; jac (6, 6) receives J and lengths (6,)
    the strut lengths. If want_mass,
    mass (6, 6) receives M (then pass twist_dot = 0 to get h alone)."""
    plat_pts, grav = params[1], params[3]
    m_p, c_p, inr_p = params[4], params[5], params[6]
    rot = wm[0]
    rotation(pose[3], pose[4], pose[5], rot)
    v, omega = twist[:3], twist[3:]
    vdot, alpha = twist_dot[:3], twist_dot[3:]
    if want_mass:
        for r in range(6):
            for col in range(6):
                mass[r, col] = 0.0
    r_vec, w_r, wwr, p, pdot, pddot, q, t = ws[16], ws[17], ws[18], ws[19], ws[20], ws[21], ws[22], ws[23]
    f, n = ws[24], ws[25]
    # Platform: Newton-Euler about its COM, moved to the origin.
    for k in range(3):
        r_vec[k] = rot[k, 0] * c_p[0] + rot[k, 1] * c_p[1] + rot[k, 2] * c_p[2]
    inertia_w = wm[1]
    _world_inertia(rot, inr_p, inertia_w)
    _cross(omega, r_vec, w_r)
    _cross(omega, w_r, wwr)
    _cross(alpha, r_vec, t)
    for k in range(3):
        f[k] = m_p * (vdot[k] + t[k] + wwr[k] - grav[k])
    _euler_wrench(inertia_w, omega, alpha, n, ws[26])
    _cross(r_vec, f, t)
    for k in range(3):
        bias[k] = f[k]
        bias[3 + k] = t[k] + n[k]
    if want_mass:
        # [[m I, -m [c]x], [m [c]x, I_w - m [c]x^2]]
        for r in range(3):
            mass[r, r] += m_p
            for col in range(3):
                mass[3 + r, 3 + col] += inertia_w[r, col] + m_p * (
                    (_dot(r_vec, r_vec) if r == col else 0.0) - r_vec[r] * r_vec[col])
        skew = wm[2]
        skew[0, 0], skew[0, 1], skew[0, 2] = 0.0, -r_vec[2], r_vec[1]
        skew[1, 0], skew[1, 1], skew[1, 2] = r_vec[2], 0.0, -r_vec[0]
        skew[2, 0], skew[2, 1], skew[2, 2] = -r_vec[1], r_vec[0], 0.0
        for r in range(3):
            for col in range(3):
                mass[r, 3 + col] -= m_p * skew[r, col]
                mass[3 + r, col] += m_p * skew[r, col]
    mass3 = wm[3]
    for i in range(6):
        b = plat_pts[i]
        for k in range(3):
            r_vec[k] = rot[k, 0] * b[0] + rot[k, 1] * b[1] + rot[k, 2] * b[2]
        _cross(omega, r_vec, w_r)
        _cross(omega, w_r, wwr)
        _cross(alpha, r_vec, t)
        for k in range(3):
            p[k] = pose[k] + r_vec[k]
            pdot[k] = v[k] + w_r[k]
            pddot[k] = vdot[k] + t[k] + wwr[k]
        length = leg_tip_force(params, i, p, pdot, pddot, cardan_viscous, q, want_mass, mass3, ws, wm)
        lengths[i] = length
        _cross(r_vec, q, t)
        for k in range(3):
            bias[k] += q[k]
            bias[3 + k] += t[k]
        # Jacobian row: (u, r x u); u = (p - a) / l.
        base = params[0][i]
        for k in range(3):
            jac[i, k] = (p[k] - base[k]) / length
        _cross(r_vec, jac[i, :3], t)
        for k in range(3):
            jac[i, 3 + k] = t[k]
        if want_mass:
            _add_projected(mass3, r_vec, mass, wm[9])


@nb.njit(**_JIT)
def _add_projected(m3, r, mass, a):
    """mass += G^T m3 G with G = [I, -[r]x] (3, 6): blocks m3, -m3 [r]x, [r]x m3, -[r]x m3 [r]x.
    a (3, 3): scratch."""
    for i in range(3):  # a = m3 [r]x
        a[i, 0] = m3[i, 1] * r[2] - m3[i, 2] * r[1]
        a[i, 1] = m3[i, 2] * r[0] - m3[i, 0] * r[2]
        a[i, 2] = m3[i, 0] * r[1] - m3[i, 1] * r[0]
    for i in range(3):
        for j in range(3):
            mass[i, j] += m3[i, j]
            mass[i, 3 + j] -= a[i, j]
            mass[3 + j, i] -= a[i, j]  # ([r]x m3) = -(m3 [r]x)^T for symmetric m3
    for j in range(3):  # -[r]x a, column j
        c0 = r[1] * a[2, j] - r[2] * a[1, j]
        c1 = r[2] * a[0, j] - r[0] * a[2, j]
        c2 = r[0] * a[1, j] - r[1] * a[0, j]
        mass[3, 3 + j] -= c0
        mass[4, 3 + j] -= c1
        mass[5, 3 + j] -= c2


@nb.njit(**_JIT)
def _inverse_dynamics_kernel(params, pose, twist, twist_dot, cardan_viscous, forces):
    ws, wm = scratch()
    q = np.empty(6)
    jac = np.empty((6, 6))
    dummy = np.empty((6, 6))
    lengths = np.empty(6)
    for n in range(pose.shape[0]):
        generalised_force(params, pose[n], twist[n], twist_dot[n], cardan_viscous, False, dummy, q, jac, lengths, ws, wm)
        forces[n] = np.linalg.solve(jac.T.copy(), q)


@nb.njit(**_JIT)
def _mass_bias_kernel(params, pose, twist, cardan_viscous, mass, bias, jac):
    ws, wm = scratch()
    zero = np.zeros(6)
    lengths = np.empty(6)
    for n in range(pose.shape[0]):
        generalised_force(params, pose[n], twist[n], zero, cardan_viscous, True, mass[n], bias[n], jac[n], lengths, ws, wm)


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
