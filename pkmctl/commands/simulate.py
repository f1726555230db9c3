"""`pkmctl simulate`: the closed loop of the truth plant on a trajectory artefact
(`pkmctl.simulate`)."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from pkmctl.artefacts import Provenance, atomic_h5
from pkmctl.progress import progress_printer
from pkmctl.commands.common import check_inputs, input_path, load_stage, output_path
from pkmctl.config import SimulateConfig
from pkmctl.errors import PkmUserError
from pkmctl.plant.simulate import RunSettings, simulate
from pkmctl.layouts.measurement import write_measurement
from pkmctl.layouts.strut_signal import read_strut_signal
from pkmctl.layouts.trajectory import read_trajectory


def run(config_path: Path, output: Path | None, trajectory: Path | None, command_line: list[str],
        quiet: bool, *, strict: bool = False, warn: Callable[[str], None] | None = None, overrides: dict | None = None) -> tuple[Path, np.ndarray]:
    """Returns the artefact written and the saturation count per strut. A run whose safety monitor
    tripped is written, then refused (PkmUserError: the monitor, the time and the stop)."""
    config, machine, machine_path = load_stage(config_path, SimulateConfig, overrides)
    target = output_path(config_path, output, config.output)
    traj_path = input_path(config_path, trajectory, config.trajectory, "trajectory")
    record = read_trajectory(traj_path, machine)
    n = len(record.time)
    inputs = [machine_path, traj_path]
    feedforward = record.nominal_forces if config.nominal_feedforward else None
    correction = None
    if config.feedforward is not None:
        inputs.append(input_path(config_path, None, config.feedforward, "feedforward"))
        feedforward = read_strut_signal(inputs[-1], "feedforward", machine, n)
    if config.reference_correction is not None:
        inputs.append(input_path(config_path, None, config.reference_correction, "reference_correction"))
        correction = read_strut_signal(inputs[-1], "correction", machine, n)
    check_inputs(inputs, strict, warn)
    result = simulate(machine, record, RunSettings(config.feedback, config.integrator, config.seed, config.faults),
                      feedforward=feedforward, length_correction=correction, effects=config.effects,
                      noise_level=config.noise_level, progress=progress_printer(n, "simulate", quiet))
    provenance = Provenance.from_config(config, seed_entropy=config.seed, inputs=inputs)
    with atomic_h5(target, "measurement", command_line, provenance) as out:
        write_measurement(out, result, machine)
        out.attrs("/", feedback_law=config.feedback.law, seed=config.seed,
                  noise_level=float(machine.sensors.noise_level if config.noise_level is None else config.noise_level))
    if result.trip is not None:
        raise PkmUserError(f"{result.trip.describe()}; wrote {target}")
    return target, result.saturation_count
