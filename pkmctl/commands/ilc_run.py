"""`pkmctl ilc-run`: measure the closed loop, tune the learning law, gate it on the coupled
convergence factor, run the trials, and write every trial (HDF5 kind "ilc", and `<stem>.csv` with
one row per trial and actuator). A diverging run stops, leaves the target untouched, and writes the
trials done so far to `<stem>_diverged.h5`, which its message names."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from pkmctl.artefacts import Provenance, atomic_h5, atomic_write_csv, output_group
from pkmctl.commands.common import check_inputs, input_path, load_stage, output_path
from pkmctl.config import IlcConfig
from pkmctl.control import armax
from pkmctl.control.learning import LearningDesign, TrialRecord, design_contraction, design_phase_lead, gate, run_trials
from pkmctl.control.plant_measurement import FrequencyResponse, measure_response
from pkmctl.configio import locate
from pkmctl.errors import PkmConfigError, PkmUserError
from pkmctl.plant.simulate import Reference, RunSettings, effective_preset, rigid_body_feedforward
from pkmctl.machine.model import nominal_model
from pkmctl.records import read_strut_signal, read_trajectory, write_machine_identity


def run(config_path: Path, output: Path | None, command_line: list[str], *, strict: bool = False,
        warn: Callable[[str], None] | None = None, progress: Callable[[str], None] | None = None
        ) -> tuple[Path, LearningDesign, TrialRecord]:
    config, preset, machine_path = load_stage(config_path, IlcConfig)
    check_rates(config_path, config, preset)
    target = output_path(config_path, output, config.output)
    traj_path = input_path(config_path, None, config.trajectory, "trajectory")
    record = read_trajectory(traj_path, preset)
    inputs = [machine_path, traj_path]
    n = len(record.time)
    forces = np.zeros((n, 6))
    if config.nominal_feedforward:
        forces = record.nominal_forces
    elif config.feedforward is not None:
        ff_path = input_path(config_path, None, config.feedforward, "feedforward")
        forces = read_strut_signal(ff_path, "feedforward", "force", "N", preset, n)
        inputs.append(ff_path)
    m = config.measurement
    if m.trajectory is not None:
        around_path = input_path(config_path, None, m.trajectory, "measurement.trajectory")
        around = read_trajectory(around_path, preset)
        inputs.append(around_path)
    check_measurable(traj_path if m.trajectory is None else around_path,
                     len(record.time if m.trajectory is None else around.time), config, preset)
    check_trial_count(config_path, config, n)
    check_inputs(inputs, strict, warn)
    ref = _reference(config, preset, record, forces)
    plant = effective_preset(preset, config.effects, config.noise_level)
    settings = RunSettings(controller=config.feedback.law, cf_bandwidth_hz=config.feedback.bandwidth_hz,
                           cf_damping=config.feedback.damping, seed=config.seed)
    motion = ref if m.trajectory is None else _reference(
        config, preset, around, around.nominal_forces if config.nominal_feedforward else np.zeros_like(around.lengths))
    fr = measure_response(plant, motion, settings, period_s=m.period_s, top_hz=m.top_hz, rms=m.rms, seed=m.seed,
                          progress=progress)
    design = design_phase_lead(config, fr) if config.law == "phase_lead" else design_contraction(config, fr, n)
    gate(design, config.gate.force)
    show = (lambda j, rms: progress(f"trial {j + 1}/{config.trials}: e_RMS {1e6 * rms.max():.1f} um")) \
        if progress else None
    trials = run_trials(plant, ref, design, config, show)
    provenance = Provenance.from_config(config, seed_entropy=config.seed, inputs=inputs)
    if trials.diverged:
        partial = target.with_name(target.stem + "_diverged" + target.suffix)
        write(partial, command_line, provenance, preset, record.time, fr, design, trials)
        raise PkmUserError(
            f"learning diverged: e_RMS reached {1e6 * trials.e_rms_measured[-1].max():.1f} um in trial "
            f"{len(trials.e_rms_measured) - 1}, more than {config.divergence_factor:g} times trial 0's "
            f"{1e6 * trials.e_rms_measured[0].max():.1f} um; {target} was not written, the trials done are in {partial}")
    write(target, command_line, provenance, preset, record.time, fr, design, trials)
    return target, design, trials


def check_rates(config_path: Path, config: IlcConfig, preset) -> None:
    """What the config and the machine alone decide, before anything runs: every frequency below
    the controller's Nyquist frequency, and a multisine period that excites at least one bin.
    Raises PkmConfigError with one located line per problem."""
    h = float(preset.controller.sample_time)
    nyquist = 0.5 / h
    m = config.measurement
    frequencies = [("measurement.top_hz", m.top_hz), ("phase_lead.cutoff_hz", config.phase_lead.cutoff_hz),
                   ("contraction.band_hz", config.contraction.band_hz)]
    if config.contraction.weighting is not None:
        frequencies.append(("contraction.weighting.corner_hz", config.contraction.weighting.corner_hz))
    problems = [f"{locate(config_path, key)}: {key}: {value:g} Hz must be below the Nyquist frequency "
                f"{nyquist:g} Hz of the machine's controller (sample time {h:g} s)"
                for key, value in frequencies if value is not None and not value < nyquist]
    n_period = int(round(m.period_s / h))
    if n_period < 4 or int(m.top_hz * n_period * h) < 1:
        problems.append(f"{locate(config_path, 'measurement.period_s')}: measurement.period_s: {m.period_s:g} s "
                        f"with top_hz {m.top_hz:g} Hz excites no frequency; the period must hold at least one "
                        f"period of top_hz and 4 samples of {h:g} s")
    if problems:
        raise PkmConfigError(problems)


def check_measurable(path: Path, n_samples: int, config: IlcConfig, preset) -> None:
    """The motion the response is measured around must last two multisine periods."""
    h = float(preset.controller.sample_time)
    n_period = int(round(config.measurement.period_s / h))
    if n_samples < 2 * n_period:
        raise PkmUserError(f"{path}: the motion lasts {n_samples * h:g} s, but measuring the response needs at "
                           f"least two periods of measurement.period_s = {config.measurement.period_s:g} s; "
                           "shorten the period or use a longer trajectory (measurement.trajectory)")


#: The most trial-samples (trials x samples of the trajectory) one run keeps: each is stored for
#: every strut as error (true and measured) and correction, about 0.7 GB at this bound.
MAX_TRIAL_SAMPLES = 5_000_000


def check_trial_count(config_path: Path, config: IlcConfig, n_samples: int) -> None:
    """Refuse a run whose trials would not fit in memory, before anything runs."""
    if config.trials * n_samples > MAX_TRIAL_SAMPLES:
        raise PkmConfigError(f"{locate(config_path, 'trials')}: trials: {config.trials} trials of {n_samples} samples "
                             f"are {config.trials * n_samples} trial-samples; at most {MAX_TRIAL_SAMPLES} are kept "
                             f"in one run (at most {MAX_TRIAL_SAMPLES // n_samples} trials of this trajectory)")


def _reference(config: IlcConfig, preset, record, forces: np.ndarray) -> Reference:
    """The closed loop's reference of a trajectory record; computed force without a feedforward gets
    the nominal rigid-body forces."""
    ref = Reference(record.time, record.pose, record.twist, record.twist_dot, record.lengths, record.length_rates,
                    forces)
    if config.feedback.law == "computed_force" and not config.nominal_feedforward and config.feedforward is None:
        ref = Reference(**{**ref.__dict__, "feedforward": rigid_body_feedforward(nominal_model(preset), ref)})
    return ref


def trial_table(trials: TrialRecord) -> pd.DataFrame:
    rows = [{"trial": j, "actuator": i + 1, "e_rms_true_m": float(trials.e_rms_true[j, i]),
             "e_rms_measured_m": float(trials.e_rms_measured[j, i]), "noise_floor_m": float(trials.noise_floor[i])}
            for j in range(len(trials.e_rms_true)) for i in range(6)]
    return pd.DataFrame(rows)


def write(target: Path, command_line: list[str], provenance: Provenance, preset, time: np.ndarray,
          fr: FrequencyResponse, design: LearningDesign, trials: TrialRecord) -> None:
    stem = target.with_suffix("")
    with output_group():
        atomic_write_csv(stem.with_name(stem.name + ".csv"), trial_table(trials))
        with atomic_h5(target, "ilc", command_line, provenance) as out:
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
