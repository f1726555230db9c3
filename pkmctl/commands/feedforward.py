"""`pkmctl feedforward`: the identified model's strut forces along a trajectory, as an artefact
that `simulate` feeds forward (dataset `force`, (N, 6) N)."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from pkmctl.artefacts import Provenance, atomic_h5, open_artefact, read_attribute, read_dataset
from pkmctl.commands.common import check_inputs, input_path, load_stage, output_path
from pkmctl.config import FeedforwardConfig, MachinePreset
from pkmctl.control.feedforward import IdentifiedModel, feedforward_forces
from pkmctl.errors import PkmUserError
from pkmctl.identification.regressor import ModelStructure
from pkmctl.machine.model import nominal_model
from pkmctl.records import TrajectoryRecord, check_machine, read_numbers, read_trajectory, write_machine_identity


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


def compute(preset: MachinePreset, record: TrajectoryRecord, identified: IdentifiedModel, variant: str,
            sign_smoothing: float) -> np.ndarray:
    """Feedforward forces (N, 6) N; refuses forces beyond the actuator limit, naming where."""
    forces = feedforward_forces(nominal_model(preset), identified, identified.values(variant), record.pose,
                                record.twist, record.twist_dot, sign_smoothing)
    limit = preset.limits.force_max
    excess = np.abs(forces) > limit
    if excess.any():
        n, strut = np.argwhere(excess)[0]
        raise PkmUserError(f"the feedforward needs {forces[n, strut]:.1f} N on strut {strut + 1} at sample {n} "
                           f"(t = {record.time[n]:.4f} s), beyond the {limit:g} N force limit "
                           f"({int(excess.sum())} strut-samples in all)")
    return forces


def load_inputs(config_path: Path, config, preset: MachinePreset, strict: bool,
                warn: Callable[[str], None] | None) -> tuple[list[Path], TrajectoryRecord, IdentifiedModel]:
    """The trajectory and parameter artefacts a config names (paths, record, model), checked."""
    traj_path = input_path(config_path, None, config.trajectory, "trajectory")
    params_path = input_path(config_path, None, config.parameters, "parameters")
    record = read_trajectory(traj_path, preset)
    identified = read_identified(params_path, preset)
    check_inputs([traj_path, params_path], strict, warn)
    return [traj_path, params_path], record, identified


def run(config_path: Path, output: Path | None, command_line: list[str], *, strict: bool = False,
        warn: Callable[[str], None] | None = None) -> Path:
    config, preset, machine_path = load_stage(config_path, FeedforwardConfig)
    target = output_path(config_path, output, config.output)
    (traj_path, params_path), record, identified = load_inputs(config_path, config, preset, strict, warn)
    forces = compute(preset, record, identified, config.variant, config.sign_smoothing_velocity)
    provenance = Provenance.from_config(config, inputs=[machine_path, traj_path, params_path])
    with atomic_h5(target, "feedforward", command_line, provenance) as out:
        out.dataset("time", record.time, "s", "sample times of the trajectory")
        out.dataset("force", forces, "N", f"feedforward strut forces ({config.variant})")
        out.attrs("/", variant=config.variant, model_structure=identified.structure.describe())
        write_machine_identity(out, preset)
    return target
