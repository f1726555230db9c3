"""The parameter artefact (kind `parameters`, written by `pkmctl identify`): its layout, written
and read here only.

Datasets: names, units, definitions (B,) text; estimate, std, relative_std, nominal (B,) in each
parameter's unit; covariance (B, B); residuals (M, 6) N; actuator_sigma (6,) N; standard/names,
standard/base_columns, standard/dependent_columns, standard/grouping, standard/singular_values
(the base parameters' definition); validation/k/{time, measured_forces, identified_forces,
nominal_forces, moving} per validation run. Attributes: the fit's figures (condition number,
error bound, HAC bandwidth and score block, prewhitening order, solution, weights) and the
model structure.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pkmctl.artefacts import Provenance, atomic_h5, open_artefact, read_attribute, read_dataset
from pkmctl.config import MachinePreset
from pkmctl.control.feedforward import IdentifiedModel
from pkmctl.errors import PkmUserError
from pkmctl.identification.regressor import ModelStructure
from pkmctl.identification.stage import Identification
from pkmctl.records import check_machine, read_numbers, write_machine_identity

__all__ = ["read_identified", "write_parameter_artefact"]


def write_parameter_artefact(target: Path, command_line: list[str], provenance: Provenance, preset: MachinePreset,
                             result: Identification) -> None:
    """The parameter artefact of an identification (atomically)."""
    base, estimate, nominal_base = result.base, result.estimate, result.nominal
    signals, moving_speed = result.validation, result.moving_speed
    with atomic_h5(target, "parameters", command_line, provenance) as out:
        out.dataset("names", np.array(base.names), "", "base parameter names")
        out.dataset("units", np.array(base.units), "", "unit of each base parameter")
        out.dataset("definitions", np.array(base.definitions()), "", "base parameters as standard combinations")
        out.dataset("estimate", estimate.params, "per parameter (see units)", "least-squares estimate")
        out.dataset("std", estimate.std, "per parameter (see units)", "standard deviation")
        out.dataset("relative_std", np.where(np.isfinite(estimate.relative_std), estimate.relative_std, -1.0), "1",
                    "std / |estimate| (-1 where the estimate is 0)")
        out.dataset("covariance", estimate.covariance, "product of the parameters' units", "covariance")
        out.dataset("nominal", nominal_base, "per parameter (see units)", "base parameters of the nominal preset")
        out.dataset("residuals", estimate.residuals, "N", "measured minus modelled force of the fitted samples")
        out.dataset("actuator_sigma", estimate.actuator_sigma, "N", "residual RMS per actuator")
        out.dataset("standard/names", np.array(base.standard_names), "", "standard parameter names")
        out.dataset("standard/base_columns", base.base_columns, "1", "standard index of each base parameter")
        out.dataset("standard/dependent_columns", base.dependent_columns, "1", "standard indices regrouped")
        out.dataset("standard/grouping", base.grouping, "ratio of the parameters' units", "base = own + grouping @ dependent")
        out.dataset("standard/singular_values", base.singular_values, "1", "of the normalised stacked regressor")
        out.attrs("/", condition_number=estimate.condition_number, error_bound=estimate.error_bound,
                  hac_bandwidth=int(estimate.hac_bandwidth), hac_score_block=int(estimate.score_block),
                  solution="instrumental variables: the regressor of the logged reference lengths"
                  if estimate.instrumental else "least squares",
                  prewhitening_order=int(estimate.prewhitening_order), weights=estimate.weights,
                  model_structure=base.structure.describe(), per_leg=base.structure.per_leg,
                  cardan_friction=base.structure.cardan_friction, strut_stiffness=base.structure.strut_stiffness,
                  base_count=base.count, smallest_kept_singular_ratio=base.smallest_kept_ratio)
        for k, item in enumerate(signals):
            group = f"validation/{k}"
            out.dataset(f"{group}/time", item.time, "s", "evaluation times of the validation motion")
            out.dataset(f"{group}/measured_forces", item.measured, "N", "measured strut forces")
            out.dataset(f"{group}/identified_forces", item.identified, "N", "strut forces of the identified model")
            out.dataset(f"{group}/nominal_forces", item.nominal, "N", "strut forces of the nominal (CAD) model")
            out.dataset(f"{group}/moving", item.moving.astype(np.uint8), "1",
                        "1 where the strut moves faster than moving_speed")
            out.attrs(group, measurement=item.label, moving_speed=moving_speed)
        write_machine_identity(out, preset)


def read_identified(path: Path, preset: MachinePreset) -> IdentifiedModel:
    """The model of a parameter artefact made for `preset`, its structure checked for consistency."""
    with open_artefact(path, "parameters") as f:
        check_machine(path, f, preset, "parameter artefact")
        structure = ModelStructure(**{key: read_attribute(f, key, bool)
                                      for key in ("per_leg", "cardan_friction", "strut_stiffness")})
        names = _texts(f, path, "names")
        standard_names = _texts(f, path, "standard/names")
        numbers = {name: read_numbers(f, path, name, units) for name, units in (
            ("standard/base_columns", "1"), ("standard/dependent_columns", "1"),
            ("standard/grouping", "ratio of the parameters' units"), ("estimate", "per parameter (see units)"),
            ("nominal", "per parameter (see units)"))}
        model = IdentifiedModel(structure, names, numbers["standard/base_columns"].astype(int),
                                numbers["standard/dependent_columns"].astype(int), numbers["standard/grouping"],
                                numbers["estimate"], numbers["nominal"])
    columns = model.base_columns
    if (standard_names != structure.names() or columns.shape != (len(names),)
            or columns.min(initial=0) < 0 or columns.max(initial=0) >= len(standard_names)
            or [standard_names[c] for c in columns] != names or model.estimate.shape != (len(names),)
            or model.nominal.shape != (len(names),)
            or model.grouping.shape != (len(names), len(model.dependent_columns))):
        raise PkmUserError(f"{path}: its parameters do not match the model structure it names "
                           f"({structure.describe()}); it was made by another pkmctl model")
    return model


def _texts(f, path: Path, name: str) -> list[str]:
    values = read_dataset(f, name)
    if isinstance(values, str) or np.ndim(values) != 1:
        raise PkmUserError(f"{path}: dataset {name!r} must be a list of names")
    return [str(v) for v in values]
