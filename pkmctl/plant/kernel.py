"""Compiled closed-loop step of the truth plant: sampled controller with zero-order hold, RK4
sub-steps of the task-space forward dynamics between samples (SI units throughout).

State: pose (6,) (position m, roll-pitch-yaw rad) and twist (6,) (v m/s, omega rad/s, world).
Between samples the commanded force F_c is held; the produced force follows the current loop,
F(t) = F_c + (F_k - F_c) exp(-(t - t_k) / tau), whose transient enters the RK4 stages through
values matched to its exact moments over each step (`lag_stage_values`), and is exact at the samples.
The equations: docs/machine-model.md, Truth plant, Closed loop and Integrator.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from pkmctl.machine.dynamics import generalised_force, scratch

_JIT = dict(cache=True, nogil=True, error_model="numpy")

STATUS_OK, STATUS_NONFINITE, STATUS_STROKE = 0, 1, 2
RK4_STABLE_STEP = 2.5  # |h lambda| kept below this (RK4's real-axis limit is 2.785)


@nb.njit(**_JIT)
def _cholesky_factor(a):
    """Overwrite the lower triangle of symmetric positive definite a (6, 6) with L, a = L L^T."""
    for j in range(6):
        s = a[j, j]
        for k in range(j):
            s -= a[j, k] * a[j, k]
        d = np.sqrt(s)
        a[j, j] = d
        for i in range(j + 1, 6):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d


@nb.njit(**_JIT)
def _forward_substitute(lower, b, out):
    """out = L^-1 b."""
    for i in range(6):
        s = b[i]
        for k in range(i):
            s -= lower[i, k] * out[k]
        out[i] = s / lower[i, i]


@nb.njit(**_JIT)
def _cholesky_solve(a, b, out):
    """Solve a x = b for symmetric positive definite a (6, 6); a is overwritten by its factor."""
    _cholesky_factor(a)
    _forward_substitute(a, b, out)
    for i in range(5, -1, -1):
        s = out[i]
        for k in range(i + 1, 6):
            s -= a[k, i] * out[k]
        out[i] = s / a[i, i]


@nb.njit(**_JIT)
def strut_friction(v, viscous, coulomb, static, v_stribeck, v_sign, dry_on, stribeck_on):
    """Friction force (N) opposing strut velocity v (m/s): viscous + smoothed Coulomb/Stribeck
    (docs/machine-model.md, Drive and friction)."""
    f = viscous * v
    if dry_on:
        level = coulomb
        if stribeck_on:
            level += (static - coulomb) * np.exp(-(v / v_stribeck) ** 2)
        f += level * np.tanh(v / v_sign)
    return f


@nb.njit(**_JIT)
def _mechanics(params, plant, state, work, lengths, ldot):
    """Mass matrix, bias and Jacobian of the state into work[0:3]; strut lengths and rates (6,)."""
    mass, bias, jac = work[0], work[1], work[2]
    twist = state[6:]
    generalised_force(params, state[:6], twist, work[6], plant[13], True, mass, bias, jac, lengths, work[7])
    for i in range(6):
        v = 0.0
        for k in range(6):
            v += jac[i, k] * twist[k]
        ldot[i] = v


@nb.njit(**_JIT)
def _derivative(plant, state, t_rel, decay, f_cmd, f_start, dist0, dist1, h_sample, deriv, lengths, ldot, work):
    """State derivative at t_rel (s) into the sample, from the mechanics in work (overwrites M);
    the produced force is f_cmd + (f_start - f_cmd) * decay (see `lag_stage_values`)."""
    (viscous, coulomb, static, v_stribeck, v_sign, dry_on, stribeck_on, _tau, rip_amp, rip_period,
     rip_phase, cable_k, l_home, _cardan_c) = plant
    mass, bias, jac, f_net, rhs, acc = work[0], work[1], work[2], work[3], work[4], work[5]
    pose, twist = state[:6], state[6:]
    w = t_rel / h_sample
    for i in range(6):
        v = ldot[i]
        f = f_cmd[i] + (f_start[i] - f_cmd[i]) * decay
        for c in range(rip_amp.shape[0]):
            f += rip_amp[c] * np.sin(2.0 * np.pi * lengths[i] / rip_period[c] + rip_phase[i, c])
        f -= strut_friction(v, viscous[i], coulomb[i], static[i], v_stribeck, v_sign, dry_on, stribeck_on)
        f -= cable_k * (lengths[i] - l_home[i])
        f += (1.0 - w) * dist0[i] + w * dist1[i]
        f_net[i] = f
    for k in range(6):
        s = -bias[k]
        for i in range(6):
            s += jac[i, k] * f_net[i]
        rhs[k] = s
    _cholesky_solve(mass, rhs, acc)
    pitch, yaw = pose[4], pose[5]
    cp, sp, cy, sy = np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    wx, wy, wz = twist[3], twist[4], twist[5]
    for k in range(3):
        deriv[k] = twist[k]
    roll_dot = (cy * wx + sy * wy) / cp
    deriv[3] = roll_dot
    deriv[4] = -sy * wx + cy * wy
    deriv[5] = wz + sp * roll_dot
    for k in range(6):
        deriv[6 + k] = acc[k]


@nb.njit(**_JIT)
def _phi(k, z):
    """phi_k(z) = sum_j z^j / (j + k)!, the exponential-integrator functions (phi_0 = exp)."""
    if abs(z) < 1.0:
        term = 1.0
        for j in range(1, k + 1):
            term /= j
        total = term
        for j in range(1, 30):
            term *= z / (j + k)
            total += term
        return total
    value = np.exp(z)
    fact = 1.0
    for j in range(k):
        value = (value - 1.0 / fact) / z
        fact *= j + 1
    return value


@nb.njit(**_JIT)
def lag_stage_values(t0, dt, tau):
    """Stage values (e1, e2, e3, e4) of the lag transient exp(-t / tau) for one classical RK4 step
    over [t0, t0 + dt]. For a force f(t) acting on a double integrator, RK4 gives the velocity
    change dt (e1 + 2 e2 + 2 e3 + e4) / 6 and the position change dt^2 (e1 + e2 + e3) / 6 (with
    e2 = e3). These values make both exact for the transient, whose time constant is shorter than a
    sample, through its moments m0 = int_0^dt e / dt and m1 = int_0^dt (dt - s) e / dt^2, both
    exp(-t0 / tau) phi_k(-dt / tau):
        e1 = e(t0),  e2 = e3 = 3 m1 - e1 / 2,  e4 = 6 m0 - 12 m1 + e1.
    For a polynomial of degree <= 2 they are its values at the RK4 nodes, so the method keeps its
    order; sampling exp(-t / tau) at the nodes instead gives a large quadrature error. See
    docs/machine-model.md, Integrator."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    base = np.exp(-t0 / tau)
    z = -dt / tau
    m0, m1 = base * _phi(1, z), base * _phi(2, z)
    e1 = base
    e2 = 3.0 * m1 - 0.5 * e1
    return e1, e2, e2, 6.0 * m0 - 12.0 * m1 + e1


@nb.njit(**_JIT)
def _produced_force(f_cmd, f_start, tau, t_rel, out):
    decay = np.exp(-t_rel / tau) if tau > 0.0 else 0.0
    for i in range(6):
        out[i] = f_cmd[i] + (f_start[i] - f_cmd[i]) * decay


@nb.njit(**_JIT)
def _stiffness_substeps(plant, work, ldot, h_sample, min_sub):
    """Sub-steps: min_sub times the number that keeps RK4 stable against the stiff smoothed dry
    friction (so doubling min_sub halves every step). With the friction slopes d_i (N s/m) and
    Y = L^-1 J^T (M = L L^T), the stiff eigenvalues are those of C = D^1/2 Y^T Y D^1/2, bounded by
    its largest absolute row sum (Gershgorin), from the mechanics in work. See docs/machine-model.md,
    Integrator."""
    viscous, coulomb, static, v_sign, dry_on, stribeck_on = plant[0], plant[1], plant[2], plant[4], plant[5], plant[6]
    if not dry_on:
        return min_sub
    lower, jac, col = work[8], work[2], work[4]
    for r in range(6):
        for c in range(6):
            lower[r, c] = work[0][r, c]
    _cholesky_factor(lower)
    y = work[10]
    slopes = work[3]
    for i in range(6):
        for k in range(6):
            col[k] = jac[i, k]
        _forward_substitute(lower, col, y[i])
        peak = static[i] if stribeck_on else coulomb[i]
        x = min(abs(ldot[i]) / v_sign, 30.0)
        slopes[i] = np.sqrt(viscous[i] + peak / v_sign / np.cosh(x) ** 2)
    lam = 0.0
    for i in range(6):
        row = 0.0
        for j in range(6):
            g = 0.0
            for k in range(6):
                g += y[i, k] * y[j, k]
            row += abs(g) * slopes[i] * slopes[j]
        lam = max(lam, row)
    return min_sub * max(1, int(np.ceil(h_sample * lam / RK4_STABLE_STEP)))


@nb.njit(**_JIT)
def closed_loop(params, plant, ctrl, ref_len, ref_vel, feedforward, gain_matrix, len_noise, force_noise,
                disturbance, carry, n_start, n_stop, out_pose, out_twist, out_len, out_ldot, out_fcmd, out_fmean,
                out_meas, out_acc, out_sub, out_sat):
    """Run the sampled closed loop over samples n_start .. n_stop - 1 of N. Returns (status, sample).

    carry (30,) holds what passes from one sample to the next, so that a run can be made in chunks:
    [0:12] pose and twist, [12:18] produced force, [18:24] filtered rate, [24:30] last reading.
    Before sample 0 set carry[0:6] to the initial pose and the rest to 0; the first sample starts
    the produced force at its command and the rate filter at the first reading.

    ctrl = (T, min_sub, adaptive, kp, kd, filt_a, quant, force_max, lo, hi, use_gain_matrix).
    The force command at sample k is ff_k + G_k (kp e_k + kd e_dot_k), G_k = I (decentralised PD) or
    the strut-space mass matrix along the reference (computed-force feedback); e = ref - measured,
    e_dot = ref_vel - low-pass filtered difference of the measured length. out_acc receives the twist
    derivative at each sample (with that sample's command). out_fmean is the produced
    force averaged over the hold interval [t_k, t_k + T) (what a current sensor integrates). The
    equations: docs/machine-model.md, Closed loop.
    """
    (h, min_sub, adaptive, kp, kd, filt_a, quant, force_max, lo, hi, use_gain) = ctrl
    tau = plant[7]
    n_samples = ref_len.shape[0]
    state = carry[0:12].copy()
    k1, k2, k3, k4, tmp = np.empty(12), np.empty(12), np.empty(12), np.empty(12), np.empty(12)
    work = (np.empty((6, 6)), np.empty(6), np.empty((6, 6)), np.empty(6), np.empty(6), np.empty(6),
            np.zeros(6), scratch(), np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6)))
    lengths, ldot = np.empty(6), np.empty(6)
    f_cmd, f_end, e, ed, meas = np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    f_start, v_filt, y_prev = carry[12:18].copy(), carry[18:24].copy(), carry[24:30].copy()
    mean_factor = tau / h * (1.0 - np.exp(-h / tau)) if tau > 0.0 else 0.0
    for n in range(n_start, n_stop):
        # Sense: true strut lengths of the current state, then Hall readings.
        _mechanics(params, plant, state, work, lengths, ldot)
        for i in range(6):
            if not np.isfinite(lengths[i]) or not np.isfinite(ldot[i]):
                return STATUS_NONFINITE, n
            if lengths[i] < lo or lengths[i] > hi:
                return STATUS_STROKE, n
            y = lengths[i] + len_noise[n, i]
            if quant > 0.0:
                y = np.round(y / quant) * quant
            meas[i] = y
            if n == 0:
                y_prev[i] = y
            v_filt[i] = filt_a * v_filt[i] + (1.0 - filt_a) * (y - y_prev[i]) / h
            y_prev[i] = y
            e[i] = ref_len[n, i] - y
            ed[i] = ref_vel[n, i] - v_filt[i]
        for i in range(6):
            u = feedforward[n, i]
            if use_gain:
                for j in range(6):
                    u += gain_matrix[n, i, j] * (kp * e[j] + kd * ed[j])
            else:
                u += kp * e[i] + kd * ed[i]
            sat = False
            if u > force_max:
                u, sat = force_max, True
            elif u < -force_max:
                u, sat = -force_max, True
            f_cmd[i] = u
            out_sat[n, i] = sat
        if n == 0:
            for i in range(6):
                f_start[i] = f_cmd[i]
        for k in range(6):
            out_pose[n, k] = state[k]
            out_twist[n, k] = state[6 + k]
        for i in range(6):
            out_len[n, i] = lengths[i]
            out_ldot[n, i] = ldot[i]
            out_fcmd[n, i] = f_cmd[i]
            out_fmean[n, i] = f_cmd[i] + (f_start[i] - f_cmd[i]) * mean_factor + force_noise[n, i]
            out_meas[n, i] = meas[i]
        # Integrate to the next sample.
        n_sub = min_sub
        if adaptive:
            n_sub = _stiffness_substeps(plant, work, ldot, h, min_sub)
        out_sub[n] = n_sub
        d0 = disturbance[n]
        d1 = disturbance[n + 1] if n + 1 < n_samples else disturbance[n]
        dt = h / n_sub
        for s in range(n_sub):
            t0 = s * dt
            e1, e2, e3, e4 = lag_stage_values(t0, dt, tau)
            if s > 0:
                _mechanics(params, plant, state, work, lengths, ldot)
            _derivative(plant, state, t0, e1, f_cmd, f_start, d0, d1, h, k1, lengths, ldot, work)
            if s == 0:
                for j in range(6):
                    out_acc[n, j] = k1[6 + j]
            for j in range(12):
                tmp[j] = state[j] + 0.5 * dt * k1[j]
            _mechanics(params, plant, tmp, work, lengths, ldot)
            _derivative(plant, tmp, t0 + 0.5 * dt, e2, f_cmd, f_start, d0, d1, h, k2, lengths, ldot, work)
            for j in range(12):
                tmp[j] = state[j] + 0.5 * dt * k2[j]
            _mechanics(params, plant, tmp, work, lengths, ldot)
            _derivative(plant, tmp, t0 + 0.5 * dt, e3, f_cmd, f_start, d0, d1, h, k3, lengths, ldot, work)
            for j in range(12):
                tmp[j] = state[j] + dt * k3[j]
            _mechanics(params, plant, tmp, work, lengths, ldot)
            _derivative(plant, tmp, t0 + dt, e4, f_cmd, f_start, d0, d1, h, k4, lengths, ldot, work)
            for j in range(12):
                state[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        _produced_force(f_cmd, f_start, tau, h, f_end)
        for i in range(6):
            f_start[i] = f_end[i]
    carry[0:12] = state
    carry[12:18] = f_start
    carry[18:24] = v_filt
    carry[24:30] = y_prev
    return STATUS_OK, n_stop


@nb.njit(**_JIT)
def open_loop(params, plant, stage_forces, state0, dt, out_states):
    """Integrate the truth plant with prescribed strut forces, no controller: RK4 steps of dt (s),
    stage_forces (n_steps, 4, 6) N the motor forces at the four RK4 stages of each step (the lag and
    the disturbance are not applied). out_states (n_steps + 1, 12) receives pose and twist."""
    state = state0.copy()
    k = (np.empty(12), np.empty(12), np.empty(12), np.empty(12))
    tmp = np.empty(12)
    work = (np.empty((6, 6)), np.empty(6), np.empty((6, 6)), np.empty(6), np.empty(6), np.empty(6),
            np.zeros(6), scratch(), np.empty((6, 6)))
    lengths, ldot, zero = np.empty(6), np.empty(6), np.zeros(6)
    stage_offsets = (0.0, 0.5, 0.5, 1.0)
    out_states[0] = state
    for n in range(stage_forces.shape[0]):
        for st in range(4):
            for j in range(12):
                tmp[j] = state[j] + (stage_offsets[st] * dt * k[st - 1][j] if st > 0 else 0.0)
            _mechanics(params, plant, tmp, work, lengths, ldot)
            _derivative(plant, tmp, 0.0, 0.0, stage_forces[n, st], zero, zero, zero, dt, k[st], lengths, ldot, work)
        for j in range(12):
            state[j] += dt / 6.0 * (k[0][j] + 2.0 * k[1][j] + 2.0 * k[2][j] + k[3][j])
        out_states[n + 1] = state
    return out_states
