"""Helpers shared by the tests that run the real console script."""
from __future__ import annotations

import functools
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

from ruamel.yaml import YAML

PKMCTL = Path(sys.executable).parent / "pkmctl"
ENV = dict(os.environ, OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", OMP_NUM_THREADS="1", COLUMNS="200")
# This test process's warm command server (pkmctl/command_server.py, started by tests/conftest.py):
# the console script run with SERVED forks from it instead of importing everything again. ENV
# leaves it out, for the tests of the console script's own start (signals during its imports).
SERVER = Path(tempfile.gettempdir()) / f"pkmctl-tests-{os.getpid()}.sock"
SERVED = dict(ENV, PKMCTL_SERVER=str(SERVER))
_YAML = YAML(typ="safe", pure=True)


def pkmctl(cwd: Path, *args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """Run `pkmctl ARGS` in `cwd` (through the warm command server), capturing its output."""
    return subprocess.run([str(PKMCTL), *args], cwd=cwd, capture_output=True, text=True, env=SERVED, timeout=timeout)


def dump_yaml(path: Path, data: dict) -> Path:
    """Write `data` as YAML to `path` and return the path."""
    _YAML.dump(data, path)
    return path


def temp_files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.glob(".*.tmp")) if folder.is_dir() else []


def check_clean_failure(result: subprocess.CompletedProcess, code: int, needles: tuple[str, ...],
                        lines: int = 1) -> tuple[list[str], str]:
    """Exit `code`, `lines` non-empty stderr lines holding every needle, no traceback, nothing on
    stdout. Returns the stderr lines and a context text for further assertions."""
    err = [line for line in result.stderr.splitlines() if line.strip()]
    context = f"exit {result.returncode}\nstdout: {result.stdout!r}\nstderr:\n{result.stderr}"
    assert result.returncode == code, context
    assert "Traceback" not in result.stderr, context
    assert result.stdout == "", context
    assert len(err) == lines, context
    for needle in needles:
        assert needle in result.stderr, f"{needle!r} not in stderr\n{context}"
    return err, context


_TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    """User and system CPU time (s) of a running process (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / _TICKS


@functools.cache
def startup_cpu_seconds() -> float:
    """CPU time (s) the console script spends before a command starts (its imports), measured on
    this machine by `pkmctl --help`: a slower CPU makes it longer, a loaded machine does not."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([str(PKMCTL), "--help"], capture_output=True, env=ENV, check=True, timeout=120)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


@functools.cache
def command_import_cpu_seconds(module: str) -> float:
    """CPU time (s) of importing the CLI and the command module `module` (pkmctl.commands.<module>),
    which a command does before it reads its config and declares its outputs (the heavy libraries
    are imported by the commands that need them, not by the CLI)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-c", f"import pkmctl.cli, pkmctl.commands.{module}"], capture_output=True,
                   env=ENV, check=True, timeout=120)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def make_stages(dry_run_stdout: str, pkmctl_path: str) -> list[str]:
    """The pkmctl subcommands a `make -n` would run, in order, from its printed recipes (each
    `[ENV=... ]<pkmctl_path> <subcommand> ...`)."""
    return [line.split(pkmctl_path, 1)[1].split()[0] for line in dry_run_stdout.splitlines() if pkmctl_path in line]


def hsp_road_spec(seed: int, periods: int = 1):
    """The HSP's road profile of `configs/hsp/road.yaml` (a flat acceleration PSD over 1-50 Hz in
    heave, roll and pitch) with another seed and number of periods."""
    from pkmctl.config import DesignTrajectoryConfig
    from pkmctl.configio import load_config

    spec = load_config(Path(__file__).resolve().parents[1] / "configs" / "hsp" / "road.yaml",
                       DesignTrajectoryConfig).trajectory
    return type(spec).model_validate({**spec.model_dump(), "seed": seed, "periods": periods})
