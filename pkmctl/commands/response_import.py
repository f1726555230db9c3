"""`pkmctl response-import`: a 6 x 6 response measured elsewhere, from CSV (`pkmctl.response_csv`),
as a response artefact (kind "response", without the multisine data)."""
from __future__ import annotations

from pathlib import Path

from pkmctl.artefacts import Provenance, atomic_h5
from pkmctl.commands.common import input_path, load_stage, output_path
from pkmctl.config import ResponseImportConfig
from pkmctl.control.response import FrequencyResponse
from pkmctl.layouts.learning_files import write_response
from pkmctl.response_csv import read_response_csv


def run(config_path: Path, output: Path | None, csv: Path | None, command_line: list[str]) -> tuple[Path, FrequencyResponse]:
    config, machine, machine_path = load_stage(config_path, ResponseImportConfig)
    target = output_path(config_path, output, config.output)
    csv_path = input_path(config_path, csv, config.csv, "csv")
    response = read_response_csv(csv_path, machine)
    with atomic_h5(target, "response", command_line, Provenance.from_config(config, inputs=[machine_path, csv_path])) as out:
        write_response(out, response, machine, "csv")
    return target, response
