"""Drive-file iteration (`law: {kind: drive_file}`) beyond the conformance suite: its design refuses a
cut-off above the band where the measured response can be inverted (a scripted plant with a
valve-like roll-off and phase lag), the regularised inverse, the gain schedule, the options' bounds."""
from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from pkmctl.config import DriveFileLaw
from pkmctl.control.laws import design_law
from pkmctl.control.laws.base import coupled_factors
from pkmctl.control.laws.drive_file import regularised_inverse
from pkmctl.control.learning_step import ilc_design
from pkmctl.control.response import FrequencyResponse
from pkmctl.errors import PkmUserError

T = 2e-4  # the HSP's 5 kHz
K = 2


def valve_like(snr: float = 1e4) -> FrequencyResponse:
    """A closed loop through a valve-like second order (100 Hz, damping 0.7) and 3 samples of delay
    (phase lag 2 pi f 3 T), with a 10 % coupling; the coherence of an H1 estimate whose output noise is
    1 / snr of the input's power, |G|^2 snr / (1 + |G|^2 snr), falls with |G|. Measured every 1 Hz to 450 Hz."""
    freqs = np.arange(1.0, 451.0)
    s = 2j * np.pi * freqs
    w = 2 * np.pi * 100.0
    g = w**2 / (s**2 + 2 * 0.7 * w * s + w**2) * np.exp(-s * 3 * T)
    response = g[:, None, None] * np.array([[1.0, 0.1], [0.1, 1.0]])
    coherence = np.abs(response) ** 2 * snr / (1 + np.abs(response) ** 2 * snr)
    return FrequencyResponse(freqs, response, coherence, np.zeros(0), np.zeros(0), T)


def test_a_cut_off_above_the_valves_roll_off_is_refused_naming_where_and_why():
    fr = valve_like()
    with pytest.raises(PkmUserError, match=r"drive_file design is refused: .* up to 4\d\d\.0 Hz \(at 4\d\d\.0 Hz the "
                                           r"smallest singular value of G is 0\.0\d+ \(min_gain 0\.05.*valve.*"
                                           r"lower law\.cutoff_hz to at most"):
        ilc_design(fr, DriveFileLaw(cutoff_hz=380.0), 5000)
    # a noisier measurement: the coherence ends the usable band first, lower down
    with pytest.raises(PkmUserError, match=r"a diagonal coherence is 0\.\d+ \(min_coherence 0\.8\)"):
        ilc_design(valve_like(snr=20.0), DriveFileLaw(cutoff_hz=150.0), 5000)
    gated = ilc_design(fr, DriveFileLaw(cutoff_hz=150.0), 5000)
    assert 0 < gated.factor <= 1 - 0.8 * (1 - 1e-3) + 1e-9  # 1 - gain W sigma^2 / (sigma^2 + lambda^2)


def test_the_gate_refuses_the_inverse_of_another_response():
    """Designed on the valve-like plant, checked on a plant with 5 samples more delay: |1 - 0.8 e^{-j phi}|
    reaches 1 where the extra lag phi = 2 pi f 5 T reaches 66.4 deg (184 Hz), and the gate refuses a
    cut-off above that."""
    fr = valve_like()
    other = FrequencyResponse(fr.freqs, fr.response * np.exp(-2j * np.pi * fr.freqs * 5 * T)[:, None, None],
                              fr.coherence, fr.inputs, fr.outputs, T)
    low = coupled_factors(other, design_law(DriveFileLaw(cutoff_hz=40.0), fr, 5000))
    high = coupled_factors(other, design_law(DriveFileLaw(cutoff_hz=300.0, min_gain=0.01), fr, 5000))
    assert low.factor < 1 <= high.factor
    assert 184 <= high.factor_freq_hz <= 300


def test_the_regularised_inverse_learns_a_weak_direction_slowly_instead_of_amplifying_it():
    g = np.array([[[1.0, 0.0], [0.0, 1e-3]]], dtype=complex)
    inv = regularised_inverse(g, 0.01)  # lambda = 0.01: sigma^2 / (sigma^2 + lambda^2) = 1 / (1 + 100) on the weak one
    np.testing.assert_allclose(np.diag((inv @ g)[0]).real, [1 / (1 + 1e-4), 1e-6 / (1e-6 + 1e-4)], rtol=1e-9)
    np.testing.assert_allclose(regularised_inverse(g, 0.0)[0], np.linalg.inv(g[0]), rtol=1e-12)


def test_the_gain_falls_once_the_step_is_small_against_the_correction():
    fr = valve_like()
    law = design_law(DriveFileLaw(cutoff_hz=100.0, gain=0.8, gain_after=0.2, settle_fraction=0.05), fr, 4000)
    t = np.arange(4000) * T
    e = np.stack([np.sin(2 * np.pi * 10 * t), np.cos(2 * np.pi * 7 * t)], axis=1) * 1e-4
    step = law.step(e)
    np.testing.assert_allclose(law.update(np.zeros_like(e), e), 0.8 * step)  # nothing learnt yet: gain
    u = 100 * e  # the step is 0.8 % of the correction: settled
    np.testing.assert_allclose(law.update(u, e), u + 0.2 * step)
    np.testing.assert_allclose(law.update(u, 10 * e), u + 8 * step)  # 8 %: the gain again


def test_the_options_are_bounded():
    with pytest.raises(ValidationError, match="gain_after .* must not exceed gain"):
        DriveFileLaw(gain=0.3, gain_after=0.5)
    with pytest.raises(ValidationError):
        DriveFileLaw(gain=1.0)
    assert DriveFileLaw(cutoff_hz=100.0, taper=0.2).frequencies() == [("law.cutoff_hz", 100.0)]
