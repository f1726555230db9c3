"""Learning control on a machine reached only through files (docs/real-machine.md): the embedded
hexapod stands in for a real machine in a process of its own (tests/stand_in_machine.py) that reads
only the controller CSV pkmctl writes and logs a measurement CSV; the response and ten trials through
those files give ilc-run's corrections trial for trial; ilc-step never imports the simulator."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from pkmctl.cli import app
from pkmctl.control.learning import TWIN_TRIAL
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
    crashed = result.exception is not None and not isinstance(result.exception, SystemExit)
    return result.exit_code, result.stderr + (f"Traceback: {result.exception!r}" if crashed else "")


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
    dump_yaml(folder / "step0.yaml", {**machine, "design": "design.h5", "trajectory": "task.h5", "twin": "twin.h5"})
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
                stand_in.run(controller, SEED + TWIN_TRIAL, folder / "twin.csv")  # again, other noise: the floor
                imported(folder, folder / "twin.csv")
            stand_in.run(controller, SEED + j, folder / f"trial{j}.csv")
            measured = imported(folder, folder / f"trial{j}.csv")
            extra = [] if j == 0 else ["--correction", folder / f"c{j}.h5", "--history", folder / f"c{j}_history.h5"]
            code, err = cli("ilc-step", folder / ("step0.yaml" if j == 0 else "step.yaml"), "-m", measured, *extra,
                            "-o", folder / f"c{j + 1}.h5")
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


def test_the_floor_comes_from_two_trials_without_learning(campaign):
    import pkmctl
    from pkmctl.layouts.measurement import read_measurement

    folder, _, steps = campaign
    machine = pkmctl.build_machine(pkmctl.load_preset(folder / "palida.yaml"))
    reference = pkmctl.read_trajectory(folder / "task.h5", machine).lengths
    e0, e_twin = (reference - read_measurement(folder / name, machine).lengths for name in ("trial0.h5", "twin.h5"))
    floor = np.sqrt(np.mean(((e0 - e_twin) / np.sqrt(2)) ** 2, axis=0))  # eq. 29 of the non-repeating error
    with h5py.File(folder / "c10_history.h5") as history:
        np.testing.assert_allclose(history["noise_floor"][()], floor, rtol=1e-12)
        rms = history["e_rms_measured"][()]
    at_floor = [j for j, err in enumerate(steps) if "the error has reached the floor" in err]
    assert at_floor == [j for j in range(len(steps)) if np.all(rms[j] <= 1.2 * floor)], (at_floor, rms, floor)


#: The pkmctl.plant modules that building a `Machine` from its preset loads (`presets.build_machine`:
#: the preset's actuator kind is found among `plant.actuators`' modules, which define each kind's
#: parameters and register its force law with numba's `overload` through `plant.seam`); no code of
#: them runs but the parameters' construction: the closed-loop kernel, its control laws and the
#: simulation (`plant.kernel`, `plant.control_laws`, `plant.simulate`) are never imported.
MACHINE_ONLY = {"pkmctl.plant", "pkmctl.plant.seam", "pkmctl.plant.actuators", "pkmctl.plant.actuators.direct_drive",
                "pkmctl.plant.actuators.hydraulic"}


def test_learning_through_files_never_imports_the_plant_simulator(campaign):
    """response-build, ilc-design and ilc-step in one fresh process: of the simulator's package only
    the actuator parameters that every Machine holds are loaded, none of the simulator."""
    folder = campaign[0]
    runs = [["response-build", folder / "build.yaml", "-o", folder / "again_response.h5"],
            ["ilc-design", folder / "design.yaml", "-o", folder / "again_design.h5"],
            ["ilc-step", folder / "step.yaml", "-m", folder / "trial1.h5", "--correction", folder / "c1.h5",
             "--history", folder / "c1_history.h5", "-o", folder / "again.h5"]]
    script = ("import sys\nfrom pkmctl.cli import main\n"
              f"for args in {[[str(a) for a in args] for args in runs]!r}:\n"
              "    sys.argv = ['pkmctl', *args, '-q']\n"
              "    try:\n        main()\n    except SystemExit as stop:\n        assert stop.code == 0, (args, stop.code)\n"
              "loaded = sorted(name for name in sys.modules if name.startswith('pkmctl.plant'))\n"
              f"assert loaded == {sorted(MACHINE_ONLY)!r}, loaded\n")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=ENV, cwd=ROOT,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    with h5py.File(folder / "again.h5") as again, h5py.File(folder / "c2.h5") as first:
        np.testing.assert_array_equal(again["length_correction"][()], first["length_correction"][()])


def test_an_output_that_is_an_input_and_a_correction_without_history_are_refused(campaign):
    folder = campaign[0]
    code, err = cli("ilc-step", folder / "step.yaml", "-m", folder / "trial1.h5", "--correction", folder / "c1.h5",
                    "--history", folder / "c2_history.h5", "-o", folder / "c2.h5")
    one_line(code, err, 2, "c2_history.h5 is also an input of this command")
    code, err = cli("ilc-step", folder / "step.yaml", "-m", folder / "trial1.h5", "--correction", folder / "c1.h5",
                    "-o", folder / "lone.h5")
    one_line(code, err, 2, "give both the correction of this trial and the history of the previous step")
    assert not (folder / "lone.h5").exists()


# --- bad inputs: one clear message, exit 1 or 2, nothing written ---------------------------------------

def write_measurement(path: Path, record, machine) -> Path:
    from pkmctl.artefacts import Provenance, atomic_h5
    from pkmctl.config import ImportMeasurementsConfig
    from pkmctl.layouts.fields import write_machine_identity
    from pkmctl.layouts.measurement import write_measured

    config = ImportMeasurementsConfig(machine="palida.yaml", csv="none.csv")
    with atomic_h5(path, "measurement", ["pkmctl", "test"], Provenance.from_config(config)) as out:
        write_measured(out, record)
        write_machine_identity(out, machine)
    return path


@pytest.fixture(scope="module")
def trial1(campaign):
    """The machine, the task and trial 1's imported measurement."""
    import pkmctl
    from pkmctl.layouts.measurement import read_measurement

    folder = campaign[0]
    machine = pkmctl.build_machine(pkmctl.load_preset(folder / "palida.yaml"))
    return machine, pkmctl.read_trajectory(folder / "task.h5", machine), read_measurement(folder / "trial1.h5", machine)


def step(folder: Path, measured: Path, name: str, config: str = "step.yaml", design: str | None = None):
    """ilc-step of trial 1 (correction c1.h5, history c1_history.h5): (exit code, stderr), and that
    none of its three outputs exists unless it succeeded."""
    if design is not None:
        dump_yaml(folder / config, {"machine": "palida.yaml", "design": design, "trajectory": "task.h5"})
    code, err = cli("ilc-step", folder / config, "-m", measured, "--correction", folder / "c1.h5", "--history",
                    folder / "c1_history.h5", "-o", folder / f"{name}.h5")
    outputs = [folder / f"{name}{suffix}" for suffix in (".h5", ".csv", "_history.h5")]
    assert all(p.exists() for p in outputs) if code == 0 else not any(p.exists() for p in outputs), (code, err)
    return code, err


def one_line(code: int, err: str, expected_code: int, *needles: str) -> None:
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == expected_code and len(lines) == 1 and "Traceback" not in err, (code, err)
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def test_a_trial_of_the_wrong_length_or_rate_is_refused(campaign, trial1):
    from dataclasses import replace

    folder, (machine, _, record) = campaign[0], trial1
    short = replace(record, **{k: getattr(record, k)[:-3] for k in ("time", "lengths", "forces", "reference_lengths")})
    one_line(*step(folder, write_measurement(folder / "short.h5", short, machine), "bad_short"), 1,
             "short.h5", "the trial has 1170 samples, but", "design.h5 was designed for trials of 1173")
    slow = replace(record, time=2 * record.time)
    one_line(*step(folder, write_measurement(folder / "slow.h5", slow, machine), "bad_slow"), 1,
             "slow.h5", "sampled every 0.002 s", "design.h5 sample every 0.001 s")


def test_a_measurement_of_another_machine_is_refused(campaign, trial1):
    import pkmctl
    from pkmctl.config import MachinePreset

    folder, record = campaign[0], trial1[2]
    preset = pkmctl.load_preset(folder / "palida.yaml").model_dump()
    preset["limits"]["force_max"] = 150.0
    other = pkmctl.build_machine(MachinePreset.model_validate(preset))
    one_line(*step(folder, write_measurement(folder / "other.h5", record, other), "bad_other"), 1,
             "other.h5", "was made for machine", "remake it with this machine")


def test_a_correction_of_another_design_is_refused(campaign):
    folder = campaign[0]
    dump_yaml(folder / "design2.yaml", {"machine": "palida.yaml", "response": "response.h5", "trajectory": "task.h5",
                                        "law": {**LAW, "gain_fraction": 0.3}})
    assert cli("ilc-design", folder / "design2.yaml", "-o", folder / "design2.h5", "-q")[0] == 0
    one_line(*step(folder, folder / "trial1.h5", "bad_design", "step2.yaml", "design2.h5"), 1,
             "c1", "another learning design", "design2.h5")


def test_a_response_of_too_little_coherence_is_refused(campaign):
    import pkmctl
    from dataclasses import replace
    from pkmctl.artefacts import Provenance, atomic_h5
    from pkmctl.config import ResponseImportConfig
    from pkmctl.layouts.learning_files import read_response, write_response

    folder = campaign[0]
    machine = pkmctl.build_machine(pkmctl.load_preset(folder / "palida.yaml"))
    response = read_response(folder / "response.h5", machine)
    coherence = response.coherence.copy()
    coherence[:, 2, 2] *= 0.3  # strut 3's own response: mostly noise
    config = ResponseImportConfig(machine="palida.yaml", csv="none.csv")
    with atomic_h5(folder / "noisy.h5", "response", ["pkmctl", "test"], Provenance.from_config(config)) as out:
        write_response(out, replace(response, coherence=coherence), machine, "test")
    dump_yaml(folder / "design_noisy.yaml", {"machine": "palida.yaml", "response": "noisy.h5", "trajectory": "task.h5",
                                             "law": LAW})
    code, err = cli("ilc-design", folder / "design_noisy.yaml", "-o", folder / "design_noisy.h5")
    one_line(code, err, 1, "noisy.h5", "too little coherence", "channel 3", "min_coherence is 0.5")
    assert not (folder / "design_noisy.h5").exists()


def test_a_trigger_offset_of_a_few_samples_is_aligned_and_a_larger_one_refused(campaign, trial1):
    from dataclasses import replace

    folder, (machine, _, record) = campaign[0], trial1

    def late(k):  # the logger started k samples after the controller
        return replace(record, **{key: np.concatenate([getattr(record, key)[k:], np.repeat(getattr(record, key)[-1:], k, 0)])
                                  for key in ("lengths", "forces", "reference_lengths")})

    code, err = step(folder, write_measurement(folder / "late2_trial.h5", late(2), machine), "late2")
    assert code == 0 and "trigger offset found and aligned: the log starts 2 samples (0.002 s) after" in err, err
    with h5py.File(folder / "late2_history.h5") as history, h5py.File(folder / "c2_history.h5") as aligned:
        assert history["trigger_offset"][-1] == 2
        e, e0 = history["trials/error_measured"][-1], aligned["trials/error_measured"][-1]
        np.testing.assert_array_equal(e[2:], e0[2:])  # the same error, the first two samples held
        np.testing.assert_array_equal(e[:2], e[[2, 2]])
    one_line(*step(folder, write_measurement(folder / "late20_trial.h5", late(20), machine), "bad_late"), 1,
             "the log starts 20 samples (0.02 s) after the played file", "max_offset_samples = 5")


@pytest.mark.parametrize("kind,needle", [
    ("stroke", "strut length above stroke maximum"),
    ("speed", "strut speed"),
    ("force", "strut force"),
])
def test_a_correction_beyond_the_limits_is_refused_naming_sample_and_strut(campaign, trial1, kind, needle):
    from dataclasses import replace

    folder, (machine, task, record) = campaign[0], trial1
    t = task.time - task.time[0]
    window = np.sin(np.pi * t / t[-1]) ** 2  # errors that start and end at zero, as a task's do
    # stroke: a 1 m error times strut 3's gain (0.46 here; 0.5 x 1/G(0)) is beyond the stroke wherever it is
    lengths = record.lengths.copy()
    lengths[:, 2] -= {"stroke": 1.0 + 0 * t, "speed": 0.1 * np.sin(2 * np.pi * 8 * t) * window,  # 2.6 m/s
                      "force": 0.02 * np.sin(2 * np.pi * 10 * t) * window}[kind]  # 0.7 m/s, 1 kN
    path = write_measurement(folder / f"{kind}.h5", replace(record, lengths=lengths), machine)
    dump_yaml(folder / "step_limits.yaml", {"machine": "palida.yaml", "design": "design.h5", "trajectory": "task.h5",
                                            "divergence_factor": 1e6})  # errors this large would stop it first
    limit = {"stroke": "(limit 0.995 m)", "speed": "(limit 2 m/s)", "force": "(limit 200 N)"}[kind]
    code, err = step(folder, path, f"bad_{kind}", "step_limits.yaml")
    one_line(code, err, 1, needle, limit, "strut 3", "at sample", "nothing was written")
    if kind == "speed":  # checked as written: at a controller's 0.25 ms, the sample of its CSV
        dump_yaml(folder / "step_limits_fast.yaml", {"machine": "palida.yaml", "design": "design.h5",
                                                     "trajectory": "task.h5", "divergence_factor": 1e6,
                                                     "csv": {"sample_time": 0.25e-3}})
        fast_code, fast = step(folder, path, "bad_speed_fast", "step_limits_fast.yaml")
        one_line(fast_code, fast, 1, needle, limit, "strut 3")
        (n, t), (n_fast, t_fast) = (re.search(r"at sample (\d+) \(t = ([\d.]+) s\)", text).groups() for text in (err, fast))
        assert int(n) > 10 and abs(int(n_fast) - 4 * int(n)) <= 4 and abs(float(t_fast) - float(t)) <= 1e-3 + 1e-9, (err, fast)


def test_a_controller_rate_too_slow_for_the_design_is_a_located_error(campaign):
    folder = campaign[0]
    dump_yaml(folder / "step_slow.yaml", {"machine": "palida.yaml", "design": "design.h5", "trajectory": "task.h5",
                                          "csv": {"sample_time": 0.05}})
    code, err = step(folder, folder / "trial1.h5", "bad_rate", "step_slow.yaml")
    with h5py.File(folder / "design.h5") as f:
        band = float(f.attrs["band_hz"])  # the design's learning band (13.7 Hz when written)
    one_line(code, err, 2, "step_slow.yaml:", "csv.sample_time: 0.05 s", f"at or below the band of design.h5 ({band:.1f} Hz)")
    shutil.copy(folder / "design.h5", folder / "design_edited.h5")
    with h5py.File(folder / "design_edited.h5", "r+") as edited:  # a design that no longer reproduces
        edited.attrs["coupled_factor"] = 0.123
    dump_yaml(folder / "step_slow_edited.yaml", {"machine": "palida.yaml", "design": "design_edited.h5",
                                                 "trajectory": "task.h5", "csv": {"sample_time": 0.05}})
    code, err = step(folder, folder / "trial1.h5", "bad_rate_edited", "step_slow_edited.yaml")
    one_line(code, err, 2, "step_slow_edited.yaml:", "csv.sample_time: 0.05 s")  # the config error first


def test_a_growing_error_stops_and_the_floor_is_reported(campaign, trial1):
    from dataclasses import replace

    folder, (machine, _, record) = campaign[0], trial1
    grown = write_measurement(folder / "grown.h5", replace(record, lengths=record.lengths - 3e-4), machine)
    one_line(*step(folder, grown, "bad_grown"), 1, "learning diverged", "stop the iteration")
    dump_yaml(folder / "step_floor.yaml", {"machine": "palida.yaml", "design": "design.h5", "trajectory": "task.h5",
                                           "floor": {"value_m": 2e-5}})
    code, err = step(folder, folder / "trial1.h5", "floor", "step_floor.yaml")
    assert code == 0 and "the error has reached the floor" in err, err


def test_a_response_from_elsewhere_is_imported_from_csv(campaign):
    import pkmctl
    from pkmctl.layouts.learning_files import read_response
    from pkmctl.response_csv import COLUMNS

    folder = campaign[0]
    machine = pkmctl.build_machine(pkmctl.load_preset(folder / "palida.yaml"))
    built = read_response(folder / "response.h5", machine)
    columns = {"frequency_Hz": built.freqs}
    for o in range(6):
        for i in range(6):
            g = built.response[:, o, i]
            columns.update({f"G_{o + 1}_{i + 1}_real_m_per_m": g.real, f"G_{o + 1}_{i + 1}_imag_m_per_m": g.imag,
                            f"coherence_{o + 1}_{i + 1}_1": built.coherence[:, o, i]})
    rows = np.column_stack([columns[name] for name in COLUMNS])
    text = "# from an analyser\n" + ",".join(COLUMNS) + "\n" + "\n".join(",".join(f"{v:.17g}" for v in row) for row in rows)
    (folder / "analyser.csv").write_text(text + "\n")
    dump_yaml(folder / "response_import.yaml", {"machine": "palida.yaml", "csv": "analyser.csv"})
    code, err = cli("response-import", folder / "response_import.yaml", "-o", folder / "imported.h5")
    assert code == 0, err
    imported = read_response(folder / "imported.h5", machine)
    np.testing.assert_array_equal(imported.response, built.response)
    assert imported.freqs[0] == 0.0 and not imported.has_data  # a 0 Hz row: the measured G(0)
    per_strut = {"kind": "contraction_mapping", "design": "per_strut"}  # ARMAX needs the time series
    for law, sources in ((LAW, ["imported"]), ({"kind": "norm_optimal"}, ["imported", "response"]),
                         (per_strut, ["imported"])):
        for source in sources:  # G(f) alone, and the response with its multisine data
            dump_yaml(folder / "design_imported.yaml", {"machine": "palida.yaml", "response": f"{source}.h5",
                                                        "trajectory": "task.h5", "law": law})
            code, err = cli("ilc-design", folder / "design_imported.yaml", "-o", folder / f"design_{source}.h5")
            if law is per_strut:
                one_line(code, err, 1, "imported.h5", "needs the multisine data", "use phase_lead")
            else:
                assert code == 0, err
        if law is LAW:
            with h5py.File(folder / "design_imported.h5") as a, h5py.File(folder / "design.h5") as b:
                assert a.attrs["coupled_factor"] == b.attrs["coupled_factor"]  # G(f) alone decides phase lead
        elif law is not per_strut:  # the FIR is fitted to G(f) alone: the same from either
            with h5py.File(folder / "design_imported.h5") as a, h5py.File(folder / "design_response.h5") as b:
                np.testing.assert_array_equal(a["design/impulse"][()], b["design/impulse"][()])
    rows[1, COLUMNS.index("coherence_1_1_1")] = 1.5
    (folder / "bad_analyser.csv").write_text(
        ",".join(COLUMNS) + "\n" + "\n".join(",".join(f"{v:.17g}" for v in row) for row in rows) + "\n")
    code, err = cli("response-import", folder / "response_import.yaml", "--csv", folder / "bad_analyser.csv",
                    "-o", folder / "bad_imported.h5")
    one_line(code, err, 1, "bad_analyser.csv", "row 3, column", "(coherence_1_1_1): 1.5", "a coherence lies in [0, 1]")
    assert not (folder / "bad_imported.h5").exists()
    rows[1, COLUMNS.index("coherence_1_1_1")] = 1.0
    rows[0, COLUMNS.index("G_2_3_imag_m_per_m")] = 0.01
    (folder / "bad_analyser.csv").write_text(
        ",".join(COLUMNS) + "\n" + "\n".join(",".join(f"{v:.17g}" for v in row) for row in rows) + "\n")
    code, err = cli("response-import", folder / "response_import.yaml", "--csv", folder / "bad_analyser.csv",
                    "-o", folder / "bad_imported.h5")
    one_line(code, err, 1, "bad_analyser.csv", "row 2, column", "(G_2_3_imag_m_per_m): 0.01 at 0 Hz", "G(0) is real")


def test_the_identified_model_gives_the_forces_and_the_csv_can_hold_the_whole_reference(campaign, trial1):
    import pkmctl
    from pkmctl.controller_csv import read_controller_csv

    folder, (machine, task, _) = campaign[0], trial1
    shutil.copy(ROOT / "data/golden/campaign/parameters.h5", folder / "parameters.h5")  # identified on this preset
    dump_yaml(folder / "step_model.yaml", {"machine": "palida.yaml", "design": "design.h5", "trajectory": "task.h5",
                                           "parameters": "parameters.h5",
                                           "csv": {"signal": "reference", "feedforward": True}})
    code, err = step(folder, folder / "trial1.h5", "model", "step_model.yaml")
    assert code == 0, err
    time, signals = read_controller_csv(folder / "model.csv")
    with h5py.File(folder / "c2.h5") as same:  # the same step as the campaign's, with another CSV
        np.testing.assert_array_equal(signals["reference"], task.lengths + same["length_correction"][()])
    identified = pkmctl.feedforward(machine, task, pkmctl.read_identified(folder / "parameters.h5", machine))
    assert np.abs(identified - task.nominal_forces).max() > 0.1  # the identified model is not the nominal one
    np.testing.assert_array_equal(signals["feedforward"], identified)


def test_a_twin_logged_late_is_aligned_before_it_gives_the_floor(campaign, trial1):
    import pkmctl
    from dataclasses import replace
    from pkmctl.layouts.measurement import read_measurement

    folder, machine = campaign[0], trial1[0]
    twin = read_measurement(folder / "twin.h5", machine)

    def late(k):  # the logger of the twin run started k samples after the controller
        return replace(twin, **{key: np.concatenate([getattr(twin, key)[k:], np.repeat(getattr(twin, key)[-1:], k, 0)])
                                for key in ("lengths", "forces", "reference_lengths")})

    reference = pkmctl.read_trajectory(folder / "task.h5", machine).lengths
    e0, e_twin = reference - read_measurement(folder / "trial0.h5", machine).lengths, reference - twin.lengths
    write_measurement(folder / "twin_late.h5", late(2), machine)
    dump_yaml(folder / "step0_late.yaml", {"machine": "palida.yaml", "design": "design.h5", "trajectory": "task.h5",
                                           "twin": "twin_late.h5"})
    code, err = cli("ilc-step", folder / "step0_late.yaml", "-m", folder / "trial0.h5", "-o", folder / "late_twin.h5")
    assert code == 0, err
    with h5py.File(folder / "late_twin_history.h5") as history, h5py.File(folder / "c1_history.h5") as aligned:
        np.testing.assert_allclose(history["noise_floor"][()], aligned["noise_floor"][()], rtol=0.02)  # per strut
    e_twin[:2] = e_twin[2]  # the two samples the late log misses hold the nearest error
    floor = np.sqrt(np.mean(((e0 - e_twin) / np.sqrt(2)) ** 2, axis=0))
    with h5py.File(folder / "late_twin_history.h5") as history:
        np.testing.assert_allclose(history["noise_floor"][()], floor, rtol=1e-12)
    write_measurement(folder / "twin_later.h5", late(20), machine)
    dump_yaml(folder / "step0_later.yaml", {"machine": "palida.yaml", "design": "design.h5", "trajectory": "task.h5",
                                            "twin": "twin_later.h5"})
    code, err = cli("ilc-step", folder / "step0_later.yaml", "-m", folder / "trial0.h5", "-o", folder / "later.h5")
    one_line(code, err, 1, "twin_later.h5", "the log starts 20 samples", "max_offset_samples = 5")
    assert not (folder / "later.h5").exists()


def test_a_trial_that_played_another_correction_is_refused(campaign, trial1):
    from dataclasses import replace

    folder, (machine, task, record) = campaign[0], trial1
    with h5py.File(folder / "c1.h5") as c1:
        u = c1["length_correction"][()]
    for scale, name in ((0.8, "scaled"), (-1.0, "negated")):  # the controller played scale x u, the log says so
        played = replace(record, reference_lengths=task.lengths + scale * u)
        one_line(*step(folder, write_measurement(folder / f"{name}_trial.h5", played, machine), f"bad_{name}"), 1,
                 f"{name}_trial.h5", "this trial played another correction than", "c1.h5")
    code, err = cli("ilc-step", folder / "step.yaml", "-m", folder / "twin.h5", "-o", folder / "other_c1.h5", "-q")
    assert code == 0, err  # another run of step 0: a correction for trial 1 that c1_history.h5 does not hold
    code, err = cli("ilc-step", folder / "step.yaml", "-m", folder / "trial1.h5", "--correction", folder / "other_c1.h5",
                    "--history", folder / "c1_history.h5", "-o", folder / "bad_other_c1.h5")
    one_line(code, err, 1, "other_c1.h5", "c1_history.h5", "not the correction this history's last step wrote")
    assert not (folder / "bad_other_c1.h5").exists()


def test_an_excitation_at_another_rate_than_the_machines_is_a_located_error(campaign):
    folder = campaign[0]
    dump_yaml(folder / "excite_fast.yaml", {"machine": "palida.yaml", "trajectory": "task.h5",
                                            "measurement": MEASUREMENT, "csv": {"sample_time": 0.5e-3}})
    code, err = cli("response-excitation", folder / "excite_fast.yaml", "-o", folder / "fast_runs.h5")
    one_line(code, err, 2, "excite_fast.yaml:", "csv.sample_time: 0.0005 s", "leave csv.sample_time out")
    assert not list(folder.glob("fast_runs*"))


def test_an_excitation_beyond_the_limits_is_refused_before_it_is_written(campaign):
    folder = campaign[0]
    dump_yaml(folder / "excite_loud.yaml", {"machine": "palida.yaml", "trajectory": "task.h5",
                                            "measurement": {**MEASUREMENT, "rms": 1e-3, "top_hz": 20.0}})  # 1 mm to 20 Hz
    code, err = cli("response-excitation", folder / "excite_loud.yaml", "-o", folder / "loud_runs.h5")
    one_line(code, err, 1, "run 1 (the task's reference plus the multisine on strut 1) crosses a limit at sample",
             "strut 1: strut acceleration", "(limit 150 m/s^2)", "lower measurement.rms")
    assert not list(folder.glob("loud_runs*"))


def test_freeze_after_makes_a_later_step_write_the_correction_it_was_given(campaign):
    folder = campaign[0]
    dump_yaml(folder / "step_frozen.yaml", {"machine": "palida.yaml", "design": "design.h5", "trajectory": "task.h5",
                                            "freeze_after": 1})
    code, err = step(folder, folder / "trial1.h5", "frozen", "step_frozen.yaml")
    assert code == 0, err
    with h5py.File(folder / "frozen.h5") as frozen, h5py.File(folder / "c1.h5") as given, \
            h5py.File(folder / "c2.h5") as learned:
        np.testing.assert_array_equal(frozen["length_correction"][()], given["length_correction"][()])
        assert np.abs(learned["length_correction"][()] - given["length_correction"][()]).max() > 1e-7


def test_a_law_frequency_above_the_nyquist_frequency_is_the_same_located_error_as_ilc_runs(campaign):
    folder = campaign[0]
    dump_yaml(folder / "design_high.yaml", {"machine": "palida.yaml", "response": "response.h5", "trajectory": "task.h5",
                                            "law": {**LAW, "cutoff_hz": 600.0}})
    code, err = cli("ilc-design", folder / "design_high.yaml", "-o", folder / "design_high.h5")
    one_line(code, err, 2, "design_high.yaml:", "law.cutoff_hz: 600 Hz must be below the Nyquist frequency 500 Hz of "
             "the machine's controller (sample time 0.001 s)")
    assert not (folder / "design_high.h5").exists()
