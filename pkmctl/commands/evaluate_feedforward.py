"""`pkmctl evaluate-feedforward`: one trajectory under PD only and with each feedforward variant
(`pkmctl.evaluate_feedforward`); a table (CSV) and the error signals (HDF5 artefact of kind
"tracking") for the report.

Table rows: per variant and strut (1-6), and `path` for the Cartesian path error; columns: RMS and
largest error of the true and of the measured strut lengths over the motion, and of the true
lengths in the constant-velocity phase (m).
"""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pandas as pd

from pkmctl.artefacts import Provenance, atomic_h5, atomic_write_csv, output_group
from pkmctl.progress import progress_printer
from pkmctl.commands.common import load_stage, output_path
from pkmctl.commands.feedforward import load_inputs
from pkmctl.config import EvaluateFeedforwardConfig
from pkmctl.control.evaluation import FeedforwardEvaluation, evaluate_feedforward
from pkmctl.layouts.tracking import write_tracking
from pkmctl.machine.machine import Machine


def run(config_path: Path, output: Path | None, command_line: list[str], quiet: bool, *, strict: bool = False,
        warn: Callable[[str], None] | None = None, overrides: dict | None = None) -> tuple[Path, pd.DataFrame]:
    config, machine, machine_path = load_stage(config_path, EvaluateFeedforwardConfig, overrides)
    target = output_path(config_path, output, config.output)
    (traj_path, params_path), record, identified = load_inputs(config_path, config, machine, strict, warn)
    printers = {v: progress_printer(len(record.time), f"evaluate {v}", quiet) for v in config.variants}
    evaluation = evaluate_feedforward(
        machine, record, identified, variants=config.variants, seed=config.seed,
        sign_smoothing=config.sign_smoothing_velocity, effects=config.effects, noise_level=config.noise_level,
        progress=None if quiet else lambda variant, done: printers[variant] and printers[variant](done))
    provenance = Provenance.from_config(config, seed_entropy=config.seed, inputs=[machine_path, traj_path, params_path])
    write_outputs(target, evaluation, machine, command_line, provenance)
    return target, evaluation.table


def write_outputs(target: Path, evaluation: FeedforwardEvaluation, machine: Machine, command_line: list[str],
                  provenance: Provenance) -> None:
    """The tracking artefact `target` and its table beside it (`<stem>.csv`), both or neither."""
    stem = target.with_suffix("")
    with output_group():
        atomic_write_csv(stem.with_name(stem.name + ".csv"), evaluation.table)
        with atomic_h5(target, "tracking", command_line, provenance) as out:
            write_tracking(out, evaluation, machine)
