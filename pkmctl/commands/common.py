"""What every stage runner does: load its config and machine, resolve paths, report progress."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from pydantic import BaseModel

from pkmctl.configio import load_config, locate, resolve_path
from pkmctl.artefacts import KIND_VERSIONS, check_inputs_current, open_artefact
from pkmctl.errors import PkmConfigError, PkmUserError
from pkmctl.run_files import note_output
from pkmctl.config import MachinePreset
from pkmctl.machine.machine import Machine
from pkmctl.presets import build_machine


def load_stage(config_path: Path, model: type[BaseModel],
               overrides: dict | None = None) -> tuple[BaseModel, Machine, Path]:
    """The stage config (its dotted keys set from `overrides`, as a sweep's point does), the machine
    of the preset it names (`build_machine`), and the preset's path."""
    config = load_config(config_path, model, overrides=overrides)
    machine_path = resolve_path(config_path, config.machine)
    if not machine_path.is_file():
        raise PkmConfigError(f"{locate(config_path, 'machine')}: machine: no such file {machine_path}")
    return config, build_machine(load_config(machine_path, MachinePreset)), machine_path


def output_path(config_path: Path, option: Path | None, configured: str | None) -> Path:
    """The output: the command-line option, else the config's `output` (relative to the config);
    declared as this run's output, so that it cannot be one of the run's inputs."""
    if option is None and configured is None:
        raise PkmConfigError(f"{config_path}: output: no output given (set `output` or pass -o)")
    path = option if option is not None else resolve_path(config_path, configured)
    note_output(path)
    return path


def input_path(config_path: Path, option: Path | None, configured: str, key: str) -> Path:
    """An input artefact: the command-line option, else the config's value; it must exist."""
    path = option if option is not None else resolve_path(config_path, configured)
    if not path.is_file():
        where = f"command line (--{key})" if option is not None else f"{locate(config_path, key)}: {key}"
        raise PkmConfigError(f"{where}: no such file {path}")
    return path


def check_inputs(paths: list[Path], strict: bool, warn: Callable[[str], None] | None) -> None:
    """For every artefact in `paths`, compare the inputs it recorded with the files now on disk
    (relative paths from the current folder, where the campaign runs). A changed input is stale
    data: a warning, or with `strict` an error; an input no longer on disk is a warning only."""
    stale, missing = [], []
    for path in paths:
        if path.suffix.lower() not in (".h5", ".hdf5"):
            continue
        with open_artefact(path, tuple(KIND_VERSIONS)) as artefact:
            for line in check_inputs_current(artefact):
                (stale if line.endswith("changed since this artefact was made") else missing).append(line)
    if stale and strict:
        raise PkmUserError("stale input (--strict): " + "; ".join(stale))
    for line in stale + missing:
        if warn is not None:
            warn(f"warning: {line}")
