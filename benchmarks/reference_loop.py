"""A bare closed loop of the same model, for the real-time ratio of benchmarks/bench_simulate.py.

The least a closed-loop simulation of this model must do per 1 ms sample: decentralised PD on the
true strut lengths and rates (no sensors, no rate filter, no checks, no outputs but the pose), one
classical RK4 step of the rigid-body forward dynamics (pkmctl's generalised_force: mass matrix,
bias and Jacobian at every stage, M solved by Cholesky) with viscous and tanh-smoothed Coulomb
friction per strut, the whole run in one compiled call. Its time is the limit pkmctl's
`simulate_closed_loop` is measured against: the ratio says what the loop costs beyond the model.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from pkmctl.machine.dynamics import generalised_force, scratch
from pkmctl.plant.kernel import _cholesky_solve


@nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _derivative(body, x, stage, ref_len, ref_rate, gains, f_cmd, blk, mass, bias, jac, lengths, rates, rhs, acc, out):
    """out (12,): the state derivative at x; at stage 0 the PD command f_cmd is made first."""
    kp, kd, viscous, coulomb, v_sign = gains
    generalised_force(body, x[:6], x[6:12], np.zeros(6), 0.0, True, mass, bias, jac, lengths, blk)
    for i in range(6):
        v = 0.0
        for k in range(6):
            v += jac[i, k] * x[6 + k]
        rates[i] = v
    if stage == 0:
        for i in range(6):
            f_cmd[i] = kp * (ref_len[i] - lengths[i]) + kd * (ref_rate[i] - rates[i])
    for i in range(6):
        rates[i] = f_cmd[i] - viscous[i] * rates[i] - coulomb[i] * np.tanh(rates[i] / v_sign)  # strut force now
    for k in range(6):
        s = -bias[k]
        for i in range(6):
            s += jac[i, k] * rates[i]
        rhs[k] = s
    _cholesky_solve(mass, rhs, acc)
    cp, sp, cy, sy = np.cos(x[4]), np.sin(x[4]), np.cos(x[5]), np.sin(x[5])
    roll_dot = (cy * x[9] + sy * x[10]) / cp
    for k in range(3):
        out[k] = x[6 + k]
    out[3] = roll_dot
    out[4] = -sy * x[9] + cy * x[10]
    out[5] = x[11] + sp * roll_dot
    for k in range(6):
        out[6 + k] = acc[k]


@nb.njit(cache=True, nogil=True, error_model="numpy")
def run(body, ref_lengths, ref_rates, pose0, gains, h, poses):
    """Simulate len(ref_lengths) samples of h s from rest at pose0 (6,) under the PD and friction
    numbers gains = (kp N/m, kd N s/m, viscous (6,) N s/m, Coulomb (6,) N, tanh velocity m/s); poses (N, 6)
    receives the pose at each sample."""
    state, tmp, k = np.zeros(12), np.empty(12), np.empty((4, 12))
    for j in range(6):
        state[j] = pose0[j]
    blk, mass, bias, jac = scratch(), np.empty((6, 6)), np.empty(6), np.empty((6, 6))
    lengths, rates, rhs, acc, f_cmd = np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    nodes = (0.0, 0.5, 0.5, 1.0)
    for n in range(ref_lengths.shape[0]):
        for j in range(6):
            poses[n, j] = state[j]
        for st in range(4):
            for j in range(12):
                tmp[j] = state[j] + (nodes[st] * h * k[st - 1, j] if st > 0 else 0.0)
            _derivative(body, tmp, st, ref_lengths[n], ref_rates[n], gains, f_cmd, blk, mass, bias, jac, lengths,
                        rates, rhs, acc, k[st])
        for j in range(12):
            state[j] += h / 6.0 * (k[0, j] + 2.0 * k[1, j] + 2.0 * k[2, j] + k[3, j])
    return poses
