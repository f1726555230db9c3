"""Reference rigid-body inverse dynamics of a 6-UPS hexapod, independent of pkmctl.machine.

Formulation: d'Alembert's principle of virtual work in the six pose coordinates q = x = (x, y, z,
roll, pitch, yaw). The machine has 13 rigid bodies: the platform (index 0), six stators (1..6) and
six sliders (7..12). Every body's COM position c_k(x) and rotation matrix R_k(x) are closed-form
functions of the platform pose (docs/conventions.md):

    p_i = r + R b_i,  l_i = |p_i - a_i|,  u_i = (p_i - a_i) / l_i,
    R_s,i = [x1 y1 z1], z1 = u_i, y1 = normalise(u_i x x0_i), x1 = y1 x z1   (stator and slider),
    c_platform = r + R c_p,  c_stator = a_i + d_s u_i,  c_slider = p_i - d_t u_i.

For any virtual displacement dx of the pose, the actuator forces (work F_i dl_i), gravity, the
inertia forces and the cardan friction torques do zero total virtual work:

    sum_i F_i dl_i/dx_j = sum_k [ m_k (a_k - g) . dc_k/dx_j
                                  + (I_k alpha_k + w_k x I_k w_k) . dth_k/dx_j ]
                          + c sum_i ( alpha_dot_i dalpha_i/dx_j + beta_dot_i dbeta_i/dx_j ),

with I_k = R_k I_k,body R_k^T the world inertia about the COM and dth_k/dx_j = vee(dR_k/dx_j R_k^T)
the virtual rotation. Written as (dl/dx)^T F = Q, solved for F.

Derivatives (no analytic Jacobian anywhere):
- with respect to the pose coordinates (dc/dx, dR/dx, dl/dx, dalpha/dx, dbeta/dx): complex step,
  f'(x) = Im f(x + i h e_j) / h with h = 1e-30, exact to rounding;
- with respect to time, first derivatives (COM velocities, R_dot for w = vee(R_dot R^T), strut and
  cardan-angle rates): complex step through pose_fn(t + i h) (pose_fn must be analytic and accept
  complex t);
- second derivatives (COM accelerations, alpha = d w / dt): central differences of the complex-step
  velocities at t +- h_k, h_k = step / 2^k, Richardson-extrapolated over `levels` halvings
  (truncation O(h^(2 levels)); ~1e-13 relative for motions below ~5 Hz with the defaults,
  step = 5e-3 s, levels = 4; smaller steps lose digits to rounding).

Cardan angles: u expressed in the home stator frame (x0, y0 = u_home x x0, u_home) is
(sin beta, -sin alpha cos beta, cos alpha cos beta), so beta = arcsin(s1), alpha = arctan(-s2 / s3)
(s3 = cos alpha cos beta > 0 inside the +-45 deg cardan range; arctan keeps it complex-analytic).

Public functions:
    actuator_forces(model, pose_fn, t, cardan_viscous=0.0) -> (6,) N
    kinetic_energy(model, pose_fn, t) -> J;  potential_energy(model, pose) -> J (relative to z = 0)
    cardan_angles(model, pose) -> (6, 2) rad (alpha, beta);  strut_lengths(model, pose) -> (6,)
    strut_rates(model, pose_fn, t) -> (6,) m/s
    platform_twist(pose_fn, t) -> (pose, twist, twist_dot), each (6,), world frame
    rotation(rpy) -> (..., 3, 3);  time_derivative(f, t) (Richardson central differences)
"""
from __future__ import annotations

import numpy as np

CS_STEP = 1e-30  # complex step
DEFAULT_STEP = 5e-3  # s, largest central-difference step (~0.03 / highest angular frequency)
DEFAULT_LEVELS = 4  # Richardson halvings
N_BODIES = 13


# ----------------------------------------------------------------------------- small algebra
def _cross(a, b):
    """Cross product along the last axis (works for complex arrays)."""
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _normalise(v):
    """v / |v| with the analytic norm sqrt(v.v) (complex-step safe)."""
    return v / np.sqrt(_dot(v, v))[..., None]


def _vee(w):
    """Axial vector of the skew part of w (..., 3, 3)."""
    s = 0.5 * (w - np.swapaxes(w, -1, -2))
    return np.stack([s[..., 2, 1], s[..., 0, 2], s[..., 1, 0]], axis=-1)


def rotation(rpy):
    """R = Rz(yaw) Ry(pitch) Rx(roll) for rpy (..., 3) = (roll, pitch, yaw); complex allowed."""
    rpy = np.asarray(rpy)
    c, s = np.cos(rpy), np.sin(rpy)
    one, zero = np.ones_like(c[..., 0]), np.zeros_like(c[..., 0])

    def mat(rows):
        return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)

    rx = mat([[one, zero, zero], [zero, c[..., 0], -s[..., 0]], [zero, s[..., 0], c[..., 0]]])
    ry = mat([[c[..., 1], zero, s[..., 1]], [zero, one, zero], [-s[..., 1], zero, c[..., 1]]])
    rz = mat([[c[..., 2], -s[..., 2], zero], [s[..., 2], c[..., 2], zero], [zero, zero, one]])
    return rz @ ry @ rx


# ----------------------------------------------------------------------------- body poses
def _bodies(model, pose):
    """Closed-form geometry for poses (..., 6), real or complex.

    Returns dict: com (..., 13, 3), rot (..., 13, 3, 3), length (..., 6), u (..., 6, 3),
    angles (..., 6, 2) (alpha, beta).
    """
    pose = np.asarray(pose)
    r = pose[..., :3]
    rot_p = rotation(pose[..., 3:])
    a = np.asarray(model.base_points, dtype=float)
    b = np.asarray(model.platform_points, dtype=float)
    x0 = np.asarray(model.cardan_axes, dtype=float)
    u_home = np.asarray(model.home_directions, dtype=float)

    tips = r[..., None, :] + np.einsum("...jk,ik->...ij", rot_p, b)  # (..., 6, 3)
    d = tips - a
    length = np.sqrt(_dot(d, d))
    u = d / length[..., None]
    y1 = _normalise(_cross(u, x0))
    x1 = _cross(y1, u)
    rot_s = np.stack([x1, y1, u], axis=-1)  # columns x1, y1, z1

    c_plat = r + np.einsum("...jk,k->...j", rot_p, np.asarray(model.platform_com, dtype=float))
    c_stat = a + np.asarray(model.stator_com, dtype=float)[:, None] * u
    c_slid = tips - np.asarray(model.slider_com, dtype=float)[:, None] * u

    com = np.concatenate([c_plat[..., None, :], c_stat, c_slid], axis=-2)
    rot = np.concatenate([rot_p[..., None, :, :], rot_s, rot_s], axis=-3)

    y0 = _cross(u_home, x0)
    s1, s2, s3 = _dot(u, x0), _dot(u, y0), _dot(u, u_home)
    beta = np.arcsin(s1)
    alpha = np.arctan(-s2 / s3)
    return {"com": com, "rot": rot, "length": length, "u": u, "tips": tips,
            "angles": np.stack([alpha, beta], axis=-1)}


def _masses(model):
    return np.concatenate([[float(model.platform_mass)], np.asarray(model.stator_mass, dtype=float),
                           np.asarray(model.slider_mass, dtype=float)])


def _body_inertias(model):
    return np.concatenate([np.asarray(model.platform_inertia, dtype=float)[None],
                           np.asarray(model.stator_inertia, dtype=float),
                           np.asarray(model.slider_inertia, dtype=float)])


def strut_lengths(model, pose):
    return np.real(_bodies(model, np.asarray(pose, dtype=float))["length"])


def cardan_angles(model, pose):
    """(6, 2) cardan angles (alpha about x0, beta about the rotated y), rad, for a real pose."""
    pose = np.asarray(pose, dtype=float)
    u = _bodies(model, pose)["u"]
    x0 = np.asarray(model.cardan_axes, dtype=float)
    u_home = np.asarray(model.home_directions, dtype=float)
    y0 = _cross(u_home, x0)
    s1, s2, s3 = _dot(u, x0), _dot(u, y0), _dot(u, u_home)
    return np.stack([np.arctan2(-s2, s3), np.arcsin(np.clip(s1, -1.0, 1.0))], axis=-1)


# ----------------------------------------------------------------------------- derivatives
def _complex_pose(pose_fn, t):
    return np.asarray(pose_fn(t + 1j * CS_STEP), dtype=complex)


def _rates_at(model, pose_fn, t):
    """Velocities at real time t by complex step: dict of com_vel (13,3), omega (13,3),
    length_rate (6,), angle_rate (6,2), plus the real geometry at t."""
    g = _bodies(model, _complex_pose(pose_fn, t))
    rot = g["rot"].real
    rot_dot = g["rot"].imag / CS_STEP
    return {"com_vel": g["com"].imag / CS_STEP,
            "omega": _vee(rot_dot @ np.swapaxes(rot, -1, -2)),
            "length_rate": g["length"].imag / CS_STEP,
            "angle_rate": g["angles"].imag / CS_STEP,
            "com": g["com"].real, "rot": rot, "length": g["length"].real,
            "angles": g["angles"].real}


def time_derivative(f, t, step=DEFAULT_STEP, levels=DEFAULT_LEVELS):
    """df/dt at t by Richardson-extrapolated central differences; f: real t -> array."""
    table = []
    for k in range(levels):
        h = step / 2.0 ** k
        row = [(np.asarray(f(t + h)) - np.asarray(f(t - h))) / (2.0 * h)]
        for m in range(1, k + 1):
            row.append(row[m - 1] + (row[m - 1] - table[k - 1][m - 1]) / (4.0 ** m - 1.0))
        table.append(row)
    return table[-1][-1]


def _pose_jacobians(model, pose):
    """Complex-step derivatives with respect to the six pose coordinates at a real pose.

    Returns dc (6, 13, 3), dtheta (6, 13, 3), dl (6 lengths, 6 coords), dangles (6 coords, 6, 2).
    """
    pose = np.asarray(pose, dtype=float)
    perturbed = pose[None, :] + 1j * CS_STEP * np.eye(6)
    g = _bodies(model, perturbed)
    rot = _bodies(model, pose)["rot"]
    dc = g["com"].imag / CS_STEP
    drot = g["rot"].imag / CS_STEP
    dtheta = _vee(drot @ np.swapaxes(rot, -1, -2)[None])
    dl = (g["length"].imag / CS_STEP).T
    dang = g["angles"].imag / CS_STEP
    return dc, dtheta, dl, dang


# ----------------------------------------------------------------------------- public API
def actuator_forces(model, pose_fn, t, cardan_viscous=0.0, *, step=DEFAULT_STEP,
                    levels=DEFAULT_LEVELS):
    """Motor forces (6,) N producing the motion pose_fn around time t.

    Rigid bodies + gravity + viscous cardan friction (torque -c alpha_dot, -c beta_dot per hinge);
    no actuator friction. pose_fn: time -> pose (6,), analytic, accepting complex time.
    """
    t = float(t)
    state = _rates_at(model, pose_fn, t)

    def velocities(tau):
        s = _rates_at(model, pose_fn, tau)
        return np.concatenate([s["com_vel"], s["omega"]])

    acc = time_derivative(velocities, t, step, levels)
    com_acc, alpha = acc[:N_BODIES], acc[N_BODIES:]

    rot, omega = state["rot"], state["omega"]
    inertia_w = rot @ _body_inertias(model) @ np.swapaxes(rot, -1, -2)  # (13, 3, 3)
    m = _masses(model)
    gravity = np.asarray(model.gravity, dtype=float)
    force = m[:, None] * (com_acc - gravity)  # inertia + gravity, (13, 3)
    iw = np.einsum("kab,kb->ka", inertia_w, omega)
    torque = np.einsum("kab,kb->ka", inertia_w, alpha) + _cross(omega, iw)

    dc, dtheta, dl, dang = _pose_jacobians(model, np.real(pose_fn(t)))
    q = np.einsum("jkc,kc->j", dc, force) + np.einsum("jkc,kc->j", dtheta, torque)
    q = q + float(cardan_viscous) * np.einsum("jia,ia->j", dang, state["angle_rate"])
    return np.linalg.solve(dl.T, q)


def kinetic_energy(model, pose_fn, t):
    """Total kinetic energy (J) of the 13 bodies at time t."""
    s = _rates_at(model, pose_fn, float(t))
    rot, omega = s["rot"], s["omega"]
    inertia_w = rot @ _body_inertias(model) @ np.swapaxes(rot, -1, -2)
    trans = 0.5 * np.sum(_masses(model) * _dot(s["com_vel"], s["com_vel"]))
    spin = 0.5 * np.sum(_dot(omega, np.einsum("kab,kb->ka", inertia_w, omega)))
    return float(trans + spin)


def potential_energy(model, pose):
    """Gravitational potential energy (J) relative to z = 0: -sum m_k g . c_k."""
    com = _bodies(model, np.asarray(pose))["com"]
    gravity = np.asarray(model.gravity, dtype=float)
    return -np.sum(_masses(model) * np.einsum("...kc,c->...k", com, gravity), axis=-1)


def strut_rates(model, pose_fn, t):
    """dl/dt (6,) m/s at time t (complex step)."""
    return _rates_at(model, pose_fn, float(t))["length_rate"]


def cardan_rates(model, pose_fn, t):
    """(6, 2) cardan angle rates (alpha_dot, beta_dot) rad/s at time t (complex step)."""
    return _rates_at(model, pose_fn, float(t))["angle_rate"]


def platform_twist(pose_fn, t, step=DEFAULT_STEP, levels=DEFAULT_LEVELS):
    """(pose, twist, twist_dot) of the platform origin, world frame; twist = (v, omega)."""
    t = float(t)

    def twist(tau):
        pc = _complex_pose(pose_fn, tau)
        rc = rotation(pc[3:])
        w = _vee((rc.imag / CS_STEP) @ rc.real.T)
        return np.concatenate([pc[:3].imag / CS_STEP, w])

    return np.real(np.asarray(pose_fn(t))), twist(t), time_derivative(twist, t, step, levels)
