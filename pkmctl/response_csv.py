"""Reader of a 6 x 6 closed-loop response measured elsewhere (docs/controller-csv.md, "A response
from elsewhere"): `#` comments before a header, then one row per frequency with the columns
`frequency_Hz` and, for every output o and input i (struts 1-6), `G_o_i_real_m_per_m`,
`G_o_i_imag_m_per_m` and `coherence_o_i_1` (0 to 1); a first row at 0 Hz holds G(0) (imaginary parts 0),
which the phase-lead design takes its gain from. Errors name the file, row and column.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pkmctl.control.response import FrequencyResponse
from pkmctl.errors import PkmUserError
from pkmctl.machine.machine import Machine
from pkmctl.measurement_csv import parse_cells, column_letter
from pkmctl.run_files import note_input

K = 6
PARTS = ("G_{o}_{i}_real_m_per_m", "G_{o}_{i}_imag_m_per_m", "coherence_{o}_{i}_1")
COLUMNS = ["frequency_Hz"] + [part.format(o=o, i=i) for o in range(1, K + 1) for i in range(1, K + 1) for part in PARTS]


def read_response_csv(path: Path, machine: Machine) -> FrequencyResponse:
    """The response (F, 6, 6) (output, input) of the CSV, at the machine's sample time; no multisine data."""
    note_input(Path(path))
    try:
        lines = Path(path).read_text(encoding="utf-8-sig").replace("\r\n", "\n").split("\n")
    except (OSError, UnicodeDecodeError) as err:
        raise PkmUserError(f"cannot read {path} as UTF-8 text: {err}") from None
    header = next((k for k, line in enumerate(lines) if line.strip() and not line.lstrip().startswith("#")), None)
    if header is None:
        raise PkmUserError(f"{path}: no header row; expected columns frequency_Hz, G_1_1_real_m_per_m, ...")
    names = [cell.strip().strip('"') for cell in lines[header].split(",")]
    missing, unknown = [c for c in COLUMNS if c not in names], [c for c in names if c not in COLUMNS]
    if missing or unknown or len(set(names)) != len(names):
        raise PkmUserError(f"{path}: row {header + 1}: the header must name frequency_Hz and, for every output o and "
                           f"input i of 1-6, G_o_i_real_m_per_m, G_o_i_imag_m_per_m and coherence_o_i_1, once each"
                           + (f"; missing {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}" if missing else "")
                           + (f"; unknown {', '.join(unknown[:4])}" if unknown else ""))
    rows, values = parse_cells(path, lines, header, names)
    column = {name: values[:, names.index(name)] for name in COLUMNS}
    freqs = column["frequency_Hz"]
    nyquist = 0.5 / machine.controller.sample_time
    bad = np.flatnonzero((freqs < 0) | (freqs >= nyquist) | np.r_[False, np.diff(freqs) <= 0])
    if bad.size:
        k = int(bad[0])
        raise PkmUserError(f"{path}: row {rows[k]}, column {column_letter(names.index('frequency_Hz'))} (frequency_Hz): "
                           f"{freqs[k]:g} Hz; frequencies must increase and lie in [0, {nyquist:g}) Hz, the Nyquist "
                           f"frequency of machine {machine.name!r}")
    grid = np.array([[[column[part.format(o=o, i=i)] for i in range(1, K + 1)] for o in range(1, K + 1)]
                     for part in PARTS])  # (3, 6, 6, F)
    if freqs[0] == 0:  # G(0) of a real plant is real: an imaginary part there is a mistake, not a phase
        imag = np.abs(grid[1][..., 0])
        wrong = np.argwhere(imag > 1e-9 * np.maximum(np.abs(grid[0][..., 0]), 1.0))
        if wrong.size:
            o, i = (int(v) for v in wrong[0])
            name = PARTS[1].format(o=o + 1, i=i + 1)
            raise PkmUserError(f"{path}: row {rows[0]}, column {column_letter(names.index(name))} ({name}): "
                               f"{grid[1][o, i, 0]:g} at 0 Hz; G(0) is real, its imaginary part must be 0")
    coherence = np.moveaxis(grid[2], -1, 0)
    outside = np.argwhere((coherence < 0) | (coherence > 1))
    if outside.size:
        f, o, i = (int(v) for v in outside[0])
        name = PARTS[2].format(o=o + 1, i=i + 1)
        raise PkmUserError(f"{path}: row {rows[f]}, column {column_letter(names.index(name))} ({name}): "
                           f"{coherence[f, o, i]:g}; a coherence lies in [0, 1]")
    return FrequencyResponse(freqs, np.moveaxis(grid[0] + 1j * grid[1], -1, 0), coherence, np.zeros(0), np.zeros(0),
                             float(machine.controller.sample_time))
