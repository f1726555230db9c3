"""Reader of the measurement CSV logged on a real machine (docs/measurement-csv.md).

The layout: a header with units in the column names (`time_s`, `length_1_m` ... `length_6_m`,
`force_1_N` ... `force_6_N`, optional `command_i_N`, `reference_i_m`, `feedforward_i_N`), `#`
comment lines before it, a decimal point, one row per sample. `read_measurement_csv` returns the
signals as a `MeasurementRecord` (no truth) and what it found as data; every problem in the CSV is a
PkmUserError naming the file, the row (1-based line of the file, as a spreadsheet shows it) and the
column. `pkmctl import-measurements` writes the result as a measurement artefact.

Example (`machine` a `pkmctl.Machine`)::

    from pkmctl.measurement_csv import read_measurement_csv
    data = read_measurement_csv("logs/run1.csv", machine, max_gap_samples=2)
    data.record.time, data.record.lengths, data.missing_samples, data.warnings
"""
from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pkmctl.config import ImportMeasurementsConfig
from pkmctl.errors import PkmUserError
from pkmctl.layouts.measurement import MEASURED, MeasurementRecord
from pkmctl.run_files import note_input
from pkmctl.machine.machine import Machine

__all__ = ["MeasurementCsv", "column_letter", "read_measurement_csv"]

TIME_TOLERANCE = ImportMeasurementsConfig.model_fields["time_tolerance"].default  # relative, the config's default
MAX_GAP_SAMPLES = ImportMeasurementsConfig.model_fields["max_gap_samples"].default  # the config's default


@dataclass(frozen=True)
class Group:
    """Six columns `<prefix>_<i>_<unit>` of a strut signal, stored as `measured/<dataset>`."""

    prefix: str
    unit: str
    dataset: str
    required: bool
    unit_name: str

    def columns(self) -> list[str]:
        return [f"{self.prefix}_{i}_{self.unit}" for i in range(1, 7)]


GROUPS = (
    Group("length", "m", "lengths", True, "metres"),
    Group("force", "N", "forces", True, "newtons"),
    Group("command", "N", "commanded_forces", False, "newtons"),
    Group("reference", "m", "reference_lengths", False, "metres"),
    Group("feedforward", "N", "feedforward", False, "newtons"),
)
TIME = "time_s"
for _group in GROUPS:  # the CSV units are the artefact's (layouts.measurement.MEASURED)
    assert MEASURED[_group.dataset].units == _group.unit, _group
EXPECTED = (f"expected columns: {TIME}, length_1_m ... length_6_m, force_1_N ... force_6_N, and optionally "
            "command_1_N ... command_6_N, reference_1_m ... reference_6_m, feedforward_1_N ... feedforward_6_N "
            "(see docs/measurement-csv.md)")
_NAME = re.compile(r"^(?P<quantity>[A-Za-z]+)(?:_(?P<index>\d+))?(?:_(?P<unit>.*))?$")
_NUMBER = re.compile(r"^[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?$")
_UNUSUAL = re.compile(r"[^0-9eE+\-.,\s\"]")


@dataclass(frozen=True)
class MeasurementCsv:
    """The checked content of a measurement CSV.

    `record`: time (N,) s, lengths (N, 6) m and forces (N, 6) N, and, only where the CSV has their
    columns, commanded_forces (N, 6) N, reference_lengths (N, 6) m and feedforward (N, 6) N; no
    truth. `missing_samples`: samples missing in the gaps of the time column, in total (each gap at
    most `max_gap_samples`). `warnings`: what the data did that the machine's limits do not allow
    (a length outside the stroke, one line per strut naming file, row and column); it happened, so
    the data are kept as measured.
    """

    record: MeasurementRecord
    missing_samples: int
    warnings: tuple[str, ...] = ()


def read_measurement_csv(path: Path | str, machine: Machine, *, time_tolerance: float = TIME_TOLERANCE,
                         max_gap_samples: int = MAX_GAP_SAMPLES) -> MeasurementCsv:
    """Parse and check a measurement CSV (docs/measurement-csv.md) for `machine`; the
    options are the import config's, with its defaults: `time_tolerance` the relative deviation of
    each sample step from the machine's sample time allowed, `max_gap_samples` the missing samples
    allowed in one gap. Raises PkmUserError for a CSV that cannot be used (located by file, row and
    column) and ValueError for an option out of its bounds."""
    if not 0 < time_tolerance < 0.5:
        raise ValueError(f"time_tolerance must be a relative deviation in (0, 0.5), got {time_tolerance!r}")
    if not isinstance(max_gap_samples, (int, np.integer)) or max_gap_samples < 0:
        raise ValueError(f"max_gap_samples must be a whole number >= 0, got {max_gap_samples!r}")
    note_input(Path(path))
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as err:
        raise PkmUserError(f"{path}: not UTF-8 text (byte {err.start}); save the CSV as UTF-8") from None
    except OSError as err:
        raise PkmUserError(f"cannot read {path}: {err.strerror}") from None
    # Rows are what a spreadsheet shows: split at line ends only (str.splitlines also splits at form
    # feeds and Unicode separators, which would shift every row number after them).
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    header_index = next((i for i, line in enumerate(lines) if line.strip() and not line.lstrip().startswith("#")),
                        None)
    if header_index is None:
        raise PkmUserError(f"{path}: no header row (only comments or blank lines); {EXPECTED}")
    header_row = header_index + 1
    names = [cell.strip().strip('"').strip() for cell in next(csv.reader([lines[header_index]]))]
    columns = _check_header(path, header_row, names)
    rows, values = parse_cells(path, lines, header_index, names)
    time = values[:, columns[TIME]]
    missing = _check_time(path, rows, time, columns[TIME], machine, time_tolerance, max_gap_samples)
    signals = {group.dataset: values[:, [columns[name] for name in group.columns()]]
               for group in GROUPS if group.columns()[0] in columns}
    warnings = _check_stroke(path, rows, values, columns, machine)
    return MeasurementCsv(MeasurementRecord(time, **signals), missing, warnings)


def column_letter(index: int) -> str:
    """Spreadsheet letter of the 0-based column `index`: 0 -> A, 25 -> Z, 26 -> AA."""
    letters = ""
    index += 1
    while index:
        index, rest = divmod(index - 1, 26)
        letters = chr(ord("A") + rest) + letters
    return letters


def _where(path: Path, row: int, index: int | None = None, name: str | None = None) -> str:
    if index is None:
        return f"{path}: row {row}"
    return f"{path}: row {row}, column {column_letter(index)} ({name})"


def _check_header(path: Path, row: int, names: list[str]) -> dict[str, int]:
    """The column index of every known name; a PkmUserError for any problem of the header."""
    if len(names) == 1 and (";" in names[0] or "\t" in names[0]):
        separator = "semicolons" if ";" in names[0] else "tabs"
        raise PkmUserError(f"{_where(path, row)}: the header is separated by {separator}; the columns must be "
                           f"separated by commas (and numbers use a decimal point)")
    known = {TIME: ("time", "s", "seconds")}
    for group in GROUPS:
        for i, name in enumerate(group.columns(), start=1):
            known[name] = (f"{group.prefix}_{i}", group.unit, group.unit_name)
    by_quantity = {quantity: (unit, unit_name) for quantity, unit, unit_name in known.values()}
    columns: dict[str, int] = {}
    for index, name in enumerate(names):
        where = _where(path, row, index, name or "empty")
        if not name:
            raise PkmUserError(f"{where}: empty column name in the header; {EXPECTED}")
        if name in columns:
            raise PkmUserError(f"{where}: column {name!r} appears twice (also column "
                               f"{column_letter(columns[name])})")
        if name not in known:
            match = _NAME.match(name)
            quantity = None
            if match:
                quantity = match["quantity"].lower() + (f"_{match['index']}" if match["index"] else "")
            if quantity in by_quantity:
                unit, unit_name = by_quantity[quantity]
                found = f"not {match['unit']}" if match["unit"] else "and the name gives none"
                raise PkmUserError(f"{where}: the unit of {quantity} must be {unit} ({unit_name}), {found}; "
                                   f"name the column {quantity}_{unit}")
            raise PkmUserError(f"{where}: unknown column {name!r}; {EXPECTED}")
        columns[name] = index
    required = [TIME] + [name for group in GROUPS if group.required for name in group.columns()]
    missing = [name for name in required if name not in columns]
    if missing:
        raise PkmUserError(f"{_where(path, row)}: missing column{'s' if len(missing) > 1 else ''} "
                           f"{', '.join(missing)}; {EXPECTED}")
    for group in GROUPS:
        present = [name for name in group.columns() if name in columns]
        if present and len(present) < 6:
            absent = [name for name in group.columns() if name not in columns]
            raise PkmUserError(f"{_where(path, row)}: optional columns {group.prefix}_1_{group.unit} ... "
                               f"{group.prefix}_6_{group.unit} come all six or none; missing {', '.join(absent)}")
    return columns


def parse_cells(path: Path, lines: list[str], header_index: int, names: list[str]
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Row numbers (M,) (1-based lines of the file) and values (M, C) of the data rows."""
    rows: list[int] = []
    cells: list[list[str]] = []
    width = len(names)
    for index in range(header_index + 1, len(lines)):
        line = lines[index]
        if not line.strip():
            continue
        row = index + 1
        if line.lstrip().startswith("#"):
            raise PkmUserError(f"{_where(path, row)}: comment line after the header; comments (#) are allowed "
                               f"only before it")
        record = [cell.strip().strip('"').strip() for cell in next(csv.reader([line]))]
        if len(record) != width:
            hint = (" (a decimal comma? numbers need a decimal point)" if len(record) > width else "")
            raise PkmUserError(f"{_where(path, row)}: {len(record)} cells, but the header has {width} "
                               f"columns{hint}")
        rows.append(row)
        cells.append(record)
    if len(cells) < 2:
        raise PkmUserError(f"{path}: {len(cells)} data row{'s' if len(cells) != 1 else ''} after the header "
                           f"(row {header_index + 1}); at least 2 samples are needed")
    values = None
    try:
        values = np.array(cells, dtype=float)
    except ValueError:
        pass
    # numpy also reads text that is not a number as documented (1_000, other scripts' digits): be strict
    unusual = _UNUSUAL.search("\n".join(lines[header_index + 1:])) is not None
    if values is None or unusual or not np.isfinite(values).all():
        _locate_bad_cell(path, rows, cells, names)
    if values is None or not np.isfinite(values).all():  # pragma: no cover - located above
        raise PkmUserError(f"{path}: a cell holds a value that is not a finite number")
    return np.asarray(rows), values


def _locate_bad_cell(path: Path, rows: list[int], cells: list[list[str]], names: list[str]) -> None:
    """Raise for the first cell that is not a number as documented (none: return)."""
    for row, record in zip(rows, cells):
        for index, cell in enumerate(record):
            where = _where(path, row, index, names[index])
            if _NUMBER.match(cell):
                if not np.isfinite(float(cell)):
                    raise PkmUserError(f"{where}: {cell!r} is beyond the range of a double (about 1.8e308); "
                                       "a measured value must be a finite number")
                continue
            if not cell:
                raise PkmUserError(f"{where}: empty cell; every cell needs a number")
            lowered = cell.lower().lstrip("+-")
            if lowered in ("nan", "na", "n/a", "null", "none"):
                raise PkmUserError(f"{where}: {cell!r} (not a number) where a measured value is required")
            if lowered in ("inf", "infinity"):
                raise PkmUserError(f"{where}: {cell!r} (infinite) where a finite value is required")
            raise PkmUserError(f"{where}: {cell!r} is not a number (write numbers with a decimal point, "
                               f"e.g. 0.6512 or -1.5e-3)")


def _check_time(path: Path, rows: np.ndarray, time: np.ndarray, index: int, machine: Machine,
                tolerance: float, max_gap: int) -> int:
    """Strictly increasing, at the machine's sample time; returns the number of missing samples."""
    h = float(machine.controller.sample_time)
    steps = np.diff(time)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise PkmUserError(f"{_where(path, int(rows[k]), index, TIME)}: time {time[k]:.9g} s is not after "
                           f"{time[k - 1]:.9g} s of row {int(rows[k - 1])}; time must increase from row to row")
    median = float(np.median(steps))
    if abs(median - h) > tolerance * h:
        raise PkmUserError(f"{_where(path, int(rows[0]), index, TIME)}: the samples are {median:.9g} s apart "
                           f"(median step), but machine {machine.name!r} has controller.sample_time {h:g} s")
    multiple = np.rint(steps / h)
    jitter = np.abs(steps - multiple * h) > tolerance * h
    if jitter.any():
        k = int(np.flatnonzero(jitter)[0]) + 1
        raise PkmUserError(f"{_where(path, int(rows[k]), index, TIME)}: the step from row {int(rows[k - 1])} is "
                           f"{steps[k - 1]:.9g} s, not a multiple of the sample time {h:g} s within "
                           f"time_tolerance {tolerance:g} (relative deviation {abs(steps[k - 1] / h - multiple[k - 1]):.3g})")
    gaps = multiple - 1
    over = np.flatnonzero(gaps > max_gap)
    if over.size:
        k = int(over[0]) + 1
        raise PkmUserError(f"{_where(path, int(rows[k]), index, TIME)}: {int(gaps[k - 1])} missing sample"
                           f"{'s' if gaps[k - 1] > 1 else ''} between row {int(rows[k - 1])} ({time[k - 1]:.9g} s) "
                           f"and this row ({time[k]:.9g} s); max_gap_samples allows {max_gap}")
    return int(gaps.sum())


def _check_stroke(path: Path, rows: np.ndarray, values: np.ndarray, columns: dict[str, int],
                  machine: Machine) -> tuple[str, ...]:
    """A length outside the stroke is a warning per strut (a measured motion may cross a limit: the
    data are still data); one outside [stroke min / 2, 2 x stroke max] is not a length of this
    machine in metres (millimetres? another machine?): an error."""
    lo, hi = machine.limits.stroke
    names = GROUPS[0].columns()
    lengths = values[:, [columns[name] for name in names]]
    absurd = (lengths < 0.5 * lo) | (lengths > 2.0 * hi)
    if absurd.any():
        r, strut = (int(x) for x in np.argwhere(absurd)[0])
        name = names[strut]
        raise PkmUserError(f"{_where(path, int(rows[r]), columns[name], name)}: {lengths[r, strut]:.9g} m is not a "
                           f"strut length of machine {machine.name!r} (stroke [{lo:g}, {hi:g}] m); are the lengths in "
                           "metres, and is this the machine's log?")
    found = []
    for strut in np.flatnonzero(((lengths < lo) | (lengths > hi)).any(axis=0)):
        outside = (lengths[:, strut] < lo) | (lengths[:, strut] > hi)
        r, name = int(np.argmax(outside)), names[strut]
        found.append(f"{_where(path, int(rows[r]), columns[name], name)}: {lengths[r, strut]:.9g} m is outside the "
                     f"stroke [{lo:g}, {hi:g}] m of machine {machine.name!r} ({int(outside.sum())} samples of strut "
                     f"{strut + 1}); imported as measured")
    return tuple(found)
