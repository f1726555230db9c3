"""`pkmctl ilc-design`: a measured response (kind "response") and a law -> the learning design
(kind "ilc_design", `pkmctl.ilc_design`), gated, for the trials of a trajectory."""
from __future__ import annotations

from pathlib import Path

from pkmctl.artefacts import Provenance, atomic_h5
from pkmctl.commands.common import input_path, load_stage, output_path
from pkmctl.config import IlcDesignConfig
from pkmctl.configio import locate
from pkmctl.control.laws.base import GatedDesign
from pkmctl.control.learning_step import ilc_design, nyquist_problems
from pkmctl.errors import PkmConfigError, PkmUserError
from pkmctl.layouts.learning_files import read_response, write_design
from pkmctl.layouts.trajectory import read_trajectory


def run(config_path: Path, output: Path | None, command_line: list[str]) -> tuple[Path, GatedDesign]:
    config, machine, machine_path = load_stage(config_path, IlcDesignConfig)
    high = nyquist_problems(config.law.frequencies(), machine.controller.sample_time)
    if high:
        raise PkmConfigError([f"{locate(config_path, key)}: {key}: {problem}" for key, problem in high])
    target = output_path(config_path, output, config.output)
    inputs = [machine_path, input_path(config_path, None, config.response, "response"),
              input_path(config_path, None, config.trajectory, "trajectory")]
    response = read_response(inputs[1], machine)
    n_samples = len(read_trajectory(inputs[2], machine).time)
    try:
        design = ilc_design(response, config.law, n_samples, force=config.gate.force,
                            min_coherence=config.min_coherence)
    except PkmUserError as err:
        raise PkmUserError(f"{inputs[1]}: {err}") from None
    with atomic_h5(target, "ilc_design", command_line, Provenance.from_config(config, inputs=inputs)) as out:
        write_design(out, response, design, n_samples, machine)
    return target, design
