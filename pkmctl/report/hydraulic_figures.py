"""A hydraulic machine's report figures (the HSP campaign), each with the data it plots (SI units),
as `pkmctl.report.figures` draws PaLiDA's: the tracking per controller variant, the learning curves
of every law per task, the drive-file runs' error periodograms."""
from __future__ import annotations

import numpy as np

from pkmctl.control.laws import label as law_label
from pkmctl.control.spectrum import periodogram
from pkmctl.report import hydraulic_claims as hc
from pkmctl.report.criteria import floor_psd
from pkmctl.report.figures import ReportFigure, Series, _figure, _grid
from pkmctl.report.hydraulic_sources import HydraulicCampaign
from pkmctl.report.hydraulic_tables import VARIANTS

UM = 1e6


def tracking_variants(c: HydraulicCampaign) -> ReportFigure:
    """RMS error per strut and controller variant, one panel per task (log scale)."""
    fig, axes = _grid(len(c.tracking), height=3.4)
    data: dict[str, Series] = {}
    for k, (t, ax) in enumerate(zip(c.tracking, axes)):
        variants = list(t.tracking.error_true)
        width = 0.8 / len(variants)
        for j, v in enumerate(variants):
            rms = hc.strut_rms(t, v)
            ax.bar(np.arange(1, 7) + (j - (len(variants) - 1) / 2) * width, UM * rms, width, label=VARIANTS[v])
            data[f"task{k}_{v}_rms"] = Series(rms, "m", f"{t.path}:{v}/error_true, RMS over moving samples")
        ax.set_yscale("log")
        ax.set_xlabel("strut")
        ax.set_ylabel("RMS error [um]")
        ax.set_title(t.task, fontsize=9)
        ax.legend(fontsize=6)
    return ReportFigure("tracking_variants", "Tracking per controller variant",
                        "RMS of each strut's true-length error while the motion moves, per controller variant: what the "
                        "actuator model's feedforward removes, and what adding the mechanism's rigid bodies removes.",
                        fig, data)


def learning_curves(c: HydraulicCampaign) -> ReportFigure:
    """Worst-strut e_RMS over the trials, over its noise floor, every law of a task in one panel."""
    tasks = list(dict.fromkeys(r.task for r in c.learning))
    fig, axes = _grid(len(tasks), height=3.4)
    data: dict[str, Series] = {}
    for k, (task, ax) in enumerate(zip(tasks, axes)):
        for run in (r for r in c.learning if r.task == task):
            e, floor = hc.worst_strut(run)
            ax.semilogy(np.arange(len(e)), e / floor, marker=".", label=law_label(run.law))
            data[f"task{k}_{run.law}_e_rms"] = Series(e, "m", f"{run.path}:e_rms_true, worst strut")
            data[f"task{k}_{run.law}_floor"] = Series(np.array([floor]), "m", f"{run.path}:noise_floor, worst strut")
        ax.axhline(1.0, color="k", ls=":", lw=0.8, label="noise floor")
        ax.axhline(hc.WITHIN_FLOOR, color="0.5", ls="--", lw=0.8, label=f"{hc.WITHIN_FLOOR:g} x floor")
        ax.set_xlabel("trial")
        ax.set_ylabel("e_RMS / noise floor [1]")
        ax.set_title(task, fontsize=9)
        ax.legend(fontsize=7)
    return ReportFigure("learning_curves", "Learning: worst-strut e_RMS over the trials",
                        "The worst strut's RMS error on the true lengths per trial over its noise floor (trial 0 against "
                        "a twin run of another noise seed), per task; drive-file iteration and the paper's two laws.",
                        fig, data)


def periodograms(c: HydraulicCampaign) -> ReportFigure | None:
    """The drive-file runs' error periodograms before and after learning, summed over the struts."""
    runs = [r for r in hc._drive_file_runs(c) if r.floor_error is not None]
    if not runs:
        return None
    fig, axes = _figure(len(runs), 1, height=2.6)
    data: dict[str, Series] = {}
    for k, (run, ax) in enumerate(zip(runs, axes)):
        f, before = periodogram(run.first_error, c.sample_time)
        _, after = periodogram(run.last_error, c.sample_time)
        _, floor = floor_psd(run.floor_error, c.sample_time)
        ax.semilogy(f[1:], before[1:].sum(axis=1), lw=0.7, label="trial 0")
        ax.semilogy(f[1:], after[1:].sum(axis=1), lw=0.7, label=f"trial {len(run.e_rms_true) - 1}")
        ax.semilogy(f[1:], floor[1:].sum(axis=1), "k:", lw=0.9, label="noise floor (smoothed)")
        ax.axvline(hc.BANDWIDTH_HZ, color="0.4", ls="--", lw=0.7, label=f"{hc.BANDWIDTH_HZ:g} Hz (the target)")
        ax.set_xscale("log")
        ax.set_title(f"{run.task}, {law_label(run.law)}", fontsize=9)
        ax.set_ylabel("PSD [m^2/Hz]")
        ax.legend(fontsize=7)
        data[f"run{k}_freqs"] = Series(f, "Hz", "periodogram frequencies")
        data[f"run{k}_before"] = Series(before.sum(axis=1), "m^2/Hz", f"{run.path}:trials/error_true[0], periodogram")
        data[f"run{k}_after"] = Series(after.sum(axis=1), "m^2/Hz", f"{run.path}:trials/error_true[-1], periodogram")
        data[f"run{k}_floor"] = Series(floor.sum(axis=1), "m^2/Hz", f"{run.path}:noise_floor_error, periodogram "
                                       "smoothed over 21 bins")
    axes[-1].set_xlabel("frequency [Hz]")
    return ReportFigure("periodograms", "Drive-file iteration: error periodograms before and after learning",
                        "One-sided periodogram of the true strut errors over a whole trial, summed over the struts; "
                        "dotted: the noise floor.", fig, data)


BUILDERS = (tracking_variants, learning_curves, periodograms)


def all_figures(c: HydraulicCampaign) -> list[ReportFigure]:
    """Every figure the campaign has data for, in the report's order."""
    return [f for f in (build(c) for build in BUILDERS) if f is not None]
