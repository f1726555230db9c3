"""`pkmctl identify`: base parameters by least squares from measurement artefacts, validated on others.

Writes the parameter artefact (HDF5) and beside it `<stem>.csv` (one row per base parameter) and
`<stem>_validation.csv` (per validation measurement and actuator: measured against modelled force).
Reads only what a real machine measures: never a simulation's `truth/` group.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from pkmctl.artefacts import Provenance, atomic_h5, atomic_write_csv, output_group
from pkmctl.commands.common import check_inputs, input_path, load_stage, output_path
from pkmctl.configio import locate
from pkmctl.config import IdentifyConfig, MachinePreset, MeasurementInput
from pkmctl.errors import PkmConfigError, PkmUserError
from pkmctl.identification.alignment import align
from pkmctl.identification.base import BaseParameters, base_parameters
from pkmctl.identification.derivatives import noise_floor_rms, zero_phase_derivatives
from pkmctl.identification.estimation import Estimate, coulomb_exclusion_mask, fit
from pkmctl.identification.instruments import reference_instruments
from pkmctl.identification.motion import MotionEstimate, estimate_motion, parallel_filter, score_block
from pkmctl.identification.regressor import ModelStructure, regressor, standard_parameters
from pkmctl.machine.model import MachineModel, nominal_model
from pkmctl.machine.kinematics import inverse_kinematics, workspace_violations
from pkmctl.records import (FourierExcitation, MeasurementRecord, read_measurement, read_trajectory,
                            write_machine_identity)

MAX_LIMIT_WARNINGS = 6  # limit crossings of a measured motion named one by one


@dataclass(frozen=True)
class Dataset:
    """One measurement prepared for the model: its motion estimate and the base regressor."""

    label: str
    motion: MotionEstimate
    regressor: np.ndarray  # (M, 6, B)


@dataclass(frozen=True)
class ValidationSignals:
    """Measured and modelled forces (M, 6) N of one validation measurement at its evaluation times
    (M,) s, with the identified and with the nominal base parameters (the Coulomb force at rest
    predicted as `at_rest_unknown_sign` says); `moving` (M, 6) bool where the strut moves faster
    than the config's moving_speed."""

    label: str
    time: np.ndarray
    measured: np.ndarray
    identified: np.ndarray
    nominal: np.ndarray
    moving: np.ndarray


def structure_of(config: IdentifyConfig) -> ModelStructure:
    return ModelStructure(per_leg=config.model.legs == "per_leg", cardan_friction=config.model.cardan_friction,
                          strut_stiffness=config.model.strut_stiffness)


def prepare(config_path: Path, config: IdentifyConfig, preset: MachinePreset, model: MachineModel,
            base: BaseParameters, item: MeasurementInput, key: str, validation: bool, strict: bool = False,
            warn: Callable[[str], None] | None = None) -> tuple[Dataset, MeasurementRecord, list[Path]]:
    """Read a measurement (and the trajectory it ran, if given: their match is checked), estimate
    the motion, build the base regressor. A validation motion without a Fourier excitation takes the
    zero-phase route; a measured motion outside a limit of the machine is a warning (it happened).
    A stale input (`check_inputs`) is a warning, or with `strict` an error."""
    meas_path = input_path(config_path, None, item.measurement, f"{key}.measurement")
    meas = read_measurement(meas_path, preset)
    min_samples = 2 * base.count
    if len(meas.time) < min_samples:
        raise PkmUserError(f"{meas_path}: {len(meas.time)} samples are too few to identify {base.count} "
                           f"base parameters (at least {min_samples} needed)")
    paths = [meas_path]
    excitation = None
    if item.trajectory is not None:
        traj_path = input_path(config_path, None, item.trajectory, f"{key}.trajectory")
        traj = read_trajectory(traj_path, preset)
        paths.append(traj_path)
    check_inputs(paths, strict, warn)  # a stale pair is named as such before it is compared
    if item.trajectory is not None:
        match = align(meas.time, meas.lengths, traj.time, traj.lengths, float(preset.controller.sample_time))
        if match.problem:
            raise PkmUserError(f"{meas_path} does not match the trajectory {traj_path} it is said to have run: "
                               f"{match.problem}")
        if traj.excitation is not None:
            ex = traj.excitation
            excitation = replace(ex, window=(ex.window[0] + match.offset, ex.window[1] + match.offset))
    elif item.excitation is not None:
        ex = item.excitation
        excitation = FourierExcitation(ex.fundamental_hz, ex.harmonics, (ex.window_s[0], ex.window_s[1]))
    route = config.derivatives.route
    if route == "fourier" and excitation is None:
        if not validation:
            what = (f"{item.trajectory} is not a Fourier excitation" if item.trajectory is not None else
                    "it needs the excitation: give `trajectory` (the artefact that was run) or `excitation` "
                    "(fundamental_hz, harmonics, window_s of a logged run)")
            raise PkmConfigError(f"{locate(config_path, 'derivatives.route')}: derivatives.route: the Fourier route "
                                 f"needs a Fourier excitation, and {key}: {what}; or use derivatives.route: "
                                 "zero_phase")
        route = "zero_phase"
    if route == "fourier":
        _check_window(config_path, key, meas_path, meas.time, excitation, item.trajectory is not None)
    motion = estimate_motion(model, meas.time, meas.lengths, meas.forces, route, excitation=excitation,
                             harmonics=config.derivatives.harmonics, cutoff_hz=config.derivatives.cutoff_hz,
                             length_noise=_length_noise(preset))
    _warn_limits(meas_path, preset, model, motion, warn)
    if motion.route == "zero_phase" and config.derivatives.cutoff_hz is None:
        _warn_noise(meas_path, preset, meas, warn)
    a_std = regressor(model, base.structure, motion.pose, motion.twist, motion.twist_dot)
    return Dataset(str(meas_path), motion, base.base_regressor(a_std)), meas, paths


def _check_window(config_path: Path, key: str, meas_path: Path, time: np.ndarray, excitation: FourierExcitation,
                  from_trajectory: bool) -> None:
    """The excitation's window of whole periods must lie inside the measurement's time span."""
    start, end = excitation.window
    if time[0] <= start and end <= time[-1] + 0.5 * (time[1] - time[0]):
        return
    if from_trajectory:
        raise PkmUserError(f"{meas_path}: its time runs from {time[0]:.6g} to {time[-1]:.6g} s, but the trajectory's "
                           f"excitation window, aligned on its first sample, is [{start:.6g}, {end:.6g}) s: the run was "
                           "logged shorter than the trajectory")
    raise PkmConfigError(f"{locate(config_path, key + '.excitation.window_s')}: {key}.excitation.window_s: "
                         f"[{start:g}, {end:g}] s is not inside the measurement's time, {time[0]:.6g} to "
                         f"{time[-1]:.6g} s ({meas_path}); give the window in the log's own time")


def _warn_limits(meas_path: Path, preset: MachinePreset, model: MachineModel, motion: MotionEstimate,
                 warn: Callable[[str], None] | None) -> None:
    """One warning per limit that the measured motion crossed (first crossing per limit and strut)."""
    if warn is None:
        return
    found = workspace_violations(inverse_kinematics(motion.pose, model), preset.limits)
    for violation in found[:MAX_LIMIT_WARNINGS]:
        warn(f"warning: {meas_path}: the measured motion crosses a limit of machine {preset.name!r} at "
             f"{violation.describe(motion.time)}; the data are used as measured")
    if len(found) > MAX_LIMIT_WARNINGS:
        warn(f"warning: {meas_path}: and {len(found) - MAX_LIMIT_WARNINGS} more limit crossings")


NOISE_RATIO_WARNED = 2.0  # measured / stated length noise beyond which (or below whose inverse) identify warns


def _warn_noise(meas_path: Path, preset: MachinePreset, meas: MeasurementRecord,
                warn: Callable[[str], None] | None) -> None:
    """A warning when the measured lengths' noise floor is not the one the preset states: the
    zero-phase cutoff is chosen for the stated noise (too high for noisier sensors: a fit off by
    tens of sigma)."""
    if warn is None or len(meas.time) < 64:
        return
    measured = float(np.median(noise_floor_rms(meas.time, meas.lengths)))
    stated = _length_noise(preset)
    if not 1.0 / NOISE_RATIO_WARNED <= measured / stated <= NOISE_RATIO_WARNED:
        warn(f"warning: {meas_path}: the measured strut lengths' noise floor is {measured:.3g} m RMS (white "
             f"equivalent, above half the Nyquist frequency), {measured / stated:.2g} times what machine "
             f"{preset.name!r} states ({stated:.3g} m: sensors.length_noise_rms x noise_level, with the "
             "quantisation); the zero-phase cutoff is chosen for the stated figure: correct the preset, or give "
             "derivatives.cutoff_hz")


def _length_noise(preset: MachinePreset) -> float:
    s = preset.sensors
    return float(np.hypot(s.length_noise_rms * s.noise_level, s.length_quantisation / np.sqrt(12)))


def speed_jitter(preset: MachinePreset, data: Dataset, time: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Per strut (6,), m/s: RMS difference between the strut speeds of the motion estimate and a
    zero-phase derivative of the measured lengths, the jitter of the speed at each sample."""
    _, rates, _ = zero_phase_derivatives(time, lengths, None, noise_rms=_length_noise(preset))
    return np.sqrt(np.mean((rates[data.motion.rows] - data.motion.rates) ** 2, axis=0))


def run(config_path: Path, output: Path | None, command_line: list[str], *, strict: bool = False,
        warn: Callable[[str], None] | None = None) -> tuple[Path, Estimate, BaseParameters]:
    config, preset, machine_path = load_stage(config_path, IdentifyConfig)
    target = output_path(config_path, output, config.output)
    structure = structure_of(config)
    model = nominal_model(preset)
    base = base_parameters(model, preset.limits, structure, seed=config.base.seed, n_states=config.base.states,
                           tol=config.base.tolerance)
    inputs = [machine_path]
    rows_x, rows_y, rows_q, datasets = [], [], [], []
    for k, item in enumerate(config.measurements):
        data, meas, paths = prepare(config_path, config, preset, model, base, item, f"measurements[{k}]", False,
                                    strict, warn)
        inputs += paths
        datasets.append(data)
        threshold = sign_threshold(config, preset, data, meas)
        inner = data.motion.interior
        keep = coulomb_exclusion_mask(data.motion.rates[inner], threshold, 1.0)
        rows_x.append(parallel_filter(data.regressor, data.motion)[inner][keep])
        rows_y.append(parallel_filter(data.motion.forces, data.motion)[inner][keep])
        q = reference_instruments(model, base, data.motion, meas.time, meas.reference_lengths)
        rows_q.append(None if q is None else q[inner][keep])
    instruments = None if any(q is None for q in rows_q) else np.concatenate(rows_q)
    estimate = fit(np.concatenate(rows_x), np.concatenate(rows_y), weights=config.estimator.weights,
                   hac_bandwidth=config.estimator.hac_bandwidth, names=base.names,
                   rank_tol=1.0 / config.estimator.max_condition, score_block=score_block([d.motion for d in datasets]),
                   instruments=instruments)
    nominal_base = base.from_standard(standard_parameters(model, structure))
    validation, signals = [], []
    for k, item in enumerate(config.validation):
        data, meas, paths = prepare(config_path, config, preset, model, base, item, f"validation[{k}]", True, strict,
                                    warn)
        inputs += paths
        inner = data.motion.interior
        honest = parallel_filter(at_rest_unknown_sign(data.regressor, base, data.motion.rates,
                                                      sign_threshold(config, preset, data, meas)), data.motion)[inner]
        moving = np.abs(data.motion.rates[inner]) > config.moving_speed
        measured = parallel_filter(data.motion.forces, data.motion)[inner]
        item_signals = ValidationSignals(data.label, data.motion.time[inner], measured,
                                         honest @ estimate.params, honest @ nominal_base, moving)
        validation += validation_rows(data.label, data.motion.route, item_signals, config.moving_speed)
        signals.append(item_signals)
    provenance = Provenance.from_config(config, inputs=inputs)
    write_outputs(target, command_line, provenance, preset, base, estimate, nominal_base, validation, signals,
                  config.moving_speed)
    return target, estimate, base


def sign_threshold(config: IdentifyConfig, preset: MachinePreset, data: Dataset, meas: MeasurementRecord
                   ) -> np.ndarray:
    """Per strut (6,), m/s: below this speed the sign of the estimated strut speed, and so of the
    Coulomb force, is uncertain (a few times the speed's noise-induced jitter)."""
    jitter = speed_jitter(preset, data, meas.time, meas.lengths)
    return np.maximum(config.coulomb_exclusion.min_speed, config.coulomb_exclusion.factor * jitter)


def at_rest_unknown_sign(base_regressor: np.ndarray, base: BaseParameters, rates: np.ndarray,
                         threshold: np.ndarray) -> np.ndarray:
    """The base regressor (M, 6, B) for predicting forces honestly where a strut is (nearly) at rest.

    The model's Coulomb force is fc sign(rate); at rest the true dry friction is anywhere in
    [-fc, fc] and sign(noisy rate) is a coin toss, so the prediction +-fc is wrong by up to 2 fc.
    Below `threshold` (per strut, m/s) the Coulomb column ramps linearly through zero,
    fc rate / threshold: the middle of what the model allows at rest, never more than fc off."""
    out = base_regressor.copy()
    scale = np.minimum(1.0, np.abs(rates) / threshold)  # (M, 6)
    for strut in range(6):
        name = f"fc_{strut + 1}"
        if name in base.names:
            out[:, strut, base.names.index(name)] *= scale[:, strut]
    return out


def validation_rows(label: str, route: str, item: "ValidationSignals", moving_speed: float) -> list[dict]:
    """Per actuator: RMS of measured force, of measured minus modelled (identified and nominal
    parameters), over all samples and over the samples where that strut moves faster than
    `moving_speed` m/s (the headline figure: at rest the Coulomb force is unknown within +-fc)."""
    rms = lambda x: float(np.sqrt(np.mean(x**2))) if x.size else ""  # noqa: E731  (no samples: empty cell)
    rows = []
    for i in range(6):
        moving = item.moving[:, i]
        measured, identified, nominal = item.measured[:, i], item.identified[:, i], item.nominal[:, i]
        force_rms = rms(measured)
        rows.append({
            "measurement": label, "route": route, "actuator": i + 1,
            "rms_force_N": force_rms,
            "rms_residual_moving_N": rms((measured - identified)[moving]),
            "rms_residual_N": rms(measured - identified),
            "residual_ratio": rms(measured - identified) / force_rms,
            "rms_residual_nominal_moving_N": rms((measured - nominal)[moving]),
            "rms_residual_nominal_N": rms(measured - nominal),
            "residual_ratio_nominal": rms(measured - nominal) / force_rms,
            "moving_samples": int(moving.sum()), "samples": int(moving.size), "moving_speed_m_s": moving_speed,
        })
    return rows


def write_outputs(target: Path, command_line: list[str], provenance: Provenance, preset: MachinePreset,
                  base: BaseParameters, estimate: Estimate, nominal_base: np.ndarray, validation: list[dict],
                  signals: list[ValidationSignals], moving_speed: float) -> None:
    """The parameter artefact and its CSV tables beside it, all or none of them."""
    table = pd.DataFrame({
        "name": base.names, "value": estimate.params, "std": estimate.std, "relative_std": estimate.relative_std,
        "unit": base.units, "nominal_value": nominal_base, "definition": base.definitions()})
    stem = target.with_suffix("")
    with output_group():
        atomic_write_csv(stem.with_name(stem.name + ".csv"), table)
        if validation:
            atomic_write_csv(stem.with_name(stem.name + "_validation.csv"), pd.DataFrame(validation))
        write_parameter_artefact(target, command_line, provenance, preset, base, estimate, nominal_base, signals,
                                 moving_speed)


def write_parameter_artefact(target: Path, command_line: list[str], provenance: Provenance, preset: MachinePreset,
                             base: BaseParameters, estimate: Estimate, nominal_base: np.ndarray,
                             signals: list[ValidationSignals] = (), moving_speed: float = 0.01) -> None:
    with atomic_h5(target, "parameters", command_line, provenance) as out:
        out.dataset("names", np.array(base.names), "", "base parameter names")
        out.dataset("units", np.array(base.units), "", "unit of each base parameter")
        out.dataset("definitions", np.array(base.definitions()), "", "base parameters as standard combinations")
        out.dataset("estimate", estimate.params, "per parameter (see units)", "least-squares estimate")
        out.dataset("std", estimate.std, "per parameter (see units)", "standard deviation")
        out.dataset("relative_std", np.where(np.isfinite(estimate.relative_std), estimate.relative_std, -1.0), "1",
                    "std / |estimate| (-1 where the estimate is 0)")
        out.dataset("covariance", estimate.covariance, "product of the parameters' units", "covariance")
        out.dataset("nominal", nominal_base, "per parameter (see units)", "base parameters of the nominal preset")
        out.dataset("residuals", estimate.residuals, "N", "measured minus modelled force of the fitted samples")
        out.dataset("actuator_sigma", estimate.actuator_sigma, "N", "residual RMS per actuator")
        out.dataset("standard/names", np.array(base.standard_names), "", "standard parameter names")
        out.dataset("standard/base_columns", base.base_columns, "1", "standard index of each base parameter")
        out.dataset("standard/dependent_columns", base.dependent_columns, "1", "standard indices regrouped")
        out.dataset("standard/grouping", base.grouping, "ratio of the parameters' units", "base = own + grouping @ dependent")
        out.dataset("standard/singular_values", base.singular_values, "1", "of the normalised stacked regressor")
        out.attrs("/", condition_number=estimate.condition_number, error_bound=estimate.error_bound,
                  hac_bandwidth=int(estimate.hac_bandwidth), hac_score_block=int(estimate.score_block),
                  solution="instrumental variables: the regressor of the logged reference lengths"
                  if estimate.instrumental else "least squares",
                  prewhitening_order=int(estimate.prewhitening_order), weights=estimate.weights,
                  model_structure=base.structure.describe(), per_leg=base.structure.per_leg,
                  cardan_friction=base.structure.cardan_friction, strut_stiffness=base.structure.strut_stiffness,
                  base_count=base.count, smallest_kept_singular_ratio=base.smallest_kept_ratio)
        for k, item in enumerate(signals):
            group = f"validation/{k}"
            out.dataset(f"{group}/time", item.time, "s", "evaluation times of the validation motion")
            out.dataset(f"{group}/measured_forces", item.measured, "N", "measured strut forces")
            out.dataset(f"{group}/identified_forces", item.identified, "N", "strut forces of the identified model")
            out.dataset(f"{group}/nominal_forces", item.nominal, "N", "strut forces of the nominal (CAD) model")
            out.dataset(f"{group}/moving", item.moving.astype(np.uint8), "1",
                        "1 where the strut moves faster than moving_speed")
            out.attrs(group, measurement=item.label, moving_speed=moving_speed)
        write_machine_identity(out, preset)
