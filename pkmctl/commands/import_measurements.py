"""`pkmctl import-measurements`: a CSV logged on a real machine -> a measurement artefact.

The CSV is read and checked by `pkmctl.measurement_csv.read_measurement_csv` (layout in
docs/measurement-csv.md). The artefact holds the datasets `pkmctl simulate` writes under
`measured/` (the optional ones only if present) and no truth.
"""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from pkmctl.artefacts import Provenance, atomic_h5
from pkmctl.commands.common import input_path, load_stage, output_path
from pkmctl.config import ImportMeasurementsConfig
from pkmctl.measurement_csv import read_measurement_csv
from pkmctl.layouts.fields import write_machine_identity
from pkmctl.layouts.measurement import write_measured


def run(config_path: Path, output: Path | None, csv_path_option: Path | None, command_line: list[str],
        warn: Callable[[str], None] | None = None) -> Path:
    """Import the CSV the config names (or `csv_path_option`) and write the measurement artefact;
    `warn` receives what the data did that the machine's limits do not allow (it happened)."""
    config, machine, machine_path = load_stage(config_path, ImportMeasurementsConfig)
    target = output_path(config_path, output, config.output)
    csv_path = input_path(config_path, csv_path_option, config.csv, "csv")
    data = read_measurement_csv(csv_path, machine, time_tolerance=config.time_tolerance,
                                max_gap_samples=config.max_gap_samples)
    if warn is not None:
        for message in data.warnings:
            warn(f"warning: {message}")
    provenance = Provenance.from_config(config, inputs=[machine_path, csv_path])
    with atomic_h5(target, "measurement", command_line, provenance) as out:
        write_measured(out, data.record)
        out.attrs("/", sample_time=float(machine.controller.sample_time), source="csv",
                  missing_samples=int(data.missing_samples))
        write_machine_identity(out, machine)
    return target
