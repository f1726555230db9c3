"""Writer of the controller CSV: what pkmctl gives a real machine's controller to play
(docs/controller-csv.md).

Columns, units in the names: `time_s`, then `correction_1_m` ... `correction_6_m` (to add to the
controller's own strut reference) or `reference_1_m` ... `reference_6_m` (the whole corrected
reference), optionally `feedforward_1_N` ... `feedforward_6_N`; `#` comment lines before the header say
what the file is, for which design and trial, and at which sample time. Every number is written with
17 significant digits, so that it reads back as the same double. At a sample time other than the
design's, each column is resampled by a cubic spline through the design's samples (not-a-knot ends),
and the header says so.
"""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from pkmctl.artefacts import atomic_write_bytes
from pkmctl.errors import PkmUserError

SIGNALS = {"correction": "m", "reference": "m", "feedforward": "N"}


def resampled(time: np.ndarray, values: np.ndarray, sample_time: float) -> tuple[np.ndarray, np.ndarray]:
    """time (N,) s and values (N, k) on the grid of `sample_time` s from time[0] to no later than
    time[-1], by a cubic spline (the values themselves where the grids agree)."""
    h = float(np.median(np.diff(time)))
    if abs(sample_time - h) <= 1e-9 * h:
        return time, values
    from scipy.interpolate import CubicSpline

    grid = time[0] + sample_time * np.arange(int(np.floor((time[-1] - time[0]) / sample_time + 1e-9)) + 1)
    return grid, CubicSpline(time, values, axis=0)(grid)


def controller_text(time: np.ndarray, signals: dict[str, np.ndarray], comments: list[str],
                    sample_time: float | None = None) -> str:
    """The CSV text: `signals` by kind ("correction" or "reference", and optionally "feedforward"),
    each (N, 6) at the design's times (N,) s, resampled to `sample_time` s when given."""
    if sum(kind in signals for kind in ("correction", "reference")) != 1:
        raise ValueError("give a correction or a reference, not both")
    names, columns = ["time_s"], []
    for kind in ("correction", "reference", "feedforward"):
        if kind in signals:
            names += [f"{kind}_{i}_{SIGNALS[kind]}" for i in range(1, 7)]
            columns.append(np.asarray(signals[kind], dtype=float))
    values = np.concatenate(columns, axis=1)
    if not np.isfinite(values).all():
        raise PkmUserError("refusing to write a controller CSV with NaN or Inf values")
    design_h = float(np.median(np.diff(time)))
    grid, values = resampled(time, values, design_h if sample_time is None else sample_time)
    lines = [f"# {line}" for line in comments]
    if len(grid) != len(time) or sample_time is not None and abs(sample_time - design_h) > 1e-9 * design_h:
        lines.append(f"# resampled from the design's sample time {design_h:.9g} s to {sample_time:.9g} s "
                     "(cubic spline through the design's samples)")
    lines.append(f"# sample time {float(np.median(np.diff(grid))):.9g} s, {len(grid)} samples")
    out = io.StringIO()
    out.write("\n".join(lines) + "\n" + ",".join(names) + "\n")
    np.savetxt(out, np.column_stack([grid, values]), fmt="%.17g", delimiter=",")
    return out.getvalue()


def write_controller_csv(path: Path, time: np.ndarray, signals: dict[str, np.ndarray], comments: list[str],
                         sample_time: float | None = None) -> None:
    """Write the controller CSV atomically (inside an open output group, with the other outputs)."""
    atomic_write_bytes(Path(path), controller_text(time, signals, comments, sample_time).encode("utf-8"))


def read_controller_csv(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """time (N,) s and the signals (N, 6) by kind of a controller CSV that pkmctl wrote (for a
    controller, or a simulator standing in for one)."""
    text = Path(path).read_text(encoding="utf-8")
    lines = [line for line in text.splitlines() if line.strip() and not line.startswith("#")]
    names = lines[0].split(",")
    data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    kinds = {name.rsplit("_", 2)[0] for name in names[1:]}
    return data[:, 0], {kind: data[:, [names.index(f"{kind}_{i}_{SIGNALS[kind]}") for i in range(1, 7)]]
                        for kind in kinds}
