"""pydantic v2 models of the trajectory part of a ``design-trajectory`` config (SI units).

``TrajectorySpec`` is a discriminated union on ``kind``:

- ``circle``: a horizontal circle at constant orientation (level), with C2 speed ramps.
- ``square``: a horizontal square, each edge a rest-to-rest quintic move, dwells at the corners.
- ``fourier``: a finite Fourier series (the paper's eq. 10) about ``offset``, faded in and out.
- ``sine_sweep``: a sine of rising (or falling) frequency in any direction of the platform, faded in
  and out (a vibration test stand's sweep; the sine of one frequency is a ``fourier`` of one harmonic).
- ``road``: a road-like random profile, a random-phase multisine whose amplitudes follow a target
  acceleration or displacement PSD over a band, per pose coordinate (sampled as a ``fourier``).

Every kind has the common fields ``sample_time`` (controller sample time, s) and ``rest_before`` /
``rest_after`` (time at rest at the first / last pose, s). Poses are (x, y, z, roll, pitch, yaw) in
m and rad, with R = Rz(yaw) Ry(pitch) Rx(roll). All models forbid unknown keys and are frozen.
"""
from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Union

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    FiniteFloat,
    TypeAdapter,
    ValidationInfo,
    field_validator,
    model_validator,
)

__all__ = [
    "POSE_COORDINATES",
    "CircleSpec",
    "SquareSpec",
    "FourierSpec",
    "SineSweepSpec",
    "RoadSpec",
    "TrajectorySpec",
    "parse_trajectory_spec",
]

#: Names of the six pose coordinates, in order (m, m, m, rad, rad, rad).
POSE_COORDINATES = ("x", "y", "z", "roll", "pitch", "yaw")

#: The longest trajectory pkmctl samples (1000 s at 1 kHz; its artefact alone is about 0.5 GB):
#: a config asking for more is refused before anything is allocated.
MAX_SAMPLES = 1_000_000
#: Bound of every length, coordinate and coefficient (m or rad): far beyond any hexapod's workspace,
#: so that arithmetic on a config's numbers cannot overflow before the workspace check refuses them.
MAX_EXTENT = 100.0
#: Bound of a path speed (m/s).
MAX_SPEED = 100.0

Extent = Annotated[FiniteFloat, Field(ge=-MAX_EXTENT, le=MAX_EXTENT)]
Vec3 = tuple[Extent, Extent, Extent]
Vec6 = tuple[Extent, Extent, Extent, Extent, Extent, Extent]
CoefficientRows = tuple[tuple[Extent, ...], ...]


def check_sample_count(duration_s: float, sample_time: float) -> None:
    """Raise ValueError (a config error) if a motion of `duration_s` s sampled every `sample_time` s
    would have more than MAX_SAMPLES samples."""
    samples = duration_s / sample_time if math.isfinite(duration_s) else math.inf
    if not samples <= MAX_SAMPLES:
        raise ValueError(f"the trajectory would last {duration_s:.6g} s, {samples:.3g} samples of {sample_time:g} s; "
                         f"at most {MAX_SAMPLES} samples are allowed (shorten the rests, laps, periods or "
                         "durations, or raise the speed)")


class _TrajectoryBase(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    sample_time: Annotated[
        FiniteFloat,
        Field(gt=0, description="Controller sample time in s; samples run from 0 to the end inclusive."),
    ] = 0.001
    rest_before: Annotated[
        FiniteFloat,
        Field(ge=0, description="Time in s at rest at the first pose before the motion starts."),
    ] = 0.2
    rest_after: Annotated[
        FiniteFloat,
        Field(
            ge=0,
            description=(
                "Time in s at rest at the last pose after the motion ends (lengthened by less than "
                "one sample so that the end lies on the sample grid)."
            ),
        ),
    ] = 0.2

    @model_validator(mode="after")
    def _sample_count(self):
        """The whole motion must fit in MAX_SAMPLES samples (checked before anything is sampled)."""
        from pkmctl.trajectory.tasks import duration  # tasks builds on these models

        check_sample_count(duration(self), self.sample_time)
        return self


class CircleSpec(_TrajectoryBase):
    """Horizontal circle, platform level (angles 0), counter-clockwise seen from above.

    It starts at rest at ``centre + (radius, 0, 0)``, ramps the path speed from 0 to
    ``path_speed`` over ``ramp_time`` (C2 ramp), runs ``laps`` full laps at constant speed and
    ramps down to rest over ``ramp_time``. Each ramp covers ``path_speed * ramp_time / 2`` m of
    arc in addition to the laps, so the end point is generally not the start point.
    """

    kind: Literal["circle"] = "circle"
    centre: Annotated[Vec3, Field(description="Centre [x, y, z] of the circle in m (world frame).")]
    radius: Annotated[FiniteFloat, Field(gt=0, le=MAX_EXTENT, description="Radius of the circle in m.")]
    path_speed: Annotated[
        FiniteFloat, Field(gt=0, le=MAX_SPEED, description="Path speed in m/s during the constant-speed laps.")
    ]
    laps: Annotated[
        int, Field(ge=1, description="Number of full laps at constant path speed (integer >= 1).")
    ] = 1
    ramp_time: Annotated[
        FiniteFloat,
        Field(
            gt=0,
            description=(
                "Duration in s of each smooth speed ramp (0 -> path_speed at the start, "
                "path_speed -> 0 at the end), in addition to the laps."
            ),
        ),
    ]


class SquareSpec(_TrajectoryBase):
    """Horizontal square, platform level (angles 0), corners visited counter-clockwise.

    The corners are ``centre + (-h, -h, 0), (+h, -h, 0), (+h, +h, 0), (-h, +h, 0)`` with
    ``h = side / 2``; the motion starts and ends at the first corner. Each edge is a rest-to-rest
    quintic move of ``edge_time``; the platform dwells ``dwell_time`` at every corner between two
    edges (4 * laps - 1 dwells), the first corner is preceded by ``rest_before`` and the last
    followed by ``rest_after``.
    """

    kind: Literal["square"] = "square"
    centre: Annotated[Vec3, Field(description="Centre [x, y, z] of the square in m (world frame).")]
    side: Annotated[FiniteFloat, Field(gt=0, le=MAX_EXTENT, description="Side length of the square in m.")]
    edge_time: Annotated[
        FiniteFloat, Field(gt=0, description="Duration in s of each rest-to-rest quintic edge move.")
    ]
    dwell_time: Annotated[
        FiniteFloat, Field(ge=0, description="Time in s at rest at each corner between two edges.")
    ]
    laps: Annotated[int, Field(ge=1, description="Number of laps around the square (integer >= 1).")] = 1


class FourierSpec(_TrajectoryBase):
    """Finite Fourier series about ``offset`` (the paper's eq. 10), faded in and out.

    With the trajectory's own time t (0 at the first sample), f = ``fundamental_hz`` and
    n = the number of harmonics (columns of ``a`` and ``b``), coordinate k is

        q_k(t) = offset_k + w(t) * sum_{l=1..n} [a_kl sin(2 pi l f t) + b_kl cos(2 pi l f t)]

    where the window w is 0 during ``rest_before``, rises from 0 to 1 over ``fade_time`` as a
    quintic step, is 1 during ``periods`` whole periods 1/f (the periodic window, where the motion
    *is* the pure series), falls back to 0 over ``fade_time`` and stays 0 during ``rest_after``.
    The paper's coefficients relate as a_kl = mu_kl / (l omega_f), b_kl = -nu_kl / (l omega_f).
    """

    kind: Literal["fourier"] = "fourier"
    fundamental_hz: Annotated[
        FiniteFloat, Field(gt=0, description="Fundamental frequency f of the series in Hz (period 1/f s).")
    ]
    a: Annotated[
        CoefficientRows,
        Field(
            description=(
                "Sine coefficients, shape (6, n): row k = coordinate x, y, z (m) or roll, pitch, yaw "
                "(rad), column l-1 = harmonic l."
            )
        ),
    ]
    b: Annotated[
        CoefficientRows,
        Field(description="Cosine coefficients, shape (6, n), same layout and units as `a`."),
    ]
    offset: Annotated[
        Vec6,
        Field(
            description=(
                "Pose [x, y, z, roll, pitch, yaw] (m, rad) about which the series oscillates; the "
                "motion starts and ends at rest there."
            )
        ),
    ]
    periods: Annotated[
        int, Field(ge=1, description="Number of whole periods at full amplitude (integer >= 1).")
    ] = 1
    fade_time: Annotated[
        FiniteFloat,
        Field(gt=0, description="Duration in s of the quintic fade-in and of the fade-out window."),
    ]

    @field_validator("a", "b")
    @classmethod
    def _coefficient_shape(cls, value: CoefficientRows, info: ValidationInfo) -> CoefficientRows:
        name = info.field_name
        if len(value) != 6:
            raise ValueError(
                f"{name} must have shape (6, n): one row per coordinate {', '.join(POSE_COORDINATES)}; "
                f"got {len(value)} rows"
            )
        lengths = sorted({len(row) for row in value})
        if len(lengths) != 1:
            raise ValueError(f"{name} must have shape (6, n): rows have different lengths {lengths}")
        if lengths[0] < 1:
            raise ValueError(f"{name} must have shape (6, n) with n >= 1 harmonics; got n = 0")
        if name == "b" and "a" in info.data:
            n_a = len(info.data["a"][0])
            if lengths[0] != n_a:
                raise ValueError(
                    f"b must have the same shape as a, (6, {n_a}); got (6, {lengths[0]})"
                )
        return value

    @model_validator(mode="after")
    def _below_nyquist(self) -> "FourierSpec":
        highest = self.n_harmonics * self.fundamental_hz
        nyquist = 0.5 / self.sample_time
        if not highest < nyquist:
            raise ValueError(
                f"the highest harmonic, fundamental_hz * n = {self.fundamental_hz} * {self.n_harmonics}"
                f" = {highest} Hz, must be below the Nyquist frequency 0.5 / sample_time = {nyquist} Hz"
            )
        return self

    @property
    def n_harmonics(self) -> int:
        """Number n of harmonics (columns of ``a`` and ``b``)."""
        return len(self.a[0])

    @property
    def period(self) -> float:
        """Period 1 / fundamental_hz of the series in s."""
        return 1.0 / self.fundamental_hz

    @property
    def omega(self) -> float:
        """Fundamental pulsation 2 pi f in rad/s (the paper's omega_f)."""
        return 2.0 * math.pi * self.fundamental_hz


class SineSweepSpec(_TrajectoryBase):
    """A multi-axis sine sweep about ``offset``: with tau = t - rest_before over the sweep's
    ``sweep_time`` T and the instantaneous frequency f(tau) from ``start_hz`` to ``stop_hz``
    (``linear``: f0 + (f1 - f0) tau / T; ``logarithmic``: f0 (f1 / f0)^(tau / T)), coordinate k is

        q_k(t) = offset_k + w(tau) * peak_to_peak_k / 2 * sin(phi(tau) + phase_k),  phi' = 2 pi f

    with w rising from 0 to 1 over ``fade_time`` at the start of the sweep as a quintic step and
    falling back over ``fade_time`` at its end; at rest during ``rest_before`` and ``rest_after``."""

    kind: Literal["sine_sweep"] = "sine_sweep"
    offset: Annotated[Vec6, Field(description="Pose [x, y, z, roll, pitch, yaw] (m, rad) about which the sweep runs.")]
    peak_to_peak: Annotated[Vec6, Field(description="Peak-to-peak amplitude per pose coordinate (m, rad).")]
    phase_deg: Annotated[Vec6, Field(description="Phase per coordinate (deg).")] = (0.0,) * 6
    start_hz: Annotated[FiniteFloat, Field(gt=0, description="Frequency at the start of the sweep (Hz).")]
    stop_hz: Annotated[FiniteFloat, Field(gt=0, description="Frequency at the end of the sweep (Hz).")]
    sweep_time: Annotated[FiniteFloat, Field(gt=0, description="Duration of the sweep in s, fades included.")]
    law: Literal["linear", "logarithmic"] = "logarithmic"
    fade_time: Annotated[FiniteFloat, Field(gt=0, description="Duration in s of the fade-in and of the fade-out.")]

    @model_validator(mode="after")
    def _consistent(self) -> "SineSweepSpec":
        if not 2 * self.fade_time <= self.sweep_time:
            raise ValueError(f"the two fades (2 x {self.fade_time} s) must fit in sweep_time {self.sweep_time} s")
        nyquist = 0.5 / self.sample_time
        if not max(self.start_hz, self.stop_hz) < nyquist:
            raise ValueError(f"the sweep's frequencies must be below the Nyquist frequency {nyquist} Hz")
        if not any(self.peak_to_peak):
            raise ValueError("peak_to_peak must not be all 0")
        check_sample_count(self.rest_before + self.sweep_time + self.rest_after, self.sample_time)
        return self


class RoadSpec(_TrajectoryBase):
    """A road-like random profile about ``offset``: per pose coordinate k a random-phase multisine
    of period P = ``period_s`` whose lines l / P inside ``band_hz`` follow the one-sided target PSD

        S_k(f) = psd_k (f / band_hz[0])^slope,

    of the acceleration ((m/s^2)^2/Hz, (rad/s^2)^2/Hz) or of the displacement (m^2/Hz, rad^2/Hz), as
    ``quantity`` says. A line carries the power of its bin, S_k(f_l) df with df = 1 / P, so its
    amplitude is A_kl = sqrt(2 S_k(f_l) df) (a sine of amplitude A has the power A^2 / 2); the
    displacement amplitude of an acceleration line is A_kl / (2 pi f_l)^2. The phases are uniform in
    [0, 2 pi), drawn from ``seed`` (the same seed, the same profile). Sampled as the ``fourier`` series
    of these lines (fundamental 1 / P, ``periods`` periods at full amplitude, quintic fades of
    ``fade_time``), so the periodic part's periodogram is the target PSD at every line."""

    kind: Literal["road"] = "road"
    offset: Annotated[Vec6, Field(description="Pose [x, y, z, roll, pitch, yaw] (m, rad) about which the profile runs.")]
    quantity: Literal["acceleration", "displacement"] = Field(
        "acceleration", description="what the target PSD is of: the pose coordinates' acceleration or displacement")
    psd: Annotated[tuple[Annotated[FiniteFloat, Field(ge=0, le=1e6)], ...], Field(min_length=6, max_length=6, description=(
        "one-sided target PSD per pose coordinate at band_hz[0]: (m/s^2)^2/Hz or (rad/s^2)^2/Hz for an "
        "acceleration, m^2/Hz or rad^2/Hz for a displacement; 0: no motion in that coordinate"))]
    slope: Annotated[FiniteFloat, Field(ge=-6, le=6, description=(
        "exponent n of the PSD's shape (f / band_hz[0])^n (0: flat; -2: a displacement PSD like ISO 8608's)"))] = 0.0
    band_hz: Annotated[tuple[Annotated[FiniteFloat, Field(gt=0)], Annotated[FiniteFloat, Field(gt=0)]], Field(
        description="[lowest, highest] frequency of the lines (Hz)")] = (1.0, 50.0)
    period_s: Annotated[FiniteFloat, Field(gt=0, le=100, description=(
        "period P of the multisine (s): its lines are 1 / P Hz apart (the PSD's bin width)"))] = 1.0
    periods: Annotated[int, Field(ge=1, description="Number of whole periods at full amplitude.")] = 4
    seed: Annotated[int, Field(ge=0, description="seed of the random phases")] = 0
    fade_time: Annotated[FiniteFloat, Field(gt=0, description="Duration in s of the quintic fade-in and fade-out.")] = 0.2

    @model_validator(mode="after")
    def _consistent(self) -> "RoadSpec":
        low, high = self.band_hz
        nyquist = 0.5 / self.sample_time
        if not low < high < nyquist:
            raise ValueError(f"band_hz [{low}, {high}] must rise and stay below the Nyquist frequency {nyquist} Hz")
        if not self.line_numbers:
            raise ValueError(f"no line of the multisine (every {1 / self.period_s:g} Hz: 1 / period_s) lies in band_hz "
                             f"[{low}, {high}]: lengthen period_s or widen the band")
        if not any(self.psd):
            raise ValueError("psd must not be all 0")
        return self

    @property
    def line_numbers(self) -> range:
        """The harmonics l of 1 / period_s inside band_hz."""
        low, high = self.band_hz
        return range(max(1, math.ceil(low * self.period_s - 1e-9)), math.floor(high * self.period_s + 1e-9) + 1)


TrajectorySpec = Annotated[Union[CircleSpec, SquareSpec, FourierSpec, SineSweepSpec, RoadSpec],
                           Field(discriminator="kind")]
"""The trajectory part of a ``design-trajectory`` config, chosen by ``kind``."""

_ADAPTER: TypeAdapter[Any] = TypeAdapter(TrajectorySpec)


def parse_trajectory_spec(data: Any) -> CircleSpec | SquareSpec | FourierSpec | SineSweepSpec | RoadSpec:
    """Validate a mapping (e.g. loaded YAML) as a :data:`TrajectorySpec`; raises ``ValidationError``."""
    return _ADAPTER.validate_python(data)
