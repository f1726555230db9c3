"""What every layout is made of: a table of fields (dataset, units, long name, shape), written and
read by the same table, and the machine identity every artefact carries."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pkmctl.artefacts import ArtefactWriter, read_attribute, read_dataset
from pkmctl.errors import PkmUserError
from pkmctl.machine.machine import Machine


@dataclass(frozen=True)
class Field:
    """One dataset of a layout: its path in the file (`{name}` fields filled in by the caller), its
    units, a long name, and its shape in sizes (int) or named dimensions (str: "N" samples, "J"
    trials, ...) that every field of one artefact must agree on."""

    path: str
    units: str
    long_name: str
    shape: tuple[int | str, ...]

    def at(self, **names: str) -> str:
        return self.path.format(**names)


Table = Mapping[str, Field]


def write_fields(out: ArtefactWriter, table: Table, values: Mapping[str, np.ndarray], **names: str) -> None:
    """Write `values[key]` as the dataset of `table[key]`, for every key of `values`."""
    for key, value in values.items():
        field = table[key]
        out.dataset(field.at(**names), np.asarray(value), field.units, field.long_name)


def read_field(f, path: Path, field: Field, dims: dict[str, int], **names: str) -> np.ndarray:
    """The field's dataset as real numbers (units checked), its shape checked against `dims`; a named
    dimension not yet in `dims` is taken from this dataset. Raises PkmUserError naming the file."""
    name = field.at(**names)
    array = read_numbers(f, path, name, field.units)
    fixed = [dims.get(d, None) if isinstance(d, str) else d for d in field.shape]
    if array.ndim != len(field.shape) or any(n is not None and n != m for n, m in zip(fixed, array.shape)):
        wanted = "(" + ", ".join("any" if n is None else str(n) for n in fixed) + ")"
        raise PkmUserError(f"{path}: dataset {name!r} has shape {array.shape}, expected {wanted}")
    for d, m in zip(field.shape, array.shape):
        if isinstance(d, str):
            dims.setdefault(d, m)
    return array


def read_fields(f, path: Path, table: Table, dims: dict[str, int] | None = None, keys=None,
                **names: str) -> dict[str, np.ndarray]:
    """`read_field` for each key of `table` (or of `keys`), sharing the named dimensions."""
    dims = {} if dims is None else dims
    return {key: read_field(f, path, table[key], dims, **names) for key in (table if keys is None else keys)}


def read_numbers(f, path: Path, name: str, units: str | None = None) -> np.ndarray:
    """A numeric dataset of an open artefact as float, its units checked when given."""
    array = read_dataset(f, name, units)
    if isinstance(array, str) or array.dtype.kind not in "biuf":
        raise PkmUserError(f"{path}: dataset {name!r} holds {'text' if isinstance(array, str) else array.dtype}, "
                           "expected real numbers")
    return np.asarray(array, dtype=float)


def read_texts(f, path: Path, name: str, count: int | None = None) -> list[str]:
    """A text dataset (B,) of an open artefact, of `count` entries when given."""
    value = read_dataset(f, name)
    if isinstance(value, str) or getattr(value, "dtype", None) is None or value.dtype.kind not in "OUS" \
            or value.ndim != 1:
        raise PkmUserError(f"{path}: dataset {name!r} should hold a list of texts")
    if count is not None and value.shape != (count,):
        raise PkmUserError(f"{path}: dataset {name!r} has shape {value.shape}, expected ({count},)")
    return [v.decode() if isinstance(v, bytes) else str(v) for v in value]


def write_machine_identity(out: ArtefactWriter, machine: Machine) -> None:
    out.attrs("/", machine_name=machine.name, machine_sha256=machine.identity)


def check_machine(path: Path, file, machine: Machine, what: str) -> None:
    """Refuse an artefact (open as `file`) made for another machine (preset) than `machine`."""
    name, sha = (read_attribute(file, key, str, default="") for key in ("machine_name", "machine_sha256"))
    if sha != machine.identity:
        raise PkmUserError(
            f"{path}: this {what} was made for machine {name!r} (preset sha256 {sha[:12]}), but the config "
            f"names machine {machine.name!r} (sha256 {machine.identity[:12]}); remake it with this machine")
