"""`pkmctl evaluate-actuator-feedforward`: one trajectory on a hydraulic machine per controller variant
(`pkmctl.control.hydraulic_evaluation`); a table (CSV) and the error signals (HDF5 artefact of kind
"tracking", the variants' groups named as the variants). Table rows and columns as
`evaluate-feedforward`'s."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pandas as pd

from pkmctl.artefacts import Provenance
from pkmctl.commands.common import check_inputs, input_path, load_stage, output_path
from pkmctl.commands.evaluate_feedforward import write_outputs
from pkmctl.config import EvaluateActuatorFeedforwardConfig
from pkmctl.control.hydraulic_evaluation import evaluate_hydraulic_feedforward
from pkmctl.errors import PkmConfigError
from pkmctl.configio import locate
from pkmctl.layouts.actuator_table import read_actuator_table
from pkmctl.layouts.parameters import read_identified
from pkmctl.layouts.trajectory import read_trajectory
from pkmctl.progress import progress_printer


def run(config_path: Path, output: Path | None, command_line: list[str], quiet: bool, *, strict: bool = False,
        warn: Callable[[str], None] | None = None, overrides: dict | None = None) -> tuple[Path, pd.DataFrame]:
    config, machine, machine_path = load_stage(config_path, EvaluateActuatorFeedforwardConfig, overrides)
    if machine.controller.decoupled is None:
        raise PkmConfigError(f"{locate(config_path, 'machine')}: machine: {machine_path} has no decoupled axis "
                             "controller (a hydraulic machine's); use `pkmctl evaluate-feedforward`")
    target = output_path(config_path, output, config.output)
    paths = [input_path(config_path, None, getattr(config, key), key) for key in ("trajectory", "actuators",
                                                                                  "parameters")]
    check_inputs(paths, strict, warn)
    record = read_trajectory(paths[0], machine)
    actuators, mechanism = read_actuator_table(paths[1]), read_identified(paths[2], machine)
    printers = {v: progress_printer(len(record.time), f"evaluate {v}", quiet) for v in config.variants}
    evaluation = evaluate_hydraulic_feedforward(
        machine, record, actuators, mechanism, variants=config.variants, seed=config.seed,
        sign_smoothing=config.sign_smoothing_velocity, effects=config.effects, noise_level=config.noise_level,
        progress=None if quiet else lambda variant, done: printers[variant] and printers[variant](done))
    provenance = Provenance.from_config(config, seed_entropy=config.seed, inputs=[machine_path] + paths)
    write_outputs(target, evaluation, machine, command_line, provenance)
    return target, evaluation.table
