"""Learning control on a machine reached only through files (docs/real-machine.md): the embedded
hexapod stands in for a real machine in a process of its own (tests/stand_in_machine.py) that reads
only the controller CSV pkmctl writes and logs a measurement CSV; the response and ten trials through
those files give ilc-run's corrections trial for trial; ilc-step never imports the simulator."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from pkmctl.cli import app
from tests.helpers import ENV, dump_yaml

ROOT = Path(__file__).resolve().parents[1]
CIRCLE = {"kind": "circle", "centre": [0.0, 0.0, 0.65], "radius": 0.015, "path_speed": 0.2, "laps": 1,
          "ramp_time": 0.15}
LAW = {"kind": "phase_lead", "design": "coupled", "gain_fraction": 0.5}
SEED, TRIALS = 7, 10
MEASUREMENT = {"period_s": 0.35}
runner = CliRunner()


def cli(*args: str):
    """Run a pkmctl command in this process: (exit code, stderr)."""
    result = runner.invoke(app, [str(a) for a in args])
    return result.exit_code, result.stderr


class StandIn:
    """The stand-in machine's process: play a controller CSV with a seed, log a measurement CSV."""

    def __init__(self, folder: Path):
        self.process = subprocess.Popen(
            [sys.executable, str(ROOT / "tests/stand_in_machine.py"), str(folder / "palida.yaml"),
             str(folder / "task.h5"), "pd"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=ENV,
            cwd=ROOT)

    def run(self, played: Path, seed: int, logged: Path) -> None:
        self.process.stdin.write(f"{played} {seed} {logged}\n")
        self.process.stdin.flush()
        answer = self.process.stdout.readline().strip()
        assert answer == "done", answer

    def close(self) -> None:
        self.process.stdin.close()
        assert self.process.wait(timeout=60) == 0


def imported(folder: Path, csv: Path) -> Path:
    target = csv.with_suffix(".h5")
    code, err = cli("import-measurements", folder / "import.yaml", "--csv", csv, "-o", target, "-q")
    assert code == 0, err
    return target


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """ilc-run on the task, and the same campaign through files: response runs, response-build,
    ilc-design, then ten times stand-in trial, import, ilc-step."""
    folder = tmp_path_factory.mktemp("real")
    shutil.copy(ROOT / "configs/machines/palida.yaml", folder / "palida.yaml")
    dump_yaml(folder / "task.yaml", {"machine": "palida.yaml", "trajectory": CIRCLE})
    assert cli("design-trajectory", folder / "task.yaml", "-o", folder / "task.h5", "-q")[0] == 0
    machine = {"machine": "palida.yaml"}
    dump_yaml(folder / "run.yaml", {**machine, "trajectory": "task.h5", "seed": SEED, "trials": TRIALS, "law": LAW,
                                    "feedback": {"law": "pd"}, "nominal_feedforward": True,
                                    "measurement": MEASUREMENT})
    code, err = cli("ilc-run", folder / "run.yaml", "-o", folder / "ilc.h5", "-q")
    assert code == 0, err
    dump_yaml(folder / "import.yaml", {**machine, "csv": "unused.csv"})
    dump_yaml(folder / "excite.yaml", {**machine, "trajectory": "task.h5", "measurement": {**MEASUREMENT, "seed": 0}})
    dump_yaml(folder / "build.yaml", {**machine, "excitation": "runs.h5",
                                      "runs": [f"runs_run{i}_log.h5" for i in range(7)]})
    dump_yaml(folder / "design.yaml", {**machine, "response": "response.h5", "trajectory": "task.h5", "law": LAW})
    dump_yaml(folder / "step.yaml", {**machine, "design": "design.h5", "trajectory": "task.h5"})
    stand_in = StandIn(folder)
    try:
        assert cli("response-excitation", folder / "excite.yaml", "-o", folder / "runs.h5", "-q")[0] == 0
        for i in range(7):
            stand_in.run(folder / f"runs_run{i}.csv", SEED, folder / f"runs_run{i}_log.csv")
            imported(folder, folder / f"runs_run{i}_log.csv")
        code, err = cli("response-build", folder / "build.yaml", "-o", folder / "response.h5", "-q")
        assert code == 0, err
        code, err = cli("ilc-design", folder / "design.yaml", "-o", folder / "design.h5", "-q")
        assert code == 0, err
        played, steps = None, []
        for j in range(TRIALS):
            controller = folder / ("zero.csv" if j == 0 else f"c{j}.csv")
            if j == 0:
                shutil.copy(folder / "runs_run0.csv", controller)  # trial 0 plays no correction
            stand_in.run(controller, SEED + j, folder / f"trial{j}.csv")
            measured = imported(folder, folder / f"trial{j}.csv")
            extra = [] if j == 0 else ["--correction", folder / f"c{j}.h5", "--history", folder / f"c{j}_history.h5"]
            code, err = cli("ilc-step", folder / "step.yaml", "-m", measured, *extra, "-o", folder / f"c{j + 1}.h5")
            assert code == 0, err
            steps.append(err)
            played = folder / f"c{j + 1}.h5"
    finally:
        stand_in.close()
    return folder, played, steps


def test_ten_trials_through_files_give_ilc_runs_corrections(campaign):
    folder, last, _ = campaign
    with h5py.File(folder / "ilc.h5") as run, h5py.File(folder / "c10_history.h5") as history, \
            h5py.File(last) as correction:
        expected = run["trials/correction"][()]
        got = history["trials/correction"][()]
        assert got.shape == expected.shape == (TRIALS, len(run["time"]), 6)
        assert np.abs(expected[1:]).max() > 1e-6  # it learned
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
        np.testing.assert_allclose(history["e_rms_measured"][()], run["e_rms_measured"][()], rtol=0, atol=1e-9)
        np.testing.assert_array_equal(history["trigger_offset"][()], np.zeros(TRIALS))
        assert correction.attrs["trial"] == TRIALS and correction["length_correction"].attrs["units"] == "m"
    with h5py.File(folder / "response.h5") as built:
        np.testing.assert_allclose(built["plant/response_real"][()], h5py.File(folder / "ilc.h5")["plant/response_real"][()],
                                   rtol=0, atol=1e-9)


def test_ilc_step_never_imports_the_plant_simulator(campaign):
    folder = campaign[0]
    script = ("import sys\nfrom pkmctl.cli import main\n"
              f"sys.argv = ['pkmctl', 'ilc-step', {str(folder / 'step.yaml')!r}, '-m', {str(folder / 'trial1.h5')!r}, "
              f"'--correction', {str(folder / 'c1.h5')!r}, '--history', {str(folder / 'c1_history.h5')!r}, "
              f"'-o', {str(folder / 'again.h5')!r}, '-q']\n"
              "try:\n    main()\nexcept SystemExit as stop:\n    assert stop.code == 0, stop.code\n"
              "print(sorted(name for name in sys.modules if name.startswith('pkmctl.plant')))\n"
              "assert 'pkmctl.plant.simulate' not in sys.modules and 'pkmctl.plant.kernel' not in sys.modules\n")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=ENV, cwd=ROOT,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert (folder / "again.h5").is_file()
    with h5py.File(folder / "again.h5") as again, h5py.File(folder / "c2.h5") as first:
        np.testing.assert_array_equal(again["length_correction"][()], first["length_correction"][()])
