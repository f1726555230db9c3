"""Learning-control designs from the measured closed loop, their coupled-convergence gate, and the
trial loop of iterative learning control on the simulated hexapod (SI units, arrays (N, 6)).

Designs:
- phase lead per strut (the paper's tuning on each G_ii), or `coupled`: the per-strut gains and
  leads with one cutoff for all struts, lowered until the coupled convergence factor stays below 1
  up to it;
- contraction mapping: per strut an ARMAX model from the multisine data of the measurement, its
  impulse response P, and Phi = fraction x 2 / ||P||^2; or the 6 x 6 strut-to-strut FIR P. With a
  weighting W (ilc.ErrorWeighting), L = Phi P^T W and the bound uses ||W^{1/2} P||.
The gate is the largest spectral radius of I - G L over the learning band (phase lead: up to the
cutoff; contraction mapping: the measured band), from the full measured 6 x 6 response.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from pkmctl.config import LearningConfig
from pkmctl.control import armax, frequency, ilc
from pkmctl.control.plant_measurement import FrequencyResponse
from pkmctl.errors import PkmUserError
from pkmctl.plant.simulate import Reference, RunSettings, SimulationResult, simulate_closed_loop


@dataclass(frozen=True)
class LearningDesign:
    """A tuned learning law and its coupled check."""

    law: str
    phase_lead: list | None  # PhaseLeadDesign per strut
    impulse: np.ndarray | None  # contraction mapping: P per strut (6, M), or strut to strut (6, 6, M)
    gains: np.ndarray  # (6,) Phi per strut
    band_hz: float  # top of the learning band
    factor: float  # coupled convergence factor: the largest spectral radius of I - G L in the band
    factor_freq_hz: float
    per_strut_factor: float  # the same with the off-diagonal response left out (what a SISO check sees)
    rho: np.ndarray  # (F,) spectral radius over the measured frequencies
    armax_models: list | None = None  # contraction mapping per strut: the ArmaxModel of each strut
    weighting: ilc.ErrorWeighting | None = None  # contraction mapping: L = Phi P^T W


def learning_response(design_law: str, fr: FrequencyResponse, phase_lead: list | None, impulse: np.ndarray | None,
                      gains: np.ndarray, order: int, weighting: ilc.ErrorWeighting | None = None) -> np.ndarray:
    """L(e^{jw}) (F, 6, 6): diagonal learning operator in frequency."""
    f, h = fr.freqs, fr.sample_time
    values = np.zeros((len(f), 6, 6), dtype=complex)
    w = np.ones(len(f)) if weighting is None else weighting.gain(f)
    for i in range(6):
        if design_law == "phase_lead":
            d = phase_lead[i]
            values[:, i, i] = (d.gain * np.exp(1j * 2 * np.pi * f * (1 + d.lead) * h)
                               * frequency.lowpass_gain_squared(f, d.cutoff_hz, order, sample_time=h))
        else:
            taps = impulse[i]
            p = np.exp(-1j * 2 * np.pi * np.outer(f, np.arange(len(taps))) * h) @ taps
            values[:, i, i] = gains[i] * np.conj(p) * w
    return values


def _factors(fr: FrequencyResponse, learning: np.ndarray, band_hz: float) -> tuple[float, float, float, np.ndarray]:
    rho, _, _ = frequency.coupled_convergence(fr.freqs, fr.response, learning)
    diagonal = np.zeros_like(fr.response)
    for i in range(6):
        diagonal[:, i, i] = fr.response[:, i, i]
    rho_diag, _, _ = frequency.coupled_convergence(fr.freqs, diagonal, learning)
    band = fr.freqs <= band_hz
    k = int(np.argmax(np.where(band, rho, -np.inf)))
    return float(rho[k]), float(fr.freqs[k]), float(rho_diag[band].max()), rho


def design_phase_lead(config: LearningConfig, fr: FrequencyResponse) -> LearningDesign:
    pl = config.phase_lead
    leads = range(pl.leads[0], pl.leads[1] + 1)
    designs = [frequency.phase_lead_design(fr.freqs, fr.response[:, i, i], fr.sample_time, leads=leads, gain=pl.gain,
                                           order=pl.order) for i in range(6)]
    if pl.cutoff_hz is not None:
        designs = [d.with_cutoff(pl.cutoff_hz) for d in designs]
    elif pl.design == "coupled":
        cutoff = min(d.cutoff_hz for d in designs)
        for _ in range(60):  # lower the common cutoff until the coupled factor is below 1 up to it
            trial = [d.with_cutoff(cutoff) for d in designs]
            factor = _factors(fr, learning_response("phase_lead", fr, trial, None, None, pl.order), cutoff)[0]
            if factor < 1.0 or cutoff <= fr.freqs[0]:
                break
            cutoff *= 0.9
        designs = [d.with_cutoff(cutoff) for d in designs]
    if pl.gain_fraction != 1.0:  # lead and cutoff as tuned at the full gain; learn with a fraction of it
        designs = [d.with_gain(pl.gain_fraction * d.gain) for d in designs]
    gains = np.array([d.gain for d in designs])
    band = max(d.cutoff_hz for d in designs)
    learning = learning_response("phase_lead", fr, designs, None, None, pl.order)
    factor, freq, per_strut, rho = _factors(fr, learning, band)
    return LearningDesign("phase_lead", designs, None, gains, band, factor, freq, per_strut, rho)


def fir_from_multisine(fr: FrequencyResponse, taps: int) -> np.ndarray:
    """Strut-to-strut impulse responses h (6 outputs, 6 inputs, taps) by least squares on the
    multisine data: y_j = h_ji * u_i for the run that excites strut i alone."""
    h = np.empty((6, 6, taps))
    for i in range(6):
        u = fr.inputs[i]
        lagged = np.zeros((len(u), taps))
        for m in range(taps):
            lagged[m:, m] = u[: len(u) - m]
        h[:, i, :] = np.linalg.lstsq(lagged, fr.outputs[i], rcond=None)[0].T
    return h


def mimo_apply(h: np.ndarray, x: np.ndarray, transpose: bool = False) -> np.ndarray:
    """P x (or P^T x) for the 6 x 6 FIR operator h (6, 6, M) and x (N, 6)."""
    out = np.zeros_like(x)
    for j in range(6):
        for i in range(6):
            if transpose:  # (P^T x)_i = sum_j P_ji^T x_j
                out[:, i] += ilc.apply_pt(h[j, i], x[:, j])
            else:
                out[:, j] += ilc.apply_p(h[j, i], x[:, i])
    return out


def mimo_norm(h: np.ndarray, n: int, iterations: int = 60, seed: int = 0,
               weighting: ilc.ErrorWeighting | None = None) -> float:
    """||P||_2 of the 6 x 6 FIR operator on trials of n samples, by power iteration on P^T P
    (P^T W P with a weighting: ||W^{1/2} P||_2)."""
    x = np.random.default_rng(np.random.SeedSequence(seed)).standard_normal((n, 6))
    value = 0.0
    for _ in range(iterations):
        x /= np.linalg.norm(x)
        px = mimo_apply(h, x)
        y = mimo_apply(h, px if weighting is None else weighting.apply(px), transpose=True)
        value = float(np.sqrt(np.vdot(x, y).real))
        x = y
    return value


def error_weighting(config: LearningConfig, sample_time: float) -> ilc.ErrorWeighting | None:
    """The contraction-mapping weighting W of the config (None: the paper's L = Phi P^T)."""
    w = config.contraction.weighting
    if w is None:
        return None
    try:
        return ilc.ErrorWeighting(w.corner_hz, w.high_fraction, w.order, sample_time)
    except PkmUserError as exc:
        raise PkmUserError(f"contraction.weighting.corner_hz: {exc}") from None


def _fraction_of_bound(cm, bound: float, weighting: ilc.ErrorWeighting | None, strut: int | None = None) -> float:
    """Phi = gain_fraction x bound, refused at or beyond the bound unless forced."""
    gain = cm.gain_fraction * bound
    if gain >= bound and not cm.force:
        norm = "||P||" if weighting is None else "||W^{1/2} P||"
        whose = "the gain" if strut is None else f"the gain of strut {strut + 1}"
        raise PkmUserError(f"contraction.gain_fraction {cm.gain_fraction} puts {whose} at or beyond the bound "
                           f"2/{norm}^2 = {bound:.4g}; use a fraction below 1 or force: true")
    return gain


def design_contraction(config: LearningConfig, fr: FrequencyResponse, n_samples: int) -> LearningDesign:
    cm = config.contraction
    if cm.design == "coupled":
        return design_contraction_coupled(config, fr, n_samples)
    weighting = error_weighting(config, fr.sample_time)
    o = cm.orders
    taps, gains, models = [], [], []
    for i in range(6):
        model = armax.select_orders(fr.inputs[i], fr.outputs[i][:, i], range(o.na[0], o.na[1] + 1),
                                    range(o.nb[0], o.nb[1] + 1), range(o.nc[0], o.nc[1] + 1),
                                    range(o.delay[0], o.delay[1] + 1), min_simulation_fit=cm.min_simulation_fit)
        h = armax.impulse_response(model, cm.impulse_length)
        gain = _fraction_of_bound(cm, ilc.gain_bound(ilc.p_norm(h, n_samples, weighting=weighting)), weighting, i)
        taps.append(h)
        gains.append(gain)
        models.append(model)
    impulse, gains = np.array(taps), np.array(gains)
    learning = learning_response("contraction_mapping", fr, None, impulse, gains, 1, weighting)
    band = min(cm.band_hz, float(fr.freqs.max()))
    factor, freq, per_strut, rho = _factors(fr, learning, band)
    return LearningDesign("contraction_mapping", None, impulse, gains, band, factor, freq, per_strut, rho, models,
                          weighting)


def design_contraction_coupled(config: LearningConfig, fr: FrequencyResponse, n_samples: int) -> LearningDesign:
    """L = Phi P^T with the full strut-to-strut P: I - Phi P P^T is a contraction for any Phi
    below 2 / ||P||^2 when P matches the plant, coupling included."""
    cm = config.contraction
    h = fir_from_multisine(fr, cm.impulse_length)
    weighting = error_weighting(config, fr.sample_time)
    gain = _fraction_of_bound(cm, ilc.gain_bound(mimo_norm(h, n_samples, weighting=weighting)), weighting)
    f, t = fr.freqs, fr.sample_time
    p = np.stack([np.stack([frequency.fir_response(h[j, i], f, t) for i in range(6)], axis=-1) for j in range(6)],
                 axis=1)  # (F, out, in)
    w = np.ones(len(f)) if weighting is None else weighting.gain(f)
    learning = gain * np.conj(np.transpose(p, (0, 2, 1))) * w[:, None, None]
    band = min(cm.band_hz, float(f.max()))
    factor, freq, per_strut, rho = _factors(fr, learning, band)
    return LearningDesign("contraction_mapping", None, h, np.full(6, gain), band, factor, freq, per_strut, rho,
                          weighting=weighting)


def gate(design: LearningDesign, force: bool) -> None:
    """Refuse a design whose coupled convergence factor reaches 1 in its learning band."""
    if design.factor >= 1.0 and not force:
        raise PkmUserError(
            f"the {design.law} design does not pass the coupled-convergence gate: the largest spectral radius "
            f"of I - G L is {design.factor:.3g} at {design.factor_freq_hz:.1f} Hz inside its learning band "
            f"(up to {design.band_hz:.1f} Hz; per strut alone {design.per_strut_factor:.3g}); designs that passed "
            "the gate on the default machine: phase_lead and contraction_mapping with design: coupled, and "
            "computed-force feedback (feedback: {law: computed_force}); or set gate: {force: true}")


@dataclass(frozen=True)
class TrialRecord:
    """Trials 0..J-1: corrections (J, N, 6) m, measured and true errors (J, N, 6) m, e_RMS (J, 6);
    the noise floor (6,) m: eq. 29 of floor_error, the non-repeating error (e_a - e_b) / sqrt(2)
    (N, 6) m of trial 0 and a run without learning that differs only in its noise seed (true
    lengths); freeze_after: the first trial that ran with the frozen correction (J if none did)."""

    corrections: np.ndarray
    errors_measured: np.ndarray
    errors_true: np.ndarray
    e_rms_measured: np.ndarray
    e_rms_true: np.ndarray
    noise_floor: np.ndarray
    floor_error: np.ndarray
    diverged: bool
    freeze_after: int


def run_trials(preset, ref: Reference, design: LearningDesign, config: LearningConfig,
               progress: Callable[[int, np.ndarray], None] | None = None) -> TrialRecord:
    """Iterative learning over the trials: u_{j+1} = u_j + L e_j on the strut references, learning
    from the measured lengths, the corrected reference kept inside the stroke; stops early when
    e_RMS exceeds `divergence_factor` times trial 0's (then `diverged`). With `freeze_after` F,
    only trials 0 .. F - 1 update the correction: trials F, F + 1, ... all run with u_F."""
    lo, hi = (b + s for b, s in zip(preset.limits.stroke, (config.stroke_margin, -config.stroke_margin)))
    n = len(ref.time)
    twin = simulate_closed_loop(preset, ref, _settings(config, config.seed + NOISE_FLOOR_SEED_OFFSET))
    learning_trials = config.trials if config.freeze_after is None else config.freeze_after
    u = np.zeros((n, 6))
    corrections, meas, true, rms_meas, rms_true = [], [], [], [], []
    diverged = False
    for trial in range(config.trials):
        result: SimulationResult = simulate_closed_loop(preset, replace(ref, lengths=ref.lengths + u),
                                                        _settings(config, config.seed + trial))
        e_meas = ref.lengths - result.measured_lengths
        e_true = ref.lengths - result.true_lengths
        corrections.append(u.copy())
        meas.append(e_meas)
        true.append(e_true)
        rms_meas.append(ilc.e_rms(e_meas))
        rms_true.append(ilc.e_rms(e_true))
        if progress:
            progress(trial, rms_true[-1])
        if rms_meas[-1].max() > config.divergence_factor * rms_meas[0].max():
            diverged = True
            break
        if trial + 1 > learning_trials:
            continue
        if design.law == "phase_lead":
            u = ilc.phase_lead_update(u, e_meas, design.phase_lead, preset.controller.sample_time,
                                      form=config.phase_lead.form)
        elif design.impulse.ndim == 3:  # the full strut-to-strut P
            weighted = e_meas if design.weighting is None else design.weighting.apply(e_meas)
            u = u + design.gains[0] * mimo_apply(design.impulse, weighted, transpose=True)
        else:
            u = ilc.contraction_update(u, e_meas, design.impulse, design.gains, weighting=design.weighting)
        u = np.clip(ref.lengths + u, lo, hi) - ref.lengths
    floor_error = (true[0] - (ref.lengths - twin.true_lengths)) / np.sqrt(2.0)
    return TrialRecord(np.array(corrections), np.array(meas), np.array(true), np.array(rms_meas),
                       np.array(rms_true), ilc.e_rms(floor_error), floor_error, diverged,
                       min(learning_trials, config.trials))


NOISE_FLOOR_SEED_OFFSET = 1_000_003  # the twin run's seed, far from the trials' seeds


def _settings(config: LearningConfig, seed: int) -> RunSettings:
    return RunSettings(config.feedback, seed=seed)
