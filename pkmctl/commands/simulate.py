"""`pkmctl simulate`: the closed loop of the truth plant on a trajectory artefact."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from pkmctl.artefacts import Provenance, atomic_h5
from pkmctl.commands.common import check_inputs, input_path, load_stage, output_path, progress_printer
from pkmctl.config import SimulateConfig
from pkmctl.machine.model import nominal_model
from pkmctl.plant.simulate import (Reference, RunSettings, effective_preset, rigid_body_feedforward,
                                   simulate_closed_loop)
from pkmctl.records import read_strut_signal, read_trajectory, write_measurement


def run(config_path: Path, output: Path | None, trajectory: Path | None, command_line: list[str],
        quiet: bool, *, strict: bool = False, warn: Callable[[str], None] | None = None) -> tuple[Path, np.ndarray]:
    """Returns the artefact written and the saturation count per strut."""
    config, preset, machine_path = load_stage(config_path, SimulateConfig)
    target = output_path(config_path, output, config.output)
    traj_path = input_path(config_path, trajectory, config.trajectory, "trajectory")
    record = read_trajectory(traj_path, preset)
    n = len(record.time)
    inputs = [machine_path, traj_path]
    feedforward = np.zeros((n, 6))
    if config.feedforward is not None:
        ff_path = input_path(config_path, None, config.feedforward, "feedforward")
        feedforward = read_strut_signal(ff_path, "feedforward", "force", "N", preset, n)
        inputs.append(ff_path)
    if config.nominal_feedforward:
        feedforward = record.nominal_forces
    lengths = record.lengths
    if config.reference_correction is not None:
        corr_path = input_path(config_path, None, config.reference_correction, "reference_correction")
        lengths = lengths + read_strut_signal(corr_path, "correction", "length_correction", "m", preset, n)
        inputs.append(corr_path)
    ref = Reference(record.time, record.pose, record.twist, record.twist_dot, lengths, record.length_rates,
                    feedforward)
    if config.feedback.law == "computed_force" and config.feedforward is None and not config.nominal_feedforward:
        ref = Reference(**{**ref.__dict__, "feedforward": rigid_body_feedforward(nominal_model(preset), ref)})
    check_inputs(inputs, strict, warn)
    plant_preset = effective_preset(preset, config.effects, config.noise_level)
    settings = RunSettings(controller=config.feedback.law, cf_bandwidth_hz=config.feedback.bandwidth_hz,
                           cf_damping=config.feedback.damping, min_substeps=config.integrator.substeps,
                           adaptive_substeps=config.integrator.adaptive, seed=config.seed)
    result = simulate_closed_loop(plant_preset, ref, settings, progress_printer(n, "simulate", quiet))
    provenance = Provenance.from_config(config, seed_entropy=config.seed, inputs=inputs)
    with atomic_h5(target, "measurement", command_line, provenance) as out:
        write_measurement(out, result, preset)
        out.attrs("/", feedback_law=config.feedback.law, seed=config.seed,
                  noise_level=float(plant_preset.sensors.noise_level))
    return target, result.saturation_count
