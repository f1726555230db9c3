"""Velocities and accelerations of measured motion (docs/conventions.md, derivatives). Pure numerics, no I/O.

Two routes, for samples ``time`` (N,) s and a measured signal (N, k) (poses from the forward
kinematics of the measured strut lengths, or the lengths themselves):

- **Fourier route** (:func:`fourier_fit`, :func:`fourier_derivatives`): on the samples of a window
  [t0, t1) holding whole periods of an excitation of the form of eq. 10, least squares of a finite
  Fourier series (the excitation's fundamental, ``n_harmonics`` harmonics, a constant term; the
  basis of :func:`pkmctl.trajectory.fourier.fourier_basis`, in the same time ``t``) to each
  coordinate, then the analytic first and second derivatives of the fit. The noise reaches the
  estimate only through the 2n+1 coefficients per coordinate, each averaged over the whole window,
  so the derivative error falls as 1/sqrt(window length) and does not grow with a filter band.
  It assumes the motion *is* such a series on the window (after the fade-in, with the machine
  following the designed series): anything else (tracking errors at other frequencies) shows up
  in the fit's residual RMS, which :class:`FourierFit` reports per coordinate.
- **Zero-phase route** (:func:`zero_phase_derivatives`), kept for comparison and for motions that
  are not periodic: a Butterworth low-pass run forward and backward (``scipy.signal.sosfiltfilt``,
  no phase lag; the magnitude response is squared, 1 / (1 + (f / fc)^(2 order))), then central
  differences. The cutoff comes from the caller or from :func:`choose_cutoff`.

Rule of :func:`choose_cutoff`. With a signal power spectral density S(f) and white sensor noise of
one-sided density N0 = 2 sigma^2 / fs, an ideal low-pass at fc followed by exact differentiation
of order d has the mean-square error

    E(fc) = int_fc^inf (2 pi f)^(2d) S(f) df + int_0^fc (2 pi f)^(2d) N0 df,

and dE/dfc = (2 pi fc)^(2d) (N0 - S(fc)) = 0 gives S(fc) = N0 for every derivative order: the
best cutoff is where the signal's spectrum falls to the noise floor. A Butterworth is not a brick
wall, and an excitation's spectrum is made of lines standing 80 dB or more above the floor, which
a cutoff near the top line would attenuate (filtfilt gain 1/2 at fc): the best cutoff then lies
well above the top line, the further the stronger the line. :func:`choose_cutoff` therefore
evaluates the same error, E(fc), with the real filter's gain and the difference operators' gain,
on the spectrum estimated from the data and the documented noise floor, and returns the fc that
minimises it; it reduces to S(fc) = N0 for an ideal filter. In tests/test_derivatives.py the
cutoff chosen this way gives errors within a few per cent of the best cutoff of a grid search.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pkmctl.errors import PkmUserError
from pkmctl.trajectory.fourier import fourier_basis

__all__ = [
    "FourierFit",
    "fourier_fit",
    "fourier_derivatives",
    "fit_residual_rms",
    "zero_phase_derivatives",
    "choose_cutoff",
    "common_cutoff",
    "noise_floor_rms",
    "white_noise_density",
]

#: Relative deviation of a sample step from the median step that still counts as uniform sampling.
UNIFORM_TOLERANCE = 1e-6
#: A fit needs at least this many samples per basis function (coefficient) in the window.
SAMPLES_PER_COEFFICIENT = 3


# ------------------------------------------------------------------------------------------------
# Fourier route


@dataclass(frozen=True)
class FourierFit:
    """Least-squares Fourier fit on the samples of a window of whole periods.

    ``mask`` (N,) marks the samples used (those in ``window`` = [t0, t0 + periods / f)); ``time``
    (M,) are their times; ``pose``, ``pose_dot``, ``pose_ddot`` (M, k) the fitted series and its
    analytic time derivatives there (units of the signal, per s, per s^2); ``coefficients``
    (2n+1, k) in the column order of :func:`fourier_basis`; ``residual_rms`` (k,) the RMS of
    signal - fit per coordinate (units of the signal): for a motion of the excitation's form it is
    the sensor noise, more means the motion has content the series does not hold.
    """

    fundamental_hz: float
    n_harmonics: int
    window: tuple[float, float]
    periods: int
    mask: np.ndarray
    time: np.ndarray
    coefficients: np.ndarray
    pose: np.ndarray
    pose_dot: np.ndarray
    pose_ddot: np.ndarray
    residual_rms: np.ndarray

    def shifted(self, shift: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The series and its derivatives at the window's sample times plus `shift` (s), each (M, k)."""
        if _whole_samples_per_period(self.time, self.fundamental_hz, self.periods):
            return _synthesise(self.coefficients, self.fundamental_hz, self.periods, self.time[0], shift,
                               len(self.time))
        return self.evaluate(self.time + shift)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The fitted series and its first and second derivatives at any times ``t`` (s), each (len(t), k)."""
        basis, basis_dot, basis_ddot = fourier_basis(t, self.fundamental_hz, self.n_harmonics)
        return basis @ self.coefficients, basis_dot @ self.coefficients, basis_ddot @ self.coefficients


def fourier_fit(time: np.ndarray, pose: np.ndarray, fundamental_hz: float, n_harmonics: int,
                window: tuple[float, float]) -> FourierFit:
    """Fit a Fourier series (constant, ``n_harmonics`` harmonics of ``fundamental_hz``) to each
    column of ``pose`` (N, k) on the samples in [t0, t1) and differentiate it analytically.

    The window is shortened to a whole number of periods from t0 (t1 - t0 need not be exact);
    use :func:`pkmctl.trajectory.fourier.periodic_window` for an excitation trajectory. Raises
    PkmUserError if the window holds less than one whole period, is not covered by the samples,
    holds fewer than 3x (2 n_harmonics + 1) samples, or if the top harmonic is not below the
    Nyquist frequency of the sampling.
    """
    time, pose = _check_signal(time, pose, "pose")
    f = float(fundamental_hz)
    if not f > 0 or not np.isfinite(f):
        raise PkmUserError(f"fundamental frequency must be > 0 Hz (got {fundamental_hz})")
    if int(n_harmonics) != n_harmonics or n_harmonics < 1:
        raise PkmUserError(f"n_harmonics must be an integer >= 1 (got {n_harmonics})")
    n = int(n_harmonics)
    t0, t1 = (float(x) for x in window)
    period = 1.0 / f
    periods = int(np.floor((t1 - t0) * f + 1e-9))
    if periods < 1:
        raise PkmUserError(
            f"the fit window [{t0:g}, {t1:g}) s lasts {t1 - t0:g} s, less than one whole period of "
            f"the fundamental ({period:g} s at {f:g} Hz)")
    t_end = t0 + periods * period
    step = float(np.median(np.diff(time)))
    nyquist = 0.5 / step
    if n * f >= nyquist:
        raise PkmUserError(
            f"harmonic {n} of {f:g} Hz ({n * f:g} Hz) is not below the Nyquist frequency {nyquist:g} Hz "
            f"of the samples (step {step:g} s)")
    tol = 1e-6 * step
    if time[0] > t0 + 0.5 * step + tol or time[-1] < t_end - 1.5 * step - tol:
        raise PkmUserError(
            f"the fit window [{t0:g}, {t_end:g}) s ({periods} periods) is not covered by the samples, "
            f"which run from {time[0]:g} s to {time[-1]:g} s")
    mask = (time >= t0 - tol) & (time < t_end - tol)
    size = 2 * n + 1
    m = int(mask.sum())
    if m < SAMPLES_PER_COEFFICIENT * size:
        raise PkmUserError(
            f"the fit window [{t0:g}, {t_end:g}) s holds {m} samples, fewer than "
            f"{SAMPLES_PER_COEFFICIENT} x {size} = {SAMPLES_PER_COEFFICIENT * size} for {size} "
            f"coefficients ({n} harmonics and a constant)")
    t = time[mask]
    if _whole_samples_per_period(t, f, periods):
        coefficients = _dft_coefficients(t, pose[mask], f, n, periods)
        fit, fit_dot, fit_ddot = _synthesise(coefficients, f, periods, t[0], 0.0, len(t))
    else:
        basis, basis_dot, basis_ddot = fourier_basis(t, f, n)
        coefficients, _, rank, _ = np.linalg.lstsq(basis, pose[mask], rcond=None)
        if rank < size:
            raise PkmUserError(
                f"the Fourier basis of {n} harmonics of {f:g} Hz is rank deficient ({rank} of {size}) "
                f"on the {m} samples of the window")
        fit, fit_dot, fit_ddot = basis @ coefficients, basis_dot @ coefficients, basis_ddot @ coefficients
    residual_rms = np.sqrt(np.mean((pose[mask] - fit) ** 2, axis=0))
    return FourierFit(f, n, (t0, t_end), periods, mask, t, coefficients, fit, fit_dot, fit_ddot, residual_rms)


def _whole_samples_per_period(t: np.ndarray, f: float, periods: int) -> bool:
    """True when the window's samples are uniform and hold exactly `periods` periods of a whole
    number of samples each: then the least-squares fit is the discrete Fourier projection."""
    step = (t[-1] - t[0]) / (len(t) - 1)
    per_period = len(t) / periods
    return (per_period == int(per_period) and abs(per_period * step * f - 1.0) < 1e-9
            and np.allclose(np.diff(t), step, rtol=1e-9, atol=0.0))


def _dft_coefficients(t: np.ndarray, values: np.ndarray, f: float, n: int, periods: int) -> np.ndarray:
    """Least-squares coefficients (2n+1, k) in the column order of `fourier_basis`, by FFT: on a
    grid of whole periods the basis columns are orthogonal, so each harmonic l is the DFT bin l P."""
    m = len(t)
    spectrum = np.fft.rfft(values, axis=0)
    bins = np.arange(1, n + 1) * periods
    amplitude = 2.0 * spectrum[bins] / m  # y ~ Re(C e^(i l w (t - t0)))
    d = amplitude * np.exp(-1j * 2.0 * np.pi * f * np.arange(1, n + 1)[:, None] * t[0])
    return np.vstack([spectrum[:1].real / m, -d.imag, d.real])


def _synthesise(coefficients: np.ndarray, f: float, periods: int, t0: float, shift: float, m: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The series and its two derivatives at t0 + shift + j T (j < m, T = 1 / (f m / periods)), by
    inverse FFT; exact for the trigonometric polynomial."""
    n = (coefficients.shape[0] - 1) // 2
    w = 2.0 * np.pi * f * np.arange(1, n + 1)[:, None]
    complex_amp = (coefficients[n + 1:] - 1j * coefficients[1:n + 1]) * np.exp(1j * w * (t0 + shift))
    out = []
    for factor in (np.ones_like(w), 1j * w, -(w**2)):  # value, first and second derivative
        spectrum = np.zeros((m, coefficients.shape[1]), dtype=complex)
        spectrum[np.arange(1, n + 1) * periods] = complex_amp * factor
        out.append(m * np.fft.ifft(spectrum, axis=0).real)
    return out[0] + coefficients[0], out[1], out[2]


def fourier_derivatives(time: np.ndarray, pose: np.ndarray, fundamental_hz: float, n_harmonics: int,
                        window: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pose_fit, pose_dot, pose_ddot), each (M, k), on the M samples of the window of whole
    periods: see :func:`fourier_fit`, which also gives the mask of those samples and the residual."""
    fit = fourier_fit(time, pose, fundamental_hz, n_harmonics, window)
    return fit.pose, fit.pose_dot, fit.pose_ddot


def fit_residual_rms(time: np.ndarray, pose: np.ndarray, fundamental_hz: float, n_harmonics: int,
                     window: tuple[float, float]) -> np.ndarray:
    """RMS (k,) per coordinate of the measured signal minus its Fourier fit on the window."""
    return fourier_fit(time, pose, fundamental_hz, n_harmonics, window).residual_rms


# ------------------------------------------------------------------------------------------------
# Zero-phase route


def zero_phase_derivatives(time: np.ndarray, signal: np.ndarray, cutoff_hz: float | np.ndarray | None,
                           order: int = 4, *, noise_rms: float | np.ndarray | None = None
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(smoothed, first derivative, second derivative), each (N, k), of ``signal`` (N, k).

    Low-pass: Butterworth of ``order`` at ``cutoff_hz`` (a number, or one per column) run forward
    and backward (sosfiltfilt, zero phase, odd extension of about 3 / cutoff s at each end). Then
    central differences: ``np.gradient`` with second-order edges for the first derivative, the
    three-point second difference (second-order one-sided at the two ends) for the second. With
    ``cutoff_hz=None`` the cutoff is chosen by :func:`choose_cutoff` for ``noise_rms``. Needs
    uniform sampling; raises PkmUserError otherwise or for a cutoff not in (0, Nyquist).
    """
    time, signal = _check_signal(time, signal, "signal")
    step = _uniform_step(time)
    n, k = signal.shape
    if cutoff_hz is None:
        if noise_rms is None:
            raise PkmUserError("zero-phase differentiation needs a cutoff frequency or the sensor noise RMS")
        cutoff_hz = choose_cutoff(time, signal, noise_rms)
    cutoffs = np.broadcast_to(np.asarray(cutoff_hz, dtype=float), (k,))
    nyquist = 0.5 / step
    for fc in cutoffs:
        if not 0 < fc < nyquist:
            raise PkmUserError(f"cutoff {fc:g} Hz must be between 0 and the Nyquist frequency {nyquist:g} Hz")
    if int(order) != order or order < 1:
        raise PkmUserError(f"filter order must be an integer >= 1 (got {order})")
    smooth = np.empty_like(signal)
    for j, fc in enumerate(cutoffs):
        smooth[:, j] = zero_phase_lowpass(signal[:, j], step, float(fc), int(order))
    first = np.gradient(smooth, step, axis=0, edge_order=2)
    return smooth, first, _second_difference(smooth, step)


def zero_phase_lowpass(signal: np.ndarray, step: float, cutoff_hz: float, order: int = 4) -> np.ndarray:
    """`signal` (N, ...) low-passed along time (axis 0, samples `step` s apart) by a Butterworth of
    `order` at `cutoff_hz`, forward and backward (zero phase; odd extension of about 3 / cutoff s)."""
    from scipy import signal as sps
    n = signal.shape[0]
    sos = sps.butter(int(order), cutoff_hz / (0.5 / step), output="sos")
    padlen = int(min(n - 1, np.ceil(3.0 / (cutoff_hz * step))))
    return sps.sosfiltfilt(sos, signal, axis=0, padtype="odd", padlen=padlen)


def _second_difference(x: np.ndarray, step: float) -> np.ndarray:
    out = np.empty_like(x)
    out[1:-1] = (x[2:] - 2.0 * x[1:-1] + x[:-2]) / step**2
    if len(x) >= 4:
        out[0] = (2.0 * x[0] - 5.0 * x[1] + 4.0 * x[2] - x[3]) / step**2
        out[-1] = (2.0 * x[-1] - 5.0 * x[-2] + 4.0 * x[-3] - x[-4]) / step**2
    else:
        out[0], out[-1] = out[1], out[-2]
    return out


def white_noise_density(noise_rms: float, step: float) -> float:
    """One-sided power spectral density (units^2/Hz) of white noise of RMS ``noise_rms`` sampled
    every ``step`` s: 2 sigma^2 step. Include quantisation q as sqrt(sigma^2 + q^2 / 12)."""
    return 2.0 * float(noise_rms) ** 2 * step


def noise_floor_rms(time: np.ndarray, signal: np.ndarray, band: tuple[float, float] = (0.5, 0.9),
                    segment_seconds: float = 2.0) -> np.ndarray:
    """White-noise-equivalent RMS (k,) of each column of ``signal`` (N, k), in its units, from the
    median of its spectrum over ``band`` (fractions of the Nyquist frequency), where a machine's
    motion has long died out: sqrt(median P(f) / (2 step)). The spectrum is the second
    difference's divided by its gain, as in :func:`choose_cutoff`; the median ignores a few lines
    (a vibration) in the band."""
    from scipy import signal as sps
    time, signal = _check_signal(time, signal, "signal")
    step = _uniform_step(time)
    dd = np.diff(signal, n=2, axis=0)
    nperseg = int(min(len(dd), max(32, round(segment_seconds / step))))
    freq, psd_dd = sps.welch(dd, fs=1.0 / step, window="hann", nperseg=nperseg, noverlap=0,
                             detrend="constant", axis=0)
    nyquist = 0.5 / step
    inside = (freq >= band[0] * nyquist) & (freq <= band[1] * nyquist)
    density = np.median(psd_dd[inside] / (2.0 * np.sin(np.pi * freq[inside, None] * step)) ** 4, axis=0)
    return np.sqrt(density / (2.0 * step))


def choose_cutoff(time: np.ndarray, signal: np.ndarray, noise_rms: float | np.ndarray, *,
                  derivative: int = 2, order: int = 4, segment_seconds: float = 2.0,
                  false_alarm: float = 0.01) -> np.ndarray:
    """Cutoff (k,) in Hz per column of ``signal`` (N, k) for white sensor noise of ``noise_rms``
    (a number, or one per column, in the signal's units; quantisation q included as
    sqrt(sigma^2 + q^2 / 12)), for :func:`zero_phase_derivatives` with the same ``order``.

    Rule: the cutoff that minimises the predicted mean-square error of the ``derivative`` (1 or
    2), given the measured spectrum and the noise floor N0 = 2 sigma^2 step. For each frequency
    bin f of a Welch estimate P(f) of the signal's spectrum, the signal's own spectrum is
    S(f) = P(f) - N0 where P(f) stands clearly above the floor, and 0 elsewhere ("clearly": above
    the level that pure noise exceeds in no bin with probability 1 - ``false_alarm``, a chi-square
    quantile with 2K degrees of freedom for K segments; without this, the scatter of P about a
    pure-noise floor, weighted by (2 pi f)^(2d), would pass for signal near Nyquist), and a cutoff fc with filtfilt gain G(f) = 1 / (1 + (f / fc)^(2 order))
    and the difference operator's gain r(f) (sin(2 pi f step) / step, or
    4 sin^2(pi f step) / step^2) costs

        E(fc) = sum_f [S(f) (G(f) r(f) - (2 pi f)^d)^2 + N0 G(f)^2 r(f)^2] df:

    the signal lost in the transition band plus the noise let through. For an ideal low-pass and
    exact derivatives the minimum is where S(fc) = N0 (module docstring); the Butterworth's finite
    slope and the excitation's line spectrum move it above the top line, the further the larger
    the line stands above the noise floor, which this rule accounts for and a fixed margin would
    not. The spectrum is that of the *second difference* of the signal divided by its gain
    (2 sin(pi f step))^4: the same estimate, but without the strong low-frequency lines leaking
    over the weak floor at high frequencies (Hann windows of ``segment_seconds``, no overlap).
    fc is searched on a logarithmic grid from the lowest resolved frequency to 0.9 x Nyquist.
    """
    candidates, risk = _cutoff_risks(time, signal, noise_rms, derivative, order, segment_seconds, false_alarm)
    return candidates[np.argmin(risk, axis=1)]


def common_cutoff(time: np.ndarray, signal: np.ndarray, noise_rms: float | np.ndarray,
                  weights: np.ndarray | None = None, *, derivative: int = 2, order: int = 4,
                  segment_seconds: float = 2.0, false_alarm: float = 0.01) -> float:
    """One cutoff (Hz) for all columns of ``signal`` (N, k): the one minimising the sum over the
    columns of ``weights`` (k,) squared times :func:`choose_cutoff`'s predicted mean-square error
    (the other arguments as there; unit weights if None). With weights that turn each coordinate's
    acceleration into force (mass, moments of inertia) it minimises the error of the inertial
    force. Unlike the lowest of the per-column cutoffs, a coordinate that barely moves (the yaw of a
    circle, whose few low lines ask for ~1 Hz) cannot smooth away the motion of the others."""
    candidates, risk = _cutoff_risks(time, signal, noise_rms, derivative, order, segment_seconds, false_alarm)
    w = np.ones(risk.shape[0]) if weights is None else np.broadcast_to(np.asarray(weights, dtype=float),
                                                                       (risk.shape[0],))
    if np.any(~np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
        raise PkmUserError(f"weights must be finite, >= 0 and not all 0 (got {weights})")
    return float(candidates[int(np.argmin(w**2 @ risk))])


def _cutoff_risks(time, signal, noise_rms, derivative, order, segment_seconds, false_alarm
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The candidate cutoffs (C,) Hz and each column's predicted mean-square error at each (k, C)."""
    from scipy import signal as sps
    time, signal = _check_signal(time, signal, "signal")
    step = _uniform_step(time)
    n, k = signal.shape
    if derivative not in (1, 2):
        raise PkmUserError(f"derivative must be 1 or 2 (got {derivative})")
    sigmas = np.broadcast_to(np.asarray(noise_rms, dtype=float), (k,))
    if np.any(~np.isfinite(sigmas)) or np.any(sigmas <= 0):
        raise PkmUserError(f"noise_rms must be > 0 (got {noise_rms})")
    if n < 32:
        raise PkmUserError(f"choosing a cutoff needs at least 32 samples (got {n})")
    dd = np.diff(signal, n=2, axis=0)
    nperseg = int(min(len(dd), max(32, round(segment_seconds / step))))
    freq, psd_dd = sps.welch(dd, fs=1.0 / step, window="hann", nperseg=nperseg, noverlap=0,
                             detrend="constant", axis=0)
    freq, psd_dd = freq[1:], psd_dd[1:]  # the mean carries no derivative
    dof = 2 * (len(dd) // nperseg)
    from scipy import stats  # scipy.stats costs about 1 s to import: only where a band is tested

    factor = max(2.0, float(stats.chi2.ppf(1.0 - false_alarm / len(freq), dof)) / dof)
    df = freq[1] - freq[0] if len(freq) > 1 else freq[0]
    shaping = (2.0 * np.sin(np.pi * freq * step)) ** 4
    omega = 2.0 * np.pi * freq
    if derivative == 1:
        gain, exact = np.sin(omega * step) / step, omega
    else:
        gain, exact = 4.0 * np.sin(0.5 * omega * step) ** 2 / step**2, omega**2
    nyquist = 0.5 / step
    candidates = np.geomspace(freq[0], 0.9 * nyquist, 400)
    filt = 1.0 / (1.0 + (freq[None, :] / candidates[:, None]) ** (2 * int(order)))  # (fc, f)
    lost = (filt * gain - exact) ** 2
    passed = (filt * gain) ** 2
    risk = np.empty((k, len(candidates)))
    for j in range(k):
        floor = white_noise_density(sigmas[j], step)
        measured = psd_dd[:, j] / shaping
        spectrum = np.where(measured > factor * floor, measured - floor, 0.0)
        risk[j] = (lost @ spectrum + floor * passed.sum(axis=1)) * df
    return candidates, risk


# ------------------------------------------------------------------------------------------------


def _check_signal(time: np.ndarray, values: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    if time.ndim != 1 or values.ndim != 2 or len(values) != len(time):
        raise PkmUserError(f"need time (N,) and {name} (N, k); got {time.shape} and {values.shape}")
    if len(time) < 3:
        raise PkmUserError(f"need at least 3 samples (got {len(time)})")
    if not (np.isfinite(time).all() and np.isfinite(values).all()):
        raise PkmUserError(f"time and {name} must be finite (no NaN or Inf)")
    if np.any(np.diff(time) <= 0):
        first = int(np.nonzero(np.diff(time) <= 0)[0][0]) + 1
        raise PkmUserError(f"sample times must increase (sample {first} at {time[first]:g} s does not)")
    return time, values


def _uniform_step(time: np.ndarray) -> float:
    diffs = np.diff(time)
    step = float(np.median(diffs))
    bad = np.abs(diffs - step) > UNIFORM_TOLERANCE * step
    if bad.any():
        first = int(np.nonzero(bad)[0][0])
        raise PkmUserError(
            f"zero-phase differentiation needs uniform sampling: the step after sample {first} "
            f"({time[first]:g} s) is {diffs[first]:g} s, the median step {step:g} s")
    return step
