"""Layout of the learning-run artefact (kind "ilc", written by `pkmctl ilc-run`) and of its
per-trial table `<stem>.csv`.

time (N,) s; trials/correction, trials/error_measured, trials/error_true (J, N, 6) m, errors
e = desired - actual; e_rms_measured, e_rms_true (J, 6) m (eq. 29); noise_floor (6,) m and
noise_floor_error (N, 6) m; plant/freqs (F,) Hz, plant/response_real, _imag, plant/coherence
(F, 6, 6) 1; design/gains (6,), design/rho (F,), and what the law stores of its tuning (phase lead: leads,
cutoffs Hz, Nyquist data; contraction mapping: weighting, impulse responses, ARMAX models).
Root attributes: law, coupled_factor, coupled_factor_freq_hz, per_strut_factor, band_hz,
diverged, freeze_after, stopped (only when a safety trip ended the iteration: why), and the
machine's identity.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from pkmctl.artefacts import ArtefactWriter, open_artefact, read_attribute, read_recorded_config
from pkmctl.config import IlcConfig
from pkmctl.control.laws import law_modules
from pkmctl.errors import PkmUserError
from pkmctl.layouts.fields import Field, check_machine, read_fields, write_fields, write_machine_identity
from pkmctl.machine.machine import Machine

if TYPE_CHECKING:
    from pkmctl.control.learning import TrialRecord
    from pkmctl.control.learning_run import LearningRun


def trial_table(trials: "TrialRecord") -> pd.DataFrame:
    """One row per trial and actuator: e_RMS of the true and measured lengths and the noise floor (m)."""
    rows = [{"trial": j, "actuator": i + 1, "e_rms_true_m": float(trials.e_rms_true[j, i]),
             "e_rms_measured_m": float(trials.e_rms_measured[j, i]), "noise_floor_m": float(trials.noise_floor[i])}
            for j in range(len(trials.e_rms_true)) for i in range(6)]
    return pd.DataFrame(rows)


TUNING = "Phi e^{j(1+l)wT} G_ii per strut at the tuning gain"
FIELDS = {
    "time": Field("time", "s", "sample times of a trial", ("N",)),
    "corrections": Field("trials/correction", "m", "strut reference correction of each trial", ("J", "N", 6)),
    "errors_measured": Field("trials/error_measured", "m", "desired minus measured strut length", ("J", "N", 6)),
    "errors_true": Field("trials/error_true", "m", "desired minus true strut length", ("J", "N", 6)),
    "e_rms_measured": Field("e_rms_measured", "m", "eq. 29 per trial and strut, measured", ("J", 6)),
    "e_rms_true": Field("e_rms_true", "m", "eq. 29 per trial and strut, true", ("J", 6)),
    "noise_floor": Field("noise_floor", "m", "eq. 29 of two runs without learning, per strut", (6,)),
    "freqs": Field("plant/freqs", "Hz", "frequencies of the measured response", ("F",)),
    "response_real": Field("plant/response_real", "1", "G (F, output, input), real part", ("F", 6, 6)),
    "response_imag": Field("plant/response_imag", "1", "G (F, output, input), imaginary part", ("F", 6, 6)),
    "coherence": Field("plant/coherence", "1", "quality of each response entry", ("F", 6, 6)),
    "gains": Field("design/gains", "1", "learning gain per strut", (6,)),
    "rho": Field("design/rho", "1", "spectral radius of I - G L per frequency", ("F",)),
    "floor_error": Field("noise_floor_error", "m",
                         "(e_a - e_b) / sqrt(2), true lengths: trial 0 against a run without learning, other seed",
                         ("N", 6)),
}
PHASE_LEAD_FIGURE = {  # what the report's Nyquist figure reads, where a law stores it
    "cutoffs": Field("design/cutoffs", "Hz", "filter cutoff", (6,)),
    "nyquist_real": Field("design/nyquist_real", "1", "Nyquist data, real part", (6, "Q")),
    "nyquist_imag": Field("design/nyquist_imag", "1", "Nyquist data, imaginary part", (6, "Q")),
    "nyquist_freqs": Field("design/nyquist_freqs", "Hz", "frequencies of the Nyquist data", ("Q",)),
}


def write_learning(out: ArtefactWriter, run: "LearningRun", machine: Machine) -> None:
    """The learning-run artefact (kind "ilc"): every trial's correction and errors, e_RMS per trial,
    the noise floor, the measured response, the design and its gate."""
    fr, design, trials = run.response, run.design, run.trials
    write_fields(out, FIELDS, {
        "time": run.time, "corrections": trials.corrections, "errors_measured": trials.errors_measured,
        "errors_true": trials.errors_true, "e_rms_measured": trials.e_rms_measured, "e_rms_true": trials.e_rms_true,
        "noise_floor": trials.noise_floor, "freqs": fr.freqs, "response_real": fr.response.real,
        "response_imag": fr.response.imag, "coherence": fr.coherence, "gains": design.law.gains, "rho": design.rho})
    for name, (values, units, long_name) in design.law.datasets(fr.freqs).items():
        out.dataset(f"design/{name}", values, units, long_name)
    write_fields(out, FIELDS, {"floor_error": trials.floor_error})
    out.attrs("/", law=design.kind, coupled_factor=design.factor, coupled_factor_freq_hz=design.factor_freq_hz,
              per_strut_factor=design.per_channel_factor, band_hz=design.law.band_hz, diverged=trials.diverged,
              freeze_after=trials.freeze_after)
    if trials.stopped:  # a safety trip ended the iteration
        out.attrs("/", stopped=trials.stopped)
    write_machine_identity(out, machine)


@dataclass(frozen=True, eq=False)
class LearningSummary:
    """What the report reads of a learning run: its law and recorded config, times (N,) s, e_RMS
    (J, 6) m per trial on the true lengths, the noise floor (6,) m, the true errors (N, 6) m of the
    first and last trial (or None), the gate (factor, its frequency Hz, the per-strut factor, the
    band Hz), gains (6,), and where the law stores them (phase lead), its cutoffs (6,) Hz and
    Nyquist data (6, Q), else None; diverged; with the signals also the non-repeating error
    (N, 6) m of the noise floor (`floor_error`, else None); the measured closed-loop response
    (F, 6, 6) 1 (output, input) at `freqs` (F,) Hz and its coherence (F, 6, 6) 1."""

    law: str
    config: IlcConfig
    time: np.ndarray
    e_rms_true: np.ndarray
    noise_floor: np.ndarray
    first_error: np.ndarray | None
    last_error: np.ndarray | None
    factor: float
    factor_freq_hz: float
    per_strut_factor: float
    band_hz: float
    gains: np.ndarray
    cutoffs: np.ndarray | None
    nyquist: np.ndarray | None
    diverged: bool
    floor_error: np.ndarray | None = None
    freqs: np.ndarray | None = None
    response: np.ndarray | None = None
    coherence: np.ndarray | None = None


def read_learning_summary(path: Path, machine: Machine, with_signals: bool) -> LearningSummary:
    """The summary of a learning-run artefact made for `machine` (the trial signals only with
    `with_signals`: the first and the last trial, read alone)."""
    with open_artefact(path, "ilc") as f:
        check_machine(path, f, machine, "learning run")
        law = read_attribute(f, "law", str, default="")
        if law not in law_modules():
            raise PkmUserError(f"{path}: attribute 'law' is {law!r}; expected one of {', '.join(law_modules())}")
        dims: dict[str, int] = {}
        values = read_fields(f, path, FIELDS, dims, keys=("time", "e_rms_true", "noise_floor", "gains", "freqs",
                                                          "response_real", "response_imag", "coherence")
                             + (("floor_error",) if with_signals else ()))
        if dims["J"] == 0:
            raise PkmUserError(f"{path}: the run holds no trial")
        errors = f.get(FIELDS["errors_true"].path)
        if errors is None or errors.ndim != 3 or errors.shape != (dims["J"], dims["N"], 6):
            raise PkmUserError(f"{path}: dataset 'trials/error_true' is missing or does not match its "
                               f"{dims['J']} trials of {dims['N']} samples")
        first, last = (np.asarray(errors[j], dtype=float) for j in (0, -1)) if with_signals else (None, None)
        cutoffs = nyquist = None
        if PHASE_LEAD_FIGURE["nyquist_real"].path in f:
            lead = read_fields(f, path, PHASE_LEAD_FIGURE, dims, keys=("cutoffs", "nyquist_freqs", "nyquist_real",
                                                                        "nyquist_imag"))
            cutoffs, nyquist = lead["cutoffs"], lead["nyquist_real"] + 1j * lead["nyquist_imag"]
        attrs = {key: read_attribute(f, key, float)
                 for key in ("coupled_factor", "coupled_factor_freq_hz", "per_strut_factor", "band_hz")}
        return LearningSummary(law, read_recorded_config(f, IlcConfig), values["time"], values["e_rms_true"],
                               values["noise_floor"], first, last, attrs["coupled_factor"],
                               attrs["coupled_factor_freq_hz"], attrs["per_strut_factor"], attrs["band_hz"],
                               values["gains"], cutoffs, nyquist, read_attribute(f, "diverged", bool, default=False),
                               values.get("floor_error"), values["freqs"],
                               values["response_real"] + 1j * values["response_imag"], values["coherence"])
