"""The paper's claims, declared once as data (claim, figure, source datasets, measure, criterion),
and their verdicts on a campaign's artefacts.

`CLAIMS` lists the paper's claims, `BEYOND` the campaign's own findings stated the same way; each
entry's `judge` reads the `Campaign` records and returns a `Verdict`. `judge_all(campaign)` gives
one `ClaimResult` per entry. A measured number within `NEAR` (relative) of its criterion is
flagged, so that a verdict that a small change of the data could flip says so. e_RMS throughout:
eq. 29 on the true strut lengths summed over the six struts; lengths printed in um."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pkmctl.control.laws import label as law_label
from pkmctl.control.laws.base import factor_text
from pkmctl.report import criteria
from pkmctl.report.numbers import sig
from pkmctl.report.sources import LOOPS, Campaign, LearningRun

HOLDS, FAILS, DIFFERS, UNTESTABLE = "holds", "does not hold", "holds with a difference", "not testable here"
NEAR = 0.05  # a measure within 5 % of its threshold is reported as near the criterion
UM = 1e6

FEW_TRIALS, FEW_FACTOR = 10, 1.5          # "a few trials": within 1.5 x the final level in <= 10 trials
SIMILAR = 0.25                             # "similar performance", "the same level": within 25 %
FAR_BETTER = 2.0                           # excitation: the bound of eq. 8 at most half that of random motion
PREDICTS = 0.2                             # validation: residual <= 0.2 x the force (>= 96 % of its power)
REDUCES = 0.5                              # feedforward: "significant reductions" = at least halved
RATE_SPREAD = 1                            # noise: half-lives within one trial of each other
ABOVE_FLOOR = 1.25                         # phase lead, noise 0: not at the floor = > 1.25 x floor
ATTENUATION_DB, BELOW_HZ, START_DB = 30.0, 50.0, 36.0  # Fig. 12 (docs/ilc-studies.md, section 3)
AT_FLOOR = 1.5                             # the learning studies' end criterion: <= 1.5 x noise floor
GATE_MARGIN = 0.05                         # the coupling raises the gate factor by more than this
COUPLING_HZ = 50.0                         # the coupling of the measured response up to this frequency


@dataclass(frozen=True)
class Verdict:
    """The outcome of one claim: verdict (HOLDS, FAILS, DIFFERS, UNTESTABLE), the numbers measured
    (text, um and dB as stated), why, and whether a measure sits within NEAR of its criterion."""

    verdict: str
    measured: str
    why: str
    near: bool = False


@dataclass(frozen=True)
class Claim:
    """One row of the claims table; `judge` computes its verdict from a campaign."""

    key: str
    paper: str
    figure: str
    sources: str
    measure: str
    criterion: str
    judge: Callable[[Campaign], Verdict]


@dataclass(frozen=True)
class ClaimResult:
    claim: Claim
    verdict: Verdict


def _near(value: float, threshold: float) -> bool:
    return bool(np.isfinite(value) and abs(value - threshold) <= NEAR * abs(threshold))


def _e(run: LearningRun) -> np.ndarray:
    return run.e_rms_true.sum(axis=1)


def _floor(run: LearningRun) -> float:
    return float(run.noise_floor.sum())


def _over_floor(run: LearningRun) -> float:
    """The run's final level over its noise floor [1] (inf for a zero floor)."""
    floor = _floor(run)
    return criteria.final_level(_e(run)) / floor if floor > 0 else float("inf")


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else float("inf")


def _runs(c: Campaign, loop: str, per_strut: bool = False) -> list[LearningRun]:
    return [r for r in c.learning if r.loop == loop and (r.config.law.design == "per_strut") == per_strut]


def _missing(what: str) -> Verdict:
    return Verdict(UNTESTABLE, "", f"the campaign's report config holds no {what}")


def excitation(c: Campaign) -> Verdict:
    optimised, median = c.excitation_attrs.get("condition_number"), c.excitation_attrs.get(
        "random_median_condition_number", -1.0)
    if optimised is None or median is None or median <= 0:
        return _missing("optimised excitation design with random feasible designs beside it")
    ratio = _ratio(median, optimised)
    return Verdict(HOLDS if ratio >= FAR_BETTER else FAILS,
                   f"cond: optimised {sig(optimised)}, median of random feasible designs {sig(median)}; "
                   f"ratio {sig(ratio, 3)}", f"{'at least' if ratio >= FAR_BETTER else 'less than'} {FAR_BETTER:g} x "
                   "lower condition number", _near(ratio, FAR_BETTER))


def _residual_ratios(c: Campaign) -> tuple[float, float] | None:
    v = c.parameters.validation
    if v is None:
        return None
    moving = v.moving
    if not moving.any():
        return None
    force = np.sqrt(np.sum(np.where(moving, v.measured ** 2, 0.0)) / moving.sum())
    ratios = [_ratio(float(np.sqrt(np.sum(np.where(moving, (v.measured - m) ** 2, 0.0)) / moving.sum())), float(force))
              for m in (v.identified, v.nominal)]
    return ratios[0], ratios[1]


def validation(c: Campaign) -> Verdict:
    ratios = _residual_ratios(c)
    if ratios is None:
        return _missing("validation run in the parameters artefact")
    identified, nominal = ratios
    return Verdict(HOLDS if identified <= PREDICTS else FAILS,
                   f"RMS residual / RMS force while moving, all struts: identified {sig(identified, 3)}, "
                   f"nominal (CAD) {sig(nominal, 3)} on {c.parameters.validation.label}",
                   f"the identified model's residual is {'within' if identified <= PREDICTS else 'above'} "
                   f"{PREDICTS:g} x the force", _near(identified, PREDICTS))


def feedforward(c: Campaign) -> Verdict:
    tr = c.tracking
    if "rigid_body_friction" not in tr.path_error:
        return _missing("feedforward run with the identified rigid-body and friction model")
    rms = {v: float(np.sqrt(np.mean(tr.path_error[v][tr.moving] ** 2))) for v in ("pd", "rigid_body_friction")}
    struts = {v: float(np.sqrt(np.mean(tr.error_true[v][tr.moving] ** 2))) for v in ("pd", "rigid_body_friction")}
    path, strut = _ratio(rms["rigid_body_friction"], rms["pd"]), _ratio(struts["rigid_body_friction"], struts["pd"])
    worst = max(path, strut)
    return Verdict(HOLDS if worst <= REDUCES else FAILS,
                   f"RMS while moving, PD -> PD + identified feedforward: path {sig(UM * rms['pd'], 3)} -> "
                   f"{sig(UM * rms['rigid_body_friction'], 3)} um ({sig(path, 2)} x), struts "
                   f"{sig(UM * struts['pd'], 3)} -> {sig(UM * struts['rigid_body_friction'], 3)} um ({sig(strut, 2)} x)",
                   f"{'both' if worst <= REDUCES else 'not both'} at most {REDUCES:g} x", _near(worst, REDUCES))


def _trials_text(runs: list[LearningRun], counts: list[int | None]) -> str:
    return "; ".join(f"{r.task}, {law_label(r.law)}: {'never' if n is None else n}" for r, n in zip(runs, counts))


def few_trials(c: Campaign) -> Verdict:
    runs = _runs(c, "decentralised_ff")
    if not runs:
        return _missing("learning run in the PD + feedforward loop (the paper's Fig. 9)")
    counts = [criteria.trials_to_within(_e(r), FEW_FACTOR) for r in runs]
    ok = all(n is not None and n <= FEW_TRIALS for n in counts)
    worst = max(np.inf if n is None else n for n in counts)
    return Verdict(HOLDS if ok else FAILS, f"trials to stay within {FEW_FACTOR:g} x the final level: "
                   + _trials_text(runs, counts), f"{'all' if ok else 'not all'} within {FEW_TRIALS} trials",
                   bool(np.isfinite(worst) and abs(worst - FEW_TRIALS) <= 1))


def _pairs(runs: list[LearningRun]) -> list[tuple[LearningRun, LearningRun]]:
    by_task: dict[str, dict[str, LearningRun]] = {}
    for r in runs:
        by_task.setdefault(r.task, {})[r.law] = r
    return [(d["phase_lead"], d["contraction_mapping"]) for d in by_task.values()
            if {"phase_lead", "contraction_mapping"} <= set(d)]


def _spread(a: float, b: float) -> float:
    return _ratio(max(a, b), min(a, b)) - 1


def similar(c: Campaign) -> Verdict:
    pairs = _pairs(_runs(c, "decentralised_ff"))
    if not pairs:
        return _missing("pair of both laws on one task in the PD + feedforward loop")
    spreads = [_spread(criteria.final_level(_e(pl)), criteria.final_level(_e(cm))) for pl, cm in pairs]
    text = "; ".join(f"{pl.task}: phase lead {sig(UM * criteria.final_level(_e(pl)), 3)} um, contraction mapping "
                     f"{sig(UM * criteria.final_level(_e(cm)), 3)} um (+{sig(100 * s, 2)} %)"
                     for (pl, cm), s in zip(pairs, spreads))
    worst = max(spreads)
    return Verdict(HOLDS if worst <= SIMILAR else FAILS, "final level: " + text,
                   f"the larger {'within' if worst <= SIMILAR else 'more than'} {100 * SIMILAR:g} % above the smaller",
                   _near(worst, SIMILAR))


def long_term(c: Campaign) -> Verdict:
    if not c.long_runs:
        return _missing("long run")
    short = [r for r in c.long_runs if len(_e(r)) < 4 * criteria.BLOCK]
    if short:
        return Verdict(UNTESTABLE, f"{short[0].label}: {len(_e(short[0]))} trials", f"the block criterion needs at "
                       f"least {4 * criteria.BLOCK} trials per long run")
    drifts = [criteria.drift_after_convergence(_e(r)) for r in c.long_runs]
    ok = all(d.holds for d in drifts)
    text = "; ".join(f"{r.label}, {len(_e(r))} trials: " + ("not converged" if d.converged_block is None else
                     f"converged at block {d.converged_block}, largest later block +{sig(100 * (d.worst_ratio - 1), 2)} %")
                     for r, d in zip(c.long_runs, drifts))
    worst = max((d.worst_ratio for d in drifts if d.converged_block is not None), default=np.nan)
    return Verdict(HOLDS if ok else FAILS, text, f"{'no' if ok else 'a'} block above +{100 * criteria.BLOCK_TOLERANCE:g} %"
                   " of the converged block", _near(worst - 1, criteria.BLOCK_TOLERANCE))


def _levels(c: Campaign) -> dict[str, list[tuple[float, LearningRun]]]:
    by_law: dict[str, list[tuple[float, LearningRun]]] = {}
    for level, run in sorted(c.noise_study, key=lambda x: x[0]):
        by_law.setdefault(run.law, []).append((level, run))
    return {law: runs for law, runs in by_law.items() if len(runs) > 1}


def noise_rate(c: Campaign) -> Verdict:
    by_law = _levels(c)
    if not by_law:
        return _missing("noise study with two levels of one law")
    parts, spreads = [], []
    for law, runs in by_law.items():
        lives = [criteria.half_life(_e(r)) for _, r in runs]
        known = [n for n in lives if n is not None]
        spreads.append(max(known) - min(known) if len(known) == len(lives) else np.inf)
        parts.append(f"{law_label(law)}: " + ", ".join(f"x {level:g}: {'-' if n is None else n}"
                                                        for (level, _), n in zip(runs, lives)))
    worst = max(spreads)
    return Verdict(HOLDS if worst <= RATE_SPREAD else FAILS, "half-life [trials] per noise level: " + "; ".join(parts),
                   f"half-lives {'within' if worst <= RATE_SPREAD else 'not within'} {RATE_SPREAD} trial of each other",
                   bool(np.isfinite(worst) and worst == RATE_SPREAD))


def noise_final(c: Campaign) -> Verdict:
    by_law = _levels(c)
    if not by_law:
        return _missing("noise study with two levels of one law")
    parts, ok, closest = [], True, np.inf
    for law, runs in by_law.items():
        finals = np.array([criteria.final_level(_e(r)) for _, r in runs])
        ok &= bool(np.all(np.diff(finals) > 0))
        closest = min(closest, min(_ratio(b, a) for a, b in zip(finals[:-1], finals[1:])) - 1)
        parts.append(f"{law_label(law)}: " + ", ".join(f"x {level:g}: {sig(UM * f, 3)}" for (level, _), f in
                                                        zip(runs, finals)))
    return Verdict(HOLDS if ok else FAILS, "final level [um]: " + "; ".join(parts),
                   f"{'rises' if ok else 'does not rise'} with every step of the noise level", closest < NEAR)


def phase_lead_floor(c: Campaign) -> Verdict:
    runs = [r for level, r in c.noise_study if level == 0 and r.law == "phase_lead"]
    if not runs:
        return _missing("noise-free phase-lead run")
    ratio = max(_over_floor(r) for r in runs)
    others = [_over_floor(r) for level, r in c.noise_study
              if level == 0 and r.law == "contraction_mapping"]
    text = f"noise 0, final level / noise floor: phase lead {sig(ratio, 3)}"
    text += f", contraction mapping {sig(max(others), 3)}" if others else ""
    return Verdict(HOLDS if ratio > ABOVE_FLOOR else FAILS, text,
                   f"phase lead ends {'above' if ratio > ABOVE_FLOOR else 'within'} {ABOVE_FLOOR:g} x the floor (the "
                   "floor at noise 0 is the plant's non-repeating disturbance; zero error is not reachable here)",
                   _near(ratio, ABOVE_FLOOR))


def _loop_pairs(c: Campaign) -> list[tuple[LearningRun, LearningRun]]:
    out = []
    for pd in _runs(c, "decentralised"):
        cf = [r for r in _runs(c, "centralised") if r.task == pd.task and r.law == pd.law]
        out += [(pd, cf[0])] if cf else []
    return out


def compensation_level(c: Campaign) -> Verdict:
    pairs = _loop_pairs(c)
    if not pairs:
        return _missing("run of one law and task in both the PD and the computed-force loop")
    spreads = [_spread(criteria.final_level(_e(pd)), criteria.final_level(_e(cf))) for pd, cf in pairs]
    text = "; ".join(f"{pd.task}, {law_label(pd.law)}: PD {sig(UM * criteria.final_level(_e(pd)), 3)}, computed force "
                     f"{sig(UM * criteria.final_level(_e(cf)), 3)} um (+{sig(100 * s, 2)} %)"
                     for (pd, cf), s in zip(pairs, spreads))
    worst = max(spreads)
    if worst <= SIMILAR:
        return Verdict(HOLDS, "final level: " + text, f"within {100 * SIMILAR:g} % of each other", _near(worst, SIMILAR))
    runs = [r for pair in pairs for r in pair]
    ratios = [_over_floor(r) for r in runs]
    floors = "; ".join(dict.fromkeys(f"{pd.task}: PD {sig(UM * _floor(pd), 3)}, computed force "
                                     f"{sig(UM * _floor(cf), 3)} um" for pd, cf in pairs))
    if max(ratios) <= AT_FLOOR:
        return Verdict(DIFFERS, f"final level: {text}; noise floors: {floors}", f"the levels differ by more than {100 * SIMILAR:g} %, "
                       f"but each loop ends within {AT_FLOOR:g} x its own noise floor (at most {sig(max(ratios), 3)} x): "
                       "the same level relative to what learning cannot remove", _near(max(ratios), AT_FLOOR))
    return Verdict(FAILS, f"final level: {text}; noise floors: {floors}", f"the levels differ by more than {100 * SIMILAR:g} % and a "
                   f"run ends above {AT_FLOOR:g} x its floor", _near(worst, SIMILAR))


def compensation_speed(c: Campaign) -> Verdict:
    pairs = _loop_pairs(c)
    if not pairs:
        return _missing("run of one law and task in both the PD and the computed-force loop")
    counts = [(criteria.trials_to_within(_e(pd), FEW_FACTOR), criteria.trials_to_within(_e(cf), FEW_FACTOR))
              for pd, cf in pairs]
    big = len(_e(pairs[0][0]))
    slower = [(big if a is None else a) > (big if b is None else b) for a, b in counts]
    text = "; ".join(f"{pd.task}, {law_label(pd.law)}: PD {a}, computed force {b}"
                     for (pd, _), (a, b) in zip(pairs, counts))
    return Verdict(HOLDS if all(slower) else FAILS, f"trials to stay within {FEW_FACTOR:g} x the final level: " + text,
                   f"without compensation slower in {sum(slower)} of {len(slower)} pairs",
                   any(a is not None and b is not None and abs(a - b) <= 1 for a, b in counts))


def attenuation(c: Campaign) -> Verdict:
    runs = [r for r in _runs(c, "decentralised") if r.floor_error is not None]
    if not runs:
        return _missing("PD-loop learning run with its trial signals")
    results = [criteria.learnable_attenuation(r.first_error, r.last_error, r.floor_error,
                                              float(r.time[1] - r.time[0]), BELOW_HZ, START_DB) for r in runs]
    text = "; ".join(f"{r.task}, {law_label(r.law)}, trial 0 -> {len(_e(r)) - 1}: {a.selected} of {a.bins} bins, least "
                     + ("-" if a.selected == 0 else f"{sig(a.least_db, 3)} dB") + f" (whole band {sig(a.band_db, 3)} dB)"
                     for r, a in zip(runs, results))
    if all(a.selected == 0 for a in results):
        return Verdict(UNTESTABLE, text, f"no bin below {BELOW_HZ:g} Hz starts {START_DB:g} dB above the floor")
    least = min(a.least_db for a in results if a.selected)
    return Verdict(HOLDS if least >= ATTENUATION_DB else FAILS, text,
                   f"the bins that start {START_DB:g} dB above the floor are attenuated by "
                   f"{'at least' if least >= ATTENUATION_DB else 'less than'} {ATTENUATION_DB:g} dB",
                   _near(least, ATTENUATION_DB))


def _coupling(runs: list[LearningRun]) -> float:
    """The largest, over the runs, of criteria.coupling_ratio of the measured responses up to COUPLING_HZ."""
    return max(criteria.coupling_ratio(r.freqs, r.response, COUPLING_HZ) for r in runs)


def siso(c: Campaign) -> Verdict:
    per_strut = _runs(c, "centralised", per_strut=True)
    if not per_strut:
        return _missing("run of the paper's per-strut design under computed force")
    ok = all(r.factor < 1 and _over_floor(r) <= AT_FLOOR for r in per_strut)
    text = "; ".join(f"{r.task}, {law_label(r.law)}: coupled factor {factor_text(r.factor)}, final "
                     f"{sig(_over_floor(r), 3)} x floor" for r in per_strut)
    pd = [r for r in c.learning if r.loop != "centralised"]
    if not ok:
        return Verdict(FAILS, text, f"a per-strut design fails the coupled gate or ends above {AT_FLOOR:g} x the floor")
    if pd and _coupling(pd) > 1:
        return Verdict(DIFFERS, text + f"; under PD the other struts feed {sig(_coupling(pd), 2)} x a strut's own "
                       f"response into it (median over f <= {COUPLING_HZ:g} Hz)", "admissible under computed force (the per-strut "
                       "designs pass the coupled gate and end at the floor); under PD the struts are not diagonally "
                       "dominant, and the campaign's PD designs are coupled ones", _near(_coupling(pd), 1.0))
    return Verdict(HOLDS, text, f"the per-strut designs pass the coupled gate and end within {AT_FLOOR:g} x the floor")


def real_machine(c: Campaign) -> Verdict:
    pairs = _pairs(_runs(c, "decentralised_ff")) or _pairs(_runs(c, "decentralised"))
    parts = [f"{pl.task}: contraction mapping / phase lead final level "
             f"{sig(_ratio(criteria.final_level(_e(cm)), criteria.final_level(_e(pl))), 3)}" for pl, cm in pairs]
    signals = _pairs([r for r in _runs(c, "decentralised") if r.first_error is not None])
    for pl, cm in signals:
        dt = float(pl.time[1] - pl.time[0])
        (pl_low, cm_low), (pl_high, cm_high) = ([criteria.band_attenuation_db(r.first_error, r.last_error, dt, *band)
                                                 for r in (pl, cm)] for band in ((0.0, 10.0), (50.0, 0.5 / dt)))
        parts.append(f"{pl.task}, PD: attenuation below 10 Hz phase lead {sig(pl_low, 3)}, contraction mapping "
                     f"{sig(cm_low, 3)} dB; above 50 Hz {sig(pl_high, 3)}, {sig(cm_high, 3)} dB")
    return Verdict(UNTESTABLE, "; ".join(parts) or "-", "the campaign runs the simulated machine only; the numbers "
                   "are what the simulation shows")


def coupling_under_pd(c: Campaign) -> Verdict:
    pd = [r for r in c.learning if r.loop != "centralised"]
    cf = _runs(c, "centralised") + _runs(c, "centralised", per_strut=True)
    if not pd or not cf:
        return _missing("learning design in both a PD and the computed-force loop")
    a, b = _coupling(pd), _coupling(cf)
    ok = a > 1 >= b
    return Verdict(HOLDS if ok else FAILS, f"off-diagonal row sum / diagonal of the measured response, worst strut, median "
                   f"over f <= {COUPLING_HZ:g} Hz, largest over the runs: PD loops {sig(a, 2)}, computed force {sig(b, 2)}",
                   f"{'PD couples the struts beyond their own response, computed force keeps each strut dominant' if ok else 'not so'}",
                   _near(a, 1.0) or _near(b, 1.0))


def _paper_gate(run: LearningRun):
    return criteria.per_strut_phase_lead_gate(run.freqs, run.response, run.coherence, float(run.time[1] - run.time[0]),
                                              len(run.time))


def _distinct_responses(runs: list[LearningRun]) -> list[LearningRun]:
    """One run per measured response (runs that share a response measurement share its design)."""
    seen: dict[bytes, LearningRun] = {}
    for r in runs:
        seen.setdefault(r.response.tobytes(), r)
    return list(seen.values())


def gate_refuses_per_strut(c: Campaign) -> Verdict:
    pd = _distinct_responses([r for r in c.learning if r.loop != "centralised"])
    cf = _distinct_responses([r for r in c.learning if r.loop == "centralised"])
    if not pd or not cf:
        return _missing("measured response in both a PD and the computed-force loop")
    gates = {id(r): _paper_gate(r) for r in pd + cf}
    refused = all(gates[id(r)].factor >= 1 and gates[id(r)].factor > gates[id(r)].per_channel_factor + GATE_MARGIN
                  for r in pd)
    passes = all(gates[id(r)].factor < 1 for r in cf)
    text = "; ".join(f"{LOOPS[r.loop]} ({r.task}): coupled {factor_text(gates[id(r)].factor)} at "
                     f"{sig(gates[id(r)].factor_freq_hz, 3)} Hz, per strut {factor_text(gates[id(r)].per_channel_factor)}"
                     for r in pd + cf)
    worst = [gates[id(r)].factor for r in pd + cf]
    outcome = ("refused under PD, where a per-strut check sees no more than about 1, passed under computed force"
               if refused and passes else "not so in every loop")
    return Verdict(HOLDS if refused and passes else FAILS, "paper's per-strut phase-lead design tuned on each measured "
                   "response: " + text, f"{outcome} (the per-strut contraction mapping needs ARMAX fits of time data "
                   "the artefacts do not keep: not re-tuned here)", any(_near(w, 1.0) for w in worst))


def at_floor(c: Campaign) -> Verdict:
    runs = c.learning
    ratios = [_over_floor(r) for r in runs]
    worst = int(np.argmax(ratios))
    above = sum(x > AT_FLOOR for x in ratios)
    return Verdict(HOLDS if above == 0 else FAILS, f"final level / noise floor: {sig(min(ratios), 3)} to "
                   f"{sig(ratios[worst], 3)} (largest: {runs[worst].label}); {above} of {len(runs)} above {AT_FLOOR:g}",
                   f"{'every' if above == 0 else 'not every'} run ends within {AT_FLOOR:g} x its floor",
                   _near(ratios[worst], AT_FLOOR))


def identified_beats_nominal(c: Campaign) -> Verdict:
    ratios = _residual_ratios(c)
    if ratios is None:
        return _missing("validation run in the parameters artefact")
    identified, nominal = ratios
    return Verdict(HOLDS if identified < nominal else FAILS, f"RMS residual / RMS force while moving: identified "
                   f"{sig(identified, 3)}, nominal (CAD) {sig(nominal, 3)}",
                   f"the identified model {'predicts better' if identified < nominal else 'does not predict better'}",
                   _near(identified, nominal))


LEARNING = "ilc: e_rms_true, noise_floor"
CLAIMS = (
    Claim("excitation", "The optimised excitation conditions the regressor far better than arbitrary motion",
          "Fig. 5; table conditioning", "trajectory: design attrs condition_number, random_median_condition_number",
          "condition number of the scaled base regressor, optimised and median of random feasible designs",
          f"random median >= {FAR_BETTER:g} x optimised (the error bound of eq. 8 at most half)", excitation),
    Claim("validation", "The identified model predicts the measured forces on motion it was not fitted on",
          "figure validation_forces; table validation", "parameters: validation/0/measured_forces, identified_forces, "
          "moving", "RMS residual / RMS force over the moving samples of all struts",
          f"<= {PREDICTS:g} (the model carries >= {100 * (1 - PREDICTS ** 2):g} % of the force power)", validation),
    Claim("feedforward", "Model-based feedforward reduces the tracking error significantly", "Fig. 6, 7; figures "
          "tracking_struts, tracking_path", "tracking: pd/, rigid_body_friction/ error_true, path_error; moving",
          "RMS path and strut errors while moving, identified feedforward over PD alone",
          f"both <= {REDUCES:g}", feedforward),
    Claim("few_trials", "Both learning laws converge within a few trials to a fixed level", "Fig. 9; figure "
          "learning_curves", f"{LEARNING} (PD + feedforward loop)", "first trial from which e_RMS stays within "
          f"{FEW_FACTOR:g} x the final level (mean of the last 5 trials)", f"<= {FEW_TRIALS} trials", few_trials),
    Claim("similar", "Both learning laws show similar performance", "Fig. 9; figure learning_curves",
          f"{LEARNING} (PD + feedforward loop)", "final levels of the two laws on each task",
          f"the larger within {100 * SIMILAR:g} % of the smaller", similar),
    Claim("long_term", "No divergence in the long-term runs", "Fig. 9; figure long_runs", f"{LEARNING} (long runs)",
          "block means of 5 trials after convergence over the converged block",
          f"every later block <= +{100 * criteria.BLOCK_TOLERANCE:g} %", long_term),
    Claim("noise_rate", "The rate of convergence does not change with the noise level", "Fig. 10; figure noise_study",
          f"{LEARNING} (noise study)", "half-life: first trial from which the excess over the final level stays "
          "<= half of trial 0's", f"within {RATE_SPREAD} trial across the levels, per law", noise_rate),
    Claim("noise_final", "The final error grows with the noise level", "Fig. 10; figure noise_study",
          f"{LEARNING} (noise study)", "final level per noise level", "rises with every level, per law", noise_final),
    Claim("phase_lead_floor", "Phase lead does not reach zero error even without noise", "Fig. 10; figure noise_study",
          f"{LEARNING} (noise study, level 0)", "final level / noise floor at noise 0",
          f"> {ABOVE_FLOOR:g}", phase_lead_floor),
    Claim("compensation_level", "The same error level is reached with and without compensation of the nonlinear "
          "dynamics", "Fig. 11; figure loops", f"{LEARNING} (PD and computed-force loops)",
          "final levels, PD alone against computed force + feedforward, per task and law",
          f"within {100 * SIMILAR:g} %", compensation_level),
    Claim("compensation_speed", "Without compensation the learning is slower", "Fig. 11; figure loops",
          f"{LEARNING} (PD and computed-force loops)", f"trials to stay within {FEW_FACTOR:g} x the final level",
          "more trials under PD alone, every pair", compensation_speed),
    Claim("attenuation", "At least 30 dB attenuation below 50 Hz after 20 trials", "Fig. 12; figure periodograms",
          "ilc: trials/error_true[0], [-1], noise_floor_error (PD loop)", f"attenuation of the periodogram bins in "
          f"(0, {BELOW_HZ:g}] Hz that start >= {START_DB:g} dB above the smoothed floor periodogram",
          f">= {ATTENUATION_DB:g} dB at every such bin", attenuation),
    Claim("siso", "The SISO assumption is admissible", "section 'Design of ILC'; table designs",
          "ilc: attrs coupled_factor; e_rms_true, noise_floor; plant/response_*",
          "the paper's per-strut designs under computed force: coupled gate and final level / floor; the coupling "
          "of the measured response under PD", f"gate factor < 1 and final <= {AT_FLOOR:g} x floor (a difference: "
          "under PD the off-diagonal response exceeds the diagonal)", siso),
    Claim("real_machine", "On the real machine contraction mapping did better, especially below 10 Hz and above "
          "50 Hz", "Fig. 13, 14; figures learning_curves, periodograms", "ilc: e_rms_true, trials/error_true",
          "final-level ratio of the laws; attenuation below 10 Hz and above 50 Hz (PD loop)",
          "none: the real machine is not part of the campaign", real_machine),
)
BEYOND = (
    Claim("coupling_under_pd", "Under PD the struts are coupled more than each strut's own response (the per-strut "
          "view does not hold there); computed force keeps each strut dominant", "table designs",
          "ilc: plant/freqs, plant/response_real, plant/response_imag",
          f"median over f <= {COUPLING_HZ:g} Hz of max over struts i of sum_(j != i) |G_ij| / |G_ii|",
          "PD > 1 >= computed force (Gershgorin: below 1 each strut's own response dominates)", coupling_under_pd),
    Claim("gate_refuses_per_strut", "The coupled gate refuses the paper's per-strut phase-lead design under PD, "
          "which a per-strut check would pass; under computed force it passes", "table designs",
          "ilc: time, plant/freqs, plant/response_*, plant/coherence",
          "coupled convergence factor (largest spectral radius of I - G L over the band) of the per-strut "
          "phase-lead design re-tuned on each loop's measured response, and the same on the diagonal alone",
          f"under PD: coupled >= 1 and more than {GATE_MARGIN:g} above the per-strut factor (which is about 1: "
          "above its cutoff the filtered law leaves the error as it is); under computed force: coupled < 1",
          gate_refuses_per_strut),
    Claim("at_floor", "Every 20-trial learning run ends at the noise floor", "table learning_results",
          LEARNING, "final level / noise floor", f"<= {AT_FLOOR:g} for every run", at_floor),
    Claim("identified_beats_nominal", "The identified model predicts the forces better than the CAD parameters",
          "figure validation_forces; table validation", "parameters: validation/0/*_forces, moving",
          "RMS residual / RMS force while moving", "identified < nominal", identified_beats_nominal),
)


def judge_all(c: Campaign, claims: tuple[Claim, ...] = CLAIMS + BEYOND) -> list[ClaimResult]:
    """Every claim's verdict on the campaign `c`."""
    return [ClaimResult(claim, claim.judge(c)) for claim in claims]
