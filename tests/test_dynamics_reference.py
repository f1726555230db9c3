"""Inverse dynamics: self-checks of the independent reference (tests/reference/rigid_body.py) and
the comparison of pkmctl.machine.dynamics.inverse_dynamics against it.

The reference shares no Jacobian or velocity code with pkmctl: it uses only the model's data.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pkmctl.config import MachinePreset
from pkmctl.presets import nominal_model
from tests.reference import rigid_body as rb

PRESET_PATH = Path(__file__).resolve().parents[1] / "configs" / "machines" / "palida.yaml"
N_MOTIONS = 24


def _load_yaml(path: Path):
    try:
        import yaml
    except ModuleNotFoundError:  # the venv carries ruamel.yaml rather than PyYAML
        from ruamel.yaml import YAML

        with open(path) as fh:
            return YAML(typ="safe").load(fh)
    with open(path) as fh:
        return yaml.safe_load(fh)


@pytest.fixture(scope="module")
def model():
    return nominal_model(MachinePreset.model_validate(_load_yaml(PRESET_PATH)))


@pytest.fixture(scope="module")
def spread_model(model):
    return model.with_leg_spread(0.03, np.random.default_rng(7))


def _platform_only(model):
    return dataclasses.replace(
        model,
        stator_mass=np.zeros(6), stator_inertia=np.zeros((6, 3, 3)),
        slider_mass=np.zeros(6), slider_inertia=np.zeros((6, 3, 3)),
    )


class Motion:
    """x(t) = home + sum_k A_k sin(w_k t + phi_k) per coordinate (analytic, complex-safe)."""

    def __init__(self, home, rng, n_terms=3, amp_m=0.05, amp_rad=0.1, f_hz=(0.3, 3.0)):
        scale = np.array([amp_m] * 3 + [amp_rad] * 3) / np.sqrt(n_terms)
        self.home = np.asarray(home, dtype=float)
        self.amp = rng.uniform(0.3, 1.0, (n_terms, 6)) * scale
        self.omega = 2 * np.pi * rng.uniform(*f_hz, (n_terms, 6))
        self.phase = rng.uniform(0, 2 * np.pi, (n_terms, 6))

    def __call__(self, t):
        return self.home + np.sum(self.amp * np.sin(self.omega * t + self.phase), axis=0)

    def dot(self, t):
        return np.sum(self.amp * self.omega * np.cos(self.omega * t + self.phase), axis=0)

    def ddot(self, t):
        return np.sum(-self.amp * self.omega**2 * np.sin(self.omega * t + self.phase), axis=0)


def _motions(model, seed, n):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        motion, t = Motion(model.home_pose, rng), float(rng.uniform(0.0, 10.0))
        lengths = rb.strut_lengths(model, motion(t))
        assert lengths.min() > 0.5 and lengths.max() < 1.0
        assert np.abs(rb.cardan_angles(model, motion(t))).max() < np.radians(45)
        out.append((motion, t))
    return out


# ----------------------------------------------------------------------------- reference self-checks
def test_rotation_convention():
    rng = np.random.default_rng(0)
    for rpy in rng.uniform(-1.5, 1.5, (10, 3)):
        expected = Rotation.from_euler("ZYX", rpy[::-1]).as_matrix()  # Rz(yaw) Ry(pitch) Rx(roll)
        np.testing.assert_allclose(rb.rotation(rpy), expected, atol=1e-14)


def test_home_geometry_and_cardan_data(model):
    home = model.home_pose
    np.testing.assert_allclose(rb.strut_lengths(model, home), 0.7036, atol=1e-4)
    np.testing.assert_allclose(rb.cardan_angles(model, home), 0.0, atol=1e-14)
    u = rb._bodies(model, home)["u"]
    np.testing.assert_allclose(u, model.home_directions, atol=1e-14)
    x0 = np.cross([0.0, 0.0, 1.0], u)
    np.testing.assert_allclose(model.cardan_axes, x0 / np.linalg.norm(x0, axis=1, keepdims=True),
                               atol=1e-14)


def test_leg_frame_is_the_cardan_frame(model):
    """R_s = [x0 y0 u_home] Rx(alpha) Ry(beta), and u has the stated components."""
    for motion, t in _motions(model, 1, 5):
        pose = motion(t)
        geo = rb._bodies(model, pose)
        angles = rb.cardan_angles(model, pose)
        for i in range(6):
            x0, uh = model.cardan_axes[i], model.home_directions[i]
            home_frame = np.column_stack([x0, np.cross(uh, x0), uh])
            a, b = angles[i]
            cardan = home_frame @ Rotation.from_euler("XY", [a, b]).as_matrix()  # Rx(a) Ry(b)
            np.testing.assert_allclose(geo["rot"][1 + i], cardan, atol=1e-13)
            np.testing.assert_allclose(geo["rot"][7 + i], cardan, atol=1e-13)
            s = home_frame.T @ geo["u"][i]
            np.testing.assert_allclose(s, [np.sin(b), -np.sin(a) * np.cos(b), np.cos(a) * np.cos(b)],
                                       atol=1e-14)


def test_platform_twist_against_analytic_euler_rates():
    motion = Motion([0.0, 0.0, 0.65, 0.0, 0.0, 0.0], np.random.default_rng(2))
    for t in (0.1, 1.3, 4.7):
        pose, twist, twist_dot = rb.platform_twist(motion, t)
        xd, xdd = motion.dot(t), motion.ddot(t)
        np.testing.assert_allclose(twist[:3], xd[:3], rtol=0, atol=1e-14)
        np.testing.assert_allclose(twist_dot[:3], xdd[:3], rtol=0, atol=1e-12 * np.abs(xdd).max())

        def omega(tt):  # omega = yaw_d e_z + pitch_d Rz e_y + roll_d Rz Ry e_x
            (_, p, y), (rd, pd, yd) = motion(tt)[3:], motion.dot(tt)[3:]
            rz = Rotation.from_euler("z", y).as_matrix()
            ry = Rotation.from_euler("y", p).as_matrix()
            return yd * np.array([0, 0, 1.0]) + pd * rz[:, 1] + rd * (rz @ ry)[:, 0]

        np.testing.assert_allclose(twist[3:], omega(t), rtol=0, atol=1e-14)
        w_dot = (omega(t + 1e-6) - omega(t - 1e-6)) / 2e-6  # plain difference: loose bound
        np.testing.assert_allclose(twist_dot[3:], w_dot, rtol=0, atol=1e-7)


def _newton_euler_residual(model, motion, t, forces):
    """Platform-only machine: net force and moment about the COM minus the rates of momentum."""
    pose, twist, twist_dot = rb.platform_twist(motion, t)
    geo = rb._bodies(model, pose)
    rot = geo["rot"][0]
    arm = rot @ model.platform_com
    w, wd = twist[3:], twist_dot[3:]
    a_com = twist_dot[:3] + np.cross(wd, arm) + np.cross(w, np.cross(w, arm))
    inertia = rot @ model.platform_inertia @ rot.T
    strut = forces[:, None] * geo["u"]
    m = model.platform_mass
    force_res = strut.sum(axis=0) + m * model.gravity - m * a_com
    com = pose[:3] + arm
    moment_res = (np.cross(geo["tips"] - com, strut).sum(axis=0)
                  - inertia @ wd - np.cross(w, inertia @ w))
    return force_res, moment_res


def test_static_pose_balances_gravity(model):
    light = _platform_only(model)
    for motion, t in _motions(model, 3, 5):
        pose = motion(t)
        forces = rb.actuator_forces(light, lambda tt, p=pose: p + 0 * tt, 0.0)
        geo = rb._bodies(light, pose)
        strut = forces[:, None] * geo["u"]
        scale = np.abs(forces).max()
        np.testing.assert_allclose(strut.sum(axis=0), -light.platform_mass * light.gravity,
                                   rtol=0, atol=1e-12 * scale)
        com = pose[:3] + rb.rotation(pose[3:]) @ light.platform_com
        moment = np.cross(geo["tips"] - com, strut).sum(axis=0)
        np.testing.assert_allclose(moment, 0.0, atol=1e-12 * scale)


def test_platform_only_motion_obeys_newton_euler(model):
    light = _platform_only(model)
    for motion, t in _motions(model, 4, 6):
        forces = rb.actuator_forces(light, motion, t)
        force_res, moment_res = _newton_euler_residual(light, motion, t, forces)
        scale = np.abs(forces).max()
        assert np.abs(force_res).max() <= 1e-11 * scale
        assert np.abs(moment_res).max() <= 1e-11 * scale


def test_pure_vertical_translation(model):
    light = _platform_only(model)
    z0, amp, w = model.home_pose[2], 0.04, 2 * np.pi * 1.7

    def motion(t):
        return np.array([0.0, 0.0, z0 + amp * np.sin(w * t), 0.0, 0.0, 0.0]) + 0 * t

    for t in (0.0, 0.11, 0.23, 0.61):
        forces = rb.actuator_forces(light, motion, t)
        u = rb._bodies(light, motion(t))["u"]
        z_ddot = -amp * w**2 * np.sin(w * t)
        expected = light.platform_mass * (z_ddot + 9.81)
        assert abs(forces @ u[:, 2] - expected) <= 1e-12 * abs(expected)
        np.testing.assert_allclose(forces @ u[:, :2], 0.0, atol=1e-12 * abs(expected))
        np.testing.assert_allclose(forces, forces[0], rtol=1e-12)  # symmetric machine


@pytest.mark.parametrize("viscous", [0.0, 0.05])
def test_power_balance(model, spread_model, viscous):
    """sum F_i l_i_dot = d/dt (T + V) + c sum (alpha_dot^2 + beta_dot^2), full bodies."""
    for mdl, seed in ((model, 5), (spread_model, 6)):
        for motion, t in _motions(mdl, seed, 5):
            forces = rb.actuator_forces(mdl, motion, t, cardan_viscous=viscous)
            l_dot = rb.strut_rates(mdl, motion, t)
            power = forces @ l_dot
            energy_rate = rb.time_derivative(
                lambda tt: rb.kinetic_energy(mdl, motion, tt) + rb.potential_energy(mdl, motion(tt)),
                t)
            dissipation = viscous * np.sum(rb.cardan_rates(mdl, motion, t) ** 2)
            scale = np.abs(forces * l_dot).sum()
            assert abs(power - energy_rate - dissipation) <= 1e-10 * scale
            if viscous:
                assert dissipation > 1e-6 * scale  # the friction term is exercised


def test_reference_is_step_independent(model):
    motion, t = _motions(model, 8, 1)[0]
    ref = rb.actuator_forces(model, motion, t, 0.05)
    other = rb.actuator_forces(model, motion, t, 0.05, step=1e-2, levels=5)
    assert np.abs(ref - other).max() <= 1e-12 * np.abs(ref).max()


# ----------------------------------------------------------------------------- production comparison
@pytest.fixture(scope="module")
def dynamics():
    return pytest.importorskip("pkmctl.machine.dynamics")


@pytest.mark.parametrize("viscous", [0.0, 0.05])
@pytest.mark.parametrize("which", ["nominal", "spread"])
def test_inverse_dynamics_matches_reference(dynamics, model, spread_model, which, viscous):
    mdl = model if which == "nominal" else spread_model
    cases = _motions(mdl, 100 + (which == "spread") + 2 * int(viscous > 0), N_MOTIONS)
    states = [rb.platform_twist(motion, t) for motion, t in cases]
    poses, twists, twist_dots = (np.array(s) for s in zip(*states))
    ref = np.array([rb.actuator_forces(mdl, motion, t, cardan_viscous=viscous)
                    for motion, t in cases])
    prod = np.asarray(dynamics.inverse_dynamics(mdl, poses, twists, twist_dots,
                                                cardan_viscous=viscous))
    assert prod.shape == (N_MOTIONS, 6)
    err = np.abs(prod - ref).max()
    assert err <= 1e-8 * np.abs(ref).max(), f"max |F_prod - F_ref| = {err:.3e} N"
