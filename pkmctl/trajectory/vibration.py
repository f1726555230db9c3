"""Vibration trajectories of a test stand (docs/hsp.md): a sine in any platform direction, as the
Fourier series of one harmonic, faded in and out, the motion of a multi-axis sine sweep
(`SineSweepSpec`) and the road-like random profile (`RoadSpec`, sampled as its Fourier series
`road_series`), which `design_trajectory` samples and checks against every limit of the machine."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pkmctl.machine.machine import Machine
from pkmctl.trajectory.profiles import quintic_step
from pkmctl.trajectory.spec import FourierSpec, RoadSpec, SineSweepSpec


def vibration_sine(machine: Machine, *, direction: Sequence[float], peak_to_peak: float, frequency_hz: float,
                   periods: int, fade_time: float = 0.1, rest_before: float = 0.05, rest_after: float = 0.05,
                   offset: Sequence[float] | None = None, phase_deg: float = 0.0) -> FourierSpec:
    """A sine of `frequency_hz` Hz and `peak_to_peak` (m for a translation, rad for a rotation)
    along `direction` (x, y, z, roll, pitch, yaw; normalised to unit length) about `offset` (the
    machine's home pose by default), `periods` whole periods at full amplitude, sampled at the
    machine's controller rate. The standard regime of the HSP is direction (0, 0, 1, 0, 0, 0)
    (heave) or (1, 0, 0, 0, 0, 0) (surge), 25 mm peak to peak at 10 Hz.

    >>> import pkmctl
    >>> hsp = pkmctl.build_machine(pkmctl.load_preset("hsp"))
    >>> spec = pkmctl.vibration_sine(hsp, direction=[0, 0, 1, 0, 0, 0], peak_to_peak=0.025, frequency_hz=10,
    ...                              periods=5)
    >>> round(spec.a[2][0], 4)
    0.0125
    """
    d = np.asarray(direction, dtype=float)
    if d.shape != (6,) or not np.isfinite(d).all() or np.linalg.norm(d) == 0:
        raise ValueError(f"direction must be 6 finite numbers, not all 0 (got {list(direction)})")
    d = d / np.linalg.norm(d)
    amplitude = 0.5 * peak_to_peak * d
    phase = np.radians(phase_deg)
    centre = machine.model.home_pose if offset is None else np.asarray(offset, dtype=float)
    return FourierSpec(
        fundamental_hz=float(frequency_hz), a=tuple((float(v * np.cos(phase)),) for v in amplitude),
        b=tuple((float(v * np.sin(phase)),) for v in amplitude), offset=tuple(float(v) for v in centre),
        periods=int(periods), fade_time=float(fade_time), sample_time=float(machine.controller.sample_time),
        rest_before=float(rest_before), rest_after=float(rest_after))


def sweep_phase(spec: SineSweepSpec, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """phi (rad), phi' = 2 pi f (rad/s) and phi'' (rad/s^2) of the sweep at tau s into it."""
    f0, f1, T = spec.start_hz, spec.stop_hz, spec.sweep_time
    if spec.law == "linear" or f0 == f1:
        rate = (f1 - f0) / T
        return 2 * np.pi * (f0 * tau + 0.5 * rate * tau**2), 2 * np.pi * (f0 + rate * tau), 2 * np.pi * rate * np.ones_like(tau)
    k = np.log(f1 / f0) / T
    f = f0 * np.exp(k * tau)
    return 2 * np.pi * (f - f0) / k, 2 * np.pi * f, 2 * np.pi * k * f


def sine_sweep_motion(spec: SineSweepSpec, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose, pose_dot, pose_ddot (N, 6) of the sweep at times t (s), analytically (see SineSweepSpec)."""
    T, fade = spec.sweep_time, spec.fade_time
    tau = np.clip(np.asarray(t, dtype=float) - spec.rest_before, 0.0, T)
    rise, rise_d, rise_dd = quintic_step(tau / fade)
    fall, fall_d, fall_dd = quintic_step((T - tau) / fade)
    w = rise * fall
    w_d = (rise_d * fall - rise * fall_d) / fade
    w_dd = (rise_dd * fall - 2 * rise_d * fall_d + rise * fall_dd) / fade**2
    phi, phi_d, phi_dd = sweep_phase(spec, tau)
    arg = phi[:, None] + np.radians(np.asarray(spec.phase_deg))[None, :]
    s, c = np.sin(arg), np.cos(arg)
    amp = 0.5 * np.asarray(spec.peak_to_peak, dtype=float)[None, :]
    w, w_d, w_dd, phi_d, phi_dd = (v[:, None] for v in (w, w_d, w_dd, phi_d, phi_dd))
    pose = np.asarray(spec.offset, dtype=float)[None, :] + amp * w * s
    pose_dot = amp * (w_d * s + w * c * phi_d)
    pose_ddot = amp * (w_dd * s + 2 * w_d * c * phi_d + w * (c * phi_dd - s * phi_d**2))
    return pose, pose_dot, pose_ddot


def road_amplitudes(spec: RoadSpec) -> tuple[np.ndarray, np.ndarray]:
    """The lines' frequencies f_l (L,) Hz and the displacement amplitude of each line per pose
    coordinate (6, L) m or rad: A = sqrt(2 S(f_l) df), df = 1 / period_s, divided by (2 pi f_l)^2
    for an acceleration PSD (see `RoadSpec`)."""
    freqs = np.asarray(spec.line_numbers, dtype=float) / spec.period_s
    shape = (freqs / spec.band_hz[0]) ** spec.slope
    amplitude = np.sqrt(2.0 * np.outer(spec.psd, shape) / spec.period_s)
    if spec.quantity == "acceleration":
        amplitude = amplitude / (2 * np.pi * freqs) ** 2
    return freqs, amplitude


def road_series(spec: RoadSpec) -> FourierSpec:
    """The road profile as the Fourier series it is sampled as: fundamental 1 / period_s, the lines
    of `road_amplitudes` with phases uniform in [0, 2 pi) from `np.random.default_rng(spec.seed)`
    (one per coordinate and line, drawn for all six coordinates), the harmonics outside the band 0."""
    _, amplitude = road_amplitudes(spec)
    lines = np.asarray(spec.line_numbers)
    phase = np.random.default_rng(spec.seed).uniform(0.0, 2 * np.pi, amplitude.shape)
    a, b = np.zeros((6, lines[-1])), np.zeros((6, lines[-1]))
    a[:, lines - 1], b[:, lines - 1] = amplitude * np.cos(phase), amplitude * np.sin(phase)
    return FourierSpec(fundamental_hz=1.0 / spec.period_s, a=a.tolist(), b=b.tolist(), offset=spec.offset,
                       periods=spec.periods, fade_time=spec.fade_time, sample_time=spec.sample_time,
                       rest_before=spec.rest_before, rest_after=spec.rest_after)
