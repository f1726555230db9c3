"""A signal taken from the design's sample time to a controller's: low-pass filtered first when the
controller is slower (no content above its Nyquist frequency folds back into the band), then a cubic
spline through the samples. Used for the controller CSV and for the limits checked on what it holds."""
from __future__ import annotations

import numpy as np

#: The anti-alias filter's cutoff as a fraction of the new Nyquist frequency, and its order.
ANTI_ALIAS_FRACTION, ANTI_ALIAS_ORDER = 0.8, 4


def resampled(time: np.ndarray, values: np.ndarray, sample_time: float) -> tuple[np.ndarray, np.ndarray, str | None]:
    """time (N,) s and values (N, k) on the grid of `sample_time` s from time[0] to no later than
    time[-1], and what was done to them (None: the grids agree, the values themselves). Downsampling
    filters each column first with a zero-phase Butterworth (scipy.signal.sosfiltfilt, order
    ANTI_ALIAS_ORDER both ways) at ANTI_ALIAS_FRACTION x the new Nyquist frequency; then a cubic
    spline through the samples (not-a-knot ends)."""
    h = float(np.median(np.diff(time)))
    if abs(sample_time - h) <= 1e-9 * h:
        return time, values, None
    from scipy.interpolate import CubicSpline

    note = "cubic spline through the design's samples"
    if sample_time > h:
        from scipy.signal import butter, sosfiltfilt

        cutoff = ANTI_ALIAS_FRACTION * 0.5 / sample_time
        values = sosfiltfilt(butter(ANTI_ALIAS_ORDER, cutoff, fs=1.0 / h, output="sos"), values, axis=0)
        note = (f"low-pass filtered first: zero-phase Butterworth of order {ANTI_ALIAS_ORDER} at {cutoff:.6g} Hz, "
                f"{ANTI_ALIAS_FRACTION:g} x the new Nyquist frequency; then a {note}")
    grid = time[0] + sample_time * np.arange(int(np.floor((time[-1] - time[0]) / sample_time + 1e-9)) + 1)
    return grid, CubicSpline(time, values, axis=0)(grid), f"resampled from the design's sample time {h:.9g} s to " \
        f"{sample_time:.9g} s ({note})"
