"""Layouts of the two strut-signal artefacts: feedforward (kind "feedforward", written by
`pkmctl feedforward`: time (N,) s, force (N, 6) N; attributes variant, model_structure) and
reference correction (kind "correction": time (N,) s, length_correction (N, 6) m, added to a
trajectory's strut reference by `pkmctl simulate`)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pkmctl.artefacts import ArtefactWriter, open_artefact
from pkmctl.errors import PkmUserError
from pkmctl.layouts.fields import Field, check_machine, read_field, write_fields, write_machine_identity
from pkmctl.machine.machine import Machine

TIME = Field("time", "s", "sample times of the trajectory", ("N",))
SIGNALS = {
    "feedforward": Field("force", "N", "feedforward strut forces ({variant})", ("N", 6)),
    "correction": Field("length_correction", "m", "strut reference correction", ("N", 6)),
}


def write_strut_signal(out: ArtefactWriter, kind: str, time: np.ndarray, signal: np.ndarray, machine: Machine,
                       **attrs) -> None:
    """A strut signal (N, 6) of `kind` ("feedforward" or "correction") at times (N,) s; `attrs` on the
    root (a feedforward's `variant` and `model_structure`)."""
    field = SIGNALS[kind]
    long_name = field.long_name.format(variant=attrs.get("variant", ""))
    write_fields(out, {"time": TIME, "signal": Field(field.path, field.units, long_name, field.shape)},
                 {"time": time, "signal": signal})
    if attrs:
        out.attrs("/", **attrs)
    write_machine_identity(out, machine)


def read_strut_signal(path: Path, kind: str, machine: Machine, n_samples: int) -> np.ndarray:
    """The (N, 6) strut signal of an artefact of `kind`, checked against the machine and against the
    trajectory's `n_samples`."""
    field = SIGNALS[kind]
    with open_artefact(path, kind) as f:
        check_machine(path, f, machine, f"{kind} artefact")
        array = read_field(f, path, field, {})
    if array.shape != (n_samples, 6):
        raise PkmUserError(f"{path}: dataset {field.path!r} has shape {array.shape}, but the trajectory has "
                           f"{n_samples} samples of 6 struts")
    return array
