"""Trajectories: task paths (circle, square), Fourier excitation series, and their sampling.

Pure numerics: no file I/O, no printing. ``generate(spec)`` turns a validated
:data:`TrajectorySpec` into :class:`TrajectorySamples` (time, pose, pose_dot, pose_ddot, analytic).
"""
from pkmctl.trajectory.fourier import (
    fade_window,
    fourier_basis,
    fourier_motion,
    fourier_series,
    periodic_mask,
    periodic_window,
    split_coefficients,
    stack_coefficients,
)
from pkmctl.trajectory.profiles import quintic_move, quintic_step, ramp_distance, speed_ramp
from pkmctl.trajectory.spec import (
    POSE_COORDINATES,
    CircleSpec,
    FourierSpec,
    RoadSpec,
    SineSweepSpec,
    SquareSpec,
    TrajectorySpec,
    parse_trajectory_spec,
)
from pkmctl.trajectory.tasks import (
    TrajectorySamples,
    breakpoints,
    describe,
    duration,
    evaluate,
    generate,
    learning_circle,
    learning_square,
    sample_times,
    square_corners,
    validation_circle,
)

__all__ = [
    "POSE_COORDINATES",
    "CircleSpec",
    "FourierSpec",
    "RoadSpec",
    "SineSweepSpec",
    "SquareSpec",
    "TrajectorySamples",
    "TrajectorySpec",
    "breakpoints",
    "describe",
    "duration",
    "evaluate",
    "fade_window",
    "fourier_basis",
    "fourier_motion",
    "fourier_series",
    "generate",
    "learning_circle",
    "learning_square",
    "parse_trajectory_spec",
    "periodic_mask",
    "periodic_window",
    "quintic_move",
    "quintic_step",
    "ramp_distance",
    "sample_times",
    "speed_ramp",
    "split_coefficients",
    "square_corners",
    "stack_coefficients",
    "validation_circle",
]
