"""`pkmctl evaluate-feedforward`: one trajectory under PD only and with each feedforward variant;
a table (CSV) and the error signals (HDF5 artefact of kind "tracking") for the report.

Table rows: per variant and strut (1-6), and `path` for the Cartesian path error; columns: RMS and
largest error of the true and of the measured strut lengths over the motion, and of the true
lengths in the constant-velocity phase (m).
"""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from pkmctl.artefacts import Provenance, atomic_h5, atomic_write_csv, output_group
from pkmctl.commands.common import load_stage, output_path, progress_printer
from pkmctl.commands.feedforward import load_inputs
from pkmctl.control.feedforward import feedforward
from pkmctl.config import EvaluateFeedforwardConfig
from pkmctl.control.feedforward import mean_leg_base_parameters, feedforward_forces
from pkmctl.control.tracking import motion_phases, path_error, tracking_row
from pkmctl.machine.model import nominal_model, truth_model
from pkmctl.plant.simulate import Reference, RunSettings, effective_preset, simulate_closed_loop
from pkmctl.records import write_machine_identity


def run(config_path: Path, output: Path | None, command_line: list[str], quiet: bool, *, strict: bool = False,
        warn: Callable[[str], None] | None = None) -> tuple[Path, pd.DataFrame]:
    config, preset, machine_path = load_stage(config_path, EvaluateFeedforwardConfig)
    target = output_path(config_path, output, config.output)
    (traj_path, params_path), record, identified = load_inputs(config_path, config, preset, strict, warn)
    plant = effective_preset(preset, config.effects, config.noise_level)
    model = nominal_model(preset)
    moving, constant = motion_phases(record.twist, record.length_rates)
    rows, signals = [], {}
    for variant in config.variants:
        if variant == "pd":
            forces = np.zeros_like(record.lengths)
        elif variant == "exact":
            forces = feedforward_forces(model, identified, mean_leg_base_parameters(truth_model(plant), identified, plant),
                                        record.pose, record.twist, record.twist_dot, config.sign_smoothing_velocity)
        else:
            forces = feedforward(preset, record, identified, variant, config.sign_smoothing_velocity)
        ref = Reference(record.time, record.pose, record.twist, record.twist_dot, record.lengths,
                        record.length_rates, forces)
        result = simulate_closed_loop(plant, ref, RunSettings(seed=config.seed),
                                      progress_printer(len(record.time), f"evaluate {variant}", quiet))
        true_err = record.lengths - result.true_lengths  # e = desired - actual (docs/conventions.md)
        meas_err = record.lengths - result.measured_lengths
        path = path_error(model, result.measured_lengths, record.pose)
        signals[variant] = (true_err, meas_err, path, forces)
        for strut in range(6):
            rows.append(tracking_row(variant, str(strut + 1), true_err[:, strut], meas_err[:, strut], moving, constant))
        rows.append(tracking_row(variant, "path", path, path, moving, constant))
    table = pd.DataFrame(rows)
    provenance = Provenance.from_config(config, seed_entropy=config.seed, inputs=[machine_path, traj_path, params_path])
    stem = target.with_suffix("")
    with output_group():
        atomic_write_csv(stem.with_name(stem.name + ".csv"), table)
        with atomic_h5(target, "tracking", command_line, provenance) as out:
            out.dataset("time", record.time, "s", "sample times")
            out.dataset("moving", moving.astype(np.uint8), "1", "1 where the desired motion moves")
            out.dataset("constant_velocity", constant.astype(np.uint8), "1", "1 in the constant-velocity phase")
            for variant, (true_err, meas_err, path, forces) in signals.items():
                out.dataset(f"{variant}/error_true", true_err, "m", "desired minus true strut length")
                out.dataset(f"{variant}/error_measured", meas_err, "m", "desired minus measured strut length")
                out.dataset(f"{variant}/path_error", path, "m", "Cartesian path error of the measured pose")
                out.dataset(f"{variant}/feedforward", forces, "N", "feedforward strut forces")
            write_machine_identity(out, preset)
    return target, table

