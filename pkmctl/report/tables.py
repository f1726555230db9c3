"""The report's tables: each a title, column headers with units, and rows of text or numbers
(numbers are shown to 6 significant digits; lengths in um, forces in N)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pkmctl.control.tracking import tracking_row
from pkmctl.report import claims as paper_claims
from pkmctl.report.figures import VARIANTS
from pkmctl.control.laws import label as law_label
from pkmctl.report.numbers import clean, with_std
from pkmctl.report.sources import Campaign, LearningRun

UM = 1e6


@dataclass(frozen=True)
class Table:
    """A titled table; `name` is its CSV file stem."""

    name: str
    title: str
    columns: list[str]
    rows: list[list[str | float | int]]
    caption: str = ""


def _rms_per_actuator(x: np.ndarray, where: np.ndarray | None = None) -> np.ndarray:
    """RMS over time (6,) of a force difference (M, 6), over the samples `where` (M, 6) is True if
    given (NaN for an actuator without such a sample)."""
    if where is None:
        return np.sqrt(np.mean(x ** 2, axis=0))
    counts = where.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sqrt(np.where(where, x ** 2, 0.0).sum(axis=0) / counts)


def _ratio(a: float, b: float) -> float | str:
    return a / b if b > 0 else ""


CLAIM_COLUMNS = ["claim", "the paper says", "verdict", "measured", "criterion", "measure", "tested by (figure; datasets)"]


def _claim_rows(c: Campaign, declared: tuple) -> list[list[str]]:
    rows = []
    for result in paper_claims.judge_all(c, declared):
        claim, v = result.claim, result.verdict
        verdict = f"{v.verdict}: {v.why}" + (" (a measure is near its criterion)" if v.near else "")
        rows.append([claim.key, claim.paper, verdict, v.measured or "-", claim.criterion, claim.measure,
                     f"{claim.figure}; {claim.sources}"])
    return rows


def claims(c: Campaign) -> Table:
    """The paper's claims, each judged on the campaign's artefacts (pkmctl.report.claims)."""
    return Table("claims", "The paper's claims", CLAIM_COLUMNS, _claim_rows(c, paper_claims.CLAIMS),
                 "Generated from the artefacts: each claim is declared once (pkmctl/report/claims.py) with the "
                 "datasets it reads, its measure and its criterion. e_RMS: eq. 29 on the true lengths summed over the "
                 "struts; final level: the mean of the last 5 trials; lengths in um, attenuation in dB. 'Near its "
                 f"criterion': within {100 * paper_claims.NEAR:g} % of the threshold, so a small change of the data "
                 "could flip the verdict.")


def beyond(c: Campaign) -> Table:
    """Findings of the campaign beyond the paper, stated the same way."""
    return Table("beyond", "Findings beyond the paper", CLAIM_COLUMNS, _claim_rows(c, paper_claims.BEYOND),
                 "The same form: declared once, judged on the artefacts.")


def summary(c: Campaign) -> Table:
    """The headline figures of the campaign, each from the artefact that holds it."""
    rows = []
    if "condition_number" in c.excitation_attrs:
        rows.append(["excitation: condition number of the scaled base regressor", c.excitation_attrs["condition_number"],
                     "1"])
    p, tr = c.parameters, c.tracking
    rows.append([f"identification: base parameters ({p.model_structure})", len(p.names), "1"])
    if p.validation is not None:
        rows.append([f"validation: RMS residual of the identified model while moving (> {p.validation.moving_speed:g} "
                     "m/s), mean over actuators",
                     float(np.nanmean(_rms_per_actuator(p.validation.measured - p.validation.identified,
                                                     p.validation.moving))), "N"])
    for v in ("pd", "rigid_body_friction"):
        if v in tr.path_error:
            rows.append([f"tracking: RMS path error while moving, {VARIANTS[v]}",
                         UM * float(np.sqrt(np.mean(tr.path_error[v][tr.moving] ** 2))), "um"])
    for run in c.learning:
        rows.append([f"learning, {run.label}: e_RMS after {len(run.e_rms_true) - 1} trials / noise floor",
                     float(run.e_rms_true[-1].sum() / run.noise_floor.sum()), "1"])
    return Table("summary", "Summary", ["quantity", "value [unit]", "unit"], rows)


def parameters(c: Campaign) -> Table:
    """Estimates with their standard deviations at matching digits; a nominal that is round-off of
    CAD terms cancelling (below 1e-12 x the largest nominal of the same unit) prints 0."""
    p = c.parameters
    scale = {u: max(abs(float(n)) for n, w in zip(p.nominal, p.units) if w == u) for u in set(p.units)}
    rows = [[name, unit, with_std(float(v), float(s)), float(f"{float(s) / abs(float(v)):.2g}") if v != 0 else "",
             clean(float(n), scale[unit]), d]
            for name, unit, v, s, n, d in zip(p.names, p.units, p.estimate, p.std, p.nominal, p.definitions)]
    return Table("parameters", "Identified base parameters",
                 ["name", "unit", "estimate ± standard deviation [unit]", "relative std [1]", "nominal (CAD) [unit]",
                  "definition"], rows,
                 f"Model structure: {p.model_structure}. The standard deviation is rounded to two significant digits "
                 "and the estimate to the same decimal place.")


def conditioning(c: Campaign) -> Table:
    rows = []
    attrs = c.excitation_attrs
    if "condition_number" in attrs:
        rows.append(["excitation design: condition number of the scaled base regressor", attrs["condition_number"]])
    if attrs.get("random_median_condition_number", -1) > 0:  # -1: no random design was feasible
        rows.append(["median over random feasible designs", attrs["random_median_condition_number"]])
    rows.append(["identification: condition number of the fitted regressor", c.parameters.condition_number])
    return Table("conditioning", "Condition numbers", ["quantity", "value [1]"], rows)


def validation(c: Campaign) -> Table | None:
    p = c.parameters
    if p.validation is None:
        return None
    identified, nominal = p.validation.measured - p.validation.identified, p.validation.measured - p.validation.nominal
    moving = p.validation.moving
    columns = [_rms_per_actuator(p.validation.measured), _rms_per_actuator(identified, moving),
               _rms_per_actuator(identified), _rms_per_actuator(nominal, moving), _rms_per_actuator(nominal)]
    rows = [[i + 1] + [float(col[i]) if np.isfinite(col[i]) else "" for col in columns] + [int(moving[:, i].sum())]
            for i in range(6)]
    return Table("validation", "Validation residuals",
                 ["actuator", "RMS force [N]", "RMS residual while moving, identified [N]",
                  "RMS residual, identified [N]", "RMS residual while moving, nominal [N]", "RMS residual, nominal [N]",
                  "moving samples [1]"], rows,
                 f"Measured minus modelled strut force on {p.validation.label}; 'while moving': the samples where "
                 f"the strut moves faster than {p.validation.moving_speed:g} m/s (at rest the Coulomb force is "
                 "anywhere within +-fc, and the model predicts the middle of that range there).")


def tracking(c: Campaign) -> Table:
    tr = c.tracking
    rows = []
    for v in tr.error_true:
        for strut in range(7):
            true, meas = ((tr.path_error[v], tr.path_error[v]) if strut == 6 else
                          (tr.error_true[v][:, strut], tr.error_measured[v][:, strut]))
            row = tracking_row(v, "path" if strut == 6 else str(strut + 1), true, meas, tr.moving, tr.constant)
            rows.append([VARIANTS[v], row["strut"], UM * row["rms_true_m"], UM * row["max_true_m"],
                         UM * row["rms_measured_m"], UM * row["rms_true_constant_velocity_m"]])
    return Table("tracking", "Tracking with and without feedforward",
                 ["variant", "strut", "RMS true [um]", "max true [um]", "RMS measured [um]",
                  "RMS true, constant velocity [um]"], rows,
                 "While the desired motion moves; the last column in the constant-velocity phase only. "
                 "Strut 'path': the Cartesian path error.")


def _runs(c: Campaign) -> list[LearningRun]:
    return c.learning + [run for _, run in c.noise_study] + c.long_runs


def _run_label(c: Campaign, run: LearningRun) -> str:
    for level, r in c.noise_study:
        if r is run:
            return f"noise x {level:g}, {law_label(run.law)}"
    return run.label + (f", {len(run.e_rms_true)} trials" if run in c.long_runs else "")


def designs(c: Campaign) -> Table:
    rows = []
    for run in _runs(c):
        cutoff = f"{run.cutoffs.min():.4g} to {run.cutoffs.max():.4g}" if run.cutoffs is not None else ""
        rows.append([_run_label(c, run), run.factor, run.factor_freq_hz, run.per_strut_factor, run.band_hz, cutoff,
                     float(run.gains.min()), float(run.gains.max()), "passes" if run.factor < 1 else "fails"])
    return Table("designs", "Learning designs and the coupled-convergence gate",
                 ["run", "coupled factor [1]", "at [Hz]", "per-strut factor [1]", "band [Hz]", "cutoff [Hz]",
                  "smallest gain [1]", "largest gain [1]", "gate"], rows,
                 "Coupled factor: the largest spectral radius of I - G L over the learning band from the measured "
                 "6 x 6 response; per-strut factor: the same with the coupling ignored.")


def learning_results(c: Campaign) -> Table:
    rows = []
    for run in _runs(c):
        first, last, floor = (UM * float(x) for x in (run.e_rms_true[0].sum(), run.e_rms_true[-1].sum(),
                                                      run.noise_floor.sum()))
        rows.append([_run_label(c, run), len(run.e_rms_true), first, last, floor, _ratio(last, floor),
                     _ratio(last, first), "yes" if run.diverged else "no"])
    return Table("learning_results", "Learning results",
                 ["run", "trials [1]", "e_RMS trial 0 [um]", "e_RMS last trial [um]", "noise floor [um]",
                  "last / floor [1]", "last / trial 0 [1]", "diverged"], rows,
                 "e_RMS of eq. 29 (RMS error on the true lengths summed over the struts) and the noise floor of "
                 "the same loop (the non-repeating part of two runs without learning).")


def per_trial(c: Campaign) -> Table:
    runs = c.learning + [run for _, run in c.noise_study]
    trials = max(len(r.e_rms_true) for r in runs)
    rows = [[j] + [UM * float(r.e_rms_true[j].sum()) if j < len(r.e_rms_true) else "" for r in runs]
            for j in range(trials)]
    return Table("per_trial", "e_RMS per trial", ["trial [1]"] + [f"{_run_label(c, r)} [um]" for r in runs], rows)


def provenance(c: Campaign) -> Table:
    rows = [[str(s.path), s.kind, s.sha256, s.command_line] for s in c.sources]
    return Table("provenance", "Provenance", ["artefact", "kind", "sha256", "made by"], rows,
                 "Every input artefact of this report; the configs that made them follow.")


BUILDERS = (claims, beyond, summary, parameters, conditioning, validation, tracking, designs, learning_results, per_trial, provenance)


def all_tables(c: Campaign) -> list[Table]:
    """Every table, in the report's order; then one per sweep."""
    from pkmctl.report.sweeps import sweep_tables  # it builds on this module
    return [t for t in (build(c) for build in BUILDERS) if t is not None] + sweep_tables(c.sweeps)

