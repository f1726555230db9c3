"""Kinematics of the embedded hexapod (pkmctl.machine.kinematics) against independent computations:
finite differences along exact rotations, the reference formulation in tests/reference, round
trips, limits, and the machine's 3-fold symmetry.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pkmctl.errors import PkmUserError
from pkmctl.machine.kinematics import (
    euler_rate_matrix,
    euler_rate_matrix_dot,
    forward_kinematics,
    inverse_kinematics,
    jacobian_dot,
    joint_limit_violations,
    pose_rates_to_twist,
    rotation_matrix,
    strut_accelerations,
    strut_lengths,
    workspace_violations,
)
from tests.reference import rigid_body as rb

HOME_LENGTH = 0.7036  # m, docs/conventions.md


# ----------------------------------------------------------------------------- helpers
def _pose_from(position: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Pose (6,) from a position and a rotation matrix (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    yaw, pitch, roll = Rotation.from_matrix(rot).as_euler("ZYX")
    return np.r_[position, roll, pitch, yaw]


def _moved(pose: np.ndarray, twist: np.ndarray, eps: float) -> np.ndarray:
    """The pose after moving for eps along the constant world twist: p = r + eps v,
    R = expm(eps [omega]x) R (exact rotation composition, no Euler-angle addition)."""
    rot = rotation_matrix(pose[None, 3:])[0]
    rot_eps = Rotation.from_rotvec(eps * twist[3:]).as_matrix() @ rot
    return _pose_from(pose[:3] + eps * twist[:3], rot_eps)


def _richardson(diff, h: float, levels: int, order_step: int = 2) -> np.ndarray:
    """Richardson extrapolation of a difference quotient diff(h) with error in h^2, h^4, ..."""
    table = [np.asarray(diff(h / 2**k)) for k in range(levels)]
    for m in range(1, levels):
        factor = 2.0 ** (order_step * m)
        table = [(factor * table[k + 1] - table[k]) / (factor - 1.0) for k in range(len(table) - 1)]
    return table[0]


def _random_admissible_poses(model, limits, rng: np.random.Generator, n: int,
                             span=(0.12, 0.12, 0.12, 0.25, 0.25, 0.35)) -> np.ndarray:
    """n poses drawn uniformly about home (half-ranges `span`, m and rad), inside every limit."""
    out = []
    while len(out) < n:
        cand = model.home_pose + rng.uniform(-1.0, 1.0, 6) * np.asarray(span)
        if not workspace_violations(inverse_kinematics(cand[None], model), limits, margin=0.01):
            out.append(cand)
    return np.array(out)


@pytest.fixture(scope="module")
def poses(nominal, preset):
    """60 random admissible poses of the nominal machine."""
    return _random_admissible_poses(nominal, preset.limits, np.random.default_rng(11), 60)


# ----------------------------------------------------------------------------- home and IK
def test_home_strut_lengths(nominal):
    lengths = strut_lengths(nominal.home_pose[None], nominal.base_points, nominal.platform_points)[0]
    np.testing.assert_allclose(lengths, HOME_LENGTH, rtol=0, atol=1e-4)
    np.testing.assert_allclose(lengths, lengths[0], rtol=0, atol=1e-14)  # all six alike
    kin = inverse_kinematics(nominal.home_pose[None], nominal)
    np.testing.assert_allclose(kin.lengths[0], lengths, rtol=0, atol=1e-15)
    np.testing.assert_allclose(kin.units[0], nominal.home_directions, rtol=0, atol=1e-15)
    np.testing.assert_allclose(kin.cardan_angles, 0.0, atol=1e-14)


def test_units_and_offsets_are_the_geometry(nominal, poses):
    kin = inverse_kinematics(poses, nominal)
    rot = rotation_matrix(poses[:, 3:])
    tips = poses[:, None, :3] + np.einsum("nij,kj->nki", rot, nominal.platform_points)
    np.testing.assert_allclose(kin.offsets, tips - poses[:, None, :3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(kin.units * kin.lengths[..., None], tips - nominal.base_points,
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(kin.units, axis=2), 1.0, rtol=0, atol=1e-15)


def test_rotation_matrix_convention():
    rpy = np.random.default_rng(0).uniform(-1.5, 1.5, (20, 3))
    expected = Rotation.from_euler("ZYX", rpy[:, ::-1]).as_matrix()  # Rz(yaw) Ry(pitch) Rx(roll)
    np.testing.assert_allclose(rotation_matrix(rpy), expected, rtol=0, atol=1e-15)


# ----------------------------------------------------------------------------- Jacobians
def test_jacobian_against_finite_differences_along_twists(nominal, poses):
    """Column j of J is d lengths / d eps along the unit twist e_j (exact rotation composition)."""
    eps = 1e-5
    worst = 0.0
    for pose in poses[:20]:
        jac = inverse_kinematics(pose[None], nominal).jacobian[0]
        for j in range(6):
            twist = np.eye(6)[j]

            def length(e, twist=twist, pose=pose):
                return strut_lengths(_moved(pose, twist, e)[None], nominal.base_points,
                                     nominal.platform_points)[0]

            fd = _richardson(lambda h: (length(h) - length(-h)) / (2 * h), eps, 2)
            worst = max(worst, np.abs(fd - jac[:, j]).max())
    assert worst <= 1e-8, f"max |J - FD| = {worst:.2e}"


def test_jacobian_along_random_twists_uses_world_omega(nominal, poses):
    """Random twists, and the check that omega is world-frame (a body-frame omega fails)."""
    rng = np.random.default_rng(3)
    eps = 1e-5
    for pose in poses[20:30]:
        twist = rng.standard_normal(6)
        kin = inverse_kinematics(pose[None], nominal)
        lp = strut_lengths(_moved(pose, twist, eps)[None], nominal.base_points, nominal.platform_points)[0]
        lm = strut_lengths(_moved(pose, twist, -eps)[None], nominal.base_points, nominal.platform_points)[0]
        fd = (lp - lm) / (2 * eps)
        assert np.abs(kin.rates(twist[None])[0] - fd).max() <= 1e-8 * np.abs(twist).max()
        rot = rotation_matrix(pose[None, 3:])[0]
        body = np.r_[twist[:3], rot.T @ twist[3:]]  # the same twist read as a body-frame omega
        if np.abs(rot - np.eye(3)).max() > 0.05:
            assert np.abs(kin.rates(body[None])[0] - fd).max() > 1e-4


def test_jacobian_dot_against_finite_differences_of_jacobian(nominal, sine_motion):
    motion = sine_motion(nominal.home_pose, 21)
    for t in (0.13, 0.77, 2.9):
        def jac_at(tt):
            return inverse_kinematics(motion(tt)[None], nominal).jacobian[0]

        fd = _richardson(lambda h: (jac_at(t + h) - jac_at(t - h)) / (2 * h), 1e-3, 3)
        twist, _ = pose_rates_to_twist(motion(t)[None], motion.dot(t)[None], motion.ddot(t)[None])
        kin = inverse_kinematics(motion(t)[None], nominal)
        jd = jacobian_dot(kin, twist)[0]
        assert np.abs(jd - fd).max() <= 1e-9 * max(1.0, np.abs(fd).max()), np.abs(jd - fd).max()


def test_strut_rates_and_accelerations_against_differences(nominal, sine_motion):
    """l_dot = J twist against central differences, l_ddot = J twist_dot + Jdot twist against
    second differences of the strut lengths along an analytic motion (Richardson-extrapolated)."""
    motion = sine_motion(nominal.home_pose, 22)

    def lengths(tt):
        return strut_lengths(motion(tt)[None], nominal.base_points, nominal.platform_points)[0]

    for t in (0.21, 1.4, 3.3):
        twist, twist_dot = pose_rates_to_twist(motion(t)[None], motion.dot(t)[None], motion.ddot(t)[None])
        kin = inverse_kinematics(motion(t)[None], nominal)
        rate = kin.rates(twist)[0]
        acc = strut_accelerations(kin, twist, twist_dot)[0]
        fd1 = _richardson(lambda h: (lengths(t + h) - lengths(t - h)) / (2 * h), 1e-2, 4)
        fd2 = _richardson(lambda h: (lengths(t + h) - 2 * lengths(t) + lengths(t - h)) / h**2, 1e-2, 4)
        assert np.abs(rate - fd1).max() <= 1e-10 * np.abs(fd1).max()
        assert np.abs(acc - fd2).max() <= 1e-9 * np.abs(fd2).max(), np.abs(acc - fd2).max()
        # the velocity-product term matters here (the test can tell Jdot twist from 0)
        assert np.abs(acc - kin.rates(twist_dot)[0]).max() > 1e-3 * np.abs(fd2).max()


def test_euler_rate_matrix_against_rotation_differences():
    """omega = vee(R_dot R^T) = E (roll_dot, pitch_dot, yaw_dot): columns of E from central
    differences of rotation_matrix along each angle."""
    rng = np.random.default_rng(4)
    rpy = rng.uniform(-1.2, 1.2, (25, 3))
    e = euler_rate_matrix(rpy)
    h = 1e-5
    rot = rotation_matrix(rpy)
    for j in range(3):
        step = np.zeros(3)
        step[j] = h
        d_rot = (rotation_matrix(rpy + step) - rotation_matrix(rpy - step)) / (2 * h)
        skew = d_rot @ np.swapaxes(rot, 1, 2)
        np.testing.assert_allclose(skew, -np.swapaxes(skew, 1, 2), rtol=0, atol=1e-9)
        omega = np.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], axis=1)
        np.testing.assert_allclose(e[:, :, j], omega, rtol=0, atol=1e-9)


def test_euler_rate_matrix_dot_and_twist_against_reference(sine_motion, nominal):
    """E_dot against differences of E along a motion; pose_rates_to_twist against the reference's
    complex-step twist and its Richardson derivative."""
    motion = sine_motion(nominal.home_pose, 23, amp_rad=0.5)
    for t in (0.3, 1.7, 2.2):
        rpy, rpy_dot = motion(t)[None, 3:], motion.dot(t)[None, 3:]
        e_dot = euler_rate_matrix_dot(rpy, rpy_dot)[0]
        fd = _richardson(lambda h: (euler_rate_matrix(motion(t + h)[None, 3:])[0]
                                    - euler_rate_matrix(motion(t - h)[None, 3:])[0]) / (2 * h), 1e-3, 3)
        np.testing.assert_allclose(e_dot, fd, rtol=0, atol=1e-10)
        twist, twist_dot = pose_rates_to_twist(motion(t)[None], motion.dot(t)[None], motion.ddot(t)[None])
        _, ref_twist, ref_twist_dot = rb.platform_twist(motion, t)
        np.testing.assert_allclose(twist[0], ref_twist, rtol=0, atol=1e-13)
        np.testing.assert_allclose(twist_dot[0], ref_twist_dot, rtol=0, atol=1e-10)


# ----------------------------------------------------------------------------- forward kinematics
def test_forward_kinematics_round_trip(nominal, preset):
    """200 random admissible poses: FK of their IK lengths from the home guess returns them."""
    poses = _random_admissible_poses(nominal, preset.limits, np.random.default_rng(12), 200)
    lengths = inverse_kinematics(poses, nominal).lengths
    found = forward_kinematics(lengths, nominal, nominal.home_pose)
    assert found.shape == poses.shape
    err_pos = np.abs(found[:, :3] - poses[:, :3]).max()
    err_ang = np.abs(found[:, 3:] - poses[:, 3:]).max()
    assert err_pos <= 1e-10, f"position error {err_pos:.2e} m"
    assert err_ang <= 1e-10, f"angle error {err_ang:.2e} rad"


def test_forward_kinematics_from_per_sample_guesses(nominal, poses):
    """Tracking use: the guess is the last pose (N, 6), close to the answer."""
    lengths = inverse_kinematics(poses, nominal).lengths
    guesses = poses + 1e-3 * np.random.default_rng(5).standard_normal(poses.shape)
    found = forward_kinematics(lengths, nominal, guesses)
    np.testing.assert_allclose(found, poses, rtol=0, atol=1e-10)


@pytest.mark.parametrize("lengths", [
    [0.1] * 6,  # far too short for the base and platform circles
    [0.5, 1.0, 0.5, 1.0, 0.5, 1.0],  # inconsistent pairs
    [0.5, 1.0, 1.0, 0.5, 0.5, 1.0],
    [0.3] * 6,  # a real solution below the stroke: fine if its lengths match
    [1.0, 0.5, 0.5, 0.5, 0.5, 0.5],
    [-0.7036] * 6,
])
def test_forward_kinematics_never_silently_wrong(nominal, lengths):
    """Unreachable lengths raise PkmUserError; a returned pose must have the asked lengths."""
    target = np.array([lengths], dtype=float)
    try:
        pose = forward_kinematics(target, nominal, nominal.home_pose)
    except PkmUserError as err:
        assert "forward kinematics" in str(err)
        return
    got = inverse_kinematics(pose, nominal).lengths
    assert np.all(np.isfinite(pose))
    np.testing.assert_allclose(got, target, rtol=0, atol=1e-9)


def test_forward_kinematics_raises_for_all_too_short(nominal):
    with pytest.raises(PkmUserError, match="forward kinematics"):
        forward_kinematics(np.full((1, 6), 0.1), nominal, nominal.home_pose)


def test_forward_kinematics_names_the_failing_sample(nominal, poses):
    lengths = inverse_kinematics(poses[:4], nominal).lengths.copy()
    lengths[2] = 0.1
    with pytest.raises(PkmUserError, match="sample 2"):
        forward_kinematics(lengths, nominal, nominal.home_pose)


# ----------------------------------------------------------------------------- joint angles, limits
def test_cardan_angles_against_reference(nominal, truth, poses):
    for model in (nominal, truth):
        kin = inverse_kinematics(poses, model)
        ref = np.array([rb.cardan_angles(model, p) for p in poses])
        np.testing.assert_allclose(kin.cardan_angles, ref, rtol=0, atol=1e-13)
        assert np.abs(ref).max() > 0.05  # the poses exercise both hinges
    # ball-joint angle: between the strut and the platform normal R e_z
    normal = rotation_matrix(poses[:, 3:])[:, :, 2]
    cos = np.einsum("nkj,nj->nk", kin.units, normal)
    np.testing.assert_allclose(np.cos(kin.ball_angles), cos, rtol=0, atol=1e-14)


def test_workspace_violations_at_home_is_empty(nominal, preset):
    assert workspace_violations(inverse_kinematics(nominal.home_pose[None], nominal), preset.limits) == []


def test_workspace_violations_stroke(nominal, preset):
    pose = nominal.home_pose.copy()
    pose[2] = 1.3
    kin = inverse_kinematics(pose[None], nominal)
    found = workspace_violations(kin, preset.limits)
    stroke = [v for v in found if "stroke maximum" in v.limit]
    assert sorted(v.strut for v in stroke) == [1, 2, 3, 4, 5, 6]
    for v in stroke:
        assert v.sample == 0 and v.unit == "m"
        assert v.bound == preset.limits.stroke[1]
        assert v.value == pytest.approx(kin.lengths[0, v.strut - 1], abs=1e-15)
        assert v.value > 1.0
        text = v.describe()
        assert f"strut {v.strut}" in text and "stroke maximum" in text
    # below the stroke, at a later sample: the first crossing per strut is reported
    low = np.repeat(nominal.home_pose[None], 3, axis=0)
    low[1:, 2] = 0.3
    found = workspace_violations(inverse_kinematics(low, nominal), preset.limits)
    below = [v for v in found if "stroke minimum" in v.limit]
    assert sorted(v.strut for v in below) == [1, 2, 3, 4, 5, 6]
    assert all(v.sample == 1 and v.bound == preset.limits.stroke[0] and v.value < 0.5 for v in below)
    # margin shrinks the stroke: a pose 5 mm inside the stroke violates a 1 cm margin
    kin_home = inverse_kinematics(nominal.home_pose[None], nominal)
    upper = dict(stroke=[0.5, float(kin_home.lengths.max()) + 0.005])
    limits = preset.limits.model_copy(update=upper)
    assert workspace_violations(kin_home, limits) == []
    with_margin = workspace_violations(kin_home, limits, margin=0.01)
    assert {v.strut for v in with_margin} == {1, 2, 3, 4, 5, 6}


def test_workspace_violations_ball_joint_on_big_tilt(nominal, preset):
    pose = nominal.home_pose.copy()
    pose[3] = 0.9  # roll 52 deg: lengths stay inside the stroke, some ball joints do not
    kin = inverse_kinematics(pose[None], nominal)
    assert kin.lengths.min() > 0.5 and kin.lengths.max() < 1.0
    found = workspace_violations(kin, preset.limits)
    ball = [v for v in found if v.limit == "ball-joint angle"]
    expected = [i + 1 for i in range(6) if kin.ball_angles[0, i] > np.radians(preset.limits.ball_max_deg)]
    assert expected and sorted(v.strut for v in ball) == expected
    for v in ball:
        assert v.bound == pytest.approx(np.radians(40.0))
        assert v.value == pytest.approx(kin.ball_angles[0, v.strut - 1])
        assert "ball-joint" in v.describe() and f"strut {v.strut}" in v.describe()
    assert not [v for v in found if "stroke" in v.limit]


def test_workspace_violations_speed_and_acceleration(nominal, preset):
    kin = inverse_kinematics(np.repeat(nominal.home_pose[None], 2, axis=0), nominal)
    rates = np.zeros((2, 6))
    rates[1, 4] = -2.5
    acc = np.zeros((2, 6))
    acc[0, 0] = 151.0
    found = workspace_violations(kin, preset.limits, rates, acc)
    assert [(v.sample, v.strut, v.limit) for v in found] == [(0, 1, "strut acceleration"), (1, 5, "strut speed")]
    assert found[1].value == 2.5 and found[1].bound == preset.limits.velocity_max


@pytest.mark.parametrize("cardan_deg, ball_deg", [(45.0, 40.0), (12.0, 15.0), (25.0, 8.0)])
def test_joint_limit_scan_finds_what_the_angles_find(nominal, truth, preset, cardan_deg, ball_deg):
    """The compiled scan (sines and cosines against the limits) reports the same first crossings,
    values and bounds as workspace_violations on the computed angles, along random walks that cross
    the hinge and ball limits at random samples, for both models and for tighter limits."""
    limits = preset.limits.model_copy(update=dict(cardan_max_deg=cardan_deg, ball_max_deg=ball_deg))
    joint_names = ("cardan angle (first hinge)", "cardan angle (second hinge)", "ball-joint angle")
    rng = np.random.default_rng(int(cardan_deg * 10 + ball_deg))
    checked = 0
    for model in (nominal, truth):
        for _ in range(4):
            steps = rng.normal(size=(400, 6)) * [0.004, 0.004, 0.003, 0.01, 0.01, 0.012]
            pose = model.home_pose + np.cumsum(steps, axis=0)
            expected = [v for v in workspace_violations(inverse_kinematics(pose, model), limits, conditioning=False)
                        if v.limit in joint_names]
            found = joint_limit_violations(pose, model, limits)
            assert [(v.sample, v.strut, v.limit) for v in found] == [(v.sample, v.strut, v.limit) for v in expected]
            for a, b in zip(found, expected):
                assert a.value == pytest.approx(b.value, rel=1e-12) and a.bound == b.bound
            checked += len(found)
    assert checked > 10  # the walks do cross limits


# ----------------------------------------------------------------------------- symmetry
def test_three_fold_symmetry(nominal, poses):
    """The whole machine maps onto itself under a 120 deg turn about z that sends leg i to leg
    i + 2: the platform pose (r, R) turned by Rz is (Rz r, Rz R Rz^T) (its joint b_i lands where
    b_(i+2) was), and its strut lengths are those of the original shifted by two legs; the
    Jacobian rows follow with the twist turned."""
    rz = Rotation.from_euler("z", 120, degrees=True).as_matrix()
    # Rz a_i = a_(i+2), Rz b_i = b_(i+2)
    np.testing.assert_allclose(nominal.base_points @ rz.T, np.roll(nominal.base_points, -2, axis=0),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(nominal.platform_points @ rz.T, np.roll(nominal.platform_points, -2, axis=0),
                               rtol=0, atol=1e-15)
    rng = np.random.default_rng(6)
    for pose in poses[:15]:
        rot = rotation_matrix(pose[None, 3:])[0]
        turned = _pose_from(rz @ pose[:3], rz @ rot @ rz.T)
        kin, kin_t = inverse_kinematics(pose[None], nominal), inverse_kinematics(turned[None], nominal)
        np.testing.assert_allclose(kin_t.lengths[0], np.roll(kin.lengths[0], 2), rtol=0, atol=1e-14)
        twist = rng.standard_normal(6)
        twist_t = np.r_[rz @ twist[:3], rz @ twist[3:]]
        np.testing.assert_allclose(kin_t.rates(twist_t[None])[0], np.roll(kin.rates(twist[None])[0], 2),
                                   rtol=0, atol=1e-13)
        np.testing.assert_allclose(kin_t.cardan_angles[0], np.roll(kin.cardan_angles[0], 2, axis=0),
                                   rtol=0, atol=1e-12)
