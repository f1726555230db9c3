"""Identification from logged data, as a machine owner has it: no trajectory artefact, a logger's
clock, real motion.

Two runs of the embedded machine with its plant reduced to the identification model (so that the
true base parameters are known) and nominal sensor noise are written as CSV the way a logger would
(time from 1000 s). The example of docs/measurement-csv.md ("From a logged run to identified
parameters") is then run as it stands there: its config files and commands. Judged: the base
parameters against the truth (at least 95 % within 3 sigma, none beyond 4 sigma), the validation
residual while moving (<= 1 N per strut). Then the checks of a trajectory said to have been run:
a 1000 s clock with the right trajectory works, an offset of 0.3 s and a trajectory of another
motion are errors naming both files; a measured motion outside a limit is a warning.
"""
from __future__ import annotations

import re
import shlex
import shutil
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest
from ruamel.yaml import YAML

from pkmctl.config import MachinePreset
from pkmctl.configio import load_config
from pkmctl.identification.alignment import align
from pkmctl.identification.base import base_parameters
from pkmctl.identification.regressor import ModelStructure, standard_parameters
from pkmctl.machine.kinematics import inverse_kinematics
from pkmctl.presets import nominal_model
from pkmctl.plant.simulate import EFFECTS

from helpers import PKMCTL, SERVED, dump_yaml, pkmctl

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs/measurement-csv.md"
MODEL_ONLY = {name: name == "coulomb" for name in EFFECTS}
CLOCK = 1000.0  # s: the logger's time at the first sample
NAMES = (["time_s"] + [f"length_{i}_m" for i in range(1, 7)] + [f"force_{i}_N" for i in range(1, 7)]
         + [f"reference_{i}_m" for i in range(1, 7)])


def doc_example() -> tuple[dict[str, str], list[list[str]]]:
    """The config files (name -> text) and the commands of the doc's worked example."""
    section = DOC.read_text(encoding="utf-8").split("## From a logged run to identified parameters", 1)[1]
    blocks = re.findall(r"```(\w+)\n(.*?)```", section, flags=re.S)
    files = {body.splitlines()[0].lstrip("# ").strip(): body for lang, body in blocks if lang == "yaml"}
    commands = [shlex.split(line) for lang, body in blocks if lang == "sh" for line in body.splitlines() if line]
    return files, commands


def write_log(measurement: Path, csv: Path, clock: float = CLOCK, reference: bool = True) -> None:
    """A measurement artefact's time, Hall lengths, current forces and (if `reference`) the
    controller's reference lengths as a logger's CSV."""
    with h5py.File(measurement) as f:
        columns = [f["time"][()][:, None] + clock, f["measured/lengths"][()], f["measured/forces"][()]]
        if reference:
            columns.append(f["measured/reference_lengths"][()])
    names = NAMES[:len(NAMES) - (0 if reference else 6)]
    rows = [",".join(repr(float(x)) for x in row) for row in np.hstack(columns)]
    csv.write_text("\n".join(["# logged on the machine", ",".join(names), *rows]) + "\n", encoding="utf-8")


@pytest.fixture(scope="module")
def logged(tmp_path_factory) -> Path:
    """A folder with the two logs (excitation_log.csv, circle_log.csv) and the runs' artefacts."""
    folder = tmp_path_factory.mktemp("logged")
    shutil.copy(ROOT / "configs/machines/palida.yaml", folder / "palida.yaml")
    for name in ("excitation", "validation_circle"):
        spec = YAML(typ="safe").load(ROOT / f"configs/campaign/{name}.yaml")["trajectory"]
        dump_yaml(folder / f"{name}.yaml", {"machine": "palida.yaml", "trajectory": spec})
        dump_yaml(folder / f"sim_{name}.yaml", {"machine": "palida.yaml", "trajectory": f"{name}.h5", "seed": 21,
                                                 "nominal_feedforward": True, "effects": MODEL_ONLY})
        for command in (["design-trajectory", f"{name}.yaml", "-o", f"{name}.h5"],
                        ["simulate", f"sim_{name}.yaml", "-o", f"{name}_run.h5"]):
            result = pkmctl(folder, *command, "-q")
            assert result.returncode == 0, result.stderr
    write_log(folder / "excitation_run.h5", folder / "excitation_log.csv")
    write_log(folder / "validation_circle_run.h5", folder / "circle_log.csv")
    return folder


@pytest.fixture(scope="module")
def example(logged, tmp_path_factory) -> Path:
    """The doc's example run in a copy of the folder with the two logs."""
    folder = tmp_path_factory.mktemp("example")
    for name in ("palida.yaml", "excitation_log.csv", "circle_log.csv"):
        shutil.copy(logged / name, folder / name)
    files, commands = doc_example()
    assert set(files) == {"import_excitation.yaml", "import_circle.yaml", "identify_logged.yaml"}, files
    for name, text in files.items():
        (folder / name).write_text(text, encoding="utf-8")
    assert [c[:2] for c in commands] == [["pkmctl", "import-measurements"]] * 2 + [["pkmctl", "identify"]]
    for command in commands:
        result = subprocess.run([str(PKMCTL), *command[1:]], cwd=folder, capture_output=True, text=True, env=SERVED,
                                timeout=300)
        assert result.returncode == 0 and "Traceback" not in result.stderr, (command, result.stderr)
    return folder


def test_the_doc_example_recovers_the_true_parameters_within_their_uncertainty(example):
    """The plant reduced to the model: its parameters are the nominal ones."""
    preset = load_config(example / "palida.yaml", MachinePreset)
    model = nominal_model(preset)
    base = base_parameters(model, preset.limits, ModelStructure())
    truth = base.from_standard(standard_parameters(model, ModelStructure()))
    table = pd.read_csv(example / "parameters.csv")
    assert list(table["name"]) == base.names
    z = (table["value"].to_numpy() - truth) / table["std"].to_numpy()
    inside = np.abs(z) <= 3
    # the criterion, on this seed (100 % and 2.5 sigma here; over ten seeds 99.4 % and 4.1,
    # docs/measurement-csv.md)
    assert inside.mean() >= 0.95 and np.abs(z).max() <= 4, dict(zip(base.names, np.round(z, 2)))


def test_the_doc_example_predicts_the_validation_motion_within_1_newton_while_moving(example):
    table = pd.read_csv(example / "parameters_validation.csv")
    assert len(table) == 6 and (table["route"] == "zero_phase").all()
    assert (table["rms_residual_nominal_moving_N"] <= 1.0).all()  # the true parameters, filtered alike
    assert (table["rms_residual_moving_N"] <= 1.0).all(), table[["actuator", "rms_residual_moving_N"]]
    assert (table["moving_samples"] > 0.5 * table["samples"]).all()
    assert (table["moving_speed_m_s"] == 0.01).all()
    # at rest the model predicts the middle of +-fc: the figure over all samples is the larger one
    assert (table["rms_residual_N"] >= table["rms_residual_moving_N"] - 1e-9).all()


def test_rest_samples_are_predicted_within_the_dry_friction_band(example):
    """Where a strut is at rest, |measured - modelled| stays within the identified fc plus the force
    noise: never the 2 fc of a coin-tossed sign."""
    params = pd.read_csv(example / "parameters.csv").set_index("name")["value"]
    with h5py.File(example / "parameters.h5") as f:
        measured, modelled = f["validation/0/measured_forces"][()], f["validation/0/identified_forces"][()]
        moving = f["validation/0/moving"][()] > 0
    for strut in range(6):
        rest = ~moving[:, strut]
        if rest.any():
            worst = np.abs(measured[rest, strut] - modelled[rest, strut]).max()
            assert worst <= params[f"fc_{strut + 1}"] + 2.5, (strut, worst)


def identify_with_trajectory(folder: Path, measurement: str, trajectory: str, name: str) -> subprocess.CompletedProcess:
    config = dump_yaml(folder / f"{name}.yaml", {"machine": "palida.yaml", "output": f"{name}.h5",
                                                  "measurements": [{"measurement": measurement,
                                                                    "trajectory": trajectory}]})
    return pkmctl(folder, "identify", config.name, "-q")


def import_log(folder: Path, csv: str, output: str) -> None:
    config = dump_yaml(folder / f"import_{output}.yaml", {"machine": "palida.yaml", "csv": csv, "output": output})
    result = pkmctl(folder, "import-measurements", config.name, "-q")
    assert result.returncode == 0, result.stderr


def test_a_log_on_a_1000_s_clock_identifies_with_its_trajectory(logged):
    import_log(logged, "excitation_log.csv", "exc_log.h5")
    result = identify_with_trajectory(logged, "exc_log.h5", "excitation.h5", "with_trajectory")
    assert result.returncode == 0, result.stderr
    reference = identify_with_trajectory(logged, "excitation_run.h5", "excitation.h5", "from_zero")
    assert reference.returncode == 0, reference.stderr
    with h5py.File(logged / "with_trajectory.h5") as a, h5py.File(logged / "from_zero.h5") as b:
        np.testing.assert_allclose(a["estimate"][()], b["estimate"][()], rtol=1e-9, atol=1e-9)


def test_an_offset_between_log_and_trajectory_is_an_error_naming_both(logged):
    write_log(logged / "excitation_run.h5", logged / "late_log.csv", clock=CLOCK)
    lines = (logged / "late_log.csv").read_text(encoding="utf-8").splitlines()
    # the logger started 0.3 s late: the first 300 samples are missing, the clock as it was
    late = lines[:2] + lines[2 + 300:] + [lines[-1]] * 0
    (logged / "late_log.csv").write_text("\n".join(late) + "\n", encoding="utf-8")
    import_log(logged, "late_log.csv", "late_log.h5")
    result = identify_with_trajectory(logged, "late_log.h5", "excitation.h5", "late")
    err = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 1 and len(err) == 1 and "Traceback" not in result.stderr, result.stderr
    assert "late_log.h5" in err[0] and "excitation.h5" in err[0], err[0]
    assert not (logged / "late.h5").exists()


def test_another_motion_given_as_the_trajectory_is_an_error_naming_both(logged):
    result = identify_with_trajectory(logged, "excitation_run.h5", "validation_circle.h5", "wrong")
    err = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 1 and len(err) == 1 and "Traceback" not in result.stderr, result.stderr
    assert "excitation_run.h5" in err[0] and "validation_circle.h5" in err[0] and "lasts" in err[0], err[0]


def test_alignment_finds_a_known_lag_and_accepts_an_aligned_run():
    h = 0.001
    t = np.arange(4000) * h
    lengths = 0.7 + 0.05 * np.sin(2 * np.pi * 0.4 * t)[:, None] * np.linspace(0.5, 1.5, 6) + 0.01 * np.sin(
        2 * np.pi * 1.3 * t)[:, None]
    assert align(t + 1000.0, lengths, t, lengths, h).problem == ""
    delayed = np.vstack([np.repeat(lengths[:1], 300, axis=0), lengths[:-300]])  # 0.3 s late
    match = align(t, delayed, t, lengths, h)
    assert match.lag == pytest.approx(0.3, abs=0.01) and "late by" in match.problem
    assert "lasts" in align(t[:2000], lengths[:2000], t, lengths, h).problem
    assert "sampled every" in align(2 * t, lengths, t, lengths, h).problem


def test_a_measured_motion_outside_a_limit_is_a_warning_not_a_refusal(logged, tmp_path):
    """The same log identified on a machine whose ball-joint limit the motion crosses: a warning
    naming the sample, the strut and the limit; the parameters are written."""
    preset = YAML(typ="safe", pure=True).load(logged / "palida.yaml")
    with h5py.File(logged / "excitation.h5") as f:
        pose = f["pose"][()]
    model = nominal_model(load_config(logged / "palida.yaml", MachinePreset))
    largest = float(np.degrees(inverse_kinematics(pose, model).ball_angles.max()))
    preset["limits"]["ball_max_deg"] = 0.95 * largest  # the motion crosses it, random states still fit
    dump_yaml(tmp_path / "tight.yaml", preset)
    shutil.copy(logged / "excitation_log.csv", tmp_path / "log.csv")
    dump_yaml(tmp_path / "import.yaml", {"machine": "tight.yaml", "csv": "log.csv", "output": "log.h5"})
    assert pkmctl(tmp_path, "import-measurements", "import.yaml", "-q").returncode == 0
    dump_yaml(tmp_path / "id.yaml", {"machine": "tight.yaml", "output": "p.h5", "derivatives": {"route": "zero_phase"},
                                     "measurements": [{"measurement": "log.h5"}]})
    result = pkmctl(tmp_path, "identify", "id.yaml")
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    warnings = [line for line in result.stderr.splitlines() if "warning" in line]
    assert warnings and all("log.h5" in w for w in warnings), result.stderr
    assert any(re.search(r"sample \d+ \(t = [\d.]+ s\), strut \d: ball-joint angle", w) for w in warnings), warnings
    assert (tmp_path / "p.h5").exists()


def test_the_fourier_route_without_a_description_is_a_located_config_error(logged):
    config = dump_yaml(logged / "no_description.yaml", {"machine": "palida.yaml", "output": "nd.h5",
                                                        "measurements": [{"measurement": "excitation_run.h5"}]})
    result = pkmctl(logged, "identify", config.name)
    err = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2 and len(err) == 1 and "Traceback" not in result.stderr, result.stderr
    assert err[0].startswith("no_description.yaml:") and "measurements[0]" in err[0] and "zero_phase" in err[0]


def test_a_window_outside_the_log_is_a_located_config_error(logged):
    config = dump_yaml(logged / "bad_window.yaml", {
        "machine": "palida.yaml", "output": "bw.h5",
        "measurements": [{"measurement": "excitation_run.h5",
                          "excitation": {"fundamental_hz": 0.4, "harmonics": 3, "window_s": [1000.7, 1010.7]}}]})
    result = pkmctl(logged, "identify", config.name)
    err = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2 and len(err) == 1, result.stderr
    assert "window_s" in err[0] and "log's own time" in err[0] and err[0].startswith("bad_window.yaml:"), err[0]


def test_the_fourier_route_of_a_logged_run_equals_that_of_its_trajectory(logged):
    """`excitation:` in the config (the log's own 1000 s clock) gives exactly the parameters that
    the trajectory artefact gives for the same run."""
    import_log(logged, "excitation_log.csv", "exc_log_f.h5")
    config = dump_yaml(logged / "fourier_logged.yaml", {
        "machine": "palida.yaml", "output": "fourier_logged.h5",
        "measurements": [{"measurement": "exc_log_f.h5",
                          "excitation": {"fundamental_hz": 0.4, "harmonics": 3, "window_s": [1000.7, 1010.7]}}]})
    result = pkmctl(logged, "identify", config.name, "-q")
    assert result.returncode == 0, result.stderr
    reference = identify_with_trajectory(logged, "excitation_run.h5", "excitation.h5", "fourier_reference")
    assert reference.returncode == 0, reference.stderr
    with h5py.File(logged / "fourier_logged.h5") as a, h5py.File(logged / "fourier_reference.h5") as b:
        np.testing.assert_allclose(a["estimate"][()], b["estimate"][()], rtol=1e-9, atol=1e-9)
        assert a.attrs["hac_score_block"] == 1


def test_sensors_noisier_than_the_preset_says_give_a_warning(logged, tmp_path):
    """The zero-phase cutoff is chosen for the noise the preset states: a run whose Hall sensors are
    three times noisier gives a warning naming the measured and the stated figure; the nominal run
    none."""
    for name in ("palida.yaml", "excitation.h5"):
        shutil.copy(logged / name, tmp_path / name)
    dump_yaml(tmp_path / "sim.yaml", {"machine": "palida.yaml", "trajectory": "excitation.h5", "seed": 5,
                                      "nominal_feedforward": True, "effects": MODEL_ONLY, "noise_level": 3.0})
    assert pkmctl(tmp_path, "simulate", "sim.yaml", "-o", "noisy.h5", "-q").returncode == 0
    shutil.copy(logged / "excitation_run.h5", tmp_path / "nominal.h5")
    for measurement, warned in (("noisy.h5", True), ("nominal.h5", False)):
        dump_yaml(tmp_path / "id.yaml", {"machine": "palida.yaml", "output": f"p_{measurement}",
                                         "derivatives": {"route": "zero_phase"},
                                         "measurements": [{"measurement": measurement}]})
        result = pkmctl(tmp_path, "identify", "id.yaml")
        assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
        lines = [line for line in result.stderr.splitlines() if "noise floor" in line]
        assert bool(lines) == warned, result.stderr
        if warned:
            (line,) = lines
            ratio = float(re.search(r"m RMS .*?, ([\d.]+) times what machine 'palida' states", line).group(1))
            assert 2.5 < ratio < 3.5 and measurement in line and "sensors.length_noise_rms" in line, line


def test_the_covariance_sums_the_filtered_scores_in_blocks(example):
    """A zero-phase fit near 20 Hz at 1 kHz: blocks of 3 scores (1 / (16 fc T)); the Fourier route
    keeps single scores (test_the_fourier_route_of_a_logged_run_equals_that_of_its_trajectory)."""
    with h5py.File(example / "parameters.h5") as f:
        assert f.attrs["hac_score_block"] in (2, 3, 4) and f.attrs["hac_bandwidth"] >= 1


def test_reference_lengths_in_the_log_make_the_fit_instrumental(logged, example):
    """The doc's logs hold the controller's reference lengths: their regressor is the instrument.
    A log without them is fitted by least squares, and says so."""
    with h5py.File(example / "parameters.h5") as f:
        assert f.attrs["solution"].startswith("instrumental variables")
    write_log(logged / "excitation_run.h5", logged / "plain_log.csv", reference=False)
    import_log(logged, "plain_log.csv", "plain_log.h5")
    config = dump_yaml(logged / "plain.yaml", {"machine": "palida.yaml", "output": "plain.h5",
                                               "derivatives": {"route": "zero_phase"},
                                               "measurements": [{"measurement": "plain_log.h5"}]})
    result = pkmctl(logged, "identify", config.name, "-q")
    assert result.returncode == 0, result.stderr
    with h5py.File(logged / "plain.h5") as f:
        assert f.attrs["solution"] == "least squares"


def test_the_library_identifies_the_same_runs_as_the_command_and_prints_nothing(example, capsys):
    """`pkmctl.identify` on the records the doc example imported: the command's numbers, the truth
    within the issue's criterion, warnings returned as lines (none printed), and a fitted run on
    the Fourier route without its excitation refused with a ValueError."""
    import pkmctl
    from pkmctl.config import DerivativeConfig
    from pkmctl.layouts.measurement import read_measurement

    machine = pkmctl.build_machine(load_config(example / "palida.yaml", MachinePreset))
    runs = [pkmctl.LoggedRun(name, read_measurement(example / f"{name}.h5", machine))
            for name in ("excitation_log", "circle_log")]
    result = pkmctl.identify(machine, runs[:1], runs[1:], derivatives=DerivativeConfig(route="zero_phase"))
    assert isinstance(result, pkmctl.Identification) and result.estimate.instrumental
    with h5py.File(example / "parameters.h5") as f:
        np.testing.assert_allclose(result.estimate.params, f["estimate"][()], rtol=1e-12, atol=0)
        np.testing.assert_allclose(result.estimate.std, f["std"][()], rtol=1e-12, atol=0)
    truth = result.base.from_standard(standard_parameters(machine.model, ModelStructure()))
    z = (result.estimate.params - truth) / result.estimate.std
    assert np.mean(np.abs(z) <= 3) >= 0.95 and np.abs(z).max() <= 4
    assert [row["actuator"] for row in result.validation_table] == [1, 2, 3, 4, 5, 6]
    assert all(row["rms_residual_moving_N"] <= 1.0 for row in result.validation_table)
    assert capsys.readouterr() == ("", "")
    with pytest.raises(ValueError, match="excitation_log: the Fourier route needs the excitation"):
        pkmctl.identify(machine, runs[:1])
