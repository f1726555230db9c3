"""`pkmctl identify` through the real console script.

A good run writes `<stem>.h5`, `<stem>.csv` (one row per base parameter) and `<stem>_validation.csv`
(6 rows per validation measurement), and is deterministic. Every failing run must exit with its code
(2 config error, 1 other user error), print one clear message on stderr naming the file and the
problem, never a traceback, and write or change NONE of the three outputs (absent, or byte-identical
to the old files) with no `.*.tmp` file left beside them.

The data are made once per module: a Fourier excitation like configs/campaign/excitation.yaml with 2
periods (about 6 s) simulated under PD with the nominal feedforward, and a short validation circle
(r = 5 cm, 0.1 m/s, one lap, about 3.7 s). Each case has its own folder (the cwd) with a copy of
configs/machines/palida.yaml in `machines/` and copies of the artefacts it needs; all runs (good and
failing) go concurrently once per module, so that the file takes well under a minute.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest
from tests.helpers import ENV, PKMCTL, check_clean_failure, pkmctl, temp_files

REPO = Path(__file__).resolve().parents[1]
PRESET = REPO / "configs" / "machines" / "palida.yaml"
LOCATED = re.compile(r"^(?P<file>[^:]+):(?P<line>\d+):(?P<col>\d+): ")

PLATFORM_MASS = "  mass: 4.0 "
BASE_COUNT = 34  # symmetric legs, no cardan friction, no strut stiffness: the default model
CSV_COLUMNS = ["name", "value", "std", "relative_std", "unit", "definition"]
OUTPUT = "params.h5"
OUTPUTS = ("params.h5", "params.csv", "params_validation.csv")
OLD = {"params.h5": b"an older parameter artefact\n", "params.csv": b"name,value\nold,1.0\n",
       "params_validation.csv": b"measurement,actuator\nold.h5,1\n"}

# Rows x, y, z (m), roll, pitch, yaw (rad) of configs/campaign/excitation.yaml.
EXCITATION_A = [[0.060, 0.015, 0.008], [0.040, -0.020, 0.006], [0.030, 0.010, -0.006],
                [0.080, 0.020, 0.010], [0.060, -0.030, 0.012], [0.120, 0.030, -0.015]]
EXCITATION_B = [[0.0, 0.020, -0.006], [0.020, 0.0, 0.008], [0.0, -0.012, 0.004],
                [0.0, 0.030, 0.010], [0.030, 0.0, -0.010], [0.0, 0.040, 0.012]]


def z_only(rows: list[list[float]]) -> list[list[float]]:
    return [row if k == 2 else [0.0, 0.0, 0.0] for k, row in enumerate(rows)]


def excitation_config(machine: str = "machines/palida.yaml", a=EXCITATION_A, b=EXCITATION_B) -> str:
    """The campaign's excitation with 2 whole periods of 0.4 Hz between 0.5 s fades (about 6 s)."""
    rows = lambda m: "".join(f"    - {list(r)}\n" for r in m)  # noqa: E731
    return (f"machine: {machine}\ntrajectory:\n  kind: fourier\n  fundamental_hz: 0.4\n  periods: 2\n"
            f"  fade_time: 0.5\n  offset: [0.0, 0.0, 0.65, 0.0, 0.0, 0.0]\n  a:\n{rows(a)}  b:\n{rows(b)}")


def circle_config(radius: float = 0.05, path_speed: float = 0.1) -> str:
    return (f"machine: machines/palida.yaml\ntrajectory:\n  kind: circle\n  centre: [0.0, 0.0, 0.65]\n"
            f"  radius: {radius}\n  path_speed: {path_speed}\n  laps: 1\n  ramp_time: 0.3\n")


def simulate_config(trajectory: str, seed: int, extra: str = "", machine: str = "machines/palida.yaml") -> str:
    return f"machine: {machine}\ntrajectory: {trajectory}\nseed: {seed}\n{extra}"


def identify_config(measurements: list[tuple[str, str]], validation: list[tuple[str, str]] = (),
                    extra: str = "") -> str:
    """Block style: `machine` on line 1, `measurements` on line 2, item k's `measurement` key on line
    3 + 2k (column 5); then `validation` (if any) and `extra`."""
    text = "machine: machines/palida.yaml\nmeasurements:\n"
    text += "".join(f"  - measurement: {m}\n    trajectory: {t}\n" for m, t in measurements)
    if validation:
        text += "validation:\n" + "".join(f"  - measurement: {m}\n    trajectory: {t}\n" for m, t in validation)
    return text + extra


def must(result: subprocess.CompletedProcess) -> None:
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr, result.stderr


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


def stage_folder(folder: Path) -> Path:
    (folder / "machines").mkdir(parents=True, exist_ok=True)
    shutil.copyfile(PRESET, folder / "machines" / "palida.yaml")
    return folder


def assert_fails_cleanly(result: subprocess.CompletedProcess, code: int, folder: Path, *needles: str,
                         old: dict[str, bytes] | None = None, lines: int = 1) -> list[str]:
    """Exit `code`, `lines` non-empty stderr lines holding every needle, no traceback, nothing on
    stdout, none of the three outputs written (absent, or byte-identical to `old`), no temporary file."""
    err, context = check_clean_failure(result, code, needles, lines)
    for name in OUTPUTS:
        path = folder / name
        if old is None:
            assert not path.exists(), f"{name} was written\n{context}"
        else:
            assert path.read_bytes() == old[name], f"the old {name} was changed\n{context}"
    assert temp_files(folder) == []
    return err


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> dict[str, Path]:
    """The excitation and the validation circle, designed and simulated (each pair concurrently)."""
    folder = stage_folder(tmp_path_factory.mktemp("data"))
    write(folder, "exc.yaml", excitation_config())
    write(folder, "circ.yaml", circle_config())
    write(folder, "sim_exc.yaml", simulate_config("exc.h5", 11, "nominal_feedforward: true\n"))
    write(folder, "sim_circ.yaml", simulate_config("circ.h5", 1))
    for runs in ([("design-trajectory", "exc.yaml", "exc.h5"), ("design-trajectory", "circ.yaml", "circ.h5")],
                 [("simulate", "sim_exc.yaml", "exc_pd.h5"), ("simulate", "sim_circ.yaml", "circ_pd.h5")]):
        processes = [subprocess.Popen([str(PKMCTL), stage, config, "-q", "-o", out], cwd=folder, env=ENV,
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                     for stage, config, out in runs]
        for process in processes:
            _, stderr = process.communicate(timeout=120)
            assert process.returncode == 0, stderr
    return {name: folder / name for name in ("exc.h5", "exc_pd.h5", "circ.h5", "circ_pd.h5")}


def with_data(folder: Path, data: dict[str, Path], *names: str) -> None:
    for name in names:
        shutil.copyfile(data[name], folder / name)


def identify(folder: Path, config: str) -> subprocess.CompletedProcess:
    write(folder, "id.yaml", config)
    return pkmctl(folder, "identify", "id.yaml", "-o", OUTPUT)


def truncated_copy(source: Path, target: Path, start: int, count: int) -> None:
    """A measurement artefact with `count` samples from `start`: time and measured/* cut, the root
    attributes, the datasets' attributes and the provenance group kept."""
    with h5py.File(source, "r") as src, h5py.File(target, "w") as dst:
        dst.attrs.update(dict(src.attrs))
        src.copy("provenance", dst)
        names = ["time"] + [f"measured/{name}" for name in src["measured"]]
        for name in names:
            dataset = dst.create_dataset(name, data=src[name][start:start + count])
            dataset.attrs.update(dict(src[name].attrs))


def simulated(folder: Path, name: str, trajectory_yaml: str, seed: int, extra: str = "",
              machine: str = "machines/palida.yaml") -> tuple[str, str]:
    """Design and simulate `name`.h5 / `name`_pd.h5 in `folder`; returns (measurement, trajectory)."""
    write(folder, f"{name}.yaml", trajectory_yaml)
    must(pkmctl(folder, "design-trajectory", f"{name}.yaml", "-q", "-o", f"{name}.h5"))
    write(folder, f"sim_{name}.yaml", simulate_config(f"{name}.h5", seed, extra, machine))
    must(pkmctl(folder, "simulate", f"sim_{name}.yaml", "-q", "-o", f"{name}_pd.h5"))
    return f"{name}_pd.h5", f"{name}.h5"


# --- the runs -------------------------------------------------------------------------------------
# Each case prepares its own folder and runs `pkmctl identify ... -o params.h5`; all run concurrently
# once per module (each pkmctl start costs 1-3 s of imports), and each test asserts on its result.

CASES: dict[str, Callable[[Path, dict[str, Path]], subprocess.CompletedProcess]] = {}


def case(func):
    CASES[func.__name__] = func
    return func


def good_run(folder, data):
    """The default model and derivative route (fourier), validated on the circle."""
    with_data(folder, data, "exc.h5", "exc_pd.h5", "circ.h5", "circ_pd.h5")
    return identify(folder, identify_config([("exc_pd.h5", "exc.h5")], [("circ_pd.h5", "circ.h5")]))


CASES["good"] = good_run
CASES["good_again"] = good_run


@case
def wrong_kind(folder, data):
    with_data(folder, data, "exc.h5")
    return identify(folder, identify_config([("exc.h5", "exc.h5")]))


@case
def other_machine(folder, data):
    """Designed and simulated with a preset copy whose platform is 0.5 kg heavier."""
    text = PRESET.read_text(encoding="utf-8")
    assert PLATFORM_MASS in text
    write(folder / "machines", "heavier.yaml", text.replace(PLATFORM_MASS, "  mass: 4.5 ", 1))
    measurement, _ = simulated(folder, "heavy", excitation_config("machines/heavier.yaml"), 11,
                               "nominal_feedforward: true\n", machine="machines/heavier.yaml")
    with_data(folder, data, "exc.h5")
    return identify(folder, identify_config([(measurement, "exc.h5")]))


@case
def too_few_samples(folder, data):
    with_data(folder, data, "exc.h5")
    truncated_copy(data["exc_pd.h5"], folder / "short.h5", 1000, 40)
    return identify(folder, identify_config([("short.h5", "exc.h5")]))


@case
def unexcited(folder, data):
    """A Fourier excitation that moves only in z (every other coefficient row zero)."""
    measurement, trajectory = simulated(folder, "zonly", excitation_config(a=z_only(EXCITATION_A),
                                                                            b=z_only(EXCITATION_B)),
                                        11, "nominal_feedforward: true\n")
    return identify(folder, identify_config([(measurement, trajectory)]))


@case
def estimator_unknown_key(folder, data):
    with_data(folder, data, "exc.h5", "exc_pd.h5")
    return identify(folder, identify_config([("exc_pd.h5", "exc.h5")],
                                            extra="estimator:\n  weights: ols\n  bandwith: 3\n"))  # line 7


@case
def route_spline(folder, data):
    with_data(folder, data, "exc.h5", "exc_pd.h5")
    return identify(folder, identify_config([("exc_pd.h5", "exc.h5")], extra="derivatives:\n  route: spline\n"))


@case
def empty_measurements(folder, data):
    write(folder, "id.yaml", "machine: machines/palida.yaml\nmeasurements: []\n")
    return pkmctl(folder, "identify", "id.yaml", "-o", OUTPUT)


@case
def missing_measurement(folder, data):
    with_data(folder, data, "exc.h5")
    return identify(folder, identify_config([("nothere.h5", "exc.h5")]))


@case
def fourier_on_circle(folder, data):
    with_data(folder, data, "circ.h5", "circ_pd.h5")
    return identify(folder, identify_config([("circ_pd.h5", "circ.h5")], extra="derivatives:\n  route: fourier\n"))


@case
def nan_in_forces(folder, data):
    with_data(folder, data, "exc.h5", "exc_pd.h5")
    shutil.copyfile(data["exc_pd.h5"], folder / "nan.h5")
    with h5py.File(folder / "nan.h5", "r+") as f:
        f["measured/forces"][500, 2] = np.nan
    return identify(folder, identify_config([("nan.h5", "exc.h5")]))


@case
def keeps_old_outputs(folder, data):
    """A late failure (the validation measurement is a trajectory artefact, read after the fit) with
    all three outputs already there."""
    with_data(folder, data, "exc.h5", "exc_pd.h5", "circ.h5")
    for name, content in OLD.items():
        (folder / name).write_bytes(content)
    return identify(folder, identify_config([("exc_pd.h5", "exc.h5")], [("circ.h5", "circ.h5")]))


@case
def slow_validation(folder, data):
    """A validation circle so slow (3 mm, 5 mm/s) that no strut ever moves faster than moving_speed
    (0.01 m/s), with all three outputs already there."""
    measurement, trajectory = simulated(folder, "slow", circle_config(radius=0.003, path_speed=0.005), 2)
    with_data(folder, data, "exc.h5", "exc_pd.h5")
    for name, content in OLD.items():
        (folder / name).write_bytes(content)
    return identify(folder, identify_config([("exc_pd.h5", "exc.h5")], [(measurement, trajectory)]))


@pytest.fixture(scope="module")
def ran(tmp_path_factory, data) -> dict[str, tuple[Path, subprocess.CompletedProcess]]:
    """Every case run once, concurrently: name -> (its folder, its result). The slow cases first."""
    root = tmp_path_factory.mktemp("cases")
    folders = {name: stage_folder(root / name) for name in CASES}
    first = ("other_machine", "unexcited", "slow_validation")
    order = [*first, *(name for name in CASES if name not in first)]
    with ThreadPoolExecutor(max_workers=max(2, min(6, os.cpu_count() or 2))) as pool:
        futures = {name: pool.submit(CASES[name], folders[name], data) for name in order}
        return {name: (folders[name], future.result()) for name, future in futures.items()}


# --- the good run ---------------------------------------------------------------------------------


def test_good_run_writes_the_three_outputs(ran):
    folder, result = ran["good"]
    must(result)
    assert result.stdout == ""
    assert re.fullmatch(rf"pkmctl: {BASE_COUNT} base parameters \(symmetric legs[^)]*\); "
                        rf"condition number [0-9.]+; wrote {OUTPUT} in [0-9.]+ s\n", result.stderr), result.stderr
    for name in OUTPUTS:
        assert (folder / name).is_file(), name
    assert temp_files(folder) == []


def test_parameter_table_has_one_row_per_base_parameter(ran):
    folder, result = ran["good"]
    must(result)
    table = pd.read_csv(folder / "params.csv", keep_default_na=False)
    assert len(table) == BASE_COUNT
    columns = list(table.columns)
    assert set(CSV_COLUMNS) <= set(columns), columns
    assert [c for c in columns if c in CSV_COLUMNS] == CSV_COLUMNS, columns  # in this order
    assert table["name"].is_unique
    assert (table["name"].str.len() > 0).all() and (table["unit"].str.len() > 0).all()
    assert (table["definition"].str.len() > 0).all()
    values, std, rel = (table[c].to_numpy(dtype=float) for c in ("value", "std", "relative_std"))
    assert np.isfinite(values).all() and np.isfinite(std).all() and (std > 0).all()
    np.testing.assert_allclose(rel, std / np.abs(values), rtol=1e-12)
    with h5py.File(folder / OUTPUT, "r") as f:
        assert [n.decode() if isinstance(n, bytes) else n for n in f["names"][()]] == table["name"].tolist()
        np.testing.assert_array_equal(f["estimate"][()], values)  # the CSV carries full precision
        np.testing.assert_array_equal(f["std"][()], std)
        assert int(f.attrs["base_count"]) == BASE_COUNT


def test_validation_table_has_six_rows_per_validation_measurement(ran):
    folder, result = ran["good"]
    must(result)
    table = pd.read_csv(folder / "params_validation.csv")
    assert len(table) == 6
    assert table["actuator"].tolist() == [1, 2, 3, 4, 5, 6]
    assert table["measurement"].tolist() == ["circ_pd.h5"] * 6
    assert table["route"].tolist() == ["zero_phase"] * 6  # the circle is no Fourier excitation
    numbers = table.drop(columns=["measurement", "route"]).to_numpy(dtype=float)
    assert np.isfinite(numbers).all()
    assert (table["rms_force_N"] > 0).all() and (table["rms_residual_N"] > 0).all()
    np.testing.assert_allclose(table["residual_ratio"], table["rms_residual_N"] / table["rms_force_N"])


def test_inspect_describes_the_parameter_artefact(ran):
    folder, result = ran["good"]
    must(result)
    shown = pkmctl(folder, "inspect", OUTPUT)
    must(shown)
    assert shown.stdout.startswith(f"{OUTPUT}: parameters artefact, schema 1.0"), shown.stdout
    assert f"pkmctl identify id.yaml -o {OUTPUT}" in shown.stdout
    rows = [line.split() for line in shown.stdout.splitlines()]
    estimate = [row for row in rows if row[:1] == ["/estimate"]]
    assert len(estimate) == 1 and estimate[0][1] == f"({BASE_COUNT},)", estimate
    for name in ("exc_pd.h5 (measurement", "exc.h5 (trajectory", "circ_pd.h5 (measurement", "circ.h5 (trajectory"):
        assert re.search(rf"input \d: {re.escape(name)} 1\.0, sha256 [0-9a-f]+\.\.\.\): unchanged", shown.stdout), name


def test_identify_is_deterministic(ran):
    (one, first), (two, second) = ran["good"], ran["good_again"]
    must(first)
    must(second)
    untimed = [re.sub(r" in [0-9.]+ s\n$", "\n", run.stderr) for run in (first, second)]
    assert untimed[0] == untimed[1] and untimed[0].endswith(f"wrote {OUTPUT}\n"), untimed
    with h5py.File(one / OUTPUT, "r") as a, h5py.File(two / OUTPUT, "r") as b:
        for name in ("estimate", "std", "covariance", "residuals"):
            np.testing.assert_array_equal(a[name][()], b[name][()], err_msg=name)
    for name in OUTPUTS[1:]:
        assert (one / name).read_bytes() == (two / name).read_bytes(), name


# --- failing runs ---------------------------------------------------------------------------------


def test_trajectory_given_as_measurement(ran):
    folder, result = ran["wrong_kind"]
    assert_fails_cleanly(result, 1, folder, "exc.h5 is a trajectory artefact", "needs a measurement artefact")


def test_measurement_of_another_machine(ran):
    from pkmctl.config import MachinePreset
    from pkmctl.configio import load_config
    from pkmctl.presets import build_machine

    folder, result = ran["other_machine"]
    made = build_machine(load_config(folder / "machines" / "heavier.yaml", MachinePreset)).identity[:12]
    named = build_machine(load_config(PRESET, MachinePreset)).identity[:12]
    (err,) = assert_fails_cleanly(result, 1, folder, "heavy_pd.h5", "this measurement was made for machine 'palida'",
                                  f"sha256 {made}", "names machine 'palida'", f"sha256 {named}", "remake it")
    assert err.startswith("pkmctl: error: heavy_pd.h5: "), err


def test_too_few_samples(ran):
    folder, result = ran["too_few_samples"]
    (err,) = assert_fails_cleanly(result, 1, folder, "short.h5", "40 samples are too few",
                                  f"{BASE_COUNT} base parameters")
    assert err.startswith("pkmctl: error: short.h5: "), err


def test_motion_leaving_parameters_unexcited(ran):
    folder, result = ran["unexcited"]
    (err,) = assert_fails_cleanly(result, 1, folder, "not excited")
    assert err.startswith("pkmctl: error: parameters not excited"), err


def test_unknown_estimator_key_is_located(ran):
    folder, result = ran["estimator_unknown_key"]
    (err,) = assert_fails_cleanly(result, 2, folder, "estimator.bandwith: unknown key")
    assert err.startswith("id.yaml:7:3: "), err


def test_unknown_derivative_route_is_located(ran):
    folder, result = ran["route_spline"]
    (err,) = assert_fails_cleanly(result, 2, folder, "derivatives.route", "'fourier' or 'zero_phase'", "'spline'")
    assert err.startswith("id.yaml:6:3: "), err


def test_empty_measurement_list_is_located(ran):
    folder, result = ran["empty_measurements"]
    (err,) = assert_fails_cleanly(result, 2, folder, "measurements", "at least 1 item")
    assert err.startswith("id.yaml:2:1: "), err


def test_missing_measurement_file(ran):
    folder, result = ran["missing_measurement"]
    (err,) = assert_fails_cleanly(result, 2, folder, "id.yaml", "measurements[0].measurement", "no such file",
                                  "nothere.h5")


def test_missing_measurement_file_is_located(ran):
    _, result = ran["missing_measurement"]
    assert result.returncode == 2
    assert result.stderr.startswith("id.yaml:3:5: measurements[0].measurement: "), result.stderr


def test_fourier_route_on_a_circle(ran):
    folder, result = ran["fourier_on_circle"]
    (err,) = assert_fails_cleanly(result, 2, folder, "derivatives.route", "circ.h5", "not a Fourier excitation",
                                  "zero_phase")
    assert err.startswith("id.yaml"), err


def test_fourier_route_on_a_circle_is_located(ran):
    _, result = ran["fourier_on_circle"]
    assert result.returncode == 2
    assert result.stderr.startswith("id.yaml:6:3: derivatives.route: "), result.stderr


def test_nan_in_measured_forces(ran):
    folder, result = ran["nan_in_forces"]
    (err,) = assert_fails_cleanly(result, 1, folder, "nan.h5", "'measured/forces'", "NaN")
    assert err.startswith("pkmctl: error: nan.h5: "), err


def test_failure_leaves_existing_outputs_byte_identical(ran):
    folder, result = ran["keeps_old_outputs"]
    assert_fails_cleanly(result, 1, folder, "circ.h5 is a trajectory artefact", "needs a measurement artefact",
                         old=OLD)


def test_slow_validation_succeeds_or_changes_nothing(ran):
    folder, result = ran["slow_validation"]
    if result.returncode == 0:
        assert "Traceback" not in result.stderr
        table = pd.read_csv(folder / "params_validation.csv")
        assert len(table) == 6 and (table["moving_samples"] == 0).all()
    else:
        assert_fails_cleanly(result, 1, folder, old=OLD)
