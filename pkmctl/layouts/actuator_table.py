"""The actuator table (CSV) that `pkmctl identify-actuators` writes (`ActuatorIdentification.table`),
read back for the stages that use it: one row per cylinder 1-6, each estimate and its `_std` in SI
units (the units in the column names); an empty leakage cell is a coefficient the runs could not
tell (NaN)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pkmctl.errors import PkmUserError
from pkmctl.identification.hydraulic import ActuatorIdentification

# (ActuatorIdentification field, CSV column); each also has its `_std` column
COLUMNS = (("flow_gain", "flow_gain_m3_per_s_sqrtPa"), ("bulk_modulus", "bulk_modulus_Pa"),
           ("valve_frequency_hz", "valve_frequency_Hz"), ("null_leakage", "null_leakage_opening"),
           ("internal_leakage", "internal_leakage_m3_per_s_Pa"))
OPTIONAL = ("null_leakage", "internal_leakage")  # may be empty (not identifiable)
STD_FIELDS = {"valve_frequency_hz": "valve_frequency_std"}  # the std field when not `<field>_std`


def read_actuator_table(path: Path) -> ActuatorIdentification:
    """The cylinders of an actuator table at `path`; a missing column, a row count other than 6 or
    a non-positive flow gain, bulk modulus or valve frequency is refused naming the file and column."""
    try:
        table = pd.read_csv(path)
    except (OSError, ValueError, pd.errors.ParserError) as error:
        raise PkmUserError(f"{path}: not an actuator table ({' '.join(str(error).split())[:120]})") from None
    needed = ["cylinder"] + [c + s for _, c in COLUMNS for s in ("", "_std")]
    missing = [c for c in needed if c not in table.columns]
    if missing:
        raise PkmUserError(f"{path}: the actuator table lacks column {missing[0]} (the table `pkmctl "
                           f"identify-actuators` writes has {', '.join(needed)})")
    if list(table["cylinder"]) != [1, 2, 3, 4, 5, 6]:
        raise PkmUserError(f"{path}: column cylinder must hold 1 to 6 in order, got {list(table['cylinder'])}")
    values = {}
    for name, column in COLUMNS:
        for key, col, positive in ((name, column, name not in OPTIONAL), (STD_FIELDS.get(name, f"{name}_std"),
                                                                          f"{column}_std", False)):
            data = pd.to_numeric(table[col], errors="coerce").to_numpy(dtype=float)
            # an empty leakage cell is NaN (not identifiable); every other cell a finite number
            bad = np.isinf(data) if key in OPTIONAL else ~np.isfinite(data)
            bad |= ~(data > 0) if positive else False
            if bad.any():
                row = int(np.argmax(bad))
                raise PkmUserError(f"{path}: column {col}, cylinder {row + 1}: {table[col].iloc[row]!r} is not a "
                                   f"{'positive ' if positive else ''}number")
            values[key] = data
    return ActuatorIdentification(**values, estimates=(), warnings=())
