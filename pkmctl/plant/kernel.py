"""Compiled closed-loop step of the truth plant: sampled controller with zero-order hold, RK4
sub-steps of the task-space forward dynamics between samples (SI units throughout).

State: pose (6,) (position m, roll-pitch-yaw rad), twist (6,) (v m/s, omega rad/s, world), then the
actuators' continuous states. Between samples the force command is held; what each actuator makes
of it (its lag, friction, ripple...) is the actuator kind's (`pkmctl.plant.actuators`), the command
from the errors the control law's (`pkmctl.plant.control_laws`). Every parameter and state is a
NamedTuple read by name. The equations: docs/machine-model.md, Truth plant, Closed loop and
Integrator.
"""
from __future__ import annotations

import functools
import types
from types import SimpleNamespace
from typing import NamedTuple

import numba as nb
import numpy as np

from pkmctl.machine.dynamics import generalised_force, scratch
from pkmctl.plant import actuators, control_laws

_JIT = dict(cache=True, nogil=True, error_model="numpy")
# Helpers of the loop are inlined into it: a call that passes the parameter tuples' arrays costs
# more than the arithmetic of a stage. The loop holds one copy of each (the RK4 stages are a loop).
_INLINE = dict(_JIT, inline="always")
RK4_NODES = (0.0, 0.5, 0.5, 1.0)  # stage times as fractions of the step

STATUS_OK, STATUS_NONFINITE, STATUS_STROKE = 0, 1, 2
RK4_STABLE_STEP = 2.5  # |h lambda| kept below this (RK4's real-axis limit is 2.785)


class LoopParams(NamedTuple):
    """The sampled loop's numbers: sample time s, RK4 sub-steps per sample (at least) and whether
    they adapt to the stiffness, the rate filter's pole (1), the length quantisation step m (0:
    none), the force limit N, the stroke m, and the cardan joints' viscous friction N m s/rad."""

    sample_time: float
    min_substeps: int
    adaptive: bool
    rate_filter: float
    quantisation: float
    force_max: float
    stroke_min: float
    stroke_max: float
    cardan_viscous: float


class LoopCarry(NamedTuple):
    """What passes from one sample to the next, so that a run can be made in chunks: the integrated
    state (12 + actuator states), the actuators' hold state, the filtered rate (6,) m/s and the last
    length reading (6,) m. Before sample 0: state[0:6] the initial pose, the rest 0."""

    state: np.ndarray
    hold: np.ndarray
    rate_filter: np.ndarray
    last_reading: np.ndarray


class LoopSignals(NamedTuple):
    """The kernel's outputs per sample: pose, twist (N, 6), true strut lengths and rates (N, 6),
    force command after the limit (N, 6), the force sensor's reading with its noise (N, 6),
    measured lengths (N, 6), the twist derivative under the sample's command (N, 6), sub-steps (N,),
    whether the command was clipped (N, 6), and the actuators' continuous states at the sample
    (N, state_size)."""

    pose: np.ndarray
    twist: np.ndarray
    lengths: np.ndarray
    rates: np.ndarray
    command: np.ndarray
    sensed_force: np.ndarray
    measured_lengths: np.ndarray
    twist_dot: np.ndarray
    substeps: np.ndarray
    saturated: np.ndarray
    actuator_state: np.ndarray


@nb.njit(**_INLINE)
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


@nb.njit(**_INLINE)
def _forward_substitute(lower, b, out):
    """out = L^-1 b."""
    for i in range(6):
        s = b[i]
        for k in range(i):
            s -= lower[i, k] * out[k]
        out[i] = s / lower[i, i]


@nb.njit(**_INLINE)
def _cholesky_solve(a, b, out):
    """Solve a x = b for symmetric positive definite a (6, 6); a is overwritten by its factor."""
    _cholesky_factor(a)
    _forward_substitute(a, b, out)
    for i in range(5, -1, -1):
        s = out[i]
        for k in range(i + 1, 6):
            s -= a[k, i] * out[k]
        out[i] = s / a[i, i]


@nb.njit(**_INLINE)
def _mechanics(body, cardan_viscous, state, work, lengths, ldot):
    """Mass matrix, bias and Jacobian of the state into work[0:3]; strut lengths and rates (6,)."""
    mass, bias, jac = work[0], work[1], work[2]
    twist = state[6:12]
    generalised_force(body, state[:6], twist, work[6], cardan_viscous, True, mass, bias, jac, lengths, work[7])
    for i in range(6):
        v = 0.0
        for k in range(6):
            v += jac[i, k] * twist[k]
        ldot[i] = v


@nb.njit(**_INLINE)
def _derivative(actuator, hold, state, stage, weights, t_rel, f_cmd, dist0, dist1, h_sample, deriv, lengths, ldot,
                work):
    """State derivative at RK4 stage `stage`, t_rel s into the sample, from the mechanics in work
    (overwrites M): the actuators' strut forces plus the exogenous force, interpolated over the sample."""
    mass, bias, jac, f_net, rhs, acc = work[0], work[1], work[2], work[3], work[4], work[5]
    pose, twist, x = state[:6], state[6:12], state[12:]
    actuators.strut_force(actuator, hold, x, f_cmd, weights, stage, lengths, ldot, f_net)
    w = t_rel / h_sample
    for i in range(6):
        f_net[i] += (1.0 - w) * dist0[i] + w * dist1[i]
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
    actuators.state_derivative(actuator, hold, x, f_cmd, lengths, ldot, deriv[12:])


@nb.njit(**_INLINE)
def _stiffness_substeps(actuator, work, ldot, h_sample, min_sub):
    """Sub-steps: min_sub times the number that keeps RK4 stable against the stiff force-rate slope
    of the actuators (the smoothed dry friction), so doubling min_sub halves every step. With the
    slopes d_i (N s/m) and Y = L^-1 J^T (M = L L^T), the stiff eigenvalues are those of
    C = D^1/2 Y^T Y D^1/2, bounded by its largest absolute row sum (Gershgorin), from the mechanics
    in work. See docs/machine-model.md, Integrator."""
    slopes = work[3]
    if not actuators.rate_slopes(actuator, ldot, slopes):
        return min_sub
    lower, jac, col = work[8], work[2], work[4]
    for r in range(6):
        for c in range(6):
            lower[r, c] = work[0][r, c]
    _cholesky_factor(lower)
    y = work[10]
    for i in range(6):
        for k in range(6):
            col[k] = jac[i, k]
        _forward_substitute(lower, col, y[i])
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
def _work():
    """Scratch of the loop: M, bias, J, net force, rhs, acceleration, zero twist_dot, the dynamics'
    blocks, a Cholesky factor, and two (6, 6) spares."""
    return (np.empty((6, 6)), np.empty(6), np.empty((6, 6)), np.empty(6), np.empty(6), np.empty(6),
            np.zeros(6), scratch(), np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6)))


@nb.njit(**_JIT)
def closed_loop(body, actuator, law, loop, ref_len, ref_vel, feedforward, len_noise, force_noise, disturbance,
                carry, n_start, n_stop, out):
    """Run the sampled closed loop over samples n_start .. n_stop - 1 of N into `out` (LoopSignals);
    `carry` (LoopCarry) is updated. Returns (status, sample).

    body: BodyParams of the truth model; actuator: the actuator kind's NamedTuple; law: the control
    law's NamedTuple; loop: LoopParams. The first sample starts the actuators from its command and
    the rate filter at the first reading. The command at sample k is the law's (from
    e = ref - measured and e_dot = ref_vel - low-pass filtered difference of the measured length),
    clipped at the force limit. out.twist_dot receives the twist derivative at each sample (with that
    sample's command). The equations: docs/machine-model.md, Closed loop.
    """
    h = loop.sample_time
    n_samples = ref_len.shape[0]
    state = carry.state.copy()
    hold = carry.hold.copy()
    size = state.shape[0]
    stages, tmp = np.empty((4, size)), np.empty(size)
    work = _work()
    weights = np.zeros(4)
    lengths, ldot = np.empty(6), np.empty(6)
    f_cmd, e, ed, meas, sensed = np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    v_filt, y_prev = carry.rate_filter.copy(), carry.last_reading.copy()
    for n in range(n_start, n_stop):
        # Sense: true strut lengths of the current state, then Hall readings.
        _mechanics(body, loop.cardan_viscous, state, work, lengths, ldot)
        for i in range(6):
            if not np.isfinite(lengths[i]) or not np.isfinite(ldot[i]):
                return STATUS_NONFINITE, n
            if lengths[i] < loop.stroke_min or lengths[i] > loop.stroke_max:
                return STATUS_STROKE, n
            y = lengths[i] + len_noise[n, i]
            if loop.quantisation > 0.0:
                y = np.round(y / loop.quantisation) * loop.quantisation
            meas[i] = y
            if n == 0:
                y_prev[i] = y
            v_filt[i] = loop.rate_filter * v_filt[i] + (1.0 - loop.rate_filter) * (y - y_prev[i]) / h
            y_prev[i] = y
            e[i] = ref_len[n, i] - y
            ed[i] = ref_vel[n, i] - v_filt[i]
        control_laws.command(law, n, e, ed, feedforward[n], state[12:], f_cmd)
        for i in range(6):
            sat = False
            if f_cmd[i] > loop.force_max:
                f_cmd[i], sat = loop.force_max, True
            elif f_cmd[i] < -loop.force_max:
                f_cmd[i], sat = -loop.force_max, True
            out.saturated[n, i] = sat
        if n == 0:
            actuators.hold_start(actuator, hold, state[12:], f_cmd)
        actuators.sensed_force(actuator, hold, state[12:], f_cmd, h, sensed)
        for k in range(6):
            out.pose[n, k] = state[k]
            out.twist[n, k] = state[6 + k]
        for i in range(6):
            out.lengths[n, i] = lengths[i]
            out.rates[n, i] = ldot[i]
            out.command[n, i] = f_cmd[i]
            out.sensed_force[n, i] = sensed[i] + force_noise[n, i]
            out.measured_lengths[n, i] = meas[i]
        for j in range(size - 12):
            out.actuator_state[n, j] = state[12 + j]
        # Integrate to the next sample.
        n_sub = loop.min_substeps
        if loop.adaptive:
            n_sub = _stiffness_substeps(actuator, work, ldot, h, loop.min_substeps)
        out.substeps[n] = n_sub
        d0 = disturbance[n]
        d1 = disturbance[n + 1] if n + 1 < n_samples else disturbance[n]
        dt = h / n_sub
        for s in range(n_sub):
            t0 = s * dt
            actuators.substep_begin(actuator, hold, t0, dt, weights)
            for st in range(4):
                if st == 0:
                    if s > 0:
                        _mechanics(body, loop.cardan_viscous, state, work, lengths, ldot)
                    for j in range(size):
                        tmp[j] = state[j]
                else:
                    for j in range(size):
                        tmp[j] = state[j] + RK4_NODES[st] * dt * stages[st - 1, j]
                    _mechanics(body, loop.cardan_viscous, tmp, work, lengths, ldot)
                _derivative(actuator, hold, tmp, st, weights, t0 + RK4_NODES[st] * dt, f_cmd, d0, d1, h, stages[st],
                            lengths, ldot, work)
            if s == 0:
                for j in range(6):
                    out.twist_dot[n, j] = stages[0, 6 + j]
            for j in range(size):
                state[j] += dt / 6.0 * (stages[0, j] + 2.0 * stages[1, j] + 2.0 * stages[2, j] + stages[3, j])
        actuators.sample_end(actuator, hold, state[12:], f_cmd, h)
    for j in range(size):
        carry.state[j] = state[j]
    for j in range(hold.shape[0]):
        carry.hold[j] = hold[j]
    for i in range(6):
        carry.rate_filter[i] = v_filt[i]
        carry.last_reading[i] = y_prev[i]
    return STATUS_OK, n_stop


@nb.njit(**_JIT)
def open_loop(body, actuator, hold, cardan_viscous, stage_forces, state0, dt, out_states):
    """Integrate the truth plant with prescribed commands, no controller: RK4 steps of dt (s),
    stage_forces (n_steps, 4, 6) N the commands at the four RK4 stages of each step, made into
    strut forces by the actuators with the hold state `hold` and zero stage weights (for the direct
    drive: no current-loop lag); no disturbance. out_states (n_steps + 1, size) receives the state."""
    state = state0.copy()
    size = state.shape[0]
    k = (np.empty(size), np.empty(size), np.empty(size), np.empty(size))
    tmp = np.empty(size)
    work = _work()
    lengths, ldot, zero, weights = np.empty(6), np.empty(6), np.zeros(6), np.zeros(4)
    out_states[0] = state
    for n in range(stage_forces.shape[0]):
        for st in range(4):
            for j in range(size):
                tmp[j] = state[j] + (RK4_NODES[st] * dt * k[st - 1][j] if st > 0 else 0.0)
            _mechanics(body, cardan_viscous, tmp, work, lengths, ldot)
            _derivative(actuator, hold, tmp, st, weights, 0.0, stage_forces[n, st], zero, zero, dt, k[st], lengths,
                        ldot, work)
        for j in range(size):
            state[j] += dt / 6.0 * (k[0][j] + 2.0 * k[1][j] + 2.0 * k[2][j] + k[3][j])
        out_states[n + 1] = state
    return out_states


_KIND_GENERIC = ("_derivative", "_stiffness_substeps", "closed_loop", "open_loop")  # take a kind's parameters


@functools.cache
def _uncached() -> SimpleNamespace:
    """The kind-generic kernels again, compiled without numba's disk cache. Numba's cache index of a
    function records the argument types of every version it compiled, by the module of their class:
    a kind defined where another process cannot import it (a script, a test file) would make every
    later load of that index fail. pkmctl's own kinds use the cached kernels."""
    namespace = dict(globals())
    for name in _KIND_GENERIC:
        source = globals()[name].py_func
        namespace[name] = nb.njit(nogil=True, error_model="numpy")(
            types.FunctionType(source.__code__, namespace, name, source.__defaults__))
    return SimpleNamespace(closed_loop=namespace["closed_loop"], open_loop=namespace["open_loop"])


def kernels_for(*params: tuple) -> SimpleNamespace:
    """`closed_loop` and `open_loop` for these kind parameters (an actuator's, a control law's): the
    disk-cached ones when every kind is pkmctl's own, else ones compiled in this process."""
    if all(type(p).__module__.startswith("pkmctl.") for p in params):
        return SimpleNamespace(closed_loop=closed_loop, open_loop=open_loop)
    return _uncached()
