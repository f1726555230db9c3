"""The stage commands through the real console script: `pkmctl design-trajectory` and `pkmctl simulate`.

Every failing run must exit with its code (2 config error, 1 other user error, 143 SIGTERM), print one
clear message on stderr naming the file and the key or the problem, never a traceback, and leave the
output as it was (absent, or byte-identical to the old file) with no `.*.tmp` file beside it.

Each run has its own folder (the cwd) with a copy of configs/machines/palida.yaml in `machines/`; a
good trajectory and measurement (short: a 5 cm circle, about 4 s) are made once per module, and the
failing cases run concurrently once per module, so that the file takes well under a minute.
"""
from __future__ import annotations

import os
import pty
import re
import select
import shutil
import signal
import subprocess
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import h5py
import numpy as np
import pytest
import typer
from tests.helpers import ENV, PKMCTL, check_clean_failure, pkmctl, temp_files

REPO = Path(__file__).resolve().parents[1]
PRESET = REPO / "configs" / "machines" / "palida.yaml"
LOCATED = re.compile(r"^(?P<file>[^:]+):(?P<line>\d+):(?P<col>\d+): ")

PLATFORM_MASS = "  mass: 4.0 "
PLATFORM_INERTIA = "[[0.03, 0.0, 0.0], [0.0, 0.03, 0.0], [0.0, 0.0, 0.05]]"
BAD_INERTIA = "[[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.05]]"  # I1 + I2 < I3
OLD_BYTES = b"an older artefact\n"


def circle_config(machine: str = "machines/palida.yaml", output: str | None = None, *, centre_z: float = 0.65,
                  radius: float = 0.05, laps: int | str = 1, radius_key: str = "radius") -> str:
    """A design-trajectory config of a short circle (0.1 m/s, ramps 0.3 s): about 3.7 s at r = 5 cm.
    Line numbers: radius on line 6, laps on line 8."""
    lines = [
        f"machine: {machine}",                  # 1
        f"output: {output}" if output else "#", # 2
        "trajectory:",                          # 3
        "  kind: circle",                       # 4
        f"  centre: [0.0, 0.0, {centre_z}]",    # 5
        f"  {radius_key}: {radius}",            # 6
        "  path_speed: 0.1",                    # 7
        f"  laps: {laps}",                      # 8
        "  ramp_time: 0.3",                     # 9
    ]
    return "\n".join(lines) + "\n"


def simulate_config(trajectory: str, seed: int = 1, extra: str = "", machine: str = "machines/palida.yaml") -> str:
    return f"machine: {machine}\ntrajectory: {trajectory}\nseed: {seed}\n{extra}"


def stage_folder(folder: Path) -> Path:
    """`folder` with the preset copied into machines/."""
    (folder / "machines").mkdir(parents=True, exist_ok=True)
    shutil.copyfile(PRESET, folder / "machines" / "palida.yaml")
    return folder


def preset_line(text: str) -> int:
    """1-based line of the first `text` in the preset."""
    source = PRESET.read_text(encoding="utf-8")
    return source[: source.index(text)].count("\n") + 1


def machine_variant(folder: Path, name: str, old: str, new: str) -> tuple[str, int]:
    """A copy of the preset in folder/machines/<name>.yaml with the first `old` replaced by `new`;
    returns its path relative to `folder` and the 1-based line of the change."""
    text = PRESET.read_text(encoding="utf-8")
    assert old in text, old
    changed = text.replace(old, new, 1)
    line = text[: text.index(old)].count("\n") + 1
    (folder / "machines").mkdir(exist_ok=True)
    (folder / "machines" / f"{name}.yaml").write_text(changed, encoding="utf-8")
    return f"machines/{name}.yaml", line


def assert_fails_cleanly(result: subprocess.CompletedProcess, code: int, output: Path, *needles: str,
                         old: bytes | None = None, lines: int = 1) -> list[str]:
    """Exit `code`, `lines` non-empty stderr lines holding every needle, no traceback, nothing on
    stdout, the output absent (or byte-identical to `old`), no temporary file beside it."""
    err, context = check_clean_failure(result, code, needles, lines)
    if old is None:
        assert not output.exists(), context
    else:
        assert output.read_bytes() == old, "the old output was changed"
    assert temp_files(output.parent) == []
    return err


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> dict[str, Path]:
    """A folder with a good trajectory (made through the config's `output`) and its measurement."""
    folder = stage_folder(tmp_path_factory.mktemp("good"))
    write(folder, "traj.yaml", circle_config(output="traj.h5"))
    result = pkmctl(folder, "design-trajectory", "traj.yaml")
    assert result.returncode == 0, result.stderr
    # one line: what it made, its headline figure, the command's time
    assert re.fullmatch(r"pkmctl: trajectory of [0-9.]+ s \([0-9]+ samples\); wrote traj\.h5 in [0-9.]+ s\n",
                        result.stderr), result.stderr
    write(folder, "sim.yaml", simulate_config("traj.h5", seed=1))
    result = pkmctl(folder, "simulate", "sim.yaml", "-o", "meas.h5")
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    return {"folder": folder, "trajectory": folder / "traj.h5", "measurement": folder / "meas.h5"}


# --- failing runs -------------------------------------------------------------------------------------
# Each case prepares its own folder and runs pkmctl; all cases run concurrently once per module (each
# pkmctl start costs 1-3 s of imports), and each test asserts on the result of its case.

CASES: dict[str, Callable[[Path, dict[str, Path]], subprocess.CompletedProcess]] = {}


def case(func: Callable[[Path, dict[str, Path]], subprocess.CompletedProcess]):
    CASES[func.__name__] = func
    return func


@case
def design_misspelled_key(folder, good):
    write(folder, "traj.yaml", circle_config(radius_key="radus"))
    return pkmctl(folder, "design-trajectory", "traj.yaml", "-o", "out.h5")


@case
def design_wrong_type(folder, good):
    write(folder, "traj.yaml", circle_config(laps="two"))
    return pkmctl(folder, "design-trajectory", "traj.yaml", "-o", "out.h5")


@case
def design_negative_mass(folder, good):
    machine, _ = machine_variant(folder, "negative", PLATFORM_MASS, "  mass: -4 ")
    write(folder, "traj.yaml", circle_config(machine=machine))
    return pkmctl(folder, "design-trajectory", "traj.yaml", "-o", "out.h5")


@case
def design_bad_inertia(folder, good):
    machine, _ = machine_variant(folder, "inertia", PLATFORM_INERTIA, BAD_INERTIA)
    write(folder, "traj.yaml", circle_config(machine=machine))
    return pkmctl(folder, "design-trajectory", "traj.yaml", "-o", "out.h5")


@case
def design_too_high(folder, good):
    write(folder, "traj.yaml", circle_config(centre_z=1.3))
    return pkmctl(folder, "design-trajectory", "traj.yaml", "-o", "out.h5")


@case
def design_too_wide(folder, good):
    write(folder, "traj.yaml", circle_config(radius=0.6))
    return pkmctl(folder, "design-trajectory", "traj.yaml", "-o", "out.h5")


@case
def design_missing_machine(folder, good):
    write(folder, "traj.yaml", circle_config(machine="machines/nothere.yaml"))
    return pkmctl(folder, "design-trajectory", "traj.yaml", "-o", "out.h5")


@case
def design_missing_config(folder, good):
    return pkmctl(folder, "design-trajectory", "nothere.yaml", "-o", "out.h5")


@case
def design_duplicate_key(folder, good):
    write(folder, "traj.yaml", circle_config().replace("  laps: 1\n", "  radius: 0.07\n"))  # line 8
    (folder / "out.h5").write_bytes(OLD_BYTES)
    return pkmctl(folder, "design-trajectory", "traj.yaml", "-o", "out.h5")


@case
def design_unwritable_output(folder, good):
    """Into a folder of mode 0o500; where that is still writable (root), into a path whose parent is a
    regular file."""
    write(folder, "traj.yaml", circle_config())
    locked = folder / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    if os.access(locked, os.W_OK):
        (folder / "blocker").write_text("a regular file\n")
        output = "blocker/out.h5"
    else:
        output = "locked/out.h5"
    try:
        result = pkmctl(folder, "design-trajectory", "traj.yaml", "-o", output)
    finally:
        locked.chmod(0o700)
    result.output = folder / output
    return result


@case
def simulate_missing_trajectory(folder, good):
    write(folder, "sim.yaml", simulate_config("nothere.h5"))
    return pkmctl(folder, "simulate", "sim.yaml", "-o", "out.h5")


@case
def simulate_not_hdf5(folder, good):
    (folder / "garbage.h5").write_bytes(bytes(range(256)) * 8)
    write(folder, "sim.yaml", simulate_config("garbage.h5"))
    return pkmctl(folder, "simulate", "sim.yaml", "-o", "out.h5")


@case
def simulate_not_an_artefact(folder, good):
    with h5py.File(folder / "plain.h5", "w") as f:
        f["x"] = np.arange(3.0)
    write(folder, "sim.yaml", simulate_config("plain.h5"))
    return pkmctl(folder, "simulate", "sim.yaml", "-o", "out.h5")


@case
def simulate_wrong_kind(folder, good):
    shutil.copyfile(good["measurement"], folder / "meas.h5")
    write(folder, "sim.yaml", simulate_config("traj.h5"))
    return pkmctl(folder, "simulate", "sim.yaml", "-t", "meas.h5", "-o", "out.h5")


@case
def simulate_newer_schema(folder, good):
    shutil.copyfile(good["trajectory"], folder / "newer.h5")
    with h5py.File(folder / "newer.h5", "r+") as f:
        f.attrs["schema_version"] = "2.0"
    write(folder, "sim.yaml", simulate_config("newer.h5"))
    return pkmctl(folder, "simulate", "sim.yaml", "-o", "out.h5")


@case
def simulate_other_machine(folder, good):
    heavier, _ = machine_variant(folder, "heavier", PLATFORM_MASS, "  mass: 4.5 ")
    write(folder, "traj.yaml", circle_config(machine=heavier))
    made = pkmctl(folder, "design-trajectory", "traj.yaml", "-o", "heavier.h5")
    assert made.returncode == 0, made.stderr
    write(folder, "sim.yaml", simulate_config("heavier.h5"))
    return pkmctl(folder, "simulate", "sim.yaml", "-o", "out.h5")


@case
def simulate_misspelled_effect(folder, good):
    shutil.copyfile(good["trajectory"], folder / "traj.h5")
    write(folder, "sim.yaml", simulate_config("traj.h5", extra="effects:\n  stribek: false\n"))  # line 5
    return pkmctl(folder, "simulate", "sim.yaml", "-o", "out.h5")


@case
def simulate_keeps_old_output(folder, good):
    (folder / "out.h5").write_bytes(good["measurement"].read_bytes())
    (folder / "corrupt.h5").write_bytes(good["trajectory"].read_bytes()[:4096])  # a truncated artefact
    write(folder, "sim.yaml", simulate_config("corrupt.h5"))
    return pkmctl(folder, "simulate", "sim.yaml", "-o", "out.h5")


@pytest.fixture(scope="module")
def ran(tmp_path_factory, good) -> dict[str, tuple[Path, subprocess.CompletedProcess]]:
    """Every case run once, concurrently: name -> (its folder, its result)."""
    root = tmp_path_factory.mktemp("cases")
    folders = {name: stage_folder(root / name) for name in CASES}
    with ThreadPoolExecutor(max_workers=max(2, min(6, os.cpu_count() or 2))) as pool:
        futures = {name: pool.submit(func, folders[name], good) for name, func in CASES.items()}
        return {name: (folders[name], future.result()) for name, future in futures.items()}


def test_design_misspelled_key_is_located(ran):
    folder, result = ran["design_misspelled_key"]
    # The misspelling also leaves `radius` missing: a second located line, which is right.
    err = assert_fails_cleanly(result, 2, folder / "out.h5", lines=2)
    assert all(LOCATED.match(line) and line.startswith("traj.yaml:") for line in err), err
    unknown = [line for line in err if "radus" in line]
    assert len(unknown) == 1 and unknown[0].startswith("traj.yaml:6:3: ") and "radus: unknown key" in unknown[0]


def test_design_wrong_type_is_located(ran):
    folder, result = ran["design_wrong_type"]
    (line,) = assert_fails_cleanly(result, 2, folder / "out.h5", "laps", "valid integer", "'two'")
    assert line.startswith("traj.yaml:8:3: "), line


@pytest.mark.parametrize(("name", "expected"), [
    ("design_misspelled_key", "traj.yaml:6:3: trajectory.radus: unknown key"),
    ("design_wrong_type", "traj.yaml:8:3: trajectory.laps: "),
])
def test_design_error_names_the_key_as_written(ran, name, expected):
    _, result = ran[name]
    assert result.returncode == 2
    assert expected in result.stderr, result.stderr


def test_design_negative_mass_in_preset(ran):
    folder, result = ran["design_negative_mass"]
    line = preset_line(PLATFORM_MASS)
    (err,) = assert_fails_cleanly(result, 2, folder / "out.h5", "platform.mass", "greater than 0")
    assert err.startswith(f"machines/negative.yaml:{line}:3: platform.mass: "), err


def test_design_non_physical_inertia_in_preset(ran):
    folder, result = ran["design_bad_inertia"]
    line = preset_line(PLATFORM_INERTIA)
    (err,) = assert_fails_cleanly(result, 2, folder / "out.h5", "platform.inertia", "triangle inequality")
    assert err.startswith(f"machines/inertia.yaml:{line}:3: platform.inertia: "), err


@pytest.mark.parametrize(("name", "limit"), [("design_too_high", "strut length above stroke maximum"),
                                             ("design_too_wide", "angle")])
def test_design_trajectory_outside_the_workspace(ran, name, limit):
    folder, result = ran[name]
    (err,) = assert_fails_cleanly(result, 1, folder / "out.h5", "infeasible", limit)
    assert err.startswith("pkmctl: error: the trajectory is infeasible: "), err
    assert re.search(r"strut [1-6]: [^;]*\(limit [0-9.]+ (m|rad)\)", err), err


def test_design_missing_machine_file(ran):
    folder, result = ran["design_missing_machine"]
    assert_fails_cleanly(result, 2, folder / "out.h5", "traj.yaml", "machine", "machines/nothere.yaml",
                         "no such file")


def test_design_missing_config_file(ran):
    folder, result = ran["design_missing_config"]
    assert_fails_cleanly(result, 2, folder / "out.h5", "nothere.yaml", "not found")


def test_design_duplicate_key_keeps_old_output(ran):
    folder, result = ran["design_duplicate_key"]
    (err,) = assert_fails_cleanly(result, 2, folder / "out.h5", "duplicate key", "radius", old=OLD_BYTES)
    assert err.startswith("traj.yaml:8:3: "), err


def test_design_output_folder_not_writable(ran):
    folder, result = ran["design_unwritable_output"]
    relative = str(result.output.relative_to(folder))
    assert_fails_cleanly(result, 1, result.output, "cannot write", relative)
    assert temp_files(folder) == [] and temp_files(folder / "locked") == []
    if (folder / "blocker").exists():
        assert (folder / "blocker").read_text() == "a regular file\n"


def test_simulate_missing_trajectory_file(ran):
    folder, result = ran["simulate_missing_trajectory"]
    assert_fails_cleanly(result, 2, folder / "out.h5", "sim.yaml", "trajectory", "nothere.h5", "no such file")


def test_simulate_trajectory_not_hdf5(ran):
    folder, result = ran["simulate_not_hdf5"]
    assert_fails_cleanly(result, 1, folder / "out.h5", "garbage.h5", "not an HDF5 file")


def test_simulate_trajectory_not_a_pkmctl_artefact(ran):
    folder, result = ran["simulate_not_an_artefact"]
    assert_fails_cleanly(result, 1, folder / "out.h5", "plain.h5", "not a pkmctl artefact")


def test_simulate_measurement_given_as_trajectory(ran):
    folder, result = ran["simulate_wrong_kind"]
    assert_fails_cleanly(result, 1, folder / "out.h5", "meas.h5 is a measurement artefact",
                         "needs a trajectory artefact")


def test_simulate_trajectory_with_newer_schema(ran):
    folder, result = ran["simulate_newer_schema"]
    assert_fails_cleanly(result, 1, folder / "out.h5", "newer.h5", "schema 2.0", "reads 1.x", "upgrade pkmctl")


def test_simulate_trajectory_of_another_machine(ran):
    folder, result = ran["simulate_other_machine"]
    assert_fails_cleanly(result, 1, folder / "out.h5", "heavier.h5", "made for machine 'palida'",
                         "names machine 'palida'", "remake it")


def test_simulate_misspelled_effect(ran):
    folder, result = ran["simulate_misspelled_effect"]
    (err,) = assert_fails_cleanly(result, 2, folder / "out.h5", "effects.stribek", "'stribeck'")
    assert err.startswith("sim.yaml:5:3: "), err


def test_simulate_failure_leaves_an_existing_output_byte_identical(ran, good):
    folder, result = ran["simulate_keeps_old_output"]
    assert_fails_cleanly(result, 1, folder / "out.h5", "corrupt.h5", "not an HDF5 file",
                         old=good["measurement"].read_bytes())


def read_terminal(primary: int, until: Callable[[bytes], bool], process: subprocess.Popen, timeout: float) -> bytes:
    """What the process wrote to the terminal `primary` until `until(text)` holds, or to the end (EOF)."""
    seen = b""
    deadline = time.monotonic() + timeout
    while not until(seen):
        assert time.monotonic() < deadline, ("nothing more on the terminal", seen, process.poll())
        if select.select([primary], [], [], 0.5)[0]:
            try:
                chunk = os.read(primary, 4096)
            except OSError:  # EIO: every writer has closed the terminal
                chunk = b""
            if not chunk:
                break
            seen += chunk
    return seen


def test_sigterm_during_simulate_ends_the_progress_line_and_writes_nothing(tmp_path):
    """On a terminal, SIGTERM once the progress line shows the loop running: exit 143, the progress
    line ended and the message on a line of its own, no output, no temporary file."""
    stage_folder(tmp_path)
    write(tmp_path, "long.yaml", circle_config(laps=5))  # about 17 s of motion
    made = pkmctl(tmp_path, "design-trajectory", "long.yaml", "-o", "long.h5")
    assert made.returncode == 0, made.stderr
    # 10 RK4 sub-steps per sample make the run last several seconds, in chunks of 2000 samples.
    write(tmp_path, "sim.yaml", simulate_config("long.h5", extra="integrator: {substeps: 10}\n"))
    primary, secondary = pty.openpty()
    process = subprocess.Popen([str(PKMCTL), "simulate", "sim.yaml", "-o", "out.h5"], cwd=tmp_path, env=ENV,
                               stdout=subprocess.PIPE, stderr=secondary)
    os.close(secondary)
    try:
        shown = read_terminal(primary, lambda text: b"samples)" in text, process, 300)
        assert b"100.0 %" not in shown and process.poll() is None, ("simulate finished before the signal", shown)
        process.send_signal(signal.SIGTERM)
        shown += read_terminal(primary, lambda text: False, process, 60)
        stdout = process.stdout.read()
        process.wait(timeout=60)
    finally:
        os.close(primary)
        if process.poll() is None:
            process.kill()
            process.wait()
    lines = shown.decode().replace("\r\n", "\n").split("\n")
    assert process.returncode == 143, lines
    assert len(lines) == 3 and lines[-1] == "", lines
    assert re.fullmatch(r"(\r\x1b\[Ksimulate: +[0-9.]+ % \([0-9]+/[0-9]+ samples\))+", lines[0]), lines
    assert lines[1] == "pkmctl: interrupted by SIGTERM; out.h5 was not written", lines
    assert stdout == b""
    assert not (tmp_path / "out.h5").exists()
    assert temp_files(tmp_path) == []


# --- help ---------------------------------------------------------------------------------------------


def registered_commands() -> list[str]:
    from pkmctl.cli import app

    return sorted(typer.main.get_command(app).commands)


def test_root_help_has_an_example(tmp_path):
    result = pkmctl(tmp_path, "--help")
    assert result.returncode == 0, result.stderr
    assert "Example:" in result.stdout
    for name in registered_commands():
        assert name in result.stdout


@pytest.mark.parametrize("name", registered_commands())
def test_command_help_has_an_example(tmp_path, name):
    result = pkmctl(tmp_path, name, "--help")
    assert result.returncode == 0, result.stderr
    assert f"Example: pkmctl {name} " in result.stdout
    assert "Traceback" not in result.stderr


def test_stage_commands_are_registered():
    assert {"design-trajectory", "simulate", "inspect"} <= set(registered_commands())


# --- a good run ---------------------------------------------------------------------------------------


def dataset_row(listing: str, name: str) -> str:
    rows = [line for line in listing.splitlines() if line.split()[:1] == [name]]
    assert len(rows) == 1, (name, listing)
    return rows[0]


def test_inspect_lists_the_artefacts_with_units(good):
    folder = good["folder"]
    result = pkmctl(folder, "inspect", "traj.h5")
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("traj.h5: trajectory artefact, schema 1.0")
    assert "[m]" in dataset_row(result.stdout, "/lengths")
    assert "[N]" in dataset_row(result.stdout, "/nominal_forces")

    result = pkmctl(folder, "inspect", "meas.h5")
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("meas.h5: measurement artefact, schema 1.0")
    assert "[m]" in dataset_row(result.stdout, "/measured/lengths")
    assert "[N]" in dataset_row(result.stdout, "/measured/forces")
    assert "  seed entropy: 1" in result.stdout.splitlines()
    assert re.search(r"input \d: traj\.h5 \(trajectory 1\.0, sha256 [0-9a-f]+\.\.\.\): unchanged", result.stdout)


def measured_lengths(path: Path) -> np.ndarray:
    with h5py.File(path, "r") as f:
        return f["measured/lengths"][()]


def test_simulate_is_reproducible_by_seed(good):
    folder = good["folder"]
    write(folder, "sim2.yaml", simulate_config("traj.h5", seed=2))
    runs = [subprocess.Popen([str(PKMCTL), "simulate", config, "-q", "-o", output], cwd=folder, env=ENV,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for config, output in (("sim.yaml", "same.h5"), ("sim2.yaml", "other.h5"))]
    for run in runs:
        _, stderr = run.communicate(timeout=120)
        assert run.returncode == 0, stderr
        assert stderr == ""  # --quiet
    reference = measured_lengths(good["measurement"])
    same, other = measured_lengths(folder / "same.h5"), measured_lengths(folder / "other.h5")
    assert reference.shape == same.shape == other.shape and reference.shape[1] == 6
    np.testing.assert_array_equal(same, reference)
    assert not np.array_equal(other, reference)
    assert temp_files(folder) == []
