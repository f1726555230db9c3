"""`pkmctl ilc-run`: learning control of a trajectory's strut references (`pkmctl.learn`); writes
every trial (HDF5 kind "ilc", and `<stem>.csv` with one row per trial and actuator). A diverging
run leaves the target untouched and writes the trials done so far to `<stem>_diverged.h5`, which
its message names."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from pkmctl.artefacts import Provenance, atomic_h5, atomic_write_csv, output_group
from pkmctl.commands.common import check_inputs, input_path, load_stage, output_path
from pkmctl.config import IlcConfig
from pkmctl.configio import locate
from pkmctl.control.learning_run import LearningRun, config_problems, learn, require_measurable
from pkmctl.errors import PkmConfigError, PkmUserError
from pkmctl.layouts.learning import trial_table, write_learning
from pkmctl.layouts.strut_signal import read_strut_signal
from pkmctl.layouts.trajectory import read_trajectory


def run(config_path: Path, output: Path | None, command_line: list[str], *, strict: bool = False,
        warn: Callable[[str], None] | None = None, progress: Callable[[str], None] | None = None,
        overrides: dict | None = None) -> tuple[Path, LearningRun]:
    config, machine, machine_path = load_stage(config_path, IlcConfig, overrides)
    h = float(machine.controller.sample_time)
    early = [(key, text) for key, text in config_problems(config, h, 0) if key != "trials"]
    if early:  # the config and the machine alone decide these, before any file is read
        raise PkmConfigError([f"{locate(config_path, key)}: {key}: {text}" for key, text in early])
    target = output_path(config_path, output, config.output)
    inputs = [machine_path, input_path(config_path, None, config.trajectory, "trajectory")]
    record = read_trajectory(inputs[1], machine)
    forces = around = None
    if config.feedforward is not None:
        inputs.append(input_path(config_path, None, config.feedforward, "feedforward"))
        forces = read_strut_signal(inputs[-1], "feedforward", machine, len(record.time))
    if config.measurement.trajectory is not None:
        inputs.append(input_path(config_path, None, config.measurement.trajectory, "measurement.trajectory"))
        around = read_trajectory(inputs[-1], machine)
    motion = record if around is None else around
    require_measurable(str(inputs[-1] if around is not None else inputs[1]), len(motion.time), config, h)
    late = config_problems(config, h, len(record.time))
    if late:
        raise PkmConfigError([f"{locate(config_path, key)}: {key}: {text}" for key, text in late])
    check_inputs(inputs, strict, warn)
    result = learn(machine, record, config, feedforward=forces, around=around, progress=progress)
    provenance = Provenance.from_config(config, seed_entropy=config.seed, inputs=inputs)
    trials = result.trials
    written = target.with_name(target.stem + "_diverged" + target.suffix) if trials.diverged else target
    stem = written.with_suffix("")
    with output_group():
        atomic_write_csv(stem.with_name(stem.name + ".csv"), trial_table(trials))
        with atomic_h5(written, "ilc", command_line, provenance) as out:
            write_learning(out, result, machine)
    if trials.diverged:
        raise PkmUserError(
            f"learning diverged: e_RMS reached {1e6 * trials.e_rms_measured[-1].max():.1f} um in trial "
            f"{len(trials.e_rms_measured) - 1}, more than {config.divergence_factor:g} times trial 0's "
            f"{1e6 * trials.e_rms_measured[0].max():.1f} um; {target} was not written, the trials done are in {written}")
    return target, result
