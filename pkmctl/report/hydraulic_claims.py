"""A hydraulic machine's claims (the HSP's), declared once as data like the paper's PaLiDA claims
(`pkmctl.report.claims`: claim, figure, source datasets, measure, criterion, judge), and their
verdicts on a campaign's artefacts (`HydraulicCampaign`).

The paper's two claims about the HSP, then issue 24's drive-file targets; `SKIPPED` names the PaLiDA
claims and sections the HSP report leaves out, and why. Strut errors are on the true lengths; a
tracking run's RMS over the samples where the desired motion moves; a learning run's e_RMS that of
the worst strut per trial, against the worst strut's noise floor (the twin run of trial 0 with
another noise seed), as `benchmarks/study_drive_file.py` prints them."""
from __future__ import annotations

import numpy as np

from pkmctl.control.laws import label as law_label
from pkmctl.control.spectrum import learning_bandwidth, periodogram
from pkmctl.report.claims import FAILS, HOLDS, UNTESTABLE, Claim, ClaimResult, Verdict, _near
from pkmctl.report.hydraulic_sources import HydraulicCampaign, TaskTracking
from pkmctl.report.numbers import sig
from pkmctl.report.sources import LearningRun

__all__ = ["CLAIMS", "BEYOND", "SKIPPED", "judge_all"]

UM = 1e6
SINGLE = 2.0            # "set by a single actuator": the worst strut's RMS >= 2 x the median of the other five
MECHANISM_SHARE = 0.5   # "the actuator model matters more": the mechanism's dynamics explain < half the error
WITHIN_FLOOR, WITHIN_TRIALS = 2.0, 10   # drive-file: within 2 x the noise floor within 10 trials
BELOW_TRIAL_0 = 20.0                   # drive-file: the last trial at least 20 x below trial 0
BANDWIDTH_HZ = 150.0                   # drive-file: learning bandwidth (6 dB after the last trial) >= 150 Hz
BAND_EDGES_HZ = np.arange(0.0, 501.0, 10.0)  # the 10 Hz bands of the learning bandwidth


def strut_rms(t: TaskTracking, variant: str) -> np.ndarray:
    """RMS (6,) m of each strut's true-length error while the desired motion moves."""
    e = t.tracking.error_true[variant][t.tracking.moving]
    return np.sqrt(np.mean(e ** 2, axis=0))


def overall_rms(t: TaskTracking, variant: str) -> float:
    """RMS over the six struts and the moving samples (m)."""
    return float(np.sqrt(np.mean(strut_rms(t, variant) ** 2)))


def worst_over_others(rms: np.ndarray) -> tuple[int, float]:
    """The worst strut (0-based) and its RMS over the median RMS of the other five [1]."""
    worst = int(np.argmax(rms))
    others = np.delete(rms, worst)
    return worst, float(rms[worst] / np.median(others)) if np.median(others) > 0 else float("inf")


def mechanism_share(t: TaskTracking) -> float:
    """The share of the tracking error the mechanism's dynamics explain [1]: what adding the identified
    rigid bodies to the actuator model's feedforward removes, (e_actuator - e_full), over what the
    whole feedforward removes from the run without feedforward, (e_none - e_full)."""
    none, actuator, full = (overall_rms(t, v) for v in ("none", "actuator", "full"))
    return (actuator - full) / (none - full) if none > full else float("nan")


def worst_strut(run: LearningRun) -> tuple[np.ndarray, float]:
    """e_RMS (J,) m of the worst strut per trial, and the worst strut's noise floor (m)."""
    return run.e_rms_true.max(axis=1), float(run.noise_floor.max())


def first_within(run: LearningRun, factor: float = WITHIN_FLOOR) -> int | None:
    """The first trial whose worst-strut e_RMS is within `factor` x the floor (None: none is)."""
    e, floor = worst_strut(run)
    hits = np.flatnonzero(e <= factor * floor)
    return int(hits[0]) if hits.size else None


def bandwidth_hz(run: LearningRun, sample_time: float) -> float:
    """`control.spectrum.learning_bandwidth` (Hz) of the run: its first against its last trial's
    true error, over the noise floor's non-repeating error, in 10 Hz bands."""
    freqs, before = periodogram(run.first_error, sample_time)
    _, after = periodogram(run.last_error, sample_time)
    _, noise = periodogram(run.floor_error, sample_time)
    return float(learning_bandwidth(freqs, before, after, noise, BAND_EDGES_HZ).bandwidth_hz)


def _drive_file_runs(c: HydraulicCampaign) -> list[LearningRun]:
    return [r for r in c.learning if r.law == "drive_file"]


def _missing(what: str) -> Verdict:
    return Verdict(UNTESTABLE, "", f"the campaign's report config holds no {what}")


def _per_task(values: list[tuple[str, float]], unit: str = "", digits: int = 3) -> str:
    return "; ".join(f"{task}: {sig(v, digits)}{unit}" for task, v in values)


def single_actuator(c: HydraulicCampaign) -> Verdict:
    tasks = [t for t in c.tracking if "full" in t.tracking.error_true]
    if not tasks:
        return _missing("tracking run with the full feedforward (variant full)")
    found = [(t, *worst_over_others(strut_rms(t, "full"))) for t in tasks]
    ratio = min(r for _, _, r in found)
    text = "; ".join(f"{t.task}: strut {w + 1} {sig(UM * strut_rms(t, 'full')[w], 3)} um, {sig(r, 3)} x the median "
                     f"of the others, {sig(100 * strut_rms(t, 'full')[w] / strut_rms(t, 'full').sum(), 3)} % of the "
                     "summed e_RMS" for t, w, r in found)
    ok = ratio >= SINGLE
    return Verdict(HOLDS if ok else FAILS, text, f"the worst strut is {'at least' if ok else 'less than'} {SINGLE:g} x "
                   "the others on every task" if ok else f"on some task the worst strut is less than {SINGLE:g} x the "
                   "others: the struts share the error", _near(ratio, SINGLE))


def actuator_over_mechanism(c: HydraulicCampaign) -> Verdict:
    tasks = [t for t in c.tracking if {"none", "actuator", "full"} <= set(t.tracking.error_true)]
    if not tasks:
        return _missing("tracking run with the variants none, actuator and full")
    shares = [(t, mechanism_share(t)) for t in tasks]
    worst = max(s for _, s in shares)
    text = "; ".join(f"{t.task}: RMS none {sig(UM * overall_rms(t, 'none'), 3)} um, actuator model "
                     f"{sig(UM * overall_rms(t, 'actuator'), 3)} um, + rigid bodies {sig(UM * overall_rms(t, 'full'), 3)}"
                     f" um: the mechanism explains {sig(100 * s, 2)} %" for t, s in shares)
    ok = bool(worst < MECHANISM_SHARE)
    return Verdict(HOLDS if ok else FAILS, text, f"the mechanism's dynamics explain {'less' if ok else 'not less'} "
                   f"than {100 * MECHANISM_SHARE:g} % of the error on every task", _near(worst, MECHANISM_SHARE))


def drive_file_floor(c: HydraulicCampaign) -> Verdict:
    runs = _drive_file_runs(c)
    if not runs:
        return _missing("drive-file learning run")
    found = [(r, first_within(r)) for r in runs]
    ok = all(n is not None and n <= WITHIN_TRIALS for _, n in found)
    text = "; ".join(f"{r.task}: {'never' if n is None else f'trial {n}'} (last trial {sig(worst_strut(r)[0][-1] / worst_strut(r)[1], 3)} x the floor of "
                     f"{sig(UM * worst_strut(r)[1], 3)} um)" for r, n in found)
    return Verdict(HOLDS if ok else FAILS, text, f"{'every' if ok else 'not every'} task within {WITHIN_FLOOR:g} x the "
                   f"floor within {WITHIN_TRIALS} trials")


def drive_file_reduction(c: HydraulicCampaign) -> Verdict:
    runs = _drive_file_runs(c)
    if not runs:
        return _missing("drive-file learning run")
    found = [(r, worst_strut(r)[0][0] / worst_strut(r)[0][-1]) for r in runs]
    least = min(x for _, x in found)
    text = "; ".join(f"{r.task}: trial 0 {sig(UM * worst_strut(r)[0][0], 3)} um = {sig(worst_strut(r)[0][0] / worst_strut(r)[1], 3)} "
                     f"x the floor, / last trial = {sig(x, 3)}" for r, x in found)
    ok = least >= BELOW_TRIAL_0
    return Verdict(HOLDS if ok else FAILS, text, f"{'every' if ok else 'not every'} task's last trial at least "
                   f"{BELOW_TRIAL_0:g} x below its trial 0 (a trial 0 less than {BELOW_TRIAL_0:g} x the floor cannot "
                   "be)", _near(least, BELOW_TRIAL_0))


def drive_file_bandwidth(c: HydraulicCampaign) -> Verdict:
    runs = [r for r in _drive_file_runs(c) if r.floor_error is not None and r.first_error is not None]
    if not runs:
        return _missing("drive-file learning run with its signals")
    found = [(r.task, bandwidth_hz(r, c.sample_time)) for r in runs]
    least = min(b for _, b in found)
    ok = least >= BANDWIDTH_HZ
    return Verdict(HOLDS if ok else FAILS, "learning bandwidth: " + _per_task(found, " Hz"),
                   f"{'every' if ok else 'not every'} task at least {BANDWIDTH_HZ:g} Hz", _near(least, BANDWIDTH_HZ))


def drive_file_vs_paper(c: HydraulicCampaign) -> Verdict:
    by_task: dict[str, dict[str, LearningRun]] = {}
    for r in c.learning:
        by_task.setdefault(r.task, {})[r.law] = r
    tasks = {t: d for t, d in by_task.items() if "drive_file" in d and len(d) > 1}
    if not tasks:
        return _missing("task with drive-file iteration and one of the paper's laws")
    parts, ok = [], True
    for task, runs in tasks.items():
        counts = {law: first_within(r) for law, r in runs.items()}
        finals = {law: worst_strut(r)[0][-1] / worst_strut(r)[1] for law, r in runs.items()}
        df = counts["drive_file"]
        ok &= df is not None and all(n is None or df <= n for law, n in counts.items() if law != "drive_file")
        parts.append(f"{task}: " + ", ".join(f"{law_label(law)} {'never' if n is None else f'trial {n}'} "
                                            f"(last {sig(finals[law], 3)} x floor)" for law, n in counts.items()))
    return Verdict(HOLDS if ok else FAILS, "first trial within 2 x the floor: " + "; ".join(parts),
                   f"drive-file iteration {'reaches' if ok else 'does not reach'} 2 x the floor in no more trials than "
                   "the paper's laws on every task")


LEARNING = "ilc: e_rms_true, noise_floor"
TRACKING = "tracking: none/, actuator/, full/ error_true; moving"
CLAIMS = (
    Claim("single_actuator", "The accuracy is set by a single actuator", "figure tracking_variants; table tracking",
          "tracking: full/error_true; moving", "per-strut RMS error with the full feedforward (identified actuator "
          "model and mechanism): the worst strut over the median of the other five",
          f">= {SINGLE:g} on every task", single_actuator),
    Claim("actuator_over_mechanism", "The actuator model matters more than the mechanism's dynamics",
          "figure tracking_variants; table tracking", TRACKING,
          "share of the tracking error the mechanism's dynamics explain: (e_actuator - e_full) / (e_none - e_full), "
          "e the RMS over the struts (feedforward of the identified actuator model without and with the identified "
          "rigid bodies, and none)", f"< {MECHANISM_SHARE:g} on every task", actuator_over_mechanism),
    Claim("drive_file_floor", "Drive-file iteration reaches the noise floor: within 2 x it within 10 trials (issue 24)",
          "figure learning_curves; table learning_results", f"{LEARNING} (drive-file runs)",
          "first trial whose worst-strut e_RMS is within 2 x the worst strut's noise floor",
          f"<= trial {WITHIN_TRIALS} on every task", drive_file_floor),
    Claim("drive_file_reduction", "Drive-file iteration ends at least 20 x below trial 0 (issue 24)",
          "figure learning_curves; table learning_results", f"{LEARNING} (drive-file runs)",
          "worst-strut e_RMS of trial 0 over that of the last trial", f">= {BELOW_TRIAL_0:g} on every task",
          drive_file_reduction),
    Claim("drive_file_bandwidth", "Drive-file iteration's learning bandwidth is at least 150 Hz (issue 24)",
          "figure periodograms; table learning_results",
          "ilc: trials/error_true[0], [-1], noise_floor_error (drive-file runs)",
          "control.spectrum.learning_bandwidth: the highest frequency up to which every 10 Hz band whose trial-0 "
          "error power is at least 4 x the floor's is attenuated by 6 dB after the last trial",
          f">= {BANDWIDTH_HZ:g} Hz on every task", drive_file_bandwidth),
)
BEYOND = (
    Claim("drive_file_vs_paper", "Drive-file iteration learns at least as fast as the paper's two laws on the HSP",
          "figure learning_curves; table learning_results", LEARNING,
          "first trial within 2 x the noise floor (worst strut), per task and law",
          "drive-file's at most every paper law's (a law that never gets there counts as slower)", drive_file_vs_paper),
)
# the PaLiDA report's claims and sections this report leaves out, and why
SKIPPED = (
    ("excitation (claim excitation, Fig. 5, table conditioning)", "PaLiDA's optimised excitation design: the HSP's "
     "excitations are designed multisines, friction triangles and slow large motions (docs/hsp.md), with no optimised "
     "design to compare with random ones"),
    ("identification validation (claims validation, identified_beats_nominal; figures validation_forces, "
     "validation_residuals)", "PaLiDA's force-equation validation: the HSP's identification is first of all the "
     "cylinders' (table actuators); its mechanism's parameters feed the full feedforward and are judged by it"),
    ("PD and computed-force loops (claims compensation_level, compensation_speed, siso, coupling_under_pd, "
     "gate_refuses_per_strut; figure loops)", "the HSP has one controller, the decoupled axis controller; no PD or "
     "computed-force loop"),
    ("the paper's learning figures (claims few_trials, similar, attenuation, at_floor: 20 trials, 30 dB below 50 Hz)",
     "stated for PaLiDA's circle and square; on the HSP issue 24's drive-file targets take their place, the "
     "paper's laws run beside it (claim drive_file_vs_paper)"),
    ("noise study and long runs (claims noise_rate, noise_final, phase_lead_floor, long_term; Fig. 10)",
     "not part of the HSP campaign (its time budget; docs/hsp.md, The HSP campaign)"),
    ("the real machine (claim real_machine, Fig. 13-14)", "the real machine is not part of any campaign"),
)


def judge_all(c: HydraulicCampaign, claims: tuple[Claim, ...] = CLAIMS + BEYOND) -> list[ClaimResult]:
    """Every claim's verdict on the campaign `c`."""
    return [ClaimResult(claim, claim.judge(c)) for claim in claims]
