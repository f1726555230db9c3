"""Layout of the learning-run artefact (kind "ilc", written by `pkmctl ilc-run`) and of its
per-trial table `<stem>.csv`.

time (N,) s; trials/correction, trials/error_measured, trials/error_true (J, N, 6) m, errors
e = desired - actual; e_rms_measured, e_rms_true (J, 6) m (eq. 29); noise_floor (6,) m and
noise_floor_error (N, 6) m; plant/freqs (F,) Hz, plant/response_real, _imag, plant/coherence
(F, 6, 6) 1; design/gains (6,), design/rho (F,), and per law its tuning (phase lead: leads,
cutoffs Hz, Nyquist data; contraction mapping: weighting, impulse responses, ARMAX models).
Root attributes: law, coupled_factor, coupled_factor_freq_hz, per_strut_factor, band_hz,
diverged, freeze_after, and the machine's identity.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from pkmctl.artefacts import ArtefactWriter
from pkmctl.config import MachinePreset
from pkmctl.control import armax
from pkmctl.records import write_machine_identity

if TYPE_CHECKING:
    from pkmctl.control.learning import TrialRecord
    from pkmctl.control.learning_run import LearningRun


def trial_table(trials: "TrialRecord") -> pd.DataFrame:
    """One row per trial and actuator: e_RMS of the true and measured lengths and the noise floor (m)."""
    rows = [{"trial": j, "actuator": i + 1, "e_rms_true_m": float(trials.e_rms_true[j, i]),
             "e_rms_measured_m": float(trials.e_rms_measured[j, i]), "noise_floor_m": float(trials.noise_floor[i])}
            for j in range(len(trials.e_rms_true)) for i in range(6)]
    return pd.DataFrame(rows)


def write_learning(out: ArtefactWriter, run: "LearningRun", preset: MachinePreset) -> None:
    """The learning-run artefact (kind "ilc"): every trial's correction and errors, e_RMS per trial,
    the noise floor, the measured response, the design and its gate."""
    time, fr, design, trials = run.time, run.response, run.design, run.trials
    out.dataset("time", time, "s", "sample times of a trial")
    out.dataset("trials/correction", trials.corrections, "m", "strut reference correction of each trial")
    out.dataset("trials/error_measured", trials.errors_measured, "m", "desired minus measured strut length")
    out.dataset("trials/error_true", trials.errors_true, "m", "desired minus true strut length")
    out.dataset("e_rms_measured", trials.e_rms_measured, "m", "eq. 29 per trial and strut, measured")
    out.dataset("e_rms_true", trials.e_rms_true, "m", "eq. 29 per trial and strut, true")
    out.dataset("noise_floor", trials.noise_floor, "m", "eq. 29 of two runs without learning, per strut")
    out.dataset("plant/freqs", fr.freqs, "Hz", "frequencies of the measured response")
    out.dataset("plant/response_real", fr.response.real, "1", "G (F, output, input), real part")
    out.dataset("plant/response_imag", fr.response.imag, "1", "G (F, output, input), imaginary part")
    out.dataset("plant/coherence", fr.coherence, "1", "quality of each response entry")
    out.dataset("design/gains", design.gains, "1", "learning gain per strut")
    out.dataset("design/rho", design.rho, "1", "spectral radius of I - G L per frequency")
    if design.phase_lead is not None:
        out.dataset("design/leads", np.array([d.lead for d in design.phase_lead]), "1", "lead in samples")
        out.dataset("design/cutoffs", np.array([d.cutoff_hz for d in design.phase_lead]), "Hz", "filter cutoff")
        nyquist = np.array([d.nyquist for d in design.phase_lead])  # (6, F) for the report's Figure 8
        tuning = "Phi e^{j(1+l)wT} G_ii per strut at the tuning gain"
        out.dataset("design/nyquist_real", nyquist.real, "1", f"{tuning}, real part")
        out.dataset("design/nyquist_imag", nyquist.imag, "1", f"{tuning}, imaginary part")
        out.dataset("design/nyquist_freqs", design.phase_lead[0].freqs_hz, "Hz", "frequencies of the Nyquist data")
    if design.weighting is not None:
        out.dataset("design/weighting", design.weighting.gain(fr.freqs), "1",
                    "W(f) of the contraction update L = Phi P^T W at the measured frequencies")
    if design.impulse is not None:
        out.dataset("design/impulse", design.impulse, "1",
                    "P: ARMAX impulse response per strut (6, M), or strut-to-strut FIR (6, 6, M)")
    if design.armax_models is not None:
        models = design.armax_models
        out.dataset("design/armax/orders", np.array([m.orders for m in models]), "1",
                    "ARMAX orders per strut: na, nb, nc, delay (samples), chosen by BIC")
        out.dataset("design/armax/one_step_fit", np.array([m.one_step_fit for m in models]), "%",
                    "one-step-prediction fit 100 (1 - |y - yhat| / |y - mean y|) per strut")
        out.dataset("design/armax/simulation_fit", np.array([m.simulation_fit for m in models]), "%",
                    "free-run simulation fit per strut")
        for name, label in (("a", "A: a1 .. a_na"), ("b", "B: b0 .. b_(nb-1)"), ("c", "C: c1 .. c_nc")):
            width = max(len(getattr(m, name)) for m in models)
            coefficients = np.zeros((6, max(width, 1)))
            for i, m in enumerate(models):
                coefficients[i, :len(getattr(m, name))] = getattr(m, name)
            out.dataset(f"design/armax/{name}", coefficients, "1",
                        f"{label} per strut, zero-padded beyond the orders")
        unit = [armax.unit_height_impulse_response(m, design.impulse.shape[-1]) for m in models]
        out.dataset("design/armax/unit_impulse", np.array([h for h, _ in unit]), "1",
                    "impulse response per strut scaled to unit height (h / max |h|)")
        out.dataset("design/armax/impulse_scale", np.array([s for _, s in unit]), "1", "max |h| per strut")
        model_response = np.array([armax.frequency_response(m, fr.freqs, fr.sample_time) for m in models]).T
        out.dataset("design/armax/response_real", model_response.real, "1",
                    "frequency response of each strut's model at plant/freqs (F, strut), real part")
        out.dataset("design/armax/response_imag", model_response.imag, "1",
                    "frequency response of each strut's model at plant/freqs (F, strut), imaginary part")
    out.dataset("noise_floor_error", trials.floor_error, "m",
                "(e_a - e_b) / sqrt(2), true lengths: trial 0 against a run without learning, other seed")
    out.attrs("/", law=design.law, coupled_factor=design.factor, coupled_factor_freq_hz=design.factor_freq_hz,
              per_strut_factor=design.per_strut_factor, band_hz=design.band_hz, diverged=trials.diverged,
              freeze_after=trials.freeze_after)
    write_machine_identity(out, preset)
