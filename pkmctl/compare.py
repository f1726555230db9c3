"""Content comparison of two artefacts: structure, shapes, units and values within tolerances
(provenance and the root's command line ignored unless asked). For golden-file tests in CI."""
from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from pkmctl.artefacts import KIND_VERSIONS, open_artefact
from pkmctl.errors import PkmUserError

IGNORED_ROOT_ATTRS = ("command_line", "pkmctl_version")
MAX_LISTED = 20


def _items(file: h5py.File, with_provenance: bool) -> dict[str, h5py.Dataset]:
    found: dict[str, h5py.Dataset] = {}

    def visit(name: str, item) -> None:
        if isinstance(item, h5py.Dataset) and (with_provenance or not name.startswith("provenance")):
            found[name] = item

    file.visititems(visit)
    return found


def diff_artefacts(a: Path, b: Path, rtol: float = 1e-9, atol: float = 0.0,
                   with_provenance: bool = False) -> list[str]:
    """Differences between artefacts `a` and `b`, one line each (empty when they match)."""
    with open_artefact(a, tuple(KIND_VERSIONS)) as fa, open_artefact(b, tuple(KIND_VERSIONS)) as fb:
        kind_a, kind_b = str(fa.attrs["pkmctl_schema"]), str(fb.attrs["pkmctl_schema"])
        if kind_a != kind_b:
            raise PkmUserError(f"{a} is a {kind_a.removeprefix('pkmctl.')} artefact and {b} a "
                               f"{kind_b.removeprefix('pkmctl.')} artefact: different kinds cannot be compared")
        lines = []
        for key in sorted(set(fa.attrs) | set(fb.attrs)):
            if key in IGNORED_ROOT_ATTRS and not with_provenance:
                continue
            va, vb = fa.attrs.get(key), fb.attrs.get(key)
            if not _equal_values(va, vb, rtol, atol):
                lines.append(f"root attribute {key}: {_show(va)} != {_show(vb)}")
        da, db = _items(fa, with_provenance), _items(fb, with_provenance)
        for name in sorted(set(da) - set(db)):
            lines.append(f"/{name}: only in {a}")
        for name in sorted(set(db) - set(da)):
            lines.append(f"/{name}: only in {b}")
        for name in sorted(set(da) & set(db)):
            lines += _compare_dataset(name, da[name], db[name], rtol, atol)
    return lines


def _compare_dataset(name: str, x: h5py.Dataset, y: h5py.Dataset, rtol: float, atol: float) -> list[str]:
    ux, uy = x.attrs.get("units", ""), y.attrs.get("units", "")
    if str(ux) != str(uy):
        return [f"/{name}: units {ux!r} != {uy!r}"]
    if x.shape != y.shape:
        return [f"/{name}: shape {x.shape} != {y.shape}"]
    vx, vy = x[()], y[()]
    if h5py.check_string_dtype(x.dtype) or np.asarray(vx).dtype.kind in "OSU":
        return [] if np.array_equal(np.asarray(vx), np.asarray(vy)) else [f"/{name}: text differs"]
    vx, vy = np.asarray(vx, dtype=float), np.asarray(vy, dtype=float)
    close = np.isclose(vx, vy, rtol=rtol, atol=atol, equal_nan=True)
    if close.all():
        return []
    bad = np.argwhere(~close) if vx.ndim else np.zeros((1, 0), dtype=int)
    first = tuple(int(i) for i in bad[0])
    where = f"index {first}" if first else "value"
    return [f"/{name}: {len(bad)} of {vx.size} values differ beyond rtol {rtol:g}, atol {atol:g}; first at {where}: "
            f"{vx[first] if first else vx.item():.10g} != {vy[first] if first else vy.item():.10g}"]


def _equal_values(a, b, rtol: float, atol: float) -> bool:
    if a is None or b is None:
        return a is b
    try:
        return bool(np.allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float), rtol=rtol, atol=atol))
    except (TypeError, ValueError):
        return np.array_equal(np.asarray(a), np.asarray(b))


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
