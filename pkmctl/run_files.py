"""The files one command run reads and writes, so that an output can never destroy an input.

Inside `command_files()` (the CLI opens one around every command), every file that is read as an
input (a config, a machine preset, an artefact, a CSV) is noted by its identity (device and inode,
so a symbolic or hard link to it is the same file), and every output path a stage declares is
noted too. A clash is refused where it is first seen: declaring an output that is an input already
read, reading an input that is a declared output, or committing any written file (a side table
included) onto an input. Outside `command_files()` nothing is noted and nothing is refused.
"""
from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from pkmctl.errors import PkmConfigError


@dataclass
class RunFiles:
    """What one command run has read (identity -> path as given) and declared as its outputs."""

    inputs: dict[tuple[int, int], Path] = field(default_factory=dict)
    outputs: list[Path] = field(default_factory=list)


_RUNS: list[RunFiles] = []


@contextmanager
def command_files() -> Iterator[RunFiles]:
    """Note the inputs and outputs of the command run inside the block."""
    run = RunFiles()
    _RUNS.append(run)
    try:
        yield run
    finally:
        _RUNS.remove(run)


def note_input(path: Path) -> None:
    """Note `path` as an input of the current run; refuse it if it is one of the declared outputs."""
    if not _RUNS:
        return
    identity = _identity(Path(path))
    if identity is None:
        return
    run = _RUNS[-1]
    for output in run.outputs:
        if _identity(output) == identity:
            raise _clash(output, Path(path))
    run.inputs.setdefault(identity, Path(path))


def note_output(path: Path) -> None:
    """Declare `path` as an output of the current run; refuse it if it is an input already read."""
    if not _RUNS:
        return
    check_not_input(Path(path))
    _RUNS[-1].outputs.append(Path(path))


def check_not_input(target: Path) -> None:
    """Raise PkmConfigError if `target` (about to be written) is a file the current run has read."""
    if not _RUNS:
        return
    identity = _identity(Path(target))
    if identity is not None and identity in _RUNS[-1].inputs:
        raise _clash(Path(target), _RUNS[-1].inputs[identity])


def _identity(path: Path) -> tuple[int, int] | None:
    """(device, inode) of the file `path` points to, or None if there is none."""
    try:
        status = os.stat(path)
    except (OSError, ValueError):
        return None
    return status.st_dev, status.st_ino


def _clash(output: Path, source: Path) -> PkmConfigError:
    same = "" if str(output) == str(source) else f" (the same file as {source})"
    return PkmConfigError(f"output {output} is also an input of this command{same}: writing it would destroy "
                          "the input; choose another output path (nothing was written)")
