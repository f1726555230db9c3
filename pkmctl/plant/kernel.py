"""Compiled closed-loop step of the truth plant: sampled controller with zero-order hold, RK4
sub-steps of the task-space forward dynamics between samples (SI units throughout).

State: pose (6,) (position m, roll-pitch-yaw rad), twist (6,) (v m/s, omega rad/s, world), then the
actuators' continuous states. Between samples the force command is held; what each actuator makes
of it (its lag, friction, ripple...) is the actuator kind's (`pkmctl.plant.actuators`), the command
from the errors the control law's (`pkmctl.plant.control_laws`). Every parameter and state is a
NamedTuple read by name. The equations: docs/machine-model.md, Truth plant, Closed loop and
Integrator. A machine's safety functions (its monitors and the controlled stop a trip starts) run
in the same loop (`SafetyParams`, docs/safety.md).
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

STATUS_OK, STATUS_NONFINITE, STATUS_STROKE, STATUS_STOPPED = 0, 1, 2, 3
RK4_STABLE_STEP = 2.5  # |h lambda| kept below this (RK4's real-axis limit is 2.785)
# The safety monitors, in the order they are evaluated (a trip names the first; its code is index + 1).
MONITORS = ("strut_path_error", "platform_position_error", "platform_angle_error", "strut_speed",
            "valve_saturation", "chamber_pressure", "supply_pressure")
# SafetyParams.state: tripped, trip sample, monitor code, strut (0: platform), value, threshold, stop
# complete, samples run, end of the hold (s after the trip), duration of the return (s), then per
# strut (6 each) the reference length and rate at the trip, the hold length, the saturated samples.
TRIPPED, TRIP_SAMPLE, MONITOR, STRUT, VALUE, BOUND, COMPLETE, END, HOLD_END, RETURN_TIME = range(10)
START_LENGTH, START_RATE, HOLD_LENGTH, SATURATED = 10, 16, 22, 28
SAFETY_STATE_SIZE = 34
QUINTIC_ACCELERATION, QUINTIC_SPEED = 10.0 / np.sqrt(3.0), 1.875  # peaks of s'' and s' of 10t^3 - 15t^4 + 6t^5


class LoopParams(NamedTuple):
    """The sampled loop's numbers: sample time s, RK4 sub-steps per sample (at least) and whether
    they adapt to the stiffness, the rate filter's pole (1), the length quantisation step m (0:
    none), the force limit N, the stroke m, the cardan joints' viscous friction N m s/rad, and a
    sensor fault: the length sensor of strut `sensor_strut` (0-based; -1: none) reading 0 (or,
    `sensor_frozen`, its last reading) over [sensor_start, sensor_end) s."""

    sample_time: float
    min_substeps: int
    adaptive: bool
    rate_filter: float
    quantisation: float
    force_max: float
    stroke_min: float
    stroke_max: float
    cardan_viscous: float
    sensor_strut: int = -1
    sensor_frozen: bool = False
    sensor_start: float = 0.0
    sensor_end: float = 0.0


class SafetyParams(NamedTuple):
    """The control unit's monitors and controlled stop (`pkmctl.machine.machine.Safety`), in the
    kernel's numbers: thresholds (inf, or -inf for a minimum: not watched) of the strut error m, the
    platform position m and angle rad errors (strut errors through `inverse_jacobian` (N, 6, 6) of
    the reference), the measured strut speed m/s, the saturated samples in a row, the measured
    chamber pressures Pa (p_A at x[pressure_a], p_B 6 further, with `pressure_noise` (N', 12) Pa;
    pressure_a -1: none) and the supply pressure Pa (hold[supply_index]; -1: none). The stop: the
    home lengths (6,) m, deceleration m/s^2, dwell s, return speed m/s, home tolerance m, rest speed
    m/s, for at most `stop_samples` samples; the law and the feedforward read their rows from
    `reference_samples` on during the stop (the home pose at rest). `state` (SAFETY_STATE_SIZE,)
    starts at zero and records the trip and the stop."""

    enabled: bool
    strut_error: float
    platform_position: float
    platform_angle: float
    speed: float
    saturation_samples: int
    pressure_min: float
    pressure_max: float
    supply_min: float
    pressure_a: int
    supply_index: int
    pressure_noise: np.ndarray
    inverse_jacobian: np.ndarray
    home_lengths: np.ndarray
    deceleration: float
    dwell: float
    return_speed: float
    home_tolerance: float
    rest_speed: float
    stop_samples: int
    reference_samples: int
    state: np.ndarray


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
    whether the command was clipped (N, 6), the actuators' continuous states at the sample
    (N, state_size), and the strut reference the controller tracked (N, 6) m (the controlled stop's
    after a trip)."""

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
    reference: np.ndarray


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
def _cholesky_solve(a, b, out, factored=False):
    """Solve a x = b for symmetric positive definite a (6, 6); a is overwritten by its factor
    (`factored`: its lower triangle already holds it)."""
    if not factored:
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
                work, factored=False):
    """State derivative at RK4 stage `stage`, t_rel s into the sample, from the mechanics in work
    at this state (overwrites M by its Cholesky factor; `factored`: work[0] holds it already; the
    attitude's cosines and sines are the mechanics'): the actuators' strut forces plus the
    exogenous force, interpolated over the sample."""
    mass, bias, jac, f_net, rhs, acc = work[0], work[1], work[2], work[3], work[4], work[5]
    twist, x = state[6:12], state[12:]
    actuators.strut_force(actuator, hold, x, f_cmd, weights, stage, lengths, ldot, f_net)
    w = t_rel / h_sample
    for i in range(6):
        f_net[i] += (1.0 - w) * dist0[i] + w * dist1[i]
    for k in range(6):
        s = -bias[k]
        for i in range(6):
            s += jac[i, k] * f_net[i]
        rhs[k] = s
    _cholesky_solve(mass, rhs, acc, factored)
    trig = work[7][5]
    cp, sp, cy, sy = trig[0, 1], trig[1, 1], trig[0, 2], trig[1, 2]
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
    in work. M's Cholesky factor is left in work[0] (the first stage's solve uses it): returns the
    sub-steps and whether it is there."""
    slopes = work[3]
    if not actuators.rate_slopes(actuator, ldot, slopes):
        return min_sub, False
    lower, jac, col, gram, y = work[0], work[2], work[4], work[8], work[9]
    _cholesky_factor(lower)
    for i in range(6):
        for k in range(6):
            col[k] = jac[i, k]
        _forward_substitute(lower, col, y[i])
    for i in range(6):  # Y^T Y, symmetric: each entry once
        for j in range(i, 6):
            g = 0.0
            for k in range(6):
                g += y[i, k] * y[j, k]
            gram[i, j] = g
            gram[j, i] = g
    lam = 0.0
    for i in range(6):
        row = 0.0
        for j in range(6):
            row += abs(gram[i, j]) * slopes[i] * slopes[j]
        lam = max(lam, row)
    return min_sub * max(1, int(np.ceil(h_sample * lam / RK4_STABLE_STEP))), True


@nb.njit(**_JIT)
def _trip(st, code, strut, value, bound):
    """Record the first monitor that trips at this sample (later ones are not recorded); every
    argument a float, so that one version is compiled."""
    if st[TRIPPED] == 0.0:
        st[TRIPPED], st[MONITOR], st[STRUT], st[VALUE], st[BOUND] = 1.0, code, strut, value, bound


@nb.njit(**_JIT)
def _monitor(safety, n, r_len, meas, v_filt, x, hold, ep):
    """Evaluate every monitor at sample n on what the controller measures (ep (6,): scratch); True
    when one trips."""
    st = safety.state
    for i in range(6):
        err = abs(r_len[i] - meas[i])
        if err > safety.strut_error:
            _trip(st, 1.0, i + 1.0, err, safety.strut_error)
    for k in range(6):
        v = 0.0
        for i in range(6):
            v += safety.inverse_jacobian[n, k, i] * (r_len[i] - meas[i])
        ep[k] = v
    position = np.sqrt(ep[0] * ep[0] + ep[1] * ep[1] + ep[2] * ep[2])
    angle = np.sqrt(ep[3] * ep[3] + ep[4] * ep[4] + ep[5] * ep[5])
    if position > safety.platform_position:
        _trip(st, 2.0, 0.0, position, safety.platform_position)
    if angle > safety.platform_angle:
        _trip(st, 3.0, 0.0, angle, safety.platform_angle)
    for i in range(6):
        if abs(v_filt[i]) > safety.speed:
            _trip(st, 4.0, i + 1.0, abs(v_filt[i]), safety.speed)
    for i in range(6):
        if st[SATURATED + i] > safety.saturation_samples:
            _trip(st, 5.0, i + 1.0, st[SATURATED + i], float(safety.saturation_samples))
    if safety.pressure_a >= 0:
        for c in range(2):
            for i in range(6):
                p = x[safety.pressure_a + 6 * c + i] + safety.pressure_noise[n, 6 * c + i]
                if p < safety.pressure_min:
                    _trip(st, 6.0, i + 1.0, p, safety.pressure_min)
                elif p > safety.pressure_max:
                    _trip(st, 6.0, i + 1.0, p, safety.pressure_max)
    if safety.supply_index >= 0 and n > 0 and hold[safety.supply_index] < safety.supply_min:
        _trip(st, 7.0, 0.0, hold[safety.supply_index], safety.supply_min)
    if st[TRIPPED] == 0.0:
        return False
    st[TRIP_SAMPLE] = n
    return True


@nb.njit(**_JIT)
def _stop_plan(safety, h, r_len, r_vel):
    """The controlled stop from the reference (r_len m, r_vel m/s) at the trip: each strut to rest
    at the deceleration, the hold, then a quintic to home within the deceleration and return speed."""
    st, a = safety.state, safety.deceleration
    braking = 0.0
    for i in range(6):
        st[START_LENGTH + i], st[START_RATE + i] = r_len[i], r_vel[i]
        st[HOLD_LENGTH + i] = r_len[i] + r_vel[i] * abs(r_vel[i]) / (2.0 * a)
        braking = max(braking, abs(r_vel[i]) / a)
    st[HOLD_END] = braking + safety.dwell
    duration = h
    for i in range(6):
        d = abs(safety.home_lengths[i] - st[HOLD_LENGTH + i])
        duration = max(duration, np.sqrt(QUINTIC_ACCELERATION * d / a), QUINTIC_SPEED * d / safety.return_speed)
    st[RETURN_TIME] = duration


@nb.njit(**_JIT)
def _stop_reference(safety, ts, r_len, r_vel):
    """The stop's strut reference (m, m/s) ts s after the trip."""
    st, a = safety.state, safety.deceleration
    hold_end, duration = st[HOLD_END], st[RETURN_TIME]
    for i in range(6):
        v0 = st[START_RATE + i]
        if ts < abs(v0) / a:
            brake = a if v0 > 0.0 else -a
            r_len[i] = st[START_LENGTH + i] + v0 * ts - 0.5 * brake * ts * ts
            r_vel[i] = v0 - brake * ts
        elif ts < hold_end:
            r_len[i], r_vel[i] = st[HOLD_LENGTH + i], 0.0
        elif ts < hold_end + duration:
            tau = (ts - hold_end) / duration
            d = safety.home_lengths[i] - st[HOLD_LENGTH + i]
            r_len[i] = st[HOLD_LENGTH + i] + d * tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau)
            r_vel[i] = d * 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / duration
        else:
            r_len[i], r_vel[i] = safety.home_lengths[i], 0.0


@nb.njit(**_JIT)
def _stop_complete(safety, ts, meas, v_filt):
    """Whether the stop's return is over and every measured strut is at rest at home."""
    st = safety.state
    if ts < st[HOLD_END] + st[RETURN_TIME]:
        return False
    for i in range(6):
        if abs(meas[i] - safety.home_lengths[i]) > safety.home_tolerance or abs(v_filt[i]) > safety.rest_speed:
            return False
    return True


@nb.njit(**_JIT)
def _work():
    """Scratch of the loop: M, bias, J, net force, rhs, acceleration, zero twist_dot, the dynamics'
    blocks, and the sub-step rule's Gram matrix and Y = L^-1 J^T (6, 6)."""
    return (np.empty((6, 6)), np.empty(6), np.empty((6, 6)), np.empty(6), np.empty(6), np.empty(6),
            np.zeros(6), scratch(), np.empty((6, 6)), np.empty((6, 6)))


@nb.njit(**_JIT)
def closed_loop(body, actuator, law, loop, safety, ref_len, ref_vel, feedforward, len_noise, force_noise, disturbance,
                carry, n_start, n_stop, out):
    """Run the sampled closed loop over samples n_start .. n_stop - 1 of N into `out` (LoopSignals);
    `carry` (LoopCarry) is updated. Returns (status, sample).

    body: BodyParams of the truth model; actuator: the actuator kind's NamedTuple; law: the control
    law's NamedTuple; loop: LoopParams; safety: SafetyParams. The first sample starts the actuators
    from its command and the rate filter at the first reading. The command at sample k is the law's
    (from e = ref - measured and e_dot = ref_vel - low-pass filtered difference of the measured
    length), clipped at the force limit. out.twist_dot receives the twist derivative at each sample
    (with that sample's command). The equations: docs/machine-model.md, Closed loop.

    With the safety monitors enabled, a monitor that trips starts the controlled stop at that
    sample (docs/safety.md), and the call returns STATUS_STOPPED with the samples it ran: at
    n_stop, or earlier when the stop is complete, has lasted `safety.stop_samples` or a strut
    reaches its stroke's end (then safety.state[END] is the samples run). The caller continues a
    stop that is none of these into the rows of `out` beyond N.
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
    r_len, r_vel = np.empty(6), np.empty(6)
    v_filt, y_prev = carry.rate_filter.copy(), carry.last_reading.copy()
    st = safety.state
    n_run = n_stop
    for n in range(n_start, n_stop):
        stopping = st[TRIPPED] > 0.0
        if stopping and n - st[TRIP_SAMPLE] >= safety.stop_samples:  # the time limit: the stop ends here
            st[END], n_run = n, n
            break
        t = n * h
        m = n if not stopping else safety.reference_samples + n - int(st[TRIP_SAMPLE])  # the law's row
        # Sense: true strut lengths of the current state, then Hall readings.
        _mechanics(body, loop.cardan_viscous, state, work, lengths, ldot)
        for i in range(6):
            if not np.isfinite(lengths[i]) or not np.isfinite(ldot[i]):
                return STATUS_NONFINITE, n
            if lengths[i] < loop.stroke_min or lengths[i] > loop.stroke_max:
                if stopping:  # the stop ends here, incomplete
                    st[END] = n
                    return STATUS_STOPPED, n
                return STATUS_STROKE, n
            y = lengths[i] + len_noise[n, i]
            if loop.quantisation > 0.0:
                y = np.round(y / loop.quantisation) * loop.quantisation
            if i == loop.sensor_strut and loop.sensor_start <= t < loop.sensor_end:
                y = y_prev[i] if loop.sensor_frozen else 0.0
            meas[i] = y
            if n == 0:
                y_prev[i] = y
            v_filt[i] = loop.rate_filter * v_filt[i] + (1.0 - loop.rate_filter) * (y - y_prev[i]) / h
            y_prev[i] = y
        if stopping:
            _stop_reference(safety, t - st[TRIP_SAMPLE] * h, r_len, r_vel)
        else:
            for i in range(6):
                r_len[i] = ref_len[n, i]
                r_vel[i] = ref_vel[n, i]
            if safety.enabled and _monitor(safety, n, r_len, meas, v_filt, state[12:], hold, work[3]):
                _stop_plan(safety, h, r_len, r_vel)  # the stop starts from this reference, at this sample
                stopping = True
                m = safety.reference_samples
        for i in range(6):
            e[i] = r_len[i] - meas[i]
            ed[i] = r_vel[i] - v_filt[i]
        control_laws.command(law, m, e, ed, feedforward[m], state[12:], f_cmd)
        for i in range(6):
            sat = False
            if f_cmd[i] > loop.force_max:
                f_cmd[i], sat = loop.force_max, True
            elif f_cmd[i] < -loop.force_max:
                f_cmd[i], sat = -loop.force_max, True
            out.saturated[n, i] = sat
            if safety.enabled:
                st[SATURATED + i] = st[SATURATED + i] + 1.0 if sat else 0.0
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
            out.reference[n, i] = r_len[i]
        for j in range(size - 12):
            out.actuator_state[n, j] = state[12 + j]
        # Integrate to the next sample.
        n_sub, factored = loop.min_substeps, False
        if loop.adaptive:
            n_sub, factored = _stiffness_substeps(actuator, work, ldot, h, loop.min_substeps)
        out.substeps[n] = n_sub
        d0 = disturbance[n]
        d1 = disturbance[n + 1] if n + 1 < n_samples else disturbance[n]
        dt = h / n_sub
        for s in range(n_sub):
            t0 = s * dt
            actuators.substep_begin(actuator, hold, t0, dt, weights)
            for st_ in range(4):
                if st_ == 0:
                    if s > 0:
                        _mechanics(body, loop.cardan_viscous, state, work, lengths, ldot)
                    for j in range(size):
                        tmp[j] = state[j]
                else:
                    for j in range(size):
                        tmp[j] = state[j] + RK4_NODES[st_] * dt * stages[st_ - 1, j]
                    _mechanics(body, loop.cardan_viscous, tmp, work, lengths, ldot)
                _derivative(actuator, hold, tmp, st_, weights, t0 + RK4_NODES[st_] * dt, f_cmd, d0, d1, h,
                            stages[st_], lengths, ldot, work, factored and s == 0 and st_ == 0)
            if s == 0:
                for j in range(6):
                    out.twist_dot[n, j] = stages[0, 6 + j]
            for j in range(size):
                state[j] += dt / 6.0 * (stages[0, j] + 2.0 * stages[1, j] + 2.0 * stages[2, j] + stages[3, j])
        actuators.sample_end(actuator, hold, state[12:], f_cmd, h)
        if stopping and _stop_complete(safety, t - st[TRIP_SAMPLE] * h, meas, v_filt):
            st[COMPLETE], st[END] = 1.0, n + 1
            n_run = n + 1
            break
    for j in range(size):
        carry.state[j] = state[j]
    for j in range(hold.shape[0]):
        carry.hold[j] = hold[j]
    for i in range(6):
        carry.rate_filter[i] = v_filt[i]
        carry.last_reading[i] = y_prev[i]
    if st[TRIPPED] > 0.0:
        return STATUS_STOPPED, n_run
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
