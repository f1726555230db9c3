"""Tests of pkmctl.trajectory: analytic derivatives, rest, geometry, Fourier window, validators."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from pkmctl.trajectory import (
    CircleSpec,
    FourierSpec,
    SquareSpec,
    TrajectorySamples,
    breakpoints,
    evaluate,
    fade_window,
    fourier_basis,
    fourier_series,
    generate,
    learning_circle,
    learning_square,
    parse_trajectory_spec,
    periodic_mask,
    periodic_window,
    quintic_move,
    quintic_step,
    sample_times,
    speed_ramp,
    split_coefficients,
    square_corners,
    stack_coefficients,
    validation_circle,
)
from pkmctl.trajectory.tasks import duration


def _fourier_spec(**overrides) -> FourierSpec:
    rng = np.random.default_rng(7)
    n = 3
    scale = np.array([0.02, 0.02, 0.02, 0.03, 0.03, 0.03])[:, None] / np.arange(1, n + 1)
    fields = dict(
        fundamental_hz=0.5,
        a=(rng.standard_normal((6, n)) * scale).tolist(),
        b=(rng.standard_normal((6, n)) * scale).tolist(),
        offset=[0.01, -0.02, 0.65, 0.01, 0.0, -0.02],
        periods=2,
        fade_time=0.8,
        rest_before=0.1,
        rest_after=0.15,
    )
    fields.update(overrides)
    return FourierSpec(**fields)


SPECS = {
    "circle": learning_circle(),
    "validation_circle": validation_circle(),
    "square": learning_square(),
    "square_two_laps_no_dwell": SquareSpec(
        centre=(0.01, 0.02, 0.6), side=0.1, edge_time=0.3, dwell_time=0.0, laps=2
    ),
    "fourier": _fourier_spec(),
}


# ------------------------------------------------------------------------------------------
# profiles


def test_quintic_step_values_and_derivatives():
    tau = np.linspace(-0.5, 1.5, 2001)
    s, ds, dds = quintic_step(tau)
    assert s[0] == 0 and s[-1] == 1 and np.all(np.diff(s) >= 0)
    h = 1e-5
    inner = (tau > 2 * h) & (tau < 1 - 2 * h)
    sp, dsp, _ = quintic_step(tau + h)
    sm, dsm, _ = quintic_step(tau - h)
    # third derivative of s is at most 60, the fourth 360: central-difference errors h^2/6 * that
    assert np.max(np.abs((sp - sm) / (2 * h) - ds)) < 60 * h**2
    assert np.max(np.abs(((dsp - dsm) / (2 * h) - dds)[inner])) < 360 * h**2
    assert quintic_step(0.5)[0] == pytest.approx(0.5)


def test_quintic_move_and_speed_ramp_scale_with_time():
    t = np.array([0.5, 1.0, 1.5, 3.0])
    s, s_dot, _ = quintic_move(t, 1.0, 0.5)
    np.testing.assert_allclose(s, [0.0, 0.0, 1.0, 1.0])
    np.testing.assert_allclose(s_dot, 0.0, atol=1e-12)  # at rest before, at both ends of, and after the move
    assert quintic_move(1.25, 1.0, 0.5)[1] == pytest.approx(1.875 / 0.5)
    dist, speed, acc = speed_ramp(np.array([0.0, 2.0, 3.0]), 0.0, 2.0, 0.4)
    np.testing.assert_allclose(dist, [0.0, 0.4 * 2.0 / 2, 0.4 * 2.0 / 2 + 0.4])
    np.testing.assert_allclose(speed, [0.0, 0.4, 0.4])
    np.testing.assert_allclose(acc, 0.0, atol=1e-15)
    with pytest.raises(ValueError, match="duration"):
        quintic_move(t, 0.0, 0.0)


# ------------------------------------------------------------------------------------------
# analytic derivatives against central differences


@pytest.mark.parametrize("name", sorted(SPECS))
def test_derivatives_match_central_differences(name):
    spec = SPECS[name]
    rng = np.random.default_rng(3)
    end = duration(spec)
    t = np.sort(rng.uniform(0.0, end, 4000))
    h = 1e-4
    # the third derivative may jump at segment boundaries: there the second-derivative check
    # degrades to O(h), so those neighbourhoods are left out of it
    near = np.min(np.abs(t[:, None] - breakpoints(spec)[None, :]), axis=1) < 2 * h
    _, pose_dot, pose_ddot = evaluate(spec, t)
    plus, minus = evaluate(spec, t + h), evaluate(spec, t - h)
    fd_vel = (plus[0] - minus[0]) / (2 * h)
    fd_acc = (plus[1] - minus[1]) / (2 * h)
    # bounds of the third and fourth derivatives from the analytic acceleration on a fine grid
    grid = np.linspace(0.0, end, 20001)
    step = grid[1] - grid[0]
    acc_grid = evaluate(spec, grid)[2]
    jerk = np.diff(acc_grid, axis=0) / step
    snap = np.diff(jerk, axis=0) / step
    keep = np.min(np.abs(grid[1:-1, None] - breakpoints(spec)[None, :]), axis=1) > 3 * step
    jerk_max = np.max(np.abs(jerk)) + 1.0
    snap_max = np.max(np.abs(snap[keep])) + 1.0
    # central differences: error <= h^2 / 6 * max|next derivative|; factor 2 for the bound estimate
    tol_vel = 2 * h**2 / 6 * jerk_max + 1e-10
    tol_acc = 2 * h**2 / 6 * snap_max + 1e-9
    assert tol_vel < 1e-5 and tol_acc < 1e-4  # the test must stay sharp
    assert np.max(np.abs(fd_vel - pose_dot)) < tol_vel
    assert np.max(np.abs((fd_acc - pose_ddot)[~near])) < tol_acc
    # acceleration is continuous: no jump across the breakpoints either
    at_breaks = evaluate(spec, breakpoints(spec))
    up, down = evaluate(spec, breakpoints(spec) + h), evaluate(spec, breakpoints(spec) - h)
    np.testing.assert_allclose(up[2] - down[2], 0.0, atol=jerk_max * 2 * h)
    np.testing.assert_allclose((up[1] - down[1]) / (2 * h) - at_breaks[2], 0.0, atol=jerk_max * h)


@pytest.mark.parametrize("name", sorted(SPECS))
def test_starts_and_ends_at_rest_on_the_sample_grid(name):
    spec = SPECS[name]
    samples = generate(spec)
    assert isinstance(samples, TrajectorySamples)
    n = samples.n_samples
    assert samples.pose.shape == samples.pose_dot.shape == samples.pose_ddot.shape == (n, 6)
    np.testing.assert_allclose(samples.time, np.arange(n) * spec.sample_time)
    assert samples.time[0] == 0.0
    assert samples.time[-1] >= duration(spec) - 1e-9
    assert samples.time[-1] < duration(spec) + spec.sample_time
    for index in (0, -1):
        np.testing.assert_allclose(samples.pose_dot[index], 0.0, atol=1e-12)
        np.testing.assert_allclose(samples.pose_ddot[index], 0.0, atol=1e-12)
    # at rest during the rests before and after
    before = samples.time <= spec.rest_before
    after = samples.time >= duration(spec) - spec.rest_after
    for mask, index in ((before, 0), (after, -1)):
        np.testing.assert_allclose(samples.pose[mask] - samples.pose[index], 0.0, atol=1e-12)
        np.testing.assert_allclose(samples.pose_dot[mask], 0.0, atol=1e-12)
    assert samples.description
    with pytest.raises(ValueError):
        samples.pose[0, 0] = 1.0  # read-only


# ------------------------------------------------------------------------------------------
# circle


def test_circle_radius_speed_and_level_orientation():
    spec = learning_circle()
    samples = generate(spec)
    centre = np.asarray(spec.centre)
    np.testing.assert_allclose(samples.pose[0, :3], centre + [spec.radius, 0.0, 0.0], atol=1e-15)
    radius = np.linalg.norm(samples.pose[:, :2] - centre[:2], axis=1)
    np.testing.assert_allclose(radius, spec.radius, rtol=1e-12)
    np.testing.assert_allclose(samples.pose[:, 2], centre[2])
    np.testing.assert_allclose(samples.pose[:, 3:], 0.0)
    t0 = spec.rest_before + spec.ramp_time
    t1 = t0 + spec.laps * 2 * math.pi * spec.radius / spec.path_speed
    cruise = (samples.time >= t0) & (samples.time <= t1)
    speed = np.linalg.norm(samples.pose_dot[:, :3], axis=1)
    np.testing.assert_allclose(speed[cruise], spec.path_speed, rtol=1e-12)
    accel = np.linalg.norm(samples.pose_ddot[:, :3], axis=1)
    np.testing.assert_allclose(accel[cruise], spec.path_speed**2 / spec.radius, rtol=1e-9)
    assert np.all(speed <= spec.path_speed * (1 + 1e-12))
    # the laps are whole: the constant-speed phase ends where it started
    p0, _, _ = evaluate(spec, np.array([t0, t1]))
    np.testing.assert_allclose(p0[0], p0[1], atol=1e-12)
    # total arc: the laps plus half a ramp time at full speed for each ramp
    arc = np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(samples.time))
    expected = spec.laps * 2 * math.pi * spec.radius + spec.path_speed * spec.ramp_time
    assert arc == pytest.approx(expected, rel=1e-6)


def test_validation_circle_is_the_papers():
    spec = validation_circle()
    assert 2 * spec.radius == pytest.approx(0.3) and spec.path_speed == 1.0
    assert spec.centre[2] == pytest.approx(0.65)


# ------------------------------------------------------------------------------------------
# square


def test_square_visits_its_corners_with_dwells():
    spec = learning_square()
    assert spec.side == 0.28 and spec.edge_time == 0.6 and spec.dwell_time == 0.15 and spec.laps == 1
    corners = square_corners(spec)
    h = spec.side / 2
    np.testing.assert_allclose(
        corners, np.asarray(spec.centre) + [[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]]
    )
    step = spec.edge_time + spec.dwell_time
    arrivals = spec.rest_before + spec.edge_time + step * np.arange(4)
    pose, pose_dot, pose_ddot = evaluate(spec, arrivals)
    np.testing.assert_allclose(pose[:, :3], corners[[1, 2, 3, 0]], atol=1e-15)
    np.testing.assert_allclose(pose_dot, 0.0, atol=1e-15)
    np.testing.assert_allclose(pose_ddot, 0.0, atol=1e-12)
    # during a dwell the platform stays at its corner
    mid_dwell = arrivals[:3] + spec.dwell_time / 2
    np.testing.assert_allclose(evaluate(spec, mid_dwell)[0][:, :3], corners[1:], atol=1e-15)
    # every sample lies on the square's outline and at its height, level
    samples = generate(spec)
    rel = samples.pose[:, :2] - np.asarray(spec.centre)[:2]
    assert np.all(np.max(np.abs(rel), axis=1) == pytest.approx(h, abs=1e-12))
    np.testing.assert_allclose(samples.pose[:, 2], spec.centre[2])
    np.testing.assert_allclose(samples.pose[:, 3:], 0.0)
    # peak edge speed of a quintic: 1.875 side / edge_time
    speed = np.linalg.norm(samples.pose_dot[:, :3], axis=1)
    assert speed.max() == pytest.approx(1.875 * spec.side / spec.edge_time, rel=1e-5)
    expected = spec.rest_before + 4 * spec.edge_time + 3 * spec.dwell_time + spec.rest_after
    assert duration(spec) == pytest.approx(expected)


# ------------------------------------------------------------------------------------------
# Fourier


def test_fourier_equals_the_pure_series_on_the_periodic_window():
    spec = _fourier_spec()
    samples = generate(spec)
    start, end = periodic_window(spec)
    assert start == pytest.approx(spec.rest_before + spec.fade_time)
    assert end - start == pytest.approx(spec.periods / spec.fundamental_hz)
    mask = periodic_mask(spec, samples.time)
    assert mask.sum() == pytest.approx((end - start) / spec.sample_time, abs=1)
    pure = fourier_series(spec, samples.time[mask])
    for got, want in zip((samples.pose, samples.pose_dot, samples.pose_ddot), pure):
        np.testing.assert_allclose(got[mask], want, rtol=0, atol=1e-13)
    # the same, written out as eq. 10 with the a (sin) / b (cos) coefficients
    t = samples.time[mask]
    a, b, offset = np.asarray(spec.a), np.asarray(spec.b), np.asarray(spec.offset)
    harmonic = np.arange(1, spec.n_harmonics + 1)
    phase = 2 * np.pi * spec.fundamental_hz * t[:, None] * harmonic[None, :]
    series = offset + np.sin(phase) @ a.T + np.cos(phase) @ b.T
    np.testing.assert_allclose(samples.pose[mask], series, atol=1e-13)
    # starts and ends at rest at the offset
    np.testing.assert_allclose(samples.pose[0], offset, atol=1e-15)
    np.testing.assert_allclose(samples.pose[-1], offset, atol=1e-15)
    # the window is 0 / 1 where it should be
    checks = np.array([0.0, spec.rest_before, start, 0.5 * (start + end), end, samples.time[-1]])
    w = fade_window(spec, checks)[0]
    np.testing.assert_allclose(w, [0, 0, 1, 1, 1, 0], atol=1e-15)


def test_fourier_basis_and_coefficients_round_trip():
    spec = _fourier_spec()
    t = np.linspace(0.0, 3.0, 301)
    basis, basis_dot, basis_ddot = fourier_basis(t, spec.fundamental_hz, spec.n_harmonics)
    assert basis.shape == basis_dot.shape == basis_ddot.shape == (t.size, 2 * spec.n_harmonics + 1)
    h = 1e-5
    fd = (fourier_basis(t + h, 0.5, 3)[0] - fourier_basis(t - h, 0.5, 3)[0]) / (2 * h)
    np.testing.assert_allclose(fd, basis_dot, atol=(2 * np.pi * 1.5) ** 3 * h**2)
    fd2 = (fourier_basis(t + h, 0.5, 3)[1] - fourier_basis(t - h, 0.5, 3)[1]) / (2 * h)
    np.testing.assert_allclose(fd2, basis_ddot, atol=(2 * np.pi * 1.5) ** 4 * h**2)
    theta = stack_coefficients(spec.offset, spec.a, spec.b)
    assert theta.shape == (2 * spec.n_harmonics + 1, 6)
    offset, a, b = split_coefficients(theta)
    np.testing.assert_array_equal(a, np.asarray(spec.a))
    np.testing.assert_array_equal(b, np.asarray(spec.b))
    np.testing.assert_array_equal(offset, np.asarray(spec.offset))
    # least squares over whole periods recovers the coefficients from sampled poses
    samples = generate(spec)
    mask = periodic_mask(spec, samples.time)
    design = fourier_basis(samples.time[mask], spec.fundamental_hz, spec.n_harmonics)[0]
    fitted, *_ = np.linalg.lstsq(design, samples.pose[mask], rcond=None)
    np.testing.assert_allclose(fitted, theta, atol=1e-12)


# ------------------------------------------------------------------------------------------
# specs and validators


def test_union_dispatches_on_kind_and_defaults():
    spec = parse_trajectory_spec(
        {"kind": "circle", "centre": [0, 0, 0.65], "radius": 0.1, "path_speed": 0.2, "ramp_time": 0.3}
    )
    assert isinstance(spec, CircleSpec)
    assert spec.sample_time == 0.001 and spec.rest_before == 0.2 and spec.rest_after == 0.2
    assert spec.laps == 1
    square = parse_trajectory_spec(
        {"kind": "square", "centre": [0, 0, 0.65], "side": 0.1, "edge_time": 0.3, "dwell_time": 0.1}
    )
    assert isinstance(square, SquareSpec)
    with pytest.raises(ValidationError):
        spec.radius = 2.0  # frozen


def _errors(exc: pytest.ExceptionInfo) -> list[tuple[tuple, str]]:
    return [(tuple(e["loc"]), e["msg"]) for e in exc.value.errors()]


CIRCLE = {"kind": "circle", "centre": [0, 0, 0.65], "radius": 0.1, "path_speed": 0.2, "ramp_time": 0.3}


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("radius", -0.1, "greater than 0"),
        ("path_speed", 0.0, "greater than 0"),
        ("ramp_time", -1.0, "greater than 0"),
        ("laps", 0, "greater than or equal to 1"),
        ("laps", 1.5, "integer"),
        ("sample_time", 0.0, "greater than 0"),
        ("rest_before", -0.1, "greater than or equal to 0"),
        ("radius", float("nan"), "finite"),
    ],
)
def test_circle_validators_name_the_field(field, value, message):
    with pytest.raises(ValidationError) as exc:
        parse_trajectory_spec({**CIRCLE, field: value})
    errors = _errors(exc)
    assert len(errors) == 1
    loc, msg = errors[0]
    assert loc[-1] == field and message in msg


def test_bad_centre_and_unknown_keys_are_rejected():
    with pytest.raises(ValidationError) as exc:
        parse_trajectory_spec({**CIRCLE, "centre": [0, 0]})
    assert any("centre" in loc for loc, _ in _errors(exc))
    with pytest.raises(ValidationError) as exc:
        parse_trajectory_spec({**CIRCLE, "radus": 0.2})
    assert any(loc[-1] == "radus" and "Extra inputs" in msg for loc, msg in _errors(exc))
    with pytest.raises(ValidationError) as exc:
        parse_trajectory_spec({**CIRCLE, "kind": "ellipse"})
    assert "circle" in str(exc.value) and "fourier" in str(exc.value)
    with pytest.raises(ValidationError) as exc:
        SquareSpec(centre=(0, 0, 0.65), side=-0.2, edge_time=0.5, dwell_time=-0.1)
    assert {loc[-1] for loc, _ in _errors(exc)} == {"side", "dwell_time"}


def test_fourier_validators_name_the_field():
    base = _fourier_spec().model_dump()
    with pytest.raises(ValidationError) as exc:
        FourierSpec(**{**base, "a": base["a"][:5]})
    (loc, msg), = _errors(exc)
    assert loc == ("a",) and "shape (6, n)" in msg and "5 rows" in msg
    with pytest.raises(ValidationError) as exc:
        FourierSpec(**{**base, "b": [row[:2] for row in base["b"]]})
    (loc, msg), = _errors(exc)
    assert loc == ("b",) and "same shape as a" in msg
    ragged = [list(row) for row in base["a"]]
    ragged[2] = ragged[2][:1]
    with pytest.raises(ValidationError) as exc:
        FourierSpec(**{**base, "a": ragged})
    (loc, msg), = _errors(exc)
    assert loc == ("a",) and "different lengths" in msg
    with pytest.raises(ValidationError) as exc:
        FourierSpec(**{**base, "offset": [0.0] * 5})
    assert all(loc[0] == "offset" for loc, _ in _errors(exc))
    for field, value in (("fundamental_hz", -1.0), ("fade_time", 0.0), ("periods", 0)):
        with pytest.raises(ValidationError) as exc:
            FourierSpec(**{**base, field: value})
        assert [loc for loc, _ in _errors(exc)] == [(field,)]
    with pytest.raises(ValidationError, match="Nyquist"):
        FourierSpec(**{**base, "fundamental_hz": 200.0})


def test_fields_are_documented_with_units():
    for model in (CircleSpec, SquareSpec, FourierSpec):
        for name, info in model.model_fields.items():
            if name == "kind":
                continue
            assert info.description, f"{model.__name__}.{name} has no description"
    assert CircleSpec.model_config["extra"] == "forbid" and CircleSpec.model_config["frozen"]


def test_sample_grid_rounds_the_end_up():
    spec = SquareSpec(
        centre=(0, 0, 0.65), side=0.1, edge_time=0.3004, dwell_time=0.0, sample_time=0.001
    )
    t = sample_times(spec)
    assert t[-1] >= duration(spec) and t[-1] - duration(spec) < spec.sample_time
    samples = generate(spec)
    np.testing.assert_allclose(samples.pose_dot[-1], 0.0, atol=1e-15)
