"""The report's figure and table of a sweep (`pkmctl sweep`'s table.h5, named by the report config's
`sweeps`): a Monte Carlo of identifications (a normalised-error figure in the table) as the
normalised errors of every finished point per base parameter with the 3-sigma band and their RMS
per parameter; any other sweep as each figure column of its table against the varied key with the
most numeric values, one line per combination of the other keys. Lengths are plotted in um,
everything else in the table's SI unit; every series plotted is also the figure's data, in SI
units, with the table dataset it comes from."""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pkmctl.layouts.sweep import SweepTableData
from pkmctl.errors import PkmUserError
from pkmctl.report.figures import MAX_LINES, ReportFigure, Series, _figure, _grid
from pkmctl.report.tables import Table

UM = 1e6
MAX_PANELS = 6  # figure columns drawn; the table.csv holds them all
COVERAGE = 0.98  # fraction within 3 sigma expected of an honest uncertainty (0.997 in theory)
RMS_BAND = (0.75, 1.33)  # RMS of the normalised errors expected of an honest uncertainty


@dataclass(frozen=True)
class SweepRun:
    """One sweep the report shows: its folder (or table) as the report config writes it, and its table."""

    path: Path
    table: SweepTableData

    @property
    def title(self) -> str:
        folder = self.path.parent if self.path.name == "table.h5" else self.path
        return f"Sweep {folder.name}"


def sweep_figure(run: SweepRun, name: str) -> ReportFigure:
    """The figure of one sweep's table (see the module's docstring)."""
    t = run.table
    if t.summaries:
        return _monte_carlo_figure(run, name, next(iter(t.summaries)))
    return _grid_figure(run, name)


def sweep_summary_table(run: SweepRun, name: str) -> Table:
    """The short table of one sweep: its normalised-error summary (overall, and the parameters
    outside the honest bounds), or the smallest, median and largest value of each figure column."""
    t = run.table
    done, failed = int(t.done.sum()), int((t.status == "failed").sum())
    counts = f"{done} of {len(t.point)} points finished, {failed} failed"
    first = next((f"; first failure: point {int(p)}: {m}" for p, s, m in zip(t.point, t.status, t.message)
                  if s == "failed"), "")
    if t.summaries:
        figure = next(iter(t.summaries))
        s = t.summaries[figure]
        rows = []
        for k, parameter in enumerate(s["parameter"]):
            coverage, rms = float(s["within_3_sigma_fraction"][k]), float(s["normalised_error_rms"][k])
            outside = coverage < COVERAGE or not RMS_BAND[0] <= rms <= RMS_BAND[1]
            if parameter == "overall" or outside:
                rows.append([str(parameter), int(s["points"][k]), 100 * coverage, rms,
                             "yes" if outside else "no"])
        rows.sort(key=lambda row: row[0] != "overall")
        return Table(name, f"{run.title}: normalised errors ({figure})",
                     ["parameter", "points", "within 3 sigma [%]", "RMS of (estimate - truth)/sigma [1]",
                      "outside the honest bounds"], rows,
                     f"{run.path}: {counts}{first}. Overall, then every base parameter whose fraction within "
                     f"3 sigma is below {100 * COVERAGE:g} % or whose RMS is outside [{RMS_BAND[0]}, {RMS_BAND[1]}] "
                     "(all parameters: <figure>_summary.csv beside the table).")
    rows = []
    for column in _columns(t):
        values, unit = t.figures[column]
        shown, scale = _shown_unit(unit)
        finished = values[t.done]
        if not len(finished):
            continue
        best = int(np.argmin(np.where(t.done, values, np.inf)))
        rows.append([column, shown, scale * float(finished.min()), scale * float(np.median(finished)),
                     scale * float(finished.max()), _point_label(t, best)])
    return Table(name, f"{run.title}: figures over the points",
                 ["figure", "unit", "smallest", "median", "largest", "point of the smallest"], rows,
                 f"{run.path}: {counts}{first}. Over the finished points; every point's values are in table.csv "
                 "beside the table.")


def _monte_carlo_figure(run: SweepRun, name: str, figure: str) -> ReportFigure:
    t = run.table
    summary = t.summaries[figure]
    parameters = [str(p) for p in summary["parameter"] if p != "overall"]
    columns = [f"{figure}_{p}_1" for p in parameters]
    missing = [c for c in columns if c not in t.figures]
    if missing:
        raise PkmUserError(f"{t.path}: dataset 'figures/{missing[0]}' is missing; the summary "
                           f"{figure!r} lists parameter {missing[0][len(figure) + 1:-2]!r}")
    z = np.array([t.figures[c][0] for c in columns]).T[t.done]  # (points done, B)
    fig, (top, bottom) = _figure(2, 1, width=10.0, height=3.0)
    x = np.arange(len(parameters))
    for k in range(len(parameters)):
        top.plot(np.full(len(z), x[k]) + _jitter(len(z)), z[:, k], ".", color="C0", ms=3, alpha=0.5)
    top.axhspan(-3, 3, color="C2", alpha=0.12, zorder=0, label="within 3 sigma")
    top.axhline(0, color="k", lw=0.6)
    top.set_ylabel("(estimate - truth) / sigma [1]")
    top.set_xticks(x, parameters, rotation=90, fontsize=6)
    top.legend(loc="upper right", fontsize=7)
    rms = summary["normalised_error_rms"][:len(parameters)].astype(float)
    bottom.bar(x, rms, color="C0")
    bottom.axhspan(*RMS_BAND, color="C2", alpha=0.12, zorder=3, label=f"[{RMS_BAND[0]}, {RMS_BAND[1]}]")
    bottom.axhline(1, color="k", lw=0.6)
    bottom.set_ylabel("RMS of the normalised error [1]")
    bottom.set_xticks(x, parameters, rotation=90, fontsize=6)
    bottom.legend(loc="upper right", fontsize=7)
    k_all = list(summary["parameter"]).index("overall")
    caption = (f"{run.path}: the normalised error of every base parameter in each of the {len(z)} finished points "
               f"(dots; band: within 3 sigma) and its RMS per parameter (band: [{RMS_BAND[0]}, {RMS_BAND[1]}]); "
               f"overall {100 * float(summary['within_3_sigma_fraction'][k_all]):.1f} % within 3 sigma, RMS "
               f"{float(summary['normalised_error_rms'][k_all]):.3f}.")
    source = f"{run.path}:"
    data = {"done": Series(t.done.astype(np.uint8), "1", f"{source}done"),
            "normalised_error": Series(np.array([t.figures[c][0] for c in columns]).T, "1",
                                       f"{source}figures/{figure}_<parameter>_1 (points x parameters, 0 where not done)"),
            "normalised_error_rms": Series(rms, "1", f"{source}summaries/{figure}/normalised_error_rms"),
            "within_3_sigma_fraction": Series(summary["within_3_sigma_fraction"][:len(parameters)].astype(float), "1",
                                              f"{source}summaries/{figure}/within_3_sigma_fraction")}
    return ReportFigure(name, f"{run.title}: normalised errors", caption, fig, data)


def _grid_figure(run: SweepRun, name: str) -> ReportFigure:
    t = run.table
    columns = _columns(t)
    x_key, x = _x_axis(t)
    lines = _lines(t, x_key)
    # at most MAX_LINES lines in an axes, as in every figure of the report: more are split evenly
    # over panels side by side
    parts = -(-len(lines) // MAX_LINES)
    size = -(-len(lines) // parts)
    chunks = [list(range(k, min(k + size, len(lines)))) for k in range(0, len(lines), size)]
    panels = [(column, chunk) for column in columns for chunk in chunks]
    fig, axes = _grid(max(len(panels), 1), 2.6)
    data = {"done": Series(t.done.astype(np.uint8), "1", f"{run.path}:done"),
            "x": Series(x, "1", f"{run.path}:point") if x_key is None else  # a key's value as written
            Series(np.array([str(v) for v in t.keys[x_key]]), "", f"{run.path}:keys/{x_key}")}
    for ax, (column, chunk) in zip(axes, panels):
        values, unit = t.figures[column]
        shown, scale = _shown_unit(unit)
        for k in chunk:
            label, members = lines[k]
            chosen = members[t.done[members]]
            order = chosen[np.argsort(x[chosen], kind="stable")]
            ax.plot(x[order], scale * values[order], "o-", ms=3, color=f"C{k % 10}", label=label or None)
        ax.set_ylabel(f"{column} [{shown}]", fontsize=8)
        ax.set_xlabel("point" if x_key is None else x_key, fontsize=8)
        if lines[0][0]:
            ax.legend(fontsize=6, loc="best")
        data[column] = Series(values, unit, f"{run.path}:figures/{column} (0 where not done)")
    failed = int((t.status == "failed").sum())
    more = f"; the first {MAX_PANELS} of {len(t.figures)} figure columns" if len(t.figures) > MAX_PANELS else ""
    caption = (f"{run.path}: each figure column of the table over "
               + ("the points" if x_key is None else x_key)
               + (", one line per value of the other keys" if lines and lines[0][0] else "")
               + (f" ({len(chunks)} panels per column, at most {MAX_LINES} lines each)" if len(chunks) > 1 else "")
               + f"; {int(t.done.sum())} of {len(t.point)} points finished"
               + (f", {failed} failed (not drawn)" if failed else "") + more + ".")
    return ReportFigure(name, f"{run.title}: figures over its points", caption, fig, data)


def _jitter(n: int) -> np.ndarray:
    """Fixed horizontal offsets (the same every time) that spread n dots over +-0.3."""
    return np.linspace(-0.3, 0.3, n) if n > 1 else np.zeros(n)


def _columns(t: SweepTableData) -> list[str]:
    return list(t.figures)[:MAX_PANELS]


def _shown_unit(unit: str) -> tuple[str, float]:
    """The unit a value is shown in and the factor from SI: lengths in um."""
    return ("um", UM) if unit == "m" else (unit or "1", 1.0)


def _number(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        return None
    return value if np.isfinite(value) else None


def _x_axis(t: SweepTableData) -> tuple[str | None, np.ndarray]:
    """The varied key with the most distinct numeric values and each point's value of it, or None
    and the point index if no key is numeric."""
    numeric = {key: [_number(str(v)) for v in values] for key, values in t.keys.items()}
    numeric = {key: v for key, v in numeric.items() if all(x is not None for x in v) and len(set(v)) > 1}
    if not numeric:
        return None, t.point.astype(float)
    key = max(numeric, key=lambda k: (len(set(numeric[k])), k))
    return key, np.array(numeric[key], dtype=float)


def _lines(t: SweepTableData, x_key: str | None) -> list[tuple[str, np.ndarray]]:
    """The points grouped by their values of the other varied keys: (label, point positions)."""
    others = [k for k in t.keys if k != x_key and len(set(t.keys[k])) > 1]
    groups: dict[str, list[int]] = {}
    for i in range(len(t.point)):
        label = ", ".join(f"{k}={_short(str(t.keys[k][i]))}" for k in others)
        groups.setdefault(label, []).append(i)
    return [(label, np.array(members)) for label, members in groups.items()]


def _short(text: str) -> str:
    """A key's value for a legend: a mapping by its `kind` (and `design`), else its text, at most 30 characters."""
    try:
        value = json.loads(text)
    except ValueError:
        value = text
    if isinstance(value, dict) and "kind" in value:
        text = "/".join(str(value[k]) for k in ("kind", "design") if k in value)
    return text if len(text) <= 30 else text[:29] + "…"


def _point_label(t: SweepTableData, i: int) -> str:
    keys = ", ".join(f"{k}={_short(str(v[i]))}" for k, v in t.keys.items())
    return f"{int(t.point[i])}" + (f" ({keys})" if keys else "")


def sweep_figures(sweeps: list[SweepRun]) -> list[ReportFigure]:
    """The figure of every sweep, named sweep_1, sweep_2, ... in the report config's order."""
    return [sweep_figure(run, f"sweep_{k + 1}") for k, run in enumerate(sweeps)]


def sweep_tables(sweeps: list[SweepRun]) -> list[Table]:
    """The short table of every sweep, named as its figure."""
    return [sweep_summary_table(run, f"sweep_{k + 1}") for k, run in enumerate(sweeps)]
