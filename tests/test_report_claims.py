"""The claims table (pkmctl.report.claims) follows the data: every claim is pushed across its
criterion both ways by planted changes of the records read from the golden campaign's artefacts
(and one through an artefact file), and the verdict follows each time. Also: the honest digits of
pkmctl.report.numbers, and no axes of any figure with more than six lines on a crowded campaign."""
from __future__ import annotations

import dataclasses
import shutil

import h5py
import numpy as np
import pytest

from pkmctl.commands.common import load_stage
from pkmctl.config import ReportConfig
from pkmctl.report import claims as C
from pkmctl.report.figures import MAX_LINES, all_figures
from pkmctl.report.numbers import clean, with_std
from pkmctl.report.sources import LOOPS, Campaign, LearningRun, load_campaign
from test_report import GOLDEN, report_config

J = 20
FLOOR = 50e-6  # m, eq. 29 summed over the struts


def load(config_path) -> Campaign:
    config, preset, _ = load_stage(config_path, ReportConfig)
    return load_campaign(config_path, config, preset)


@pytest.fixture(scope="module")
def golden(tmp_path_factory) -> Campaign:
    return load(report_config(tmp_path_factory.mktemp("claims")))


def curve(start: float, final: float, rate: float, trials: int = J) -> np.ndarray:
    """e_RMS (J, 6) m: the excess over `final` shrinking by `rate` per trial, spread over 6 struts."""
    e = final + (start - final) * rate ** np.arange(trials)
    return np.repeat(e[:, None] / 6, 6, axis=1)


def run(base: LearningRun, law: str = "phase_lead", loop: str = "decentralised_ff", task: str = "circle",
        e: np.ndarray | None = None, floor: float = FLOOR, level: float = 1.0, design: str = "coupled",
        **summary) -> LearningRun:
    """A learning run made from a golden one with the planted values."""
    config = base.config.model_copy(update={"law": base.config.law.model_copy(update={"design": design})})
    fields = dict(law=law, config=config, e_rms_true=curve(1e-3, 1.1 * floor, 0.3) if e is None else e,
                  noise_floor=np.full(6, floor / 6))
    fields.update(summary)
    return LearningRun(base.path, task, loop, level, dataclasses.replace(base.summary, **fields))


def verdict(c: Campaign, key: str) -> C.Verdict:
    claim = next(k for k in C.CLAIMS + C.BEYOND if k.key == key)
    return claim.judge(c)


def with_learning(c: Campaign, *runs: LearningRun) -> Campaign:
    return dataclasses.replace(c, learning=list(runs))


def test_every_claim_is_declared_once_with_its_criterion():
    keys = [k.key for k in C.CLAIMS + C.BEYOND]
    assert len(keys) == len(set(keys)) and len(C.CLAIMS) >= 10
    for claim in C.CLAIMS + C.BEYOND:
        assert claim.paper and claim.figure and claim.sources and claim.measure and claim.criterion


def test_excitation_follows_the_condition_numbers(golden):
    good = dataclasses.replace(golden, excitation_attrs={"condition_number": 10.0, "random_median_condition_number": 75.0})
    bad = dataclasses.replace(golden, excitation_attrs={"condition_number": 10.0, "random_median_condition_number": 15.0})
    assert verdict(good, "excitation").verdict == C.HOLDS and verdict(bad, "excitation").verdict == C.FAILS
    assert verdict(golden, "excitation").verdict == C.UNTESTABLE  # the golden excitation is not optimised


def _validation(c: Campaign, scale: float, nominal: float = 1.0) -> Campaign:
    v = c.parameters.validation
    planted = dataclasses.replace(v, identified=v.measured + scale * (v.identified - v.measured),
                                  nominal=v.measured + nominal * (v.nominal - v.measured))
    return dataclasses.replace(c, parameters=dataclasses.replace(c.parameters, validation=planted))


def test_validation_and_the_nominal_model_follow_the_residual(golden):
    identified, nominal = C._residual_ratios(golden)
    small, large = _validation(golden, 0.1 / identified), _validation(golden, 0.3 / identified)
    assert verdict(small, "validation").verdict == C.HOLDS and verdict(large, "validation").verdict == C.FAILS
    worse_nominal = _validation(golden, 1.0, nominal=2 * identified / nominal)
    better_nominal = _validation(golden, 1.0, nominal=0.5 * identified / nominal)
    assert verdict(worse_nominal, "identified_beats_nominal").verdict == C.HOLDS
    assert verdict(better_nominal, "identified_beats_nominal").verdict == C.FAILS


def test_feedforward_follows_the_tracking_errors(golden):
    tr = golden.tracking

    def planted(k: float) -> Campaign:
        t = dataclasses.replace(tr, error_true={**tr.error_true, "rigid_body_friction": k * tr.error_true["pd"]},
                                path_error={**tr.path_error, "rigid_body_friction": k * tr.path_error["pd"]})
        return dataclasses.replace(golden, tracking=t)

    assert verdict(planted(0.2), "feedforward").verdict == C.HOLDS
    assert verdict(planted(0.7), "feedforward").verdict == C.FAILS


def test_few_trials_and_similar_follow_the_learning_curves(golden):
    b = golden.learning[0]
    fast = with_learning(golden, run(b, "phase_lead"), run(b, "contraction_mapping"))
    slow = with_learning(golden, run(b, "phase_lead", e=curve(1e-3, 55e-6, 0.85)), run(b, "contraction_mapping"))
    assert verdict(fast, "few_trials").verdict == C.HOLDS and verdict(slow, "few_trials").verdict == C.FAILS
    apart = with_learning(golden, run(b, "phase_lead", e=curve(1e-3, 80e-6, 0.3)), run(b, "contraction_mapping"))
    assert verdict(fast, "similar").verdict == C.HOLDS and verdict(apart, "similar").verdict == C.FAILS


def test_long_term_follows_a_drift(golden):
    b = golden.learning[0]
    flat = curve(1e-3, 55e-6, 0.3, trials=200)
    drift = flat * np.linspace(1, 1.12, 200)[:, None]
    assert verdict(dataclasses.replace(golden, long_runs=[run(b, e=flat)]), "long_term").verdict == C.HOLDS
    assert verdict(dataclasses.replace(golden, long_runs=[run(b, e=drift)]), "long_term").verdict == C.FAILS


def _noise(golden: Campaign, rates: list[float], finals: list[float], floor0: float = 20e-6) -> Campaign:
    b = golden.learning[0]
    levels = [0.0, 0.5, 1.0, 2.0]
    study = [(lv, run(b, law, e=curve(finals[k] + 80e-6, finals[k], rates[k]), floor=floor0 if lv == 0 else finals[k],
                      level=lv)) for law in ("phase_lead", "contraction_mapping") for k, lv in enumerate(levels)]
    return dataclasses.replace(golden, noise_study=study)


def test_noise_claims_follow_the_noise_study(golden):
    same = _noise(golden, [0.3] * 4, [30e-6, 35e-6, 50e-6, 100e-6])
    assert verdict(same, "noise_rate").verdict == C.HOLDS and verdict(same, "noise_final").verdict == C.HOLDS
    assert verdict(same, "phase_lead_floor").verdict == C.HOLDS  # 30 um over a 20 um floor at noise 0
    changed = _noise(golden, [0.3, 0.3, 0.3, 0.85], [30e-6, 35e-6, 50e-6, 100e-6])
    assert verdict(changed, "noise_rate").verdict == C.FAILS
    flat = _noise(golden, [0.3] * 4, [30e-6, 35e-6, 34e-6, 100e-6])
    assert verdict(flat, "noise_final").verdict == C.FAILS
    at_floor = _noise(golden, [0.3] * 4, [21e-6, 35e-6, 50e-6, 100e-6])
    assert verdict(at_floor, "phase_lead_floor").verdict == C.FAILS


def test_compensation_claims_follow_the_loops(golden):
    b = golden.learning[0]

    def loops(pd_final: float, pd_rate: float, cf_floor: float = FLOOR) -> Campaign:
        return with_learning(golden, run(b, loop="decentralised", e=curve(1e-3, pd_final, pd_rate)),
                             run(b, loop="centralised", e=curve(4e-4, 60e-6, 0.3), floor=cf_floor))

    assert verdict(loops(55e-6, 0.6), "compensation_level").verdict == C.HOLDS
    assert verdict(loops(40e-6, 0.6, cf_floor=45e-6), "compensation_level").verdict == C.DIFFERS
    assert verdict(loops(40e-6, 0.6, cf_floor=30e-6), "compensation_level").verdict == C.FAILS
    assert verdict(loops(55e-6, 0.6), "compensation_speed").verdict == C.HOLDS
    assert verdict(loops(55e-6, 0.1), "compensation_speed").verdict == C.FAILS


def test_attenuation_follows_the_periodograms(golden):
    b = next(r for r in golden.learning if r.law == "phase_lead")

    def planted(attenuation_db: float, floor_scale: float = 1e-3) -> Campaign:
        first = b.first_error
        return with_learning(golden, run(b, loop="decentralised", first_error=first,
                                         last_error=first * 10 ** (-attenuation_db / 20),
                                         floor_error=first * floor_scale))

    assert verdict(planted(40.0), "attenuation").verdict == C.HOLDS
    assert verdict(planted(25.0), "attenuation").verdict == C.FAILS
    assert verdict(planted(40.0, floor_scale=1.0), "attenuation").verdict == C.UNTESTABLE


def _response(b: LearningRun, coupling: float) -> np.ndarray:
    """A response (F, 6, 6) whose off-diagonal row sums are `coupling` x the diagonal."""
    g = np.full((len(b.freqs), 6, 6), coupling / 5, dtype=complex)
    g[:, range(6), range(6)] = 1.0
    return g


def test_siso_and_coupling_follow_the_gate_and_the_response(golden):
    b = golden.learning[0]

    def planted(pd_coupling: float, factor: float = 0.97, final: float = 1.2) -> Campaign:
        per_strut = run(b, loop="centralised", design="per_strut", factor=factor, e=curve(4e-4, final * FLOOR, 0.3),
                        response=_response(b, 0.4))
        pd = run(b, loop="decentralised", response=_response(b, pd_coupling))
        return with_learning(golden, per_strut, pd)

    assert verdict(planted(0.5), "siso").verdict == C.HOLDS
    assert verdict(planted(2.0), "siso").verdict == C.DIFFERS
    assert verdict(planted(0.5, factor=1.05), "siso").verdict == C.FAILS
    assert verdict(planted(0.5, final=1.8), "siso").verdict == C.FAILS
    assert verdict(planted(2.0), "coupling_under_pd").verdict == C.HOLDS
    assert verdict(planted(0.5), "coupling_under_pd").verdict == C.FAILS


def _decoupled_plant(b: LearningRun) -> np.ndarray:
    """A response (F, 6, 6) of six equal first-order struts (20 Hz), no coupling: the per-strut
    phase-lead design passes the coupled gate on it (factor 0.96)."""
    g = np.zeros((len(b.freqs), 6, 6), dtype=complex)
    g[:, range(6), range(6)] = (1 / (1 + 1j * b.freqs / 20.0))[:, None]
    return g


def test_the_gate_finding_follows_the_measured_responses(golden):
    b = golden.learning[0]  # its response, measured under PD: the per-strut design's coupled factor is about 2
    coherence = np.ones_like(b.coherence)

    def planted(pd_response: np.ndarray, cf_response: np.ndarray) -> C.Verdict:
        pd = run(b, loop="decentralised", response=pd_response, coherence=coherence)
        cf = run(b, loop="centralised", response=cf_response, coherence=coherence)
        return verdict(with_learning(golden, pd, cf), "gate_refuses_per_strut")

    assert planted(b.response, _decoupled_plant(b)).verdict == C.HOLDS
    assert planted(_decoupled_plant(b), _decoupled_plant(b)).verdict == C.FAILS  # PD no longer refused
    assert planted(b.response, b.response).verdict == C.FAILS  # computed force no longer passes


def test_real_machine_is_never_judged_but_shows_the_simulation(golden):
    b = golden.learning[0]
    one = with_learning(golden, run(b, "phase_lead"), run(b, "contraction_mapping", e=curve(1e-3, 40e-6, 0.3)))
    other = with_learning(golden, run(b, "phase_lead"), run(b, "contraction_mapping", e=curve(1e-3, 80e-6, 0.3)))
    first, second = verdict(one, "real_machine"), verdict(other, "real_machine")
    assert first.verdict == second.verdict == C.UNTESTABLE and first.measured != second.measured


def test_at_floor_follows_a_planted_artefact(tmp_path):
    """Through the files: e_RMS of a copied golden run rewritten above and below 1.5 x its floor."""
    verdicts = []
    for factor in (1.2, 1.8):
        path = tmp_path / f"run_{factor}.h5"
        shutil.copy(GOLDEN / "studies/circle_pl_decentralised.h5", path)
        with h5py.File(path, "r+") as f:
            floor = f["noise_floor"][()]
            rms = f["e_rms_true"]
            rms[...] = np.repeat(factor * floor[None, :], rms.shape[0], axis=0)
        config = report_config(tmp_path, learning=[{"artefact": str(path), "task": "circle"}])
        verdicts.append(verdict(load(config), "at_floor"))
    assert [v.verdict for v in verdicts] == [C.HOLDS, C.FAILS]
    assert "1.2" in verdicts[0].measured and "1.8" in verdicts[1].measured


def test_a_verdict_near_its_criterion_says_so(golden):
    b = golden.learning[0]
    near = with_learning(golden, run(b, "phase_lead", e=curve(1e-3, 50e-6, 0.3)),
                         run(b, "contraction_mapping", e=curve(1e-3, 62e-6, 0.3)))
    far = with_learning(golden, run(b, "phase_lead"), run(b, "contraction_mapping"))
    assert verdict(near, "similar").near and not verdict(far, "similar").near


@pytest.mark.parametrize("value, std, text", [
    (10.1736, 0.22839, "10.17 ± 0.23"), (-4.67e-5, 0.0076, "0.0000 ± 0.0076"), (24.208, 8.4717, "24.2 ± 8.5"),
    (-3.336, 10.27, "-3 ± 10"), (0.5, 0.0996, "0.50 ± 0.10"), (1234.5, 56.7, "1234 ± 57"),
    (1.5e-7, 2.3e-9, "(1.500 ± 0.023)e-7"), (123456.0, 789.0, "(1.2346 ± 0.0079)e5")])
def test_an_estimate_prints_with_two_digits_of_its_std(value, std, text):
    assert with_std(value, std) == text


def test_round_off_prints_as_zero_and_a_value_does_not():
    assert clean(6.6e-17, 0.3) == 0.0 and clean(-5.9e-17, 0.3) == 0.0
    assert clean(0.07999999999999997, 0.3) == pytest.approx(0.08) and clean(3e-9, 0.3) == 3e-9


def test_no_axes_has_more_than_six_lines_on_a_crowded_campaign(golden):
    b = golden.learning[0]
    learning = [run(b, law, loop, task) for task in ("circle", "square") for loop in LOOPS
                for law in ("phase_lead", "contraction_mapping")] + [run(b, "phase_lead", "centralised", "circle")] * 2
    learning = [dataclasses.replace(r, summary=dataclasses.replace(r.summary, floor_error=r.first_error))
                for r in learning]
    noise = [(lv, run(b, law, level=lv)) for law in ("phase_lead", "contraction_mapping") for lv in range(7)]
    crowded = dataclasses.replace(golden, learning=learning, noise_study=noise, long_runs=[run(b)] * 5)
    figures = all_figures(crowded)
    assert {"learning_curves", "noise_study", "loops", "long_runs", "nyquist", "periodograms"} <= {f.name for f in figures}
    for f in figures:
        for ax in f.figure.axes:
            assert len(ax.lines) <= MAX_LINES == 6, (f.name, ax.get_title(), len(ax.lines))
