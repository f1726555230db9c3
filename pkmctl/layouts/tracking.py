"""Layout of the tracking artefact (kind "tracking", written by `pkmctl evaluate-feedforward` and,
on a hydraulic machine, `pkmctl evaluate-actuator-feedforward`).

time (N,) s; moving, constant_velocity (N,) 1 (the phase masks); per variant (`pd`,
`rigid_body`, `rigid_body_friction`, `nominal`, `exact`; a hydraulic machine's `none`, `velocity`,
`controller`, `actuator`, `full`) a group `<variant>/` with error_true, error_measured (N, 6) m
(e = desired - actual), path_error (N,) m and feedforward (N, 6) N (a hydraulic variant's reference
force).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pkmctl.artefacts import ArtefactWriter, open_artefact
from pkmctl.config import EvaluateActuatorFeedforwardConfig
from pkmctl.errors import PkmUserError
from pkmctl.layouts.fields import Field, check_machine, read_fields, write_fields, write_machine_identity
from pkmctl.machine.machine import Machine

if TYPE_CHECKING:
    from pkmctl.control.evaluation import FeedforwardEvaluation

VARIANTS = ("pd", "rigid_body", "rigid_body_friction", "nominal", "exact")
HYDRAULIC_VARIANTS = tuple(EvaluateActuatorFeedforwardConfig.model_fields["variants"].default)
COMMON = {
    "time": Field("time", "s", "sample times", ("N",)),
    "moving": Field("moving", "1", "1 where the desired motion moves", ("N",)),
    "constant_velocity": Field("constant_velocity", "1", "1 in the constant-velocity phase", ("N",)),
}
PER_VARIANT = {
    "error_true": Field("{variant}/error_true", "m", "desired minus true strut length", ("N", 6)),
    "error_measured": Field("{variant}/error_measured", "m", "desired minus measured strut length", ("N", 6)),
    "path_error": Field("{variant}/path_error", "m", "Cartesian path error of the measured pose", ("N",)),
    "feedforward": Field("{variant}/feedforward", "N", "feedforward strut forces", ("N", 6)),
}


@dataclass(frozen=True)
class Tracking:
    """Tracking errors (N, 6) m and path errors (N,) m per feedforward variant, masks (N,) bool."""

    time: np.ndarray
    moving: np.ndarray
    constant: np.ndarray
    error_true: dict[str, np.ndarray]
    error_measured: dict[str, np.ndarray]
    path_error: dict[str, np.ndarray]


def write_tracking(out: ArtefactWriter, evaluation: "FeedforwardEvaluation", machine: Machine) -> None:
    write_fields(out, COMMON, {"time": evaluation.time, "moving": evaluation.moving.astype(np.uint8),
                               "constant_velocity": evaluation.constant_velocity.astype(np.uint8)})
    for variant, run in evaluation.runs.items():
        write_fields(out, PER_VARIANT, {key: getattr(run, key) for key in PER_VARIANT}, variant=variant)
    write_machine_identity(out, machine)


def read_tracking(path: Path, machine: Machine, hydraulic: bool = False) -> Tracking:
    """The errors of every variant in a tracking artefact made for `machine`; it must hold the run
    without feedforward (PD only: `pd`, or with `hydraulic` the decoupled controller's `none`)."""
    with open_artefact(path, "tracking") as f:
        check_machine(path, f, machine, "tracking artefact")
        dims: dict[str, int] = {}
        common = read_fields(f, path, COMMON, dims)
        variants = [v for v in (HYDRAULIC_VARIANTS if hydraulic else VARIANTS) if v in f]
        base = "none" if hydraulic else "pd"
        if base not in variants:
            raise PkmUserError(f"{path}: the tracking artefact has no run without feedforward (variant {base}); the "
                               "report compares with it")
        runs = {v: read_fields(f, path, PER_VARIANT, dims, keys=("error_true", "error_measured", "path_error"), variant=v)
                for v in variants}
    moving, constant = common["moving"] > 0.5, common["constant_velocity"] > 0.5
    if not moving.any():
        raise PkmUserError(f"{path}: dataset 'moving' marks no sample: the desired motion never moves")
    return Tracking(common["time"], moving, constant,
                    **{key: {v: runs[v][key] for v in variants} for key in ("error_true", "error_measured", "path_error")})
