"""The conformance suite every learning law under `pkmctl/control/laws/` must pass, written once:
its time-domain update is the operator it states in frequency (which the gate checks), it learns
monotonically on a known plant, its design keeps the gate below 1 there, and the gate refuses it on a
coupled plant whose channels, checked one by one, look fine. A new law module is tested here by
existing; nothing names it."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy import signal as sps

from pkmctl.config import LawConfig
from pkmctl.control.laws import design_law, law_modules
from pkmctl.control.laws.base import coupled_factors, factor_text, gate
from pkmctl.control.learning import Schedule, TrialOutput, run_trials
from pkmctl.control.response import FrequencyResponse
from pkmctl.errors import PkmUserError

T = 1e-3
K = 2  # channels: nothing in a law may assume six
POLE = 0.97  # y(k) = POLE y(k-1) + (1 - POLE) u(k-1): a unit-gain low-pass with one sample of delay
TAPS = 400


def law_config(kind: str, **options) -> LawConfig:
    """The options of the law `kind` (its config class found by its `kind`), defaults but `options`."""
    [cls] = [c for c in LawConfig.__subclasses__() if c.model_fields["kind"].default == kind]
    return cls(**options)


KINDS = sorted(law_modules())
# every law with its defaults, and the variants that run another operator
VARIANTS = [(kind, {}) for kind in KINDS] + [("phase_lead", {"form": "q_filter"}),
                                             ("drive_file", {"regularisation": 0.5, "cutoff_hz": 30.0})]


def plant_fir(coupling: float) -> np.ndarray:
    """h (K, K, TAPS) of G = g(z) [[1, coupling], [-coupling, 1]], g the low-pass above."""
    g = sps.lfilter([0.0, 1 - POLE], [1.0, -POLE], np.r_[1.0, np.zeros(TAPS - 1)])
    return np.array([[g, coupling * g], [-coupling * g, g]])


def apply_plant(h: np.ndarray, u: np.ndarray) -> np.ndarray:
    """y (N, K) = P u for the FIR plant h (K, K, M)."""
    return np.stack([sum(sps.lfilter(h[j, i], [1.0], u[:, i]) for i in range(K)) for j in range(K)], axis=1)


def measured(h: np.ndarray, periods: int = 4, n_period: int = 1000, seed: int = 0) -> FrequencyResponse:
    """What a multisine measurement of the FIR plant gives: its exact response on the DFT grid of
    one period, coherence 1, and per input channel the excitation (M,) and the outputs (M, K)."""
    rng = np.random.default_rng(seed)
    freqs = np.arange(1, n_period // 2) / (n_period * T)
    z = np.exp(-2j * np.pi * np.outer(freqs, np.arange(h.shape[-1])) * T)
    response = np.einsum("fm,jim->fji", z, h)
    inputs = rng.standard_normal((K, periods * n_period)) * 1e-5
    outputs = []
    for i in range(K):
        u = np.zeros((inputs.shape[1], K))
        u[:, i] = inputs[i]
        outputs.append(apply_plant(h, u))
    return FrequencyResponse(freqs, response, np.ones(response.shape), inputs, np.array(outputs), T)


def diagonal_only(fr: FrequencyResponse) -> FrequencyResponse:
    """The same measurement as the per-channel view sees it: the off-diagonal response and outputs zeroed."""
    response = np.zeros_like(fr.response)
    response[:, np.arange(K), np.arange(K)] = fr.response[:, np.arange(K), np.arange(K)]
    outputs = np.zeros_like(fr.outputs)
    for i in range(K):
        outputs[i][:, i] = fr.outputs[i][:, i]
    return FrequencyResponse(fr.freqs, response, fr.coherence, fr.inputs, outputs, T)


class FirPlant:
    """The `Plant` protocol on the FIR plant: noise-free, the reference a smooth multi-tone."""

    def __init__(self, h: np.ndarray, n: int):
        self.h = h
        t = np.arange(n) * T
        window = np.sin(np.pi * t / t[-1]) ** 2
        self.reference = np.stack([window * (1e-3 * np.sin(2 * np.pi * 1.5 * t) + 4e-4 * np.sin(2 * np.pi * 6 * t)),
                                   window * 7e-4 * np.cos(2 * np.pi * 2.5 * t)], axis=1)

    def run(self, correction: np.ndarray, trial: int) -> TrialOutput:
        return TrialOutput(apply_plant(self.h, self.reference + correction))

    def limit(self, correction: np.ndarray) -> np.ndarray:
        return correction


@pytest.fixture(scope="module")
def designs():
    """Each law designed on the mildly coupled plant it then learns on."""
    h = plant_fir(0.2)
    fr = measured(h)
    return h, fr, {kind: design_law(law_config(kind), fr, 4000) for kind in KINDS}


def test_there_are_laws_and_each_declares_itself():
    assert {"phase_lead", "contraction_mapping"} <= set(KINDS)
    for kind, module in law_modules().items():
        assert module.KIND == kind and isinstance(module.LABEL, str) and callable(module.design)
        assert law_config(kind).kind == kind


@pytest.mark.parametrize(("kind", "options"), VARIANTS)
def test_the_update_is_the_operator_the_gate_checks(designs, kind, options):
    """On a long trial, a sine error at a measured frequency comes out of the update as
    Q (u + L e) at that frequency, up to the trial's edges."""
    _, fr, _ = designs
    law = design_law(law_config(kind, **options), fr, 4000)
    n = 8000
    t = np.arange(n) * T
    above = fr.freqs[np.argmin(np.abs(fr.freqs - min(1.5 * law.band_hz, 300.0)))]  # where a Q filter acts
    for f in (fr.freqs[2], fr.freqs[10], above):
        e = np.zeros((n, K))
        e[:, 0] = np.cos(2 * np.pi * f * t)
        u = np.zeros((n, K))
        u[:, 1] = 0.5 * np.sin(2 * np.pi * f * t)
        out = law.update(u, e)
        learning, q_filter = law.operators(np.array([f]))
        inner = slice(2000, 6000)
        phasor = lambda x: 2 * np.mean(x[inner] * np.exp(-2j * np.pi * f * t[inner])[:, None], axis=0)  # noqa: E731
        expected = (learning[0] @ phasor(e) + phasor(u) if q_filter is None
                    else q_filter[0] @ (phasor(u) + learning[0] @ phasor(e)))
        np.testing.assert_allclose(phasor(out), expected, rtol=0, atol=2e-3 * np.abs(expected).max())


@pytest.mark.parametrize("kind", KINDS)
def test_the_design_passes_the_gate_on_its_own_plant(designs, kind):
    _, fr, laws = designs
    gated = coupled_factors(fr, laws[kind])
    assert 0 < gated.factor < 1, gated.factor
    gate(gated, force=False)
    assert laws[kind].gains.shape == (K,)


@pytest.mark.parametrize("kind", KINDS)
def test_it_learns_monotonically_on_a_known_plant(designs, kind):
    h, _, laws = designs
    record = run_trials(FirPlant(h, 4000), laws[kind], Schedule(trials=12, divergence_factor=10.0))
    total = record.e_rms_measured.sum(axis=1)
    assert np.all(np.diff(total) <= 1e-9 * total[0]), total
    assert total[-1] < 0.2 * total[0], total
    assert not record.diverged


@pytest.mark.parametrize("kind", KINDS)
def test_the_gate_refuses_a_coupled_plant_that_per_channel_checks_pass(kind):
    """Designed on what each channel alone shows, the law is fine per channel; on the strongly,
    skew-symmetrically coupled plant the coupled factor is past 1, and the gate says so."""
    fr = measured(plant_fir(1.5))
    law = design_law(law_config(kind), diagonal_only(fr), 4000)
    gated = coupled_factors(fr, law)
    assert gated.per_channel_factor < 1 <= gated.factor, (gated.per_channel_factor, gated.factor)
    with pytest.raises(PkmUserError, match="does not pass the coupled-convergence gate"):
        gate(gated, force=False)
    gate(gated, force=True)


@pytest.mark.parametrize(("factor", "text"), [(1.0018925, "1.0019"), (0.5, "0.5000"), (2.16, "2.1600"),
                                              (1.0000000288, "1 + 2.9e-08"), (0.99999993, "1 - 7.0e-08"),
                                              (1.0, "1.0000")])
def test_a_factor_that_trips_the_gate_never_reads_as_one(factor, text):
    """The gate's message and the commands' last lines print a factor to four decimals, and one
    that would round to 1.0000 as its distance from 1: a refused design never reads "1"."""
    assert factor_text(factor) == text


def test_the_gate_message_names_the_factor_past_one():
    fr = measured(plant_fir(1.5))
    law = design_law(law_config("phase_lead"), diagonal_only(fr), 4000)
    gated = coupled_factors(fr, law)
    barely = replace(gated, factor=1 + 2.9e-8)
    with pytest.raises(PkmUserError, match=r"is 1 \+ 2\.9e-08 at "):
        gate(barely, force=False)
