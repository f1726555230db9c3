"""`pkmctl design-trajectory`: sample a task or Fourier trajectory, check it, write it."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from pkmctl.artefacts import Provenance, atomic_h5
from pkmctl.commands.common import load_stage, output_path
from pkmctl.config import DesignTrajectoryConfig
from pkmctl.errors import PkmConfigError
from pkmctl.machine.motion import check_motion, strut_motion
from pkmctl.records import FourierExcitation, write_trajectory
from pkmctl.trajectory import FourierSpec, generate, periodic_window


def run(config_path: Path, output: Path | None, command_line: list[str]) -> Path:
    config, preset, machine_path = load_stage(config_path, DesignTrajectoryConfig)
    target = output_path(config_path, output, config.output)
    spec = config.trajectory
    if abs(spec.sample_time - preset.controller.sample_time) > 1e-12:
        raise PkmConfigError(
            f"{config_path}: trajectory.sample_time: must equal the machine's controller.sample_time "
            f"{preset.controller.sample_time} s (got {spec.sample_time})")
    record = strut_motion(preset, generate(spec))
    if isinstance(spec, FourierSpec):
        record = replace(record, excitation=FourierExcitation(spec.fundamental_hz, spec.n_harmonics,
                                                              periodic_window(spec)))
    check_motion(preset, record, config.force_margin)
    provenance = Provenance.from_config(config, inputs=[machine_path])
    with atomic_h5(target, "trajectory", command_line, provenance) as out:
        write_trajectory(out, record, preset)
    return target
