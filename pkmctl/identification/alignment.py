"""Does a measurement belong to the trajectory it is said to have run? Duration, sample time and
alignment in time, checked before the trajectory's excitation window is used on the measurement.

The measurement's clock may start anywhere (a logger's time of day, 1000 s): its first sample is
taken as the trajectory's first, and the alignment check confirms it. Alignment is the lag that
maximises the cross-correlation of the measured strut lengths with the trajectory's (both with
their means removed), summed over the struts: a closed loop follows its reference within a few
milliseconds, so a lag beyond `MAX_LAG_S` means the log starts elsewhere than the trajectory.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The largest lag (s) of the measured lengths behind the reference taken as aligned: the tracking
#: lag of a closed loop (a few ms), with margin.
MAX_LAG_S = 0.02
#: Relative difference of durations taken as the same run (a logger may add or drop a few samples).
DURATION_TOLERANCE = 0.01


@dataclass(frozen=True)
class Alignment:
    """How a measurement lies against a trajectory: `offset` s to add to trajectory times to get
    measurement times, `lag` s of the best cross-correlation after that offset, and whether it
    matches; `problem` says what differs when it does not."""

    offset: float
    lag: float
    problem: str = ""


def align(meas_time: np.ndarray, meas_lengths: np.ndarray, traj_time: np.ndarray, traj_lengths: np.ndarray,
          sample_time: float) -> Alignment:
    """Compare a measurement (times (N,) s, strut lengths (N, 6) m) with a trajectory (times (M,),
    lengths (M, 6)) sampled every `sample_time` s (see the module docstring)."""
    offset = float(meas_time[0] - traj_time[0])
    steps = np.diff(meas_time)
    step = float(np.median(steps)) if steps.size else sample_time
    if abs(step - sample_time) > 1e-6 * sample_time:
        return Alignment(offset, 0.0, f"the measurement is sampled every {step:.9g} s, the trajectory every "
                                      f"{sample_time:.9g} s")
    n, m = len(meas_time), len(traj_time)
    if abs(n - m) > max(2, DURATION_TOLERANCE * m):
        return Alignment(offset, 0.0, f"the measurement lasts {n * step:.6g} s ({n} samples), the trajectory "
                                      f"{m * sample_time:.6g} s ({m} samples)")
    k = min(n, m)
    a = meas_lengths[:k] - meas_lengths[:k].mean(axis=0)
    b = traj_lengths[:k] - traj_lengths[:k].mean(axis=0)
    size = 1 << int(np.ceil(np.log2(2 * k)))
    spectrum = np.fft.rfft(a, size, axis=0) * np.conj(np.fft.rfft(b, size, axis=0))
    correlation = np.fft.irfft(spectrum.sum(axis=1), size)  # lag l at index l (l < 0 at size + l)
    lags = np.concatenate([np.arange(0, k), np.arange(-k + 1, 0)])
    values = np.concatenate([correlation[:k], correlation[size - k + 1:]])
    lag = float(lags[int(np.argmax(values))] * sample_time)
    if abs(lag) > MAX_LAG_S:
        return Alignment(offset, lag, f"the measured strut lengths follow the trajectory's "
                                      f"{'late' if lag > 0 else 'early'} by {abs(lag):.4g} s (aligned runs lag by "
                                      f"at most {MAX_LAG_S:g} s)")
    return Alignment(offset, lag)
