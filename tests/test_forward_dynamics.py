"""Forward dynamics of the hexapod (pkmctl.machine.dynamics.mass_matrix_and_bias and the plant
kernels in pkmctl.plant.kernel) against the independent reference (tests/reference/rigid_body.py:
energies by complex step, virtual work) and against the inverse dynamics:

- M is symmetric positive definite and is the kinetic energy's Hessian in twist coordinates;
- h at rest is the gradient of the potential energy; M twist_dot + h = J^T F_inverse_dynamics;
- the open-loop kernel driven by inverse-dynamics forces reproduces the motion (RK4, 4th order);
- along a closed-loop run, the change of T + V equals the work of the motor forces minus the
  viscous (strut and cardan) dissipation;
- the current-loop stage values are the RK4-consistent moments of the lag transient.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import integrate

from pkmctl.machine.dynamics import inverse_dynamics, mass_matrix_and_bias, pack
from pkmctl.machine.kinematics import (
    euler_rate_matrix,
    inverse_kinematics,
    pose_rates_to_twist,
    strut_lengths,
)
from pkmctl.plant import kernel
from pkmctl.plant.actuators.direct_drive import lag_stage_values
from pkmctl.plant.simulate import (
    RunSettings,
    effective_machine,
    reference_from_motion,
    simulate_closed_loop,
)
from pkmctl.trajectory import CircleSpec, generate
from tests.reference import rigid_body as rb

CARDAN_VISCOUS = 0.05  # N m s/rad per hinge, the preset's truth value
MODEL_EFFECTS_OFF = ("coulomb", "stribeck", "force_ripple", "cable_drag", "random_force", "current_loop")


def _pose_rates(pose: np.ndarray, twist: np.ndarray) -> np.ndarray:
    """Pose derivative (..., 6) for a twist: (v, E^-1 omega)."""
    pose, twist = np.atleast_2d(pose), np.atleast_2d(twist)
    e = euler_rate_matrix(pose[:, 3:])
    return np.concatenate([twist[:, :3], np.linalg.solve(e, twist[:, 3:, None])[..., 0]], axis=1)


def _linear_motion(pose: np.ndarray, twist: np.ndarray):
    """An analytic pose function through `pose` with velocity `twist` at t = 0 (reference input)."""
    rates = _pose_rates(pose, twist)[0]
    return lambda t: pose + t * rates


@pytest.fixture(scope="module", params=["nominal", "spread"])
def model_states(request, nominal, truth, sine_motion):
    """(model, [(pose, twist, twist_dot, pose_fn, t), ...]): 8 random admissible states of the
    nominal model and of the truth model with its per-leg spread."""
    model = nominal if request.param == "nominal" else truth
    assert request.param == "nominal" or np.ptp(truth.stator_mass) > 0
    rng = np.random.default_rng(31 if request.param == "nominal" else 32)
    states = []
    for k in range(8):
        motion, t = sine_motion(model.home_pose, 100 + k), float(rng.uniform(0.0, 10.0))
        lengths = rb.strut_lengths(model, motion(t))
        assert 0.5 < lengths.min() and lengths.max() < 1.0
        pose, twist, twist_dot = rb.platform_twist(motion, t)
        states.append((pose, twist, twist_dot, motion, t))
    return model, states


# ----------------------------------------------------------------------------- (a) mass matrix
def test_mass_matrix_spd_and_kinetic_energy(model_states):
    model, states = model_states
    poses = np.array([s[0] for s in states])
    twists = np.array([s[1] for s in states])
    mass, _, _ = mass_matrix_and_bias(model, poses, twists)
    for m, (pose, twist, _, motion, t) in zip(mass, states):
        np.testing.assert_allclose(m, m.T, rtol=0, atol=1e-14 * np.abs(m).max())
        eig = np.linalg.eigvalsh(m)
        assert eig.min() > 1e-3 * eig.max() > 0
        energy = rb.kinetic_energy(model, motion, t)
        assert energy > 0
        assert abs(0.5 * twist @ m @ twist - energy) <= 1e-10 * energy


def test_mass_matrix_by_polarisation_of_reference_energy(model_states):
    """Every entry of M from the reference kinetic energy: e_i^T M e_j = T(e_i + e_j) - T(e_i) - T(e_j)
    for unit twists (polarisation of the quadratic form)."""
    model, states = model_states
    for pose, *_ in states[:3]:
        def energy(tw, pose=pose):
            return rb.kinetic_energy(model, _linear_motion(pose, tw), 0.0)

        unit = np.eye(6)
        diag = np.array([energy(unit[i]) for i in range(6)])
        ref = np.diag(2.0 * diag)
        for i in range(6):
            for j in range(i + 1, 6):
                ref[i, j] = ref[j, i] = energy(unit[i] + unit[j]) - diag[i] - diag[j]
        mass = mass_matrix_and_bias(model, pose[None], np.zeros((1, 6)))[0][0]
        assert np.abs(mass - ref).max() <= 1e-10 * np.abs(ref).max(), np.abs(mass - ref).max()


# ----------------------------------------------------------------------------- (b) bias and EOM
def test_bias_at_rest_is_the_potential_gradient(model_states):
    """h(x, 0) . twist = dV/dt = grad_x V . x_dot for every twist, i.e. h(x, 0) = B^-T grad_x V with
    twist = B x_dot, B = diag(I, E): the generalised force that the struts hold against gravity
    (so +grad V; gravity's own generalised force is -grad V)."""
    model, states = model_states
    for pose, *_ in states:
        grad = np.array([rb.potential_energy(model, pose + 1j * 1e-30 * e).imag / 1e-30 for e in np.eye(6)])
        b = np.eye(6)
        b[3:, 3:] = euler_rate_matrix(pose[None, 3:])[0]
        expected = np.linalg.solve(b.T, grad)
        _, bias, jac = mass_matrix_and_bias(model, pose[None], np.zeros((1, 6)))
        assert np.abs(bias[0] - expected).max() <= 1e-12 * np.abs(expected).max()
        # the same load through the inverse dynamics at rest, and through the reference
        static = inverse_dynamics(model, pose[None], np.zeros((1, 6)), np.zeros((1, 6)))[0]
        np.testing.assert_allclose(jac[0].T @ static, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
        ref_static = rb.actuator_forces(model, lambda t, p=pose: p + 0 * t, 0.0)
        np.testing.assert_allclose(static, ref_static, rtol=0, atol=1e-10 * np.abs(ref_static).max())


@pytest.mark.parametrize("cardan", [0.0, CARDAN_VISCOUS])
def test_equations_of_motion_match_inverse_dynamics(model_states, cardan):
    """M(x) twist_dot + h(x, twist) = J(x)^T F with F from inverse_dynamics at the same state."""
    model, states = model_states
    poses, twists, twist_dots = (np.array([s[i] for s in states]) for i in range(3))
    mass, bias, jac = mass_matrix_and_bias(model, poses, twists, cardan_viscous=cardan)
    forces = inverse_dynamics(model, poses, twists, twist_dots, cardan_viscous=cardan)
    lhs = np.einsum("nij,nj->ni", mass, twist_dots) + bias
    rhs = np.einsum("nji,nj->ni", jac, forces)
    assert np.abs(lhs - rhs).max() <= 1e-10 * np.abs(rhs).max()
    np.testing.assert_allclose(jac, inverse_kinematics(poses, model).jacobian, rtol=0, atol=1e-14)


def test_cardan_friction_in_bias_dissipates_its_power(model_states):
    """twist . (h(c) - h(0)) = c sum (alpha_dot^2 + beta_dot^2): the cardan term of h is the viscous
    hinge torque mapped to twist coordinates (reference hinge rates by complex step)."""
    model, states = model_states
    poses, twists = np.array([s[0] for s in states]), np.array([s[1] for s in states])
    h_c = mass_matrix_and_bias(model, poses, twists, cardan_viscous=CARDAN_VISCOUS)[1]
    h_0 = mass_matrix_and_bias(model, poses, twists)[1]
    for k, (pose, twist, _, motion, t) in enumerate(states):
        expected = CARDAN_VISCOUS * np.sum(rb.cardan_rates(model, motion, t) ** 2)
        assert expected > 0
        assert abs(twist @ (h_c[k] - h_0[k]) - expected) <= 1e-10 * expected


# ----------------------------------------------------------------------------- (c) open loop
@pytest.fixture(scope="module")
def model_plant(machine):
    """The machine reduced to the modelled effects (rigid bodies with leg spread, viscous strut and
    cardan friction), its truth model and the drives' kernel parameters."""
    eff = effective_machine(machine, {"coulomb": False, "stribeck": False, "force_ripple": False,
                                      "cable_drag": False}, None)
    model = eff.truth_model
    return eff, model, eff.actuator.kernel_params(eff.home_lengths)


def _stage_forces(model, motion, n_steps: int, dt: float, cardan: float) -> np.ndarray:
    """Motor forces (n_steps, 4, 6) at the RK4 stage times t_n + (0, 1/2, 1/2, 1) dt: inverse
    dynamics plus the viscous strut friction that the plant subtracts."""
    t = (np.arange(n_steps)[:, None] * dt + np.array([0.0, 0.5, 0.5, 1.0]) * dt).ravel()
    pose, twist, twist_dot = motion(t), *pose_rates_to_twist(motion(t), motion.dot(t), motion.ddot(t))
    forces = inverse_dynamics(model, pose, twist, twist_dot, cardan_viscous=cardan)
    forces += model.viscous * inverse_kinematics(pose, model).rates(twist)
    return np.ascontiguousarray(forces.reshape(n_steps, 4, 6))


def _run_open_loop(model, plant, cardan, motion, forces, dt):
    pose0 = motion(0.0)
    twist0 = pose_rates_to_twist(pose0[None], motion.dot(0.0)[None], motion.ddot(0.0)[None])[0][0]
    out = np.empty((forces.shape[0] + 1, 12))
    kernel.open_loop(pack(model), plant, np.zeros(6), cardan, forces, np.r_[pose0, twist0], dt, out)
    return out


def test_open_loop_round_trip(model_plant, sine_motion):
    """Inverse-dynamics forces at every RK4 stage, fed to the open-loop kernel over 1 s of a smooth
    6-DOF motion, reproduce its strut lengths: RK4's global error is O(dt^4), about 5e-12 m at
    dt = 1 ms here. Without the cardan friction in the forces the motion drifts by millimetres."""
    eff, model, plant = model_plant
    assert not plant.dry_friction and plant.cable_stiffness == 0.0 and plant.ripple_amplitude.size == 0
    cardan = eff.truth.cardan_viscous
    assert eff.truth.cardan_friction and cardan == CARDAN_VISCOUS
    motion = sine_motion(model.home_pose, 5, amp_m=0.03, amp_rad=0.08, f_hz=(0.5, 2.0))
    dt, n = 1e-3, 1000
    out = _run_open_loop(model, plant, cardan, motion, _stage_forces(model, motion, n, dt, cardan), dt)
    expected = strut_lengths(motion(np.arange(n + 1) * dt), model.base_points, model.platform_points)
    got = strut_lengths(out[:, :6], model.base_points, model.platform_points)
    err = np.abs(got - expected).max()
    assert err <= 1e-9, f"open-loop strut length error {err:.2e} m"
    assert np.ptp(expected) > 0.02  # the motion is not trivial
    # 4th order: doubling the step multiplies the error by about 16
    out2 = _run_open_loop(model, plant, cardan, motion, _stage_forces(model, motion, n // 2, 2 * dt, cardan), 2 * dt)
    err2 = np.abs(strut_lengths(out2[:, :6], model.base_points, model.platform_points) - expected[::2]).max()
    assert 8 < err2 / err < 32, (err, err2)
    # the test sees the cardan friction
    out0 = _run_open_loop(model, plant, cardan, motion, _stage_forces(model, motion, n, dt, 0.0), dt)
    assert np.abs(strut_lengths(out0[:, :6], model.base_points, model.platform_points) - expected).max() > 1e-4


# ----------------------------------------------------------------------------- (d) power balance
def _power_balance(machine, sample_time: float):
    """Run the closed loop on a small circle with the plant reduced to the model, and return
    (residual of the energy balance per interval (N-1,), |work| per interval, cardan dissipation)."""
    eff = effective_machine(machine, {name: False for name in MODEL_EFFECTS_OFF}, 0.0)
    eff = replace(eff, controller=replace(eff.controller, sample_time=sample_time))
    model = eff.truth_model
    spec = CircleSpec(centre=(0.0, 0.0, 0.65), radius=0.02, path_speed=0.1, laps=1, ramp_time=0.2,
                      rest_before=0.02, rest_after=0.02, sample_time=sample_time)
    traj = generate(spec)
    twist, twist_dot = pose_rates_to_twist(traj.pose, traj.pose_dot, traj.pose_ddot)
    ref = reference_from_motion(model, traj.time, traj.pose, twist, twist_dot,
                                feedforward=inverse_dynamics(model, traj.pose, twist, twist_dot))
    res = simulate_closed_loop(eff, ref, RunSettings())
    assert not res.saturated.any()
    pose, pose_dot = res.true_pose, _pose_rates(res.true_pose, res.true_twist)
    kinetic = np.array([rb.kinetic_energy(model, lambda t, p=p, q=q: p + t * q, 0.0)
                        for p, q in zip(pose, pose_dot)])
    energy = kinetic + rb.potential_energy(model, pose)
    along = lambda t: pose + t * pose_dot  # noqa: E731 (all samples at once, complex-step rates)
    lengths = rb.strut_lengths(model, pose)
    rates = rb.strut_rates(model, along, 0.0)
    hinge_rates = rb.cardan_rates(model, along, 0.0)
    np.testing.assert_allclose(lengths, res.true_lengths, rtol=0, atol=1e-14)
    np.testing.assert_allclose(rates, res.true_rates, rtol=0, atol=1e-14)
    # The command is held over each interval (no current-loop lag): its work is F_k . (l_k+1 - l_k)
    # exactly. Dissipation by the trapezoid rule on the sample grid.
    work = np.sum(res.commanded_forces[:-1] * np.diff(lengths, axis=0), axis=1)
    cardan_c = eff.truth.cardan_viscous
    cardan_power = cardan_c * np.sum(hinge_rates**2, axis=(1, 2))
    power = np.sum(model.viscous * rates**2, axis=1) + cardan_power
    dissipated = 0.5 * (power[:-1] + power[1:]) * sample_time
    residual = np.diff(energy) - (work - dissipated)
    return residual, np.abs(work), float(np.sum(0.5 * (cardan_power[:-1] + cardan_power[1:])) * sample_time)


def test_power_balance_along_closed_loop(machine):
    """T + V changes by the work of the commanded strut forces minus the viscous strut and cardan
    dissipation. The only approximation is the trapezoid rule for the dissipation on the 1 ms grid
    (the state between samples is not recorded), whose error is O(T^2): measured 5e-6 of the total
    work magnitude at T = 1 ms, 4x less at T = 0.5 ms (RK4's own error is far below: the residual
    does not change with the number of sub-steps). Tolerance 1e-4 of the work: 20x the quadrature
    error, 400x below the cardan dissipation (about 4 % of the work), so a missing or misplaced
    friction term, a wrong inertia or a wrong force mapping fails."""
    residual, work, cardan = _power_balance(machine, 1e-3)
    scale = work.sum()
    assert abs(residual.sum()) <= 1e-4 * scale, residual.sum() / scale
    assert np.abs(np.cumsum(residual)).max() <= 1e-4 * scale
    assert cardan > 100 * 1e-4 * scale  # the cardan term is large enough to be seen
    residual_half, work_half, _ = _power_balance(machine, 5e-4)
    ratio = (residual.sum() / scale) / (residual_half.sum() / work_half.sum())
    assert 3.0 < ratio < 5.0, f"residual does not scale as the quadrature error O(T^2): ratio {ratio:.2f}"


# ----------------------------------------------------------------------------- (e) current-loop lag
# lag_stage_values of the direct drive (since dd07d47): e1 = e(t0), e2 = e3, and the RK4 quadratures of a double
# integrator, dt (e1 + 2 e2 + 2 e3 + e4) / 6 and dt^2 (e1 + e2 + e3) / 6, equal the exact impulse
# and first moment of the transient; node values for polynomials of degree <= 2.
LAG_TAU = 3e-4  # s, the preset's current-loop time constant
LAG_DT = 3.3 * LAG_TAU  # a 1 ms sample: dt / tau = 3.3


def _moment(k: int, t0: float, dt: float, tau: float) -> float:
    """m_k = dt^-(k+1) int_0^dt (dt - s)^k / k! exp(-(t0 + s) / tau) ds by adaptive quadrature."""
    value = integrate.quad(lambda s: (dt - s) ** k / math.factorial(k) * math.exp(-(t0 + s) / tau),
                           0.0, dt, epsabs=0.0, epsrel=1e-13)[0]
    return value / dt ** (k + 1)


@pytest.mark.parametrize("dt_over_tau", [1e-3, 1e-4])
@pytest.mark.parametrize("t0_over_dt", [0.0, 1.0, 3.5])
def test_lag_stage_values_for_slow_lag_are_node_values(dt_over_tau, t0_over_dt):
    """For tau >> dt the transient is a near-quadratic over the step: the stage values approach its
    values exp(-(t0 + c_i dt) / tau) at the RK4 nodes c = (0, 1/2, 1/2, 1) (the deviation is the
    cubic term, O((dt / tau)^3)); as tau -> infinity they tend to exp(-t0 / tau) (1, 1, 1, 1)."""
    dt = 2.5e-4
    tau, t0 = dt / dt_over_tau, t0_over_dt * dt
    values = np.array(lag_stage_values(t0, dt, tau))
    nodes = np.exp(-(t0 + np.array([0.0, 0.5, 0.5, 1.0]) * dt) / tau)
    np.testing.assert_allclose(values, nodes, rtol=0, atol=1e-9)
    assert np.abs(values - nodes).max() <= 0.02 * dt_over_tau**3 + 1e-13  # cubic term (z^3 / 60) + rounding
    np.testing.assert_allclose(values, math.exp(-t0 / tau), rtol=0, atol=1.01 * dt_over_tau)


def test_lag_stage_values_without_lag():
    assert lag_stage_values(0.0, 1e-3, 0.0) == (0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("t0_over_dt", [0.0, 0.25, 2.0])
def test_lag_stage_values_impulse_and_first_moment(t0_over_dt):
    """For dt / tau = 3.3: e1 is the transient at t0, e2 = e3, and the RK4 weights reproduce its
    impulse m0 and first moment m1 (quadrature to 1e-13)."""
    t0 = t0_over_dt * LAG_DT
    e1, e2, e3, e4 = lag_stage_values(t0, LAG_DT, LAG_TAU)
    assert e1 == pytest.approx(math.exp(-t0 / LAG_TAU), rel=1e-15)
    assert e2 == e3
    m0, m1 = _moment(0, t0, LAG_DT, LAG_TAU), _moment(1, t0, LAG_DT, LAG_TAU)
    assert (e1 + 2 * e2 + 2 * e3 + e4) / 6 == pytest.approx(m0, rel=1e-12)
    assert (e1 + e2 + e3) / 6 == pytest.approx(m1, rel=1e-12)
    # sampling at the nodes (Simpson's rule on the transient) misses the impulse by 4e-5 relative
    nodes = [math.exp(-(t0 + c * LAG_DT) / LAG_TAU) for c in (0.0, 0.5, 0.5, 1.0)]
    assert abs((nodes[0] + 2 * nodes[1] + 2 * nodes[2] + nodes[3]) / 6 - m0) > 1e-5 * m0


def _rk4_step(a: float, x0: float, dt: float, g) -> float:
    """One classical RK4 step of x' = -a x + g(t) with the forcing's stage values g."""
    k1 = -a * x0 + g[0]
    k2 = -a * (x0 + 0.5 * dt * k1) + g[1]
    k3 = -a * (x0 + 0.5 * dt * k2) + g[2]
    k4 = -a * (x0 + dt * k3) + g[3]
    return x0 + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _lag_step_errors(a: float, t0: float) -> tuple[float, float]:
    """Relative one-step errors of RK4 on x' = -a x + exp(-t / tau), with the stage values and
    with the transient sampled at the nodes, against the exact solution."""
    dt, tau = LAG_DT, LAG_TAU
    x0 = 0.3 * dt
    exact = (math.exp(-a * dt) * x0
             + math.exp(-t0 / tau) * (math.exp(-dt / tau) - math.exp(-a * dt)) / (a - 1.0 / tau))
    stage = _rk4_step(a, x0, dt, lag_stage_values(t0, dt, tau))
    nodes = _rk4_step(a, x0, dt, [math.exp(-(t0 + c * dt) / tau) for c in (0.0, 0.5, 0.5, 1.0)])
    return abs(stage - exact) / abs(exact), abs(nodes - exact) / abs(exact)


@pytest.mark.parametrize("t0_over_dt", [0.0, 2.0])
def test_rk4_with_lag_stage_values_on_first_order_system(t0_over_dt):
    """x' = -a x + exp(-t / tau) over one step, dt / tau = 3.3. With a = 0 (a pure quadrature of the
    transient) RK4 with the stage values is exact to rounding. With a > 0 the stage values match
    the impulse and the first moment only, so the error is second order in a dt (about
    0.015 (a dt)^2 relative; a first-moment error would make it first order); sampling the
    transient at the nodes is 4e-5 wrong even for a = 0."""
    t0 = t0_over_dt * LAG_DT
    err0, nodes0 = _lag_step_errors(0.0, t0)
    assert err0 <= 4e-16
    assert nodes0 > 1e-5
    err1, _ = _lag_step_errors(1.0, t0)
    err20, nodes20 = _lag_step_errors(20.0, t0)
    for a, err in ((1.0, err1), (20.0, err20)):
        assert err <= 0.03 * (a * LAG_DT) ** 2 + 4e-16, (a, err)
    assert 250 < err20 / err1 < 550  # ~ (20 / 1)^2: second order in a dt
    assert nodes20 > 100 * err20


def test_rk4_with_lag_stage_values_on_double_integrator():
    """x'' = exp(-t / tau) over one step: RK4 with the stage values gives the exact velocity and
    position changes (the property the stage values are built for)."""
    dt, tau = LAG_DT, LAG_TAU
    for t0 in (0.0, 0.5 * dt, 3 * dt):
        g = lag_stage_values(t0, dt, tau)
        x, v = 0.01, -0.2
        k = []
        for i, c in enumerate((0.0, 0.5, 0.5, 1.0)):  # state (x, v), stage derivative (v + ..., g_i)
            vs = v if i == 0 else v + c * dt * k[-1][1]  # the stage's x does not enter g_i
            k.append((vs, g[i]))
        x1 = x + dt / 6 * (k[0][0] + 2 * k[1][0] + 2 * k[2][0] + k[3][0])
        v1 = v + dt / 6 * (k[0][1] + 2 * k[1][1] + 2 * k[2][1] + k[3][1])
        b = math.exp(-t0 / tau)
        v_exact = v + b * tau * (1 - math.exp(-dt / tau))
        x_exact = x + v * dt + b * tau * (dt - tau * (1 - math.exp(-dt / tau)))
        assert v1 == pytest.approx(v_exact, rel=1e-14, abs=1e-16)
        assert x1 == pytest.approx(x_exact, rel=1e-14, abs=1e-17)
