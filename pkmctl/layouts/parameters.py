"""Layout of the parameter artefact (kind "parameters", written by `pkmctl identify`).

B base parameters, each in its own unit (dataset `units`): names, units, definitions (B,) text;
estimate, std, nominal (B,); relative_std (B,) 1 (-1 where the estimate is 0); covariance (B, B);
residuals (M, 6) N; actuator_sigma (6,) N; standard/names (S,) text, standard/base_columns (B,),
standard/dependent_columns (D,), standard/grouping (B, D), standard/singular_values (the base
parameters' definition); validation/k/{time (V,) s, measured_forces, identified_forces,
nominal_forces (V, 6) N, moving (V, 6) 1} per validation run, with attributes measurement and
moving_speed m/s. Root attributes: the fit's figures (condition number, error bound, HAC bandwidth
and score block, prewhitening order, solution, weights) and the model structure.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pkmctl.artefacts import Provenance, atomic_h5, open_artefact, read_attribute
from pkmctl.control.feedforward import IdentifiedModel
from pkmctl.errors import PkmUserError
from pkmctl.identification.regressor import ModelStructure
from pkmctl.identification.stage import Identification
from pkmctl.layouts.fields import Field, check_machine, read_fields, read_texts, write_fields, write_machine_identity
from pkmctl.machine.machine import Machine

OWN_UNITS = "per parameter (see units)"
TEXTS = {
    "names": Field("names", "", "base parameter names", ("B",)),
    "units": Field("units", "", "unit of each base parameter", ("B",)),
    "definitions": Field("definitions", "", "base parameters as standard combinations", ("B",)),
    "standard_names": Field("standard/names", "", "standard parameter names", ("S",)),
}
NUMBERS = {
    "estimate": Field("estimate", OWN_UNITS, "least-squares estimate", ("B",)),
    "std": Field("std", OWN_UNITS, "standard deviation", ("B",)),
    "relative_std": Field("relative_std", "1", "std / |estimate| (-1 where the estimate is 0)", ("B",)),
    "covariance": Field("covariance", "product of the parameters' units", "covariance", ("B", "B")),
    "nominal": Field("nominal", OWN_UNITS, "base parameters of the nominal preset", ("B",)),
    "residuals": Field("residuals", "N", "measured minus modelled force of the fitted samples", ("M", 6)),
    "actuator_sigma": Field("actuator_sigma", "N", "residual RMS per actuator", (6,)),
    "base_columns": Field("standard/base_columns", "1", "standard index of each base parameter", ("B",)),
    "dependent_columns": Field("standard/dependent_columns", "1", "standard indices regrouped", ("D",)),
    "grouping": Field("standard/grouping", "ratio of the parameters' units", "base = own + grouping @ dependent",
                      ("B", "D")),
    "singular_values": Field("standard/singular_values", "1", "of the normalised stacked regressor", ("K",)),
}
VALIDATION = {
    "time": Field("validation/{k}/time", "s", "evaluation times of the validation motion", ("V",)),
    "measured": Field("validation/{k}/measured_forces", "N", "measured strut forces", ("V", 6)),
    "identified": Field("validation/{k}/identified_forces", "N", "strut forces of the identified model", ("V", 6)),
    "nominal": Field("validation/{k}/nominal_forces", "N", "strut forces of the nominal (CAD) model", ("V", 6)),
    "moving": Field("validation/{k}/moving", "1", "1 where the strut moves faster than moving_speed", ("V", 6)),
}


def write_parameter_artefact(target: Path, command_line: list[str], provenance: Provenance, machine: Machine,
                             result: Identification) -> None:
    """The parameter artefact of an identification (atomically)."""
    base, estimate = result.base, result.estimate
    with atomic_h5(target, "parameters", command_line, provenance) as out:
        write_fields(out, TEXTS, {"names": np.array(base.names), "units": np.array(base.units),
                                  "definitions": np.array(base.definitions()),
                                  "standard_names": np.array(base.standard_names)})
        write_fields(out, NUMBERS, {
            "estimate": estimate.params, "std": estimate.std,
            "relative_std": np.where(np.isfinite(estimate.relative_std), estimate.relative_std, -1.0),
            "covariance": estimate.covariance, "nominal": result.nominal, "residuals": estimate.residuals,
            "actuator_sigma": estimate.actuator_sigma, "base_columns": base.base_columns,
            "dependent_columns": base.dependent_columns, "grouping": base.grouping,
            "singular_values": base.singular_values})
        out.attrs("/", condition_number=estimate.condition_number, error_bound=estimate.error_bound,
                  hac_bandwidth=int(estimate.hac_bandwidth), hac_score_block=int(estimate.score_block),
                  solution="instrumental variables: the regressor of the logged reference lengths"
                  if estimate.instrumental else "least squares",
                  prewhitening_order=int(estimate.prewhitening_order), weights=estimate.weights,
                  model_structure=base.structure.describe(), per_leg=base.structure.per_leg,
                  cardan_friction=base.structure.cardan_friction, strut_stiffness=base.structure.strut_stiffness,
                  base_count=base.count, smallest_kept_singular_ratio=base.smallest_kept_ratio)
        for k, item in enumerate(result.validation):
            write_fields(out, VALIDATION, {"time": item.time, "measured": item.measured, "identified": item.identified,
                                           "nominal": item.nominal, "moving": item.moving.astype(np.uint8)}, k=str(k))
            out.attrs(f"validation/{k}", measurement=item.label, moving_speed=result.moving_speed)
        write_machine_identity(out, machine)


def parameter_table(result: Identification) -> pd.DataFrame:
    """The table beside the artefact (`<stem>.csv`): one row per base parameter, its value, std,
    relative std and nominal value in its unit, and its definition."""
    base, estimate = result.base, result.estimate
    return pd.DataFrame({
        "name": base.names, "value": estimate.params, "std": estimate.std, "relative_std": estimate.relative_std,
        "unit": base.units, "nominal_value": result.nominal, "definition": base.definitions()})


def read_identified(path: Path, machine: Machine) -> IdentifiedModel:
    """The model of a parameter artefact made for `machine`, its structure checked for consistency."""
    with open_artefact(path, "parameters") as f:
        check_machine(path, f, machine, "parameter artefact")
        structure = ModelStructure(**{key: read_attribute(f, key, bool)
                                      for key in ("per_leg", "cardan_friction", "strut_stiffness")})
        names = read_texts(f, path, TEXTS["names"].path)
        standard_names = read_texts(f, path, TEXTS["standard_names"].path)
        try:
            numbers = read_fields(f, path, NUMBERS, {"B": len(names)},
                                  keys=("base_columns", "dependent_columns", "grouping", "estimate", "nominal"))
        except PkmUserError as error:
            if "has shape" not in str(error):
                raise
            numbers = None
    columns = None if numbers is None else numbers["base_columns"].astype(int)
    if (numbers is None or standard_names != structure.names() or columns.min(initial=0) < 0
            or columns.max(initial=0) >= len(standard_names) or [standard_names[c] for c in columns] != names):
        raise PkmUserError(f"{path}: its parameters do not match the model structure it names "
                           f"({structure.describe()}); it was made by another pkmctl model")
    return IdentifiedModel(structure, names, columns, numbers["dependent_columns"].astype(int), numbers["grouping"],
                           numbers["estimate"], numbers["nominal"])


@dataclass(frozen=True)
class ValidationRun:
    """The first validation run of a parameter artefact: its label, times (V,) s, measured and
    modelled forces (V, 6) N, where each strut moves faster than moving_speed (V, 6) bool."""

    label: str
    time: np.ndarray
    measured: np.ndarray
    identified: np.ndarray
    nominal: np.ndarray
    moving: np.ndarray
    moving_speed: float


@dataclass(frozen=True)
class ParameterTable:
    """The identified base parameters (B,) with std, nominal values, names, units, definitions; the
    identification's condition number and model structure; the first validation run, or None."""

    names: list[str]
    units: list[str]
    definitions: list[str]
    estimate: np.ndarray
    std: np.ndarray
    nominal: np.ndarray
    condition_number: float
    model_structure: str
    validation: ValidationRun | None


def read_parameter_table(path: Path, machine: Machine) -> ParameterTable:
    """What the report shows of a parameter artefact made for `machine`."""
    with open_artefact(path, "parameters") as f:
        check_machine(path, f, machine, "parameter artefact")
        texts = {key: read_texts(f, path, TEXTS[key].path) for key in ("names", "units", "definitions")}
        b = len(texts["names"])
        for key in ("units", "definitions"):
            if len(texts[key]) != b:
                raise PkmUserError(f"{path}: dataset {key!r} has {len(texts[key])} entries, expected {b}")
        values = read_fields(f, path, NUMBERS, {"B": b}, keys=("estimate", "std", "nominal"))
        validation = None
        if "validation/0" in f:
            signals = read_fields(f, path, VALIDATION, k="0")
            validation = ValidationRun(read_attribute(f, "measurement", str, "/validation/0"),
                                       **{**signals, "moving": signals["moving"] > 0},
                                       moving_speed=read_attribute(f, "moving_speed", float, "/validation/0"))
        return ParameterTable(texts["names"], texts["units"], texts["definitions"], values["estimate"], values["std"],
                              values["nominal"], read_attribute(f, "condition_number", float),
                              read_attribute(f, "model_structure", str, default=""), validation)
