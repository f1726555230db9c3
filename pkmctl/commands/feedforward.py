"""`pkmctl feedforward`: the identified model's strut forces along a trajectory, as an artefact
that `simulate` feeds forward (dataset `force`, (N, 6) N)."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from pkmctl.artefacts import Provenance, atomic_h5
from pkmctl.commands.common import check_inputs, input_path, load_stage, output_path
from pkmctl.config import FeedforwardConfig
from pkmctl.control.feedforward import IdentifiedModel, feedforward
from pkmctl.layouts.parameters import read_identified
from pkmctl.layouts.strut_signal import write_strut_signal
from pkmctl.layouts.trajectory import TrajectoryRecord, read_trajectory
from pkmctl.machine.machine import Machine


def load_inputs(config_path: Path, config, machine: Machine, strict: bool,
                warn: Callable[[str], None] | None) -> tuple[list[Path], TrajectoryRecord, IdentifiedModel]:
    """The trajectory and parameter artefacts a config names (paths, record, model), checked."""
    traj_path = input_path(config_path, None, config.trajectory, "trajectory")
    params_path = input_path(config_path, None, config.parameters, "parameters")
    record = read_trajectory(traj_path, machine)
    identified = read_identified(params_path, machine)
    check_inputs([traj_path, params_path], strict, warn)
    return [traj_path, params_path], record, identified


def run(config_path: Path, output: Path | None, command_line: list[str], *, strict: bool = False,
        warn: Callable[[str], None] | None = None, overrides: dict | None = None) -> Path:
    config, machine, machine_path = load_stage(config_path, FeedforwardConfig, overrides)
    target = output_path(config_path, output, config.output)
    (traj_path, params_path), record, identified = load_inputs(config_path, config, machine, strict, warn)
    forces = feedforward(machine, record, identified, config.variant, config.sign_smoothing_velocity)
    provenance = Provenance.from_config(config, inputs=[machine_path, traj_path, params_path])
    with atomic_h5(target, "feedforward", command_line, provenance) as out:
        write_strut_signal(out, "feedforward", record.time, forces, machine, variant=config.variant,
                           model_structure=identified.structure.describe())
    return target
