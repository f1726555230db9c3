"""Content comparison of two artefacts: structure, shapes, units, and values and attributes within
tolerances (provenance and the root's command line ignored unless asked). For golden-file tests in CI.

Two numbers a (first artefact) and b (second) match when |a - b| <= atol + rtol |a|. The
tolerances are one pair for everything, or a tolerance file (`ToleranceFile`, YAML) that gives them
per quantity: by the dataset's units or by its path (`/trials/error_true`, `/design@condition_number`
for an attribute), first matching rule wins. A value that is NaN or Inf in either artefact never
matches: artefacts never hold one.
"""
from __future__ import annotations

import fnmatch
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import h5py
import numpy as np
from pydantic import Field

from pkmctl.artefacts import KIND_VERSIONS, check_plausible_size, open_artefact
from pkmctl.config import Strict
from pkmctl.configio import load_config
from pkmctl.errors import PkmConfigError, PkmUserError

IGNORED_ROOT_ATTRS = ("command_line", "pkmctl_version")
DATASET_ATTRS = ("units", "long_name")  # compared as text, with the dataset
MAX_LISTED = 20
Tolerance = Annotated[float, Field(ge=0)]


class ToleranceRule(Strict):
    """Tolerances of the values whose units or path match (glob patterns, `*` for any text)."""

    units: list[str] = Field(default_factory=list, description="units attributes this rule covers")
    paths: list[str] = Field(default_factory=list, description="/group/dataset or /group@attribute paths")
    rtol: Tolerance | None = Field(None, description="relative tolerance (default: the file's)")
    atol: Tolerance = Field(description="absolute tolerance, in the units of the values")
    why: str = Field("", max_length=500, description="what the tolerance means physically")


class ToleranceFile(Strict):
    """A tolerance file for `pkmctl diff --tolerances`: defaults and rules per quantity."""

    rtol: Tolerance = 1e-9
    atol: Tolerance = 0.0
    rules: list[ToleranceRule] = Field(default_factory=list)


@dataclass(frozen=True)
class Tolerances:
    """The tolerances `diff_artefacts` applies: defaults and rules (first match wins)."""

    rtol: float = 1e-9
    atol: float = 0.0
    rules: tuple[ToleranceRule, ...] = ()

    def __post_init__(self) -> None:
        for name in ("rtol", "atol"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise PkmConfigError(f"command line (--{name}): must be a finite number >= 0 (got {value})")

    @classmethod
    def from_file(cls, path: Path) -> "Tolerances":
        spec = load_config(path, ToleranceFile)
        return cls(spec.rtol, spec.atol, tuple(spec.rules))

    def for_value(self, path: str, units: str = "") -> tuple[float, float]:
        """(rtol, atol) of the dataset or attribute at `path` with `units`."""
        for rule in self.rules:
            if any(fnmatch.fnmatchcase(units, u) for u in rule.units) or \
                    any(fnmatch.fnmatchcase(path, p) for p in rule.paths):
                return (self.rtol if rule.rtol is None else rule.rtol), rule.atol
        return self.rtol, self.atol


def diff_artefacts(a: Path, b: Path, tolerances: Tolerances = Tolerances(), with_provenance: bool = False) -> list[str]:
    """Differences between artefacts `a` and `b`, one line each (empty when they match)."""
    with open_artefact(a, tuple(KIND_VERSIONS)) as fa, open_artefact(b, tuple(KIND_VERSIONS)) as fb:
        kind_a, kind_b = str(fa.attrs["pkmctl_schema"]), str(fb.attrs["pkmctl_schema"])
        if kind_a != kind_b:
            raise PkmUserError(f"{a} is a {kind_a.removeprefix('pkmctl.')} artefact and {b} a "
                               f"{kind_b.removeprefix('pkmctl.')} artefact: different kinds cannot be compared")
        na, nb = _nodes(fa, with_provenance), _nodes(fb, with_provenance)
        lines = [f"{name}: only in {a}" for name in sorted(set(na) - set(nb))]
        lines += [f"{name}: only in {b}" for name in sorted(set(nb) - set(na))]
        for name in sorted(set(na) & set(nb)):
            x, y = na[name], nb[name]
            if isinstance(x, h5py.Dataset) != isinstance(y, h5py.Dataset):
                lines.append(f"{name}: a dataset in one artefact, a group in the other")
                continue
            if isinstance(x, h5py.Dataset):
                lines += _compare_dataset(name, x, y, tolerances)
            lines += _compare_attributes(name, x, y, tolerances, with_provenance)
    return lines


def _nodes(file: h5py.File, with_provenance: bool) -> dict[str, h5py.Group | h5py.Dataset]:
    """Every group and dataset by its absolute path, the root included."""
    found: dict[str, h5py.Group | h5py.Dataset] = {"/": file}

    def visit(name: str, item) -> None:
        if with_provenance or not (name == "provenance" or name.startswith("provenance/")):
            found["/" + name] = item

    file.visititems(visit)
    return found


def _compare_attributes(name: str, x, y, tolerances: Tolerances, with_provenance: bool) -> list[str]:
    skip = set(DATASET_ATTRS if isinstance(x, h5py.Dataset) else ())
    if name == "/" and not with_provenance:
        skip |= set(IGNORED_ROOT_ATTRS)
    lines = []
    prefix = "" if name == "/" else name
    for key in sorted((set(x.attrs) | set(y.attrs)) - skip):
        where = f"{prefix}@{key}"
        if key not in x.attrs or key not in y.attrs:
            lines.append(f"{where}: attribute only in {'the first' if key in x.attrs else 'the second'} artefact")
            continue
        va, vb = np.asarray(x.attrs[key]), np.asarray(y.attrs[key])
        if va.dtype.kind in "biuf" and vb.dtype.kind in "biuf":
            lines += _compare_numbers(where, va, vb, *tolerances.for_value(where))
        elif not np.array_equal(va, vb):
            lines.append(f"{where}: {_show(va)} != {_show(vb)}")
    return lines


def _compare_dataset(name: str, x: h5py.Dataset, y: h5py.Dataset, tolerances: Tolerances) -> list[str]:
    ux, uy = (_text(d.attrs.get("units", "")) for d in (x, y))
    if ux != uy:
        return [f"{name}: units {ux!r} != {uy!r}"]
    if _text(x.attrs.get("long_name", "")) != _text(y.attrs.get("long_name", "")):
        return [f"{name}: long_name differs"]
    if x.shape != y.shape:
        return [f"{name}: shape {x.shape} != {y.shape}"]
    for dataset in (x, y):
        check_plausible_size(dataset.file, name, dataset)
    vx, vy = np.asarray(x[()]), np.asarray(y[()])
    if vx.dtype.kind not in "biuf" or vy.dtype.kind not in "biuf":
        if vx.dtype != vy.dtype:
            return [f"{name}: values of type {vx.dtype} != {vy.dtype}"]
        return [] if np.array_equal(vx, vy) else [f"{name}: {'text' if vx.dtype.kind in 'OSU' else 'values'} differ"]
    return _compare_numbers(name, vx, vy, *tolerances.for_value(name, ux))


def _compare_numbers(where: str, vx: np.ndarray, vy: np.ndarray, rtol: float, atol: float) -> list[str]:
    if vx.shape != vy.shape:
        return [f"{where}: shape {vx.shape} != {vy.shape}"]
    vx, vy = vx.astype(float), vy.astype(float)
    finite = np.isfinite(vx) & np.isfinite(vy)
    with np.errstate(invalid="ignore", over="ignore"):
        close = finite & (np.abs(vx - vy) <= atol + rtol * np.abs(vx))
    if close.all():
        return []
    bad = np.argwhere(~close) if vx.ndim else np.zeros((1, 0), dtype=int)
    first = tuple(int(i) for i in bad[0])
    at = f"index {first}" if first else "value"
    a, b = (vx[first], vy[first]) if first else (vx.item(), vy.item())
    if not finite.all():
        return [f"{where}: {np.count_nonzero(~finite)} of {vx.size} values are NaN or Inf (artefacts never hold "
                f"them); first at {at}: {a:.10g} vs {b:.10g}"]
    return [f"{where}: {len(bad)} of {vx.size} values differ beyond rtol {rtol:g}, atol {atol:g}; first at {at}: "
            f"{a:.10g} != {b:.10g}"]


def _text(value) -> str:
    return value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)


def _show(value) -> str:
    text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    return text if len(text) <= 60 else text[:57] + "..."
