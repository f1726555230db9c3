"""The report's figures (after the paper's Figures 5-15), each with the data it plots.

Figures are drawn on `matplotlib.figure.Figure` objects (no pyplot, so no global state); every
series drawn is also returned, in SI units, with the artefact dataset it comes from, so that the
report's `figure_data.h5` holds exactly what each figure shows."""
from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

# matplotlib's one-time font-cache notice is not the user's business (one line per message on stderr)
logging.getLogger("matplotlib").setLevel(logging.ERROR)
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402
from matplotlib.ticker import FuncFormatter, MaxNLocator  # noqa: E402

from pkmctl.control.frequency import zero_phase_lowpass
from pkmctl.control.spectrum import periodogram
from pkmctl.report.criteria import floor_psd
from pkmctl.control.laws import label as law_label
from pkmctl.report.sources import LOOPS, Campaign, LearningRun

UM = 1e6  # m -> um for the axes
VARIANTS = {"pd": "PD only", "rigid_body": "PD + rigid-body feedforward",
            "rigid_body_friction": "PD + rigid-body and friction feedforward",
            "nominal": "PD + nominal (CAD) feedforward", "exact": "PD + exact-parameter feedforward"}
STRUTS = range(6)


@dataclass
class Series:
    """One plotted array (SI units) and where it comes from: `artefact:dataset[selection]`, the
    artefact's path as the report config writes it (relative to the config)."""

    values: np.ndarray
    units: str
    source: str


@dataclass
class ReportFigure:
    """A figure, its file stem, title, caption, and the series it draws."""

    name: str
    title: str
    caption: str
    figure: Figure
    data: dict[str, Series] = field(default_factory=dict)


def _figure(rows: int, cols: int, width: float = 10.0, height: float = 2.4) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(width, height * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False).ravel())
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig, axes


def _grid(n: int, height: float) -> tuple[Figure, np.ndarray]:
    """n panels, two per row; panels beyond n are hidden."""
    cols = min(n, 2)
    fig, axes = _figure(-(-n // cols), cols, width=5.0 * cols, height=height)
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes[:n]


def excitation(c: Campaign) -> ReportFigure:
    """Figure 5: the optimised excitation trajectory, pose and strut lengths over time."""
    t, pose, lengths = c.excitation.time, c.excitation.pose, c.excitation.lengths
    fig, (a1, a2, a3) = _figure(3, 1)
    for k, name in enumerate("xyz"):
        a1.plot(t, 1e3 * (pose[:, k] - pose[0, k]), label=name)
    for k, name in enumerate(("roll", "pitch", "yaw")):
        a2.plot(t, np.degrees(pose[:, 3 + k] - pose[0, 3 + k]), label=name)
    for i in STRUTS:
        a3.plot(t, 1e3 * lengths[:, i], label=f"strut {i + 1}")
    a1.set_ylabel("position from start [mm]")
    a2.set_ylabel("angle from start [deg]")
    a3.set_ylabel("strut length [mm]")
    a3.set_xlabel("time [s]")
    for ax in (a1, a2, a3):
        ax.legend(loc="upper right", ncol=6, fontsize=7)
    path = c.config.excitation.trajectory
    cond = c.excitation_attrs.get("condition_number")
    caption = "Excitation trajectory: platform pose relative to its start and the strut lengths."
    if cond is not None:
        caption += f" Condition number of the scaled base regressor: {cond:.4g}."
    return ReportFigure("excitation", "Excitation trajectory", caption, fig, {
        "time": Series(t, "s", f"{path}:time"), "pose": Series(pose, "m, m, m, rad, rad, rad", f"{path}:pose"),
        "lengths": Series(lengths, "m", f"{path}:lengths")})


WINDOW_S = 0.5       # the raw forces are shown over this window [s], short enough to see the model follow
LOWPASS_HZ = 10.0    # the low-passed comparison: zero-phase Butterworth at this cutoff [Hz]
MODELS = (("measured", "measured", dict(lw=0.6, color="0.5")), ("identified", "identified model", dict(lw=1.0)),
          ("nominal", "nominal (CAD) model", dict(lw=0.8, ls="--")))


def _window(time: np.ndarray) -> np.ndarray:
    """The samples (N,) bool of a WINDOW_S window centred on the middle of `time` (N,) s."""
    middle = 0.5 * (time[0] + time[-1])
    return np.abs(time - middle) <= 0.5 * WINDOW_S


def validation_forces(c: Campaign) -> ReportFigure | None:
    """Measured against modelled strut forces on the validation motion: raw over a short window, and
    low-passed over the whole motion (the window shaded), per actuator."""
    p = c.parameters
    if p.validation is None:
        return None
    v = p.validation
    dt = float(v.time[1] - v.time[0])
    raw = {key: getattr(v, key) for key, _, _ in MODELS}
    low = {key: zero_phase_lowpass(x, LOWPASS_HZ, dt) for key, x in raw.items()}
    window = _window(v.time)
    fig, axes = _figure(6, 2, height=1.9)
    for i in STRUTS:
        a_raw, a_low = axes[2 * i], axes[2 * i + 1]
        for key, label, style in MODELS:
            a_raw.plot(v.time[window], raw[key][window, i], label=label, **style)
            a_low.plot(v.time, low[key][:, i], label=label, **style)
        a_low.axvspan(v.time[window][0], v.time[window][-1], color="0.9", zorder=0)
        a_raw.set_title(f"actuator {i + 1}, raw, {WINDOW_S:g} s", fontsize=9)
        a_low.set_title(f"actuator {i + 1}, low-passed at {LOWPASS_HZ:g} Hz, whole motion", fontsize=9)
        a_raw.set_ylabel("force [N]")
    for ax in axes[-2:]:
        ax.set_xlabel("time [s]")
    axes[0].legend(fontsize=7)
    src = c.config.parameters
    data = {"time": Series(v.time, "s", f"{src}:validation/0/time")}
    data.update({key: Series(raw[key], "N", f"{src}:validation/0/{key}_forces") for key, _, _ in MODELS})
    data.update({f"{key}_lowpassed": Series(low[key], "N", f"{src}:validation/0/{key}_forces, zero-phase "
                                            f"Butterworth {LOWPASS_HZ:g} Hz") for key, _, _ in MODELS})
    return ReportFigure("validation_forces", "Validation: measured and modelled forces",
                        f"Strut forces on the validation motion ({v.label}), measured and predicted by the identified "
                        f"and by the nominal model. Left: raw, over {WINDOW_S:g} s in the middle of the motion; right: "
                        f"all three low-passed (zero-phase, {LOWPASS_HZ:g} Hz) over the whole motion, the window "
                        "shaded.", fig, data)


def validation_residuals(c: Campaign) -> ReportFigure | None:
    """The distribution of the force residual (measured - model) while moving, per actuator."""
    v = c.parameters.validation
    if v is None:
        return None
    fig, axes = _figure(3, 2, height=2.2)
    data: dict[str, Series] = {}
    for i, ax in zip(STRUTS, axes):
        moving = v.moving[:, i]
        residuals = {key: (v.measured - getattr(v, key))[moving, i] for key in ("identified", "nominal")}
        edges = np.histogram_bin_edges(np.concatenate(list(residuals.values())), bins=40)
        for key, r in residuals.items():
            ax.hist(r, bins=edges, histtype="step", density=True, label=f"{key} model")
        ax.set_title(f"actuator {i + 1}", fontsize=9)
        ax.set_ylabel("density [1/N]")
    for ax in axes[-2:]:
        ax.set_xlabel("measured - model force while moving [N]")
    axes[0].legend(fontsize=7)
    src = c.config.parameters
    data["identified_residual"] = Series(v.measured - v.identified, "N", f"{src}:validation/0/measured_forces - "
                                         "identified_forces (histogram over the moving samples)")
    data["nominal_residual"] = Series(v.measured - v.nominal, "N", f"{src}:validation/0/measured_forces - "
                                      "nominal_forces (histogram over the moving samples)")
    return ReportFigure("validation_residuals", "Validation: distribution of the force residual",
                        f"Histogram (density) of measured minus modelled strut force over the samples where the strut "
                        f"moves faster than {v.moving_speed:g} m/s, identified and nominal model.", fig, data)


def tracking_struts(c: Campaign) -> ReportFigure:
    """Figure 6: strut tracking errors (true lengths) with and without feedforward."""
    tr, src = c.tracking, c.config.tracking
    shown = [v for v in ("pd", "rigid_body", "rigid_body_friction") if v in tr.error_true]
    fig, axes = _figure(3, 2, height=2.2)
    for i, ax in zip(STRUTS, axes):
        for v in shown:
            ax.plot(tr.time, UM * tr.error_true[v][:, i], lw=0.7, label=VARIANTS[v])
        ax.set_title(f"strut {i + 1}", fontsize=9)
        ax.set_ylabel("error [um]")
    for ax in axes[-2:]:
        ax.set_xlabel("time [s]")
    axes[0].legend(fontsize=7)
    data = {"time": Series(tr.time, "s", f"{src}:time")}
    data.update({f"{v}_error_true": Series(tr.error_true[v], "m", f"{src}:{v}/error_true") for v in shown})
    return ReportFigure("tracking_struts", "Strut tracking errors with and without feedforward",
                        "Desired minus true strut length on the validation motion.", fig, data)


def tracking_path(c: Campaign) -> ReportFigure:
    """Figure 7: Cartesian path error, and the RMS strut errors per variant while moving."""
    tr, src = c.tracking, c.config.tracking
    variants = list(tr.error_true)
    fig, (a1, a2) = _figure(2, 1, height=3.0)
    for v in variants:
        a1.plot(tr.time, UM * tr.path_error[v], lw=0.7, label=VARIANTS[v])
    a1.set_ylabel("path error [um]")
    a1.set_xlabel("time [s]")
    a1.legend(fontsize=7)
    rms = np.array([np.sqrt(np.mean(tr.error_true[v][tr.moving] ** 2, axis=0)) for v in variants])
    width = 0.8 / len(variants)
    for k, v in enumerate(variants):
        a2.bar(np.arange(6) + 1 + (k - (len(variants) - 1) / 2) * width, UM * rms[k], width, label=VARIANTS[v])
    a2.set_yscale("log")
    a2.set_xlabel("strut")
    a2.set_ylabel("RMS error while moving [um]")
    data = {"time": Series(tr.time, "s", f"{src}:time"), "rms_true": Series(rms, "m", f"{src}:<variant>/error_true "
                                                                              "RMS over moving, variants in order")}
    data.update({f"{v}_path_error": Series(tr.path_error[v], "m", f"{src}:{v}/path_error") for v in variants})
    return ReportFigure("tracking_path", "Cartesian path error and RMS strut errors",
                        "Distance of the platform origin (forward kinematics of the measured lengths) from the desired "
                        "path, and the RMS strut errors while the platform moves. Variants in order: "
                        + ", ".join(VARIANTS[v] for v in variants) + ".", fig, data)


def nyquist(c: Campaign) -> ReportFigure | None:
    """Figure 8: Nyquist plots of the phase-lead learning maps with the unit circle centred at +1."""
    runs = [r for r in c.learning if r.nyquist is not None]
    if not runs:
        return None
    fig, axes = _grid(len(runs), height=4.6)
    data = {}
    for k, (run, ax) in enumerate(zip(runs, axes)):
        for i in STRUTS:
            ax.plot(run.nyquist[i].real, run.nyquist[i].imag, lw=0.8, label=f"strut {i + 1}")
        ax.add_patch(Circle((1.0, 0.0), 1.0, fill=False, ls="--", lw=0.8, color="k", label="unit circle at +1"))
        ax.autoscale_view()
        ax.set_aspect("equal")
        ax.set_title(f"{run.task}, {LOOPS[run.loop]}", fontsize=9)
        ax.set_xlabel("real part [1]")
        ax.set_ylabel("imaginary part [1]")
        data[f"run{k}_nyquist_real"] = Series(run.nyquist.real, "1", f"{run.path}:design/nyquist_real")
        data[f"run{k}_nyquist_imag"] = Series(run.nyquist.imag, "1", f"{run.path}:design/nyquist_imag")
    axes[0].legend(fontsize=7)
    return ReportFigure("nyquist", "Phase-lead tuning: Nyquist plots", "Learning map Phi e^{j(1+l)wT} G_ii per strut "
                        "from the measured response at the tuning gain Phi = 1/G(0) (a run with a gain_fraction "
                        "learns with that fraction of it); it converges per strut where the curve stays inside the "
                        "unit circle centred at +1.", fig, data)


MAX_LINES = 6  # no axes draws more lines than this


def _chunks(items: list, size: int) -> list[list]:
    """`items` in consecutive groups of at most `size` (one panel each, so no axes gets crowded)."""
    return [items[k:k + size] for k in range(0, len(items), size)]


def _erms_axes(ax, runs: list[tuple[str, LearningRun]], data: dict, prefix: str, *, floors: bool = True,
               per_floor: bool = False) -> None:
    """e_RMS (eq. 29) over the trials of each run [um]; with `floors`, each run's noise floor dotted in
    its colour; with `per_floor`, e_RMS divided by the run's floor and the floor as one line at 1."""
    for label, run in runs:
        total, floor = run.e_rms_true.sum(axis=1), float(run.noise_floor.sum())
        trials = np.arange(len(total))
        line, = ax.semilogy(trials, total / floor if per_floor else UM * total, marker=".", label=label)
        if floors and not per_floor:
            ax.axhline(UM * floor, color=line.get_color(), ls=":", lw=0.8, label=f"{label}: noise floor")
        key = f"{prefix}{len(data) // 2}"
        data[f"{key}_e_rms"] = Series(total, "m", f"{run.path}:e_rms_true summed over struts")
        data[f"{key}_floor"] = Series(run.noise_floor, "m", f"{run.path}:noise_floor")
    if per_floor:
        ax.axhline(1.0, color="k", ls=":", lw=0.8, label="noise floor")
    ax.set_xlabel("trial")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    for axis in (ax.yaxis.set_major_formatter, ax.yaxis.set_minor_formatter):  # 60, not 6 x 10^1
        axis(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.set_ylabel("e_RMS / noise floor [1]" if per_floor else "e_RMS (eq. 29) [um]")
    ax.legend(fontsize=7)


def learning_curves(c: Campaign) -> ReportFigure:
    """Figures 9 and 13: e_RMS over the trials of both laws, one panel per task and loop."""
    groups: dict[tuple[str, str], list[LearningRun]] = {}
    for run in c.learning:
        groups.setdefault((run.task, run.loop), []).append(run)
    panels = [(key, chunk) for key, runs in groups.items() for chunk in _chunks(runs, MAX_LINES // 2)]
    fig, axes = _grid(len(panels), height=3.4)
    data: dict[str, Series] = {}
    for ((task, loop), runs), ax in zip(panels, axes):
        _erms_axes(ax, [(law_label(r.law), r) for r in runs], data, f"{task}_{loop}_")
        ax.set_title(f"{task}, {LOOPS[loop]}", fontsize=9)
    return ReportFigure("learning_curves", "Learning: e_RMS over the trials",
                        "Sum over the struts of the RMS error on the true lengths per trial (eq. 29), one panel per "
                        "task and loop; dotted: the noise floor of each run, in its colour.", fig, data)


def noise_study(c: Campaign) -> ReportFigure | None:
    """Figure 10: e_RMS over the trials for sensor-noise levels (1 = nominal), in um and over each
    run's noise floor."""
    if not c.noise_study:
        return None
    laws = list(dict.fromkeys(run.law for _, run in c.noise_study))
    panels = [(law, chunk) for law in laws for chunk in
              _chunks([(f"noise x {level:g}", run) for level, run in c.noise_study if run.law == law], MAX_LINES - 1)]
    fig, axes = _figure(len(panels), 2, height=3.4)
    data: dict[str, Series] = {}
    for k, (law, runs) in enumerate(panels):
        _erms_axes(axes[2 * k], runs, data, f"{law}_", floors=False)
        _erms_axes(axes[2 * k + 1], runs, {}, f"{law}_", per_floor=True)
        axes[2 * k].set_title(f"{law_label(law)}: e_RMS", fontsize=10)
        axes[2 * k + 1].set_title(f"{law_label(law)}: e_RMS over each run's noise floor", fontsize=10)
    return ReportFigure("noise_study", "Noise study", "e_RMS over the trials for sensor-noise levels relative to "
                        "the machine's nominal noise (left), and the same divided by each run's noise floor, the "
                        "floor dotted at 1 (right).", fig, data)


def loops(c: Campaign) -> ReportFigure | None:
    """Figure 11: centralised against decentralised control, per task and law."""
    groups = {}
    for run in c.learning:
        groups.setdefault((run.task, run.law), []).append(run)
    panels = [(key, chunk) for key, runs in groups.items() if len({r.loop for r in runs}) > 1
              for chunk in _chunks(runs, MAX_LINES // 2)]
    if not panels:
        return None
    fig, axes = _grid(len(panels), height=3.6)
    data: dict[str, Series] = {}
    for ((task, law), runs), ax in zip(panels, axes):
        _erms_axes(ax, [(LOOPS[r.loop], r) for r in runs], data, f"{task}_{law}_")
        ax.set_title(f"{task}, {law_label(law)}", fontsize=10)
    return ReportFigure("loops", "Centralised against decentralised control",
                        "e_RMS over the trials in the decentralised PD loop, with feedforward, and with computed-force "
                        "feedback and feedforward.", fig, data)


def periodograms(c: Campaign) -> ReportFigure:
    """Figures 12 and 14: error periodograms before (trial 0) and after learning (last trial)."""
    runs = [r for r in c.learning if r.loop == "decentralised"] or c.learning
    fig, axes = _figure(len(runs), 1, height=2.6)
    data: dict[str, Series] = {}
    for k, (run, ax) in enumerate(zip(runs, axes)):
        dt = float(run.time[1] - run.time[0])
        f, before = periodogram(run.first_error, dt)
        _, after = periodogram(run.last_error, dt)
        _, floor = floor_psd(run.floor_error, dt)
        ax.semilogy(f[1:], before[1:].sum(axis=1), lw=0.7, label="trial 0")
        ax.semilogy(f[1:], after[1:].sum(axis=1), lw=0.7, label=f"trial {len(run.e_rms_true) - 1}")
        ax.semilogy(f[1:], floor[1:].sum(axis=1), "k:", lw=0.9, label="noise floor (smoothed)")
        ax.axvline(50.0, color="0.4", ls="--", lw=0.7, label="50 Hz (the paper's Fig. 12 band)")
        ax.set_xscale("log")
        ax.set_title(run.label, fontsize=9)
        ax.set_ylabel("PSD [m^2/Hz]")
        ax.legend(fontsize=7)
        data[f"run{k}_freqs"] = Series(f, "Hz", "periodogram frequencies")
        data[f"run{k}_first_error"] = Series(run.first_error, "m", f"{run.path}:trials/error_true[0]")
        data[f"run{k}_last_error"] = Series(run.last_error, "m", f"{run.path}:trials/error_true[-1]")
        data[f"run{k}_before"] = Series(before.sum(axis=1), "m^2/Hz", "periodogram of first_error, summed over struts")
        data[f"run{k}_after"] = Series(after.sum(axis=1), "m^2/Hz", "periodogram of last_error, summed over struts")
        data[f"run{k}_floor"] = Series(floor.sum(axis=1), "m^2/Hz", f"{run.path}:noise_floor_error, periodogram "
                                       "smoothed over 21 bins, summed over struts")
    axes[-1].set_xlabel("frequency [Hz]")
    return ReportFigure("periodograms", "Error periodograms before and after learning",
                        "One-sided periodogram of the true strut errors over a whole trial (pkmctl.control.spectrum), "
                        "summed over the struts; dotted: the noise floor, the periodogram of the run's non-repeating "
                        "error (noise_floor_error) averaged over 21 bins.", fig, data)


def actuator_history(c: Campaign) -> ReportFigure:
    """Figure 15: time history of one actuator's error before and after learning."""
    i = c.config.actuator - 1
    runs = [r for r in c.learning if r.loop == "decentralised"] or c.learning
    fig, axes = _figure(len(runs), 1, height=2.4)
    data: dict[str, Series] = {}
    for k, (run, ax) in enumerate(zip(runs, axes)):
        ax.plot(run.time, UM * run.first_error[:, i], lw=0.7, label="trial 0")
        ax.plot(run.time, UM * run.last_error[:, i], lw=0.7, label=f"trial {len(run.e_rms_true) - 1}")
        ax.set_title(run.label, fontsize=9)
        ax.set_ylabel("error [um]")
        ax.legend(fontsize=7)
        data[f"run{k}_time"] = Series(run.time, "s", f"{run.path}:time")
        data[f"run{k}_first"] = Series(run.first_error[:, i], "m", f"{run.path}:trials/error_true[0, :, {i}]")
        data[f"run{k}_last"] = Series(run.last_error[:, i], "m", f"{run.path}:trials/error_true[-1, :, {i}]")
    axes[-1].set_xlabel("time [s]")
    return ReportFigure("actuator_history", f"Actuator {i + 1}: error before and after learning",
                        f"True length error of actuator {i + 1} in the first and the last trial.", fig, data)


def long_runs(c: Campaign) -> ReportFigure | None:
    """The long-term study: e_RMS over many trials."""
    if not c.long_runs:
        return None
    panels = _chunks(c.long_runs, MAX_LINES // 2)
    fig, axes = _figure(len(panels), 1, height=3.6)
    data: dict[str, Series] = {}
    for runs, ax in zip(panels, axes):
        _erms_axes(ax, [(r.label, r) for r in runs], data, "run")
    return ReportFigure("long_runs", "Long-term learning", "e_RMS over the trials of the long runs; dotted: the noise "
                        "floor.", fig, data)


BUILDERS = (excitation, validation_forces, validation_residuals, tracking_struts, tracking_path, nyquist, learning_curves, noise_study,
            loops, periodograms, actuator_history, long_runs)


def all_figures(c: Campaign) -> list[ReportFigure]:
    """Every figure the campaign has data for, in the report's order; then one per sweep."""
    from pkmctl.report.sweeps import sweep_figures  # it builds on this module
    return [f for f in (build(c) for build in BUILDERS) if f is not None] + sweep_figures(c.sweeps)

