"""Vibration trajectories of a test stand (docs/hsp.md): a sine in any platform direction, as the
Fourier series of one harmonic, faded in and out, that `design_trajectory` samples and checks
against every limit of the machine."""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pkmctl.machine.machine import Machine
from pkmctl.trajectory.spec import FourierSpec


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
    >>> spec = vibration_sine(hsp, direction=[0, 0, 1, 0, 0, 0], peak_to_peak=0.025, frequency_hz=10, periods=5)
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
