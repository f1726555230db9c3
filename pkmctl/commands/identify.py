"""`pkmctl identify`: base parameters by least squares from measurement artefacts, validated on others.

Writes the parameter artefact (HDF5) and beside it `<stem>.csv` (one row per base parameter) and
`<stem>_validation.csv` (per validation measurement and actuator: measured against modelled force).
Reads only what a real machine measures: never a simulation's `truth/` group.
"""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pandas as pd

from pkmctl.artefacts import Provenance, atomic_write_csv, output_group
from pkmctl.commands.common import load_stage, output_path
from pkmctl.commands.identify_inputs import read_run
from pkmctl.config import IdentifyConfig
from pkmctl.identification.stage import Identification, identification_basis, identify
from pkmctl.layouts.parameters import parameter_table, write_parameter_artefact


def run(config_path: Path, output: Path | None, command_line: list[str], *, strict: bool = False,
        warn: Callable[[str], None] | None = None, overrides: dict | None = None) -> tuple[Path, Identification]:
    """Read the config and its runs, identify (`pkmctl.identification.stage.identify`), write the
    parameter artefact and its tables."""
    config, machine, machine_path = load_stage(config_path, IdentifyConfig, overrides)
    target = output_path(config_path, output, config.output)
    basis = identification_basis(machine, config.model, config.base)
    inputs = [machine_path]
    runs = [read_run(config_path, config, machine, basis, item, f"measurements[{k}]", False, strict, warn, inputs)
            for k, item in enumerate(config.measurements)]
    validation = [read_run(config_path, config, machine, basis, item, f"validation[{k}]", True, strict, warn, inputs)
                  for k, item in enumerate(config.validation)]
    result = identify(machine, runs, validation, model=config.model, derivatives=config.derivatives,
                      estimator=config.estimator, coulomb_exclusion=config.coulomb_exclusion, base=config.base,
                      moving_speed=config.moving_speed, basis=basis)
    for line in result.warnings:
        if warn is not None:
            warn(f"warning: {line}")
    write_outputs(target, command_line, Provenance.from_config(config, inputs=inputs), machine, result)
    return target, result


def write_outputs(target: Path, command_line: list[str], provenance: Provenance, machine,
                  result: Identification) -> None:
    """The parameter artefact and its CSV tables beside it, all or none of them."""
    stem = target.with_suffix("")
    with output_group():
        atomic_write_csv(stem.with_name(stem.name + ".csv"), parameter_table(result))
        if result.validation_table:
            atomic_write_csv(stem.with_name(stem.name + "_validation.csv"), pd.DataFrame(list(result.validation_table)))
        write_parameter_artefact(target, command_line, provenance, machine, result)
