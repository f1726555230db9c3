"""`pkmctl response-build`: the 6 x 6 response with its coherence (kind "response") from the
imported measurements of the seven runs of a `response-excitation` artefact, by the code the
simulated measurement uses (`control.response.response_from_runs`)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pkmctl.artefacts import Provenance, atomic_h5
from pkmctl.commands.common import input_path, load_stage, output_path
from pkmctl.config import ResponseBuildConfig
from pkmctl.configio import resolve_path
from pkmctl.control.response import FrequencyResponse, response_from_runs
from pkmctl.errors import PkmConfigError, PkmUserError
from pkmctl.layouts.learning_files import read_excitation, write_response
from pkmctl.layouts.measurement import read_measurement


def run(config_path: Path, output: Path | None, command_line: list[str]) -> tuple[Path, FrequencyResponse]:
    config, machine, machine_path = load_stage(config_path, ResponseBuildConfig)
    target = output_path(config_path, output, config.output)
    inputs = [machine_path, input_path(config_path, None, config.excitation, "excitation")]
    for i, name in enumerate(config.runs):
        path = resolve_path(config_path, name)
        if not path.is_file():
            raise PkmConfigError(f"{config_path}: runs[{i}]: no such file {path}")
        inputs.append(path)
    time, runs = read_excitation(inputs[1], machine)
    lengths = []
    for i, path in enumerate(inputs[2:]):
        record = read_measurement(path, machine)
        if len(record.time) != len(time):
            raise PkmUserError(f"{path}: run {i} has {len(record.time)} samples, the excitation {len(time)}")
        lengths.append(record.lengths)
    response = response_from_runs(runs, lengths[0], np.array(lengths[1:]))
    with atomic_h5(target, "response", command_line, Provenance.from_config(config, inputs=inputs)) as out:
        write_response(out, response, machine, "multisine runs")
    return target, response
