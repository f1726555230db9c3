"""The command line: help with examples, `pkmctl inspect`, error mapping, SIGTERM/SIGINT handling."""

import os
import signal
import subprocess
import time
import sys
from pathlib import Path

import numpy as np
import pydantic
import pytest
import typer
from typer.testing import CliRunner

from pkmctl.artefacts import Provenance, atomic_h5
from pkmctl.cli import app

REPO = Path(__file__).resolve().parents[1]
runner = CliRunner()


class Settings(pydantic.BaseModel, extra="forbid"):
    radius_m: float = 0.1


def make(path: Path, kind: str, inputs=()) -> None:
    provenance = Provenance.from_config(Settings(), seed_entropy=99, inputs=list(inputs))
    with atomic_h5(path, kind, ["pkmctl", "test", str(path)], provenance) as out:
        out.dataset("t", np.arange(4) * 1e-3, "s", long_name="time")
        out.dataset("signals/force", np.zeros((4, 6)), "N", long_name="strut forces")


def python_env() -> dict[str, str]:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    return env


def test_help_lists_commands_and_every_command_has_an_example():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0 and "inspect" in result.output
    names = typer.main.get_command(app).commands
    assert names
    for name in names:
        result = runner.invoke(app, [name, "--help"])
        assert result.exit_code == 0 and f"Example: pkmctl {name} " in result.output, name


def test_inspect_lists_datasets_units_provenance_and_inputs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    make(Path("traj.h5"), "trajectory")
    make(Path("meas.h5"), "measurement", inputs=[Path("traj.h5")])
    result = runner.invoke(app, ["inspect", "meas.h5"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[0] == "meas.h5: measurement artefact, schema 1.0 (this pkmctl writes 1.0)"
    assert "    /signals/force  (4, 6)  float64  [N]  strut forces" in lines
    assert "    /t              (4,)    float64  [s]  time" in lines
    assert "  seed entropy: 99" in lines
    assert any(line.startswith("  input 0: traj.h5 (trajectory 1.0, sha256 ") and line.endswith(": unchanged")
               for line in lines)
    assert "    traj.h5: trajectory artefact, schema 1.0 (this pkmctl writes 1.0)" in lines

    result = runner.invoke(app, ["inspect", "--config", "meas.h5"])
    assert result.exit_code == 0 and result.stdout == "radius_m: 0.1\n"


def test_inspect_of_a_bad_file_is_one_line_on_stderr_and_exit_1(tmp_path):
    bad = tmp_path / "notes.h5"
    bad.write_text("hello\n")
    result = runner.invoke(app, ["inspect", str(bad)])
    assert result.exit_code == 1
    assert result.stderr == f"pkmctl: error: {bad} is not an HDF5 file (or it is truncated or corrupt)\n"
    assert result.stdout == ""


def test_console_entry_point_runs():
    result = subprocess.run(
        [sys.executable, "-c", "from pkmctl.cli import main; main()", "--help"],
        capture_output=True, text=True, env=python_env(), timeout=60,
    )
    assert result.returncode == 0 and "Usage: pkmctl" in result.stdout, result.stderr


SLOW_COMMAND = """
import time
from pathlib import Path
import numpy as np
import pydantic
from pkmctl.artefacts import Provenance, atomic_h5
from pkmctl.cli import command, command_line, main

class Empty(pydantic.BaseModel):
    pass

@command("slow")
def slow(output: Path) -> None:
    '''Write an artefact slowly. Example: pkmctl slow out.h5'''
    with atomic_h5(output, "trajectory", command_line(), Provenance.from_config(Empty())) as out:
        out.dataset("t", np.zeros(3), "s")
        print("inside", flush=True)
        time.sleep(30)

main()
"""


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_inside_atomic_write_leaves_nothing(tmp_path, signum, code):
    output = tmp_path / "out.h5"
    process = subprocess.Popen(
        [sys.executable, "-c", SLOW_COMMAND, "slow", str(output)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=python_env(),
    )
    try:
        assert process.stdout.readline() == "inside\n"
        assert [p.name for p in tmp_path.iterdir()][0].startswith(".out.h5.")  # the temporary file
        process.send_signal(signum)
        _, stderr = process.communicate(timeout=90)  # a swallowed signal still stops it at the commit, 30 s on
    finally:
        process.kill()
    assert process.returncode == code
    assert stderr == f"pkmctl: interrupted by {signum.name}; {output} was not written\n"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv,needle", [
    (["diff", "a.h5", "b.h5", "--rtol", "abc"], "--rtol"),
    (["nonsense"], "No such command"),
    (["simulate"], "Missing argument"),
    (["simulate", "x.yaml", "--bogus"], "--bogus"),
])
def test_usage_errors_are_one_line_with_exit_2(tmp_path, argv, needle):
    result = subprocess.run([str(Path(sys.executable).parent / "pkmctl"), *argv], cwd=tmp_path, capture_output=True,
                            text=True, env=python_env())
    err = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2 and len(err) == 1 and err[0].startswith("pkmctl: usage: "), result.stderr
    assert needle in err[0] and "--help" in err[0] and result.stdout == ""


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_before_the_command_starts_is_one_line(tmp_path, signum, code):
    """During the imports (the first second): no traceback, no silent death."""
    process = subprocess.Popen([str(Path(sys.executable).parent / "pkmctl"), "inspect", "x.h5"], cwd=tmp_path,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=python_env())
    time.sleep(0.15)
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    if process.returncode == 1 and "no such file" in stderr:
        pytest.skip("the command finished before the signal (a fast machine)")
    assert process.returncode == code, stderr
    assert stderr == f"pkmctl: interrupted by {signum.name} before the command started; nothing was written\n"
