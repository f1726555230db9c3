"""`pkmctl import-measurements` through the real console script (docs/measurement-csv.md).

A good CSV, written from the measured arrays of a short closed-loop simulation, imports into a
measurement artefact whose `measured/*` datasets equal the CSV's columns. Every bad CSV fails with
exit code 1 (2 for a config error), one line on stderr naming the file, the row (1-based line of
the file) and the column, and no output file (nor a temporary one) in the folder. The reader
(`pkmctl.measurement_csv`) is also called directly, as a library.
"""
from __future__ import annotations

import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import h5py
import numpy as np
import pytest

from pkmctl.errors import PkmUserError
from pkmctl.machine.kinematics import pose_rates_to_twist
from pkmctl.measurement_csv import column_letter, read_measurement_csv
from pkmctl.plant.simulate import RunSettings, reference_from_motion, simulate_closed_loop
from pkmctl.layouts.measurement import MEASURED, read_measurement
from pkmctl.trajectory import CircleSpec, generate
from tests.helpers import PKMCTL, SERVED

REPO = Path(__file__).resolve().parents[1]
PRESET = REPO / "configs" / "machines" / "palida.yaml"

COMMENTS = ["# PALIDA, test run", "# logged at 1 kHz"]
FIRST_DATA_ROW = len(COMMENTS) + 2  # the header is row 3, sample 0 is row 4
GROUPS = {"length": ("m", "lengths"), "force": ("N", "forces"), "command": ("N", "commanded_forces"),
          "reference": ("m", "reference_lengths"), "feedforward": ("N", "feedforward")}


def header(groups=tuple(GROUPS)) -> list[str]:
    return ["time_s"] + [f"{g}_{i}_{GROUPS[g][0]}" for g in groups for i in range(1, 7)]


@pytest.fixture(scope="module")
def measured(machine) -> dict[str, np.ndarray]:
    """time and the five measured signals of 1.2 s of a small circle, closed loop, every effect on."""
    spec = CircleSpec(kind="circle", centre=(0.0, 0.0, 0.65), radius=0.02, path_speed=0.1, laps=1,
                      ramp_time=0.2, rest_before=0.1, rest_after=0.0)
    samples = generate(spec)
    keep = samples.time <= 1.2 + 1e-9
    pose, pose_dot, pose_ddot = samples.pose[keep], samples.pose_dot[keep], samples.pose_ddot[keep]
    twist, twist_dot = pose_rates_to_twist(pose, pose_dot, pose_ddot)
    ref = reference_from_motion(machine.model, samples.time[keep], pose, twist, twist_dot)
    result = simulate_closed_loop(machine, ref, RunSettings(seed=3))
    return {"time": result.time, "lengths": result.measured_lengths, "forces": result.measured_forces,
            "commanded_forces": result.commanded_forces, "reference_lengths": result.reference_lengths,
            "feedforward": result.feedforward + 1.0}  # not all zero, so that columns cannot be confused


def table(measured, groups=tuple(GROUPS)) -> list[list[str]]:
    """Cells (as text, exact round trip) of the data rows."""
    columns = [measured["time"][:, None]] + [measured[GROUPS[g][1]] for g in groups]
    return [[repr(float(x)) for x in row] for row in np.hstack(columns)]


def write_csv(path: Path, names: list[str], rows: list[list[str]], comments=COMMENTS) -> None:
    lines = list(comments) + [",".join(names)] + [",".join(row) for row in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def folder_with_preset(folder: Path) -> Path:
    (folder / "machines").mkdir(parents=True, exist_ok=True)
    shutil.copyfile(PRESET, folder / "machines" / "palida.yaml")
    return folder


def config_text(csv: str = "run.csv", extra: str = "") -> str:
    return f"machine: machines/palida.yaml\ncsv: {csv}\n{extra}"


def pkmctl(folder: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(PKMCTL), *args], cwd=folder, env=SERVED, capture_output=True, text=True, timeout=120)


def test_column_letters():
    assert [column_letter(i) for i in (0, 1, 12, 25, 26, 27, 51, 52, 701, 702)] == \
        ["A", "B", "M", "Z", "AA", "AB", "AZ", "BA", "ZZ", "AAA"]


def test_good_csv_with_every_column(tmp_path, measured, preset, machine):
    folder = folder_with_preset(tmp_path)
    write_csv(folder / "run.csv", header(), table(measured))
    (folder / "import.yaml").write_text(config_text(), encoding="utf-8")
    done = pkmctl(folder, "import-measurements", "import.yaml", "-o", "run.h5")
    assert done.returncode == 0, done.stderr
    record = read_measurement(folder / "run.h5", machine)
    np.testing.assert_array_equal(record.time, measured["time"])
    for name in MEASURED:
        np.testing.assert_array_equal(getattr(record, name), measured[name], err_msg=name)
    with h5py.File(folder / "run.h5") as f:
        assert "truth" not in f and "diagnostics" not in f
        assert f.attrs["pkmctl_schema"] == "pkmctl.measurement"
        assert f.attrs["source"] == "csv" and f.attrs["missing_samples"] == 0
        assert f.attrs["sample_time"] == preset.controller.sample_time
        assert f.attrs["machine_name"] == preset.name
        assert f["measured/lengths"].attrs["units"] == "m"
        inputs = f["provenance/inputs"]
        assert sorted(inputs[k].attrs["path"] for k in inputs) == ["machines/palida.yaml", "run.csv"]


def test_library_reader_recovers_the_columns(tmp_path, measured, machine, capsys):
    """The reader returns the CSV's columns as a MeasurementRecord, the gaps and the warnings as
    data, and prints nothing."""
    rows = table(measured)
    rows[90][4] = "1.2"  # strut 4 outside the stroke at sample 90
    del rows[50]
    write_csv(tmp_path / "run.csv", header(), rows)
    data = read_measurement_csv(tmp_path / "run.csv", machine, max_gap_samples=1)
    keep = np.arange(len(measured["time"])) != 50
    np.testing.assert_array_equal(data.record.time, measured["time"][keep])
    lengths = measured["lengths"][keep].copy()
    lengths[89, 3] = 1.2
    np.testing.assert_array_equal(data.record.lengths, lengths)
    for name in ("forces", "commanded_forces", "reference_lengths", "feedforward"):
        np.testing.assert_array_equal(getattr(data.record, name), measured[name][keep], err_msg=name)
    assert data.record.truth is None and data.missing_samples == 1
    assert len(data.warnings) == 1
    assert data.warnings[0].startswith(f"{tmp_path / 'run.csv'}: row {FIRST_DATA_ROW + 89}, column E (length_4_m): 1.2 m is "
                                       "outside the stroke [0.5, 1] m")
    assert capsys.readouterr() == ("", "")
    write_csv(tmp_path / "short.csv", header(("length", "force")), table(measured, ("length", "force"))[:3])
    record = read_measurement_csv(tmp_path / "short.csv", machine).record
    assert record.lengths.shape == (3, 6) and record.commanded_forces is None and record.feedforward is None


def test_library_reader_locates_errors(tmp_path, measured, machine):
    """A bad cell is a PkmUserError naming the file, row and column; a bad option a ValueError."""
    names, rows = header(("length", "force")), table(measured, ("length", "force"))[:20]
    rows[7][9] = '"1,5e-3"'  # a decimal comma, quoted: one cell
    write_csv(tmp_path / "run.csv", names, rows)
    with pytest.raises(PkmUserError) as raised:
        read_measurement_csv(tmp_path / "run.csv", machine)
    assert str(raised.value) == (f"{tmp_path / 'run.csv'}: row {FIRST_DATA_ROW + 7}, column J (force_3_N): '1,5e-3' is not a "
                                 "number (write numbers with a decimal point, e.g. 0.6512 or -1.5e-3)")
    with pytest.raises(ValueError, match="time_tolerance"):
        read_measurement_csv(tmp_path / "run.csv", machine, time_tolerance=0.0)
    with pytest.raises(ValueError, match="max_gap_samples"):
        read_measurement_csv(tmp_path / "run.csv", machine, max_gap_samples=-1)


def test_good_csv_required_columns_only_any_order_option_csv(tmp_path, measured, preset):
    """Columns in another order, blank lines, quoted names, CRLF line ends, --csv and the config's output."""
    folder = folder_with_preset(tmp_path)
    names = header(("length", "force"))
    rows = table(measured, ("length", "force"))
    order = list(range(1, 13)) + [0]  # time last
    lines = COMMENTS + ["", ",".join(f'"{names[i]}"' for i in order)]
    lines += [",".join(row[i] for i in order) for row in rows[:100]] + [""] + \
             [",".join(row[i] for i in order) for row in rows[100:]]
    (folder / "logs").mkdir()
    (folder / "logs" / "other.csv").write_bytes("\r\n".join(lines).encode("utf-8"))
    (folder / "import.yaml").write_text(config_text("missing.csv", "output: out/run.h5\n"), encoding="utf-8")
    (folder / "out").mkdir()
    done = pkmctl(folder, "import-measurements", "import.yaml", "--csv", "logs/other.csv")
    assert done.returncode == 0, done.stderr
    with h5py.File(folder / "out" / "run.h5") as f:
        assert sorted(f["measured"]) == ["forces", "lengths"]
        np.testing.assert_array_equal(f["measured/lengths"][()], measured["lengths"])
        np.testing.assert_array_equal(f["measured/forces"][()], measured["forces"])
        np.testing.assert_array_equal(f["time"][()], measured["time"])


def test_gap_allowed_by_max_gap_samples(tmp_path, measured):
    folder = folder_with_preset(tmp_path)
    rows = table(measured, ("length", "force"))
    del rows[50], rows[80]
    write_csv(folder / "run.csv", header(("length", "force")), rows)
    (folder / "import.yaml").write_text(config_text(extra="max_gap_samples: 1\n"), encoding="utf-8")
    done = pkmctl(folder, "import-measurements", "import.yaml", "-o", "run.h5")
    assert done.returncode == 0, done.stderr
    with h5py.File(folder / "run.h5") as f:
        assert f.attrs["missing_samples"] == 2
        assert len(f["time"]) == len(measured["time"]) - 2


# --- bad cases ------------------------------------------------------------------------------------
# Each: a function (names, rows) -> (names, rows) or a raw text, the expected exit code, and the
# fragments the one stderr line must hold. Sample k is on row FIRST_DATA_ROW + k.

R = FIRST_DATA_ROW


def _set(row: int, column: int, text: str):
    def change(names, rows):
        rows[row][column] = text
        return names, rows
    return change


def _rename(old: str, new: str):
    def change(names, rows):
        names[names.index(old)] = new
        return names, rows
    return change


def _drop(name: str):
    def change(names, rows):
        k = names.index(name)
        return names[:k] + names[k + 1:], [row[:k] + row[k + 1:] for row in rows]
    return change


def _time(fn):
    def change(names, rows):
        for k, row in enumerate(rows):
            row[0] = repr(fn(k, float(row[0])))
        return names, rows
    return change


def _delete_row(k: int):
    def change(names, rows):
        del rows[k]
        return names, rows
    return change


def _insert_line(k: int, text: str):
    def change(names, rows):
        rows.insert(k, [text])
        return names, rows
    return change


BAD = {
    "missing column": (_drop("force_3_N"), 1, ["row 3", "missing column force_3_N", "expected columns: time_s"]),
    "misspelled column": (_rename("length_2_m", "lenght_2_m"), 1,
                          ["row 3, column C (lenght_2_m)", "unknown column 'lenght_2_m'", "expected columns"]),
    "unit mm": (_rename("length_1_m", "length_1_mm"), 1,
                ["row 3, column B (length_1_mm)", "unit of length_1 must be m", "not mm"]),
    "unit lower-case n": (_rename("force_4_N", "force_4_n"), 1, ["column K (force_4_n)", "must be N"]),
    "unit ms": (_rename("time_s", "time_ms"), 1, ["column A (time_ms)", "unit of time must be s"]),
    "no unit": (_rename("force_6_N", "force_6"), 1, ["column M (force_6)", "must be N (newtons), and the name gives none"]),
    "duplicate column": (_rename("force_6_N", "force_5_N"), 1, ["column M (force_5_N)", "appears twice"]),
    "partial optional group": (lambda n, r: (n + ["command_1_N"], [row + ["1.0"] for row in r]), 1,
                               ["row 3", "come all six or none", "command_2_N"]),
    "non-numeric cell": (_set(10, 5, "abc"), 1, [f"row {R + 10}, column F (length_5_m)", "'abc' is not a number"]),
    "NaN cell": (_set(20, 8, "NaN"), 1, [f"row {R + 20}, column I (force_2_N)", "not a number"]),
    "Inf cell": (_set(21, 8, "-inf"), 1, [f"row {R + 21}, column I (force_2_N)", "infinite"]),
    "overflowing cell": (_set(24, 8, "1e400"), 1, [f"row {R + 24}, column I (force_2_N)", "beyond the range"]),
    "overflowing negative cell": (_set(25, 3, "-2.5E+309"), 1, [f"row {R + 25}, column D (length_3_m)",
                                                              "beyond the range"]),
    "empty cell": (_set(22, 2, ""), 1, [f"row {R + 22}, column C (length_2_m)", "empty cell"]),
    "underscore digits": (_set(23, 9, "1_000"), 1, [f"row {R + 23}, column J (force_3_N)", "not a number"]),
    "too many cells": (_set(30, 7, "1,5"), 1, [f"row {R + 30}", "14 cells", "decimal comma"]),
    "comment after header": (_insert_line(5, "# pause"), 1, [f"row {R + 5}", "comment line after the header"]),
    "time not increasing": (_time(lambda k, t: t - 0.001 if k == 40 else t), 1,
                            [f"row {R + 40}, column A (time_s)", "is not after", f"of row {R + 39}"]),
    "time jitter": (_time(lambda k, t: t + 3e-5 if k == 60 else t), 1,
                    [f"row {R + 60}, column A (time_s)", "not a multiple of the sample time", "time_tolerance"]),
    "gap": (_delete_row(70), 1, [f"row {R + 70}, column A (time_s)", "1 missing sample", "max_gap_samples allows 0"]),
    "other sample time": (_time(lambda k, t: 2 * t), 1,
                          [f"row {R}, column A (time_s)", "0.002 s apart", "controller.sample_time 0.001"]),
    "lengths in millimetres": (_set(90, 4, "708.4"), 1,
                               [f"row {R + 90}, column E (length_4_m)", "not a strut length", "metres"]),
    "semicolons": ("# exported\ntime_s;length_1_m\n0;0.7\n", 1, ["row 2", "separated by semicolons"]),
    "header only": ("# nothing\n" + ",".join(header(("length", "force"))) + "\n", 1,
                    ["0 data rows", "at least 2 samples"]),
    "empty file": ("# only a comment\n", 1, ["no header row"]),
}
CONFIG_BAD = {
    "unknown key": (config_text(extra="time_tolerence: 1e-3\n"), 2, ["import.yaml:3:1", "time_tolerence", "unknown key"]),
    "missing csv": (config_text("nowhere.csv"), 2, ["import.yaml:2:1: csv: no such file nowhere.csv"]),
    "bad tolerance": (config_text(extra="time_tolerance: 0\n"), 2, ["import.yaml:3", "time_tolerance"]),
    "negative gap": (config_text(extra="max_gap_samples: -1\n"), 2, ["import.yaml:3", "max_gap_samples"]),
}


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory, measured) -> dict[str, tuple[subprocess.CompletedProcess, Path]]:
    """Every bad case run once, concurrently, each in its own folder."""
    jobs = {}
    for name, (change, _, _) in BAD.items():
        folder = folder_with_preset(tmp_path_factory.mktemp("bad"))
        if isinstance(change, str):
            (folder / "run.csv").write_text(change, encoding="utf-8")
        else:
            names, rows = change(header(("length", "force")), table(measured, ("length", "force"))[:200])
            write_csv(folder / "run.csv", names, rows)
        (folder / "import.yaml").write_text(config_text(), encoding="utf-8")
        jobs[name] = folder
    for name, (text, _, _) in CONFIG_BAD.items():
        folder = folder_with_preset(tmp_path_factory.mktemp("badconfig"))
        write_csv(folder / "run.csv", header(("length", "force")), table(measured, ("length", "force"))[:200])
        (folder / "import.yaml").write_text(text, encoding="utf-8")
        jobs[name] = folder
    with ThreadPoolExecutor(max_workers=8) as pool:
        futures = {name: pool.submit(pkmctl, folder, "import-measurements", "import.yaml", "-o", "run.h5")
                   for name, folder in jobs.items()}
        return {name: (future.result(), jobs[name]) for name, future in futures.items()}


@pytest.mark.parametrize("case", list(BAD) + list(CONFIG_BAD))
def test_bad_input(case, bad_runs):
    done, folder = bad_runs[case]
    code, fragments = (BAD.get(case) or CONFIG_BAD[case])[1:]
    lines = done.stderr.strip().splitlines()
    assert done.returncode == code, done.stderr
    assert len(lines) == 1, done.stderr
    assert "Traceback" not in done.stderr
    message = lines[0]
    if case in BAD:
        assert message.startswith("pkmctl: error: run.csv: "), message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"
    assert not (folder / "run.h5").exists()
    assert not list(folder.glob(".*.tmp"))


def test_a_length_outside_the_stroke_is_imported_with_a_warning(tmp_path, measured):
    """A measured motion that crossed a limit happened: the data are imported as measured, and a
    warning names the row, the column and the stroke."""
    folder = folder_with_preset(tmp_path)
    names, rows = header(("length", "force")), table(measured, ("length", "force"))[:200]
    rows[90][4] = "1.2"
    write_csv(folder / "run.csv", names, rows)
    (folder / "import.yaml").write_text(config_text(), encoding="utf-8")
    done = pkmctl(folder, "import-measurements", "import.yaml", "-o", "run.h5")
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    warning = [line for line in done.stderr.splitlines() if "warning" in line]
    assert len(warning) == 1 and f"row {R + 90}, column E (length_4_m)" in warning[0], done.stderr
    assert "outside the stroke [0.5, 1] m" in warning[0] and "imported as measured" in warning[0]
    with h5py.File(folder / "run.h5") as f:
        assert f["measured/lengths"][90, 3] == 1.2
