"""`pkmctl identify-actuators`: each hydraulic cylinder's flow gain, bulk modulus, valve frequency and
leakage from measurement artefacts (`pkmctl.identify_actuators`), written as a CSV table (one row
per cylinder, each estimate and its standard deviation; an empty cell where the runs cannot tell a
leakage coefficient). A subcommand of its own, not a variant of `identify`: its inputs are the
pressures and valve commands and blocked-piston tests, its options the chamber fit's, its result a
table per cylinder; `identify` keeps the force equation (mechanism and seal friction) on the
same measurements. Reads only what a real machine measures: never a simulation's `truth/` group.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import pandas as pd

from pkmctl.artefacts import atomic_write_csv
from pkmctl.commands.common import check_inputs, input_path, load_stage, output_path
from pkmctl.config import IdentifyActuatorsConfig
from pkmctl.identification.hydraulic import ActuatorIdentification, identify_actuators
from pkmctl.layouts.measurement import read_hydraulic_measurement


def run(config_path: Path, output: Path | None, *, strict: bool = False, warn: Callable[[str], None] | None = None,
        overrides: dict | None = None) -> tuple[Path, ActuatorIdentification]:
    """Read the config and its measurements, identify, write the table; returns its path and the result."""
    config, machine, _ = load_stage(config_path, IdentifyActuatorsConfig, overrides)
    target = output_path(config_path, output, config.output)
    paths = [input_path(config_path, None, item.measurement, f"measurements[{k}].measurement")
             for k, item in enumerate(config.measurements)]
    check_inputs(paths, strict, warn)
    records = []
    for item, path in zip(config.measurements, paths):
        record = read_hydraulic_measurement(path, machine)
        records.append(replace(record, blocked=record.blocked or item.blocked))
    result = identify_actuators(machine, records, options=config.chamber)
    for line in result.warnings:
        if warn is not None:
            warn(f"warning: {line}")
    atomic_write_csv(target, pd.DataFrame(result.table()))
    return target, result
