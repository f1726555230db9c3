"""SIGINT (Ctrl-C) and SIGTERM (what Make sends) stop the long-running commands cleanly.

`simulate`, `identify` and `design-trajectory` (kind: excitation) run as the real console script; once
it has used 2 s of CPU time (at least three times its imports, in the middle of the work) the process
gets the signal. It must
exit with 128 + the signal (130 / 143), print exactly the one stderr line
`pkmctl: interrupted by SIG...; out.h5 was not written` and nothing on stdout, and leave the folder as
it was: every old output (the .h5 and the CSV tables beside it) byte-identical, no new output, no
`.*.tmp` file.

Then what `make campaign` does after a Ctrl-C: the interrupted `simulate` is run again and completes,
and its artefact equals that of a run that was never interrupted.

The inputs are made in-process once per module: a 10-lap circle of r = 5 cm (about 32 s) simulated
with 10 RK4 sub-steps per sample (about 6 s of work), the campaign excitation with 2 periods and its
measurement (identify reads it 20 times: about 6 s), and an excitation design of about 6 s.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from ruamel.yaml import YAML
from typer.testing import CliRunner

from pkmctl.cli import app
from tests.helpers import command_import_cpu_seconds, cpu_seconds, startup_cpu_seconds

REPO = Path(__file__).resolve().parents[1]
PRESET = REPO / "configs" / "machines" / "palida.yaml"
PKMCTL = Path(sys.executable).parent / "pkmctl"
ENV = dict(os.environ, OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", OMP_NUM_THREADS="1")
YAML_OUT = YAML(typ="safe", pure=True)
TEMP = re.compile(r"^\..+\.tmp$")
# CPU time the command has used before the signal: at least 2 s and three times what the imports
# take on this CPU (about 0.6 s here), well before the end of the work (>= 5 s). CPU time, not wall
# time: a loaded machine stretches the wall time of the imports but not their CPU time.
MIN_WAIT = 2.0

LONG_CIRCLE = {"kind": "circle", "centre": [0.0, 0.0, 0.65], "radius": 0.05, "path_speed": 0.1, "laps": 10,
               "ramp_time": 0.3}
DESIGN = {"kind": "excitation", "fundamental_hz": 0.5, "harmonics": 3, "periods": 2, "starts": 16, "refine": 1,
          "max_iterations": 20, "grid_points": 80, "seed": 1}
SIGNALS = {"SIGINT": signal.SIGINT, "SIGTERM": signal.SIGTERM}
TRIED: list[tuple[str, str]] = []


def dump(path: Path, data: dict) -> Path:
    YAML_OUT.dump(data, path)
    return path


def invoke(*args: object) -> None:
    result = CliRunner().invoke(app, [str(a) for a in args])
    assert result.exit_code == 0, (result.stderr, result.exception)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("inputs")
    shutil.copyfile(PRESET, folder / "palida.yaml")
    excitation = YAML(typ="safe").load(REPO / "configs/campaign/excitation.yaml")["trajectory"]
    excitation["periods"] = 2
    for name, spec in (("exc", excitation), ("long", LONG_CIRCLE)):
        invoke("design-trajectory", dump(folder / f"{name}.yaml", {"machine": "palida.yaml", "trajectory": spec}),
               "-o", folder / f"{name}.h5", "-q")
    invoke("simulate", dump(folder / "sim_exc.yaml", {"machine": "palida.yaml", "trajectory": "exc.h5", "seed": 11,
                                                     "nominal_feedforward": True}), "-o", folder / "exc_pd.h5", "-q")
    return folder


def simulate_config(i: Path) -> dict:
    return {"machine": str(i / "palida.yaml"), "trajectory": str(i / "long.h5"), "seed": 1,
            "integrator": {"substeps": 10}}


def identify_config(i: Path) -> dict:
    item = {"measurement": str(i / "exc_pd.h5"), "trajectory": str(i / "exc.h5")}
    return {"machine": str(i / "palida.yaml"), "measurements": [item] * 20, "validation": [item]}


def design_config(i: Path) -> dict:
    return {"machine": str(i / "palida.yaml"), "trajectory": DESIGN}


# name: (subcommand, config, outputs)
COMMANDS = {
    "simulate": ("simulate", simulate_config, ("out.h5",)),
    "identify": ("identify", identify_config, ("out.h5", "out.csv", "out_validation.csv")),
    "design-excitation": ("design-trajectory", design_config, ("out.h5", "out_design.csv", "out_design_summary.csv")),
}


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def start(folder: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([str(PKMCTL), *args], cwd=folder, env=ENV, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def interrupt(process: subprocess.Popen, signum: int) -> tuple[str, str]:
    """Send `signum` once the process is well into its work by the CPU time it has used (it must still
    be working): past three times the console script's start and half as much again as its command's
    imports; its output."""
    module = process.args[1].replace("-", "_")
    wait = max(MIN_WAIT, 3 * startup_cpu_seconds(), 1.5 * command_import_cpu_seconds(module))
    try:
        began = time.monotonic()
        while cpu_seconds(process.pid) < wait:
            assert process.poll() is None, ("finished before the signal", process.communicate())
            assert time.monotonic() - began < 120, "the command used no CPU time for two minutes"
            time.sleep(0.05)
        assert process.poll() is None, "finished before the signal"
        process.send_signal(signum)
        return process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


@pytest.mark.parametrize("named_by", ["option", "config"])
@pytest.mark.parametrize("signame", SIGNALS)
@pytest.mark.parametrize("name", COMMANDS)
def test_a_signal_stops_the_command_and_leaves_the_old_outputs(inputs, tmp_path, name, signame, named_by):
    """The output named by -o, or by the config's `output` (the message names it either way)."""
    subcommand, config, outputs = COMMANDS[name]
    document = config(inputs) if named_by == "option" else {**config(inputs), "output": "out.h5"}
    dump(tmp_path / "config.yaml", document)
    for output in outputs:
        (tmp_path / output).write_bytes(f"OLD {output} of an earlier run\n".encode())
    before = snapshot(tmp_path)
    signum = SIGNALS[signame]
    option = ["-o", "out.h5"] if named_by == "option" else []
    stdout, stderr = interrupt(start(tmp_path, subcommand, "config.yaml", *option), signum)
    TRIED.append((name, signame))
    context = f"stdout: {stdout!r}\nstderr:\n{stderr}"
    assert "Traceback" not in stderr, context
    assert stderr == f"pkmctl: interrupted by {signame}; out.h5 was not written\n", context
    assert stdout == "", context
    after = snapshot(tmp_path)
    assert [n for n in after if TEMP.match(n)] == [], f"temporary files left: {sorted(after)}"
    assert sorted(set(after) - set(before)) == [], "new files appeared"
    assert [n for n in before if after.get(n) != before[n]] == [], "old outputs changed"


def contents(path: Path) -> dict[str, np.ndarray]:
    """Every dataset of an artefact, by name."""
    found = {}
    with h5py.File(path) as f:
        f.visititems(lambda n, item: found.__setitem__(n, item[()]) if isinstance(item, h5py.Dataset) else None)
    return found


def test_an_interrupted_simulate_run_again_gives_the_uninterrupted_artefact(inputs, tmp_path):
    """`make campaign`, Ctrl-C, `make campaign`: the rerun completes and its artefact is the same as
    that of a run never interrupted (run meanwhile in another folder)."""
    campaign, reference = tmp_path / "campaign", tmp_path / "reference"
    for folder in (campaign, reference):
        folder.mkdir()
        dump(folder / "sim.yaml", simulate_config(inputs))
    untouched = start(reference, "simulate", "sim.yaml", "-o", "meas.h5", "-q")
    try:
        stdout, stderr = interrupt(start(campaign, "simulate", "sim.yaml", "-o", "meas.h5", "-q"), signal.SIGTERM)
        TRIED.append(("simulate, then again", "SIGTERM"))
        assert stderr == "pkmctl: interrupted by SIGTERM; meas.h5 was not written\n", stderr
        assert sorted(p.name for p in campaign.iterdir()) == ["sim.yaml"]
        again = subprocess.run([str(PKMCTL), "simulate", "sim.yaml", "-o", "meas.h5", "-q"], cwd=campaign, env=ENV,
                               capture_output=True, text=True, timeout=120)
        assert again.returncode == 0 and again.stderr == "", again.stderr
        _, stderr = untouched.communicate(timeout=120)
        assert untouched.returncode == 0, stderr
    finally:
        if untouched.poll() is None:
            untouched.kill()
            untouched.wait()
    assert sorted(p.name for p in campaign.iterdir()) == ["meas.h5", "sim.yaml"]
    rerun, expected = contents(campaign / "meas.h5"), contents(reference / "meas.h5")
    np.testing.assert_array_equal(rerun["measured/lengths"], expected["measured/lengths"])
    assert sorted(rerun) == sorted(expected)
    for name in expected:
        np.testing.assert_array_equal(rerun[name], expected[name], err_msg=name)


def test_summary_of_signals_tried():
    if not TRIED:
        pytest.skip("no signal case ran")
    print(f"\nsignals: {len(TRIED)} interrupted runs: {TRIED}")
    assert len(TRIED) >= 7, TRIED
