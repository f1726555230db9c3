"""Writer of the controller CSV: what pkmctl gives a real machine's controller to play
(docs/controller-csv.md).

Columns, units in the names: `time_s`, then `correction_1_m` ... `correction_6_m` (to add to the
controller's own strut reference) or `reference_1_m` ... `reference_6_m` (the whole corrected
reference), optionally `feedforward_1_N` ... `feedforward_6_N`; `#` comment lines before the header say
what the file is, for which design and trial, and at which sample time. Every number is written with
17 significant digits, so that it reads back as the same double. At a sample time other than the
design's, each column is resampled (`control.resampling`: low-pass filtered first when the controller
is slower, then a cubic spline through the design's samples), and the header says so.
"""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from pkmctl.artefacts import atomic_write_bytes
from pkmctl.control.resampling import resampled
from pkmctl.errors import PkmUserError

SIGNALS = {"correction": "m", "reference": "m", "feedforward": "N"}


def controller_text(time: np.ndarray, signals: dict[str, np.ndarray], comments: list[str],
                    sample_time: float | None = None, name: str = "the controller CSV") -> str:
    """The CSV text: `signals` by kind ("correction" or "reference", and optionally "feedforward"),
    each (N, 6) at the design's times (N,) s, resampled to `sample_time` s when given; `name` is
    what a refusal calls the file."""
    if sum(kind in signals for kind in ("correction", "reference")) != 1:
        raise ValueError("give a correction or a reference, not both")
    names, columns = ["time_s"], []
    for kind in ("correction", "reference", "feedforward"):
        if kind in signals:
            names += [f"{kind}_{i}_{SIGNALS[kind]}" for i in range(1, 7)]
            columns.append(np.asarray(signals[kind], dtype=float))
    values = np.concatenate(columns, axis=1)
    if not np.isfinite(values).all():
        n, column = (int(i) for i in np.argwhere(~np.isfinite(values))[0])
        raise PkmUserError(f"{name}: refusing to write a controller CSV with NaN or Inf values (first at sample {n}, "
                           f"{names[1 + column]}: {values[n, column]}); nothing was written")
    design_h = float(np.median(np.diff(time)))
    grid, values, note = resampled(time, values, design_h if sample_time is None else sample_time)
    lines = [f"# {line}" for line in comments] + ([f"# {note}"] if note else [])
    lines.append(f"# sample time {float(np.median(np.diff(grid))):.9g} s, {len(grid)} samples")
    out = io.StringIO()
    out.write("\n".join(lines) + "\n" + ",".join(names) + "\n")
    np.savetxt(out, np.column_stack([grid, values]), fmt="%.17g", delimiter=",")
    return out.getvalue()


def write_controller_csv(path: Path, time: np.ndarray, signals: dict[str, np.ndarray], comments: list[str],
                         sample_time: float | None = None) -> None:
    """Write the controller CSV atomically (inside an open output group, with the other outputs)."""
    atomic_write_bytes(Path(path), controller_text(time, signals, comments, sample_time, str(path)).encode("utf-8"))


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
