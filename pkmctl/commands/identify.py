"""`pkmctl identify`: base parameters by least squares from measurement artefacts, validated on others.

Writes the parameter artefact (HDF5) and beside it `<stem>.csv` (one row per base parameter) and
`<stem>_validation.csv` (per validation measurement and actuator: measured against modelled force).
Reads only what a real machine measures: never a simulation's `truth/` group.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from pkmctl.artefacts import Provenance, atomic_h5, atomic_write_csv, output_group
from pkmctl.commands.common import check_inputs, input_path, load_stage, output_path
from pkmctl.configio import locate
from pkmctl.config import IdentifyConfig, MachinePreset, MeasurementInput
from pkmctl.errors import PkmConfigError, PkmUserError
from pkmctl.identification.base import BaseParameters, base_parameters
from pkmctl.identification.derivatives import zero_phase_derivatives
from pkmctl.identification.estimation import Estimate, coulomb_exclusion_mask, fit
from pkmctl.identification.motion import MotionEstimate, estimate_motion
from pkmctl.identification.regressor import ModelStructure, regressor, standard_parameters
from pkmctl.machine.model import MachineModel, nominal_model
from pkmctl.records import MeasurementRecord, read_measurement, read_trajectory, write_machine_identity

FAST_STRUT = 0.01  # m/s: validation residuals are also given over samples where the strut moves faster


@dataclass(frozen=True)
class Dataset:
    """One measurement prepared for the model: its motion estimate and the base regressor."""

    label: str
    motion: MotionEstimate
    regressor: np.ndarray  # (M, 6, B)


@dataclass(frozen=True)
class ValidationSignals:
    """Measured and modelled forces (M, 6) N of one validation measurement at its evaluation times
    (M,) s, with the identified and with the nominal base parameters."""

    label: str
    time: np.ndarray
    measured: np.ndarray
    identified: np.ndarray
    nominal: np.ndarray


def structure_of(config: IdentifyConfig) -> ModelStructure:
    return ModelStructure(per_leg=config.model.legs == "per_leg", cardan_friction=config.model.cardan_friction,
                          strut_stiffness=config.model.strut_stiffness)


def prepare(config_path: Path, config: IdentifyConfig, preset: MachinePreset, model: MachineModel,
            base: BaseParameters, item: MeasurementInput, key: str, validation: bool
            ) -> tuple[Dataset, MeasurementRecord, list[Path]]:
    """Read a measurement and its trajectory, estimate the motion, build the base regressor. For
    validation a motion that is not a Fourier excitation takes the zero-phase route."""
    meas_path = input_path(config_path, None, item.measurement, f"{key}.measurement")
    traj_path = input_path(config_path, None, item.trajectory, f"{key}.trajectory")
    meas = read_measurement(meas_path, preset)
    traj = read_trajectory(traj_path, preset)
    route = config.derivatives.route
    if route == "fourier" and traj.excitation is None:
        if not validation:
            raise PkmConfigError(f"{locate(config_path, 'derivatives.route')}: derivatives.route: {traj_path} "
                                 "is not a Fourier excitation; use route zero_phase for it")
        route = "zero_phase"
    min_samples = 2 * base.count
    if len(meas.time) < min_samples:
        raise PkmUserError(f"{meas_path}: {len(meas.time)} samples are too few to identify {base.count} "
                           f"base parameters (at least {min_samples} needed)")
    motion = estimate_motion(model, meas.time, meas.lengths, meas.forces, route, excitation=traj.excitation,
                             harmonics=config.derivatives.harmonics, cutoff_hz=config.derivatives.cutoff_hz,
                             length_noise=_length_noise(preset))
    a_std = regressor(model, base.structure, motion.pose, motion.twist, motion.twist_dot)
    return Dataset(str(meas_path), motion, base.base_regressor(a_std)), meas, [meas_path, traj_path]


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
    rows_x, rows_y = [], []
    for k, item in enumerate(config.measurements):
        data, meas, paths = prepare(config_path, config, preset, model, base, item, f"measurements[{k}]", False)
        inputs += paths
        jitter = speed_jitter(preset, data, meas.time, meas.lengths)
        threshold = np.maximum(config.coulomb_exclusion.min_speed, config.coulomb_exclusion.factor * jitter)
        keep = coulomb_exclusion_mask(data.motion.rates, threshold, 1.0)
        rows_x.append(data.regressor[keep])
        rows_y.append(data.motion.forces[keep])
    estimate = fit(np.concatenate(rows_x), np.concatenate(rows_y), weights=config.estimator.weights,
                   hac_bandwidth=config.estimator.hac_bandwidth, names=base.names,
                   rank_tol=1.0 / config.estimator.max_condition)
    nominal_base = base.from_standard(standard_parameters(model, structure))
    validation, signals = [], []
    for k, item in enumerate(config.validation):
        data, _, paths = prepare(config_path, config, preset, model, base, item, f"validation[{k}]", True)
        inputs += paths
        validation += validation_rows(data, estimate.params, nominal_base)
        signals.append(ValidationSignals(data.label, data.motion.time, data.motion.forces,
                                         data.regressor @ estimate.params, data.regressor @ nominal_base))
    check_inputs(inputs, strict, warn)
    provenance = Provenance.from_config(config, inputs=inputs)
    write_outputs(target, command_line, provenance, preset, base, estimate, nominal_base, validation, signals)
    return target, estimate, base


def validation_rows(data: Dataset, params: np.ndarray, nominal_base: np.ndarray) -> list[dict]:
    """Per actuator: RMS of measured force, of measured minus modelled (identified and nominal
    parameters), and the same residual over samples where that strut moves faster than FAST_STRUT."""
    measured = data.motion.forces
    identified = data.regressor @ params
    nominal = data.regressor @ nominal_base
    rows = []
    for i in range(6):
        fast = np.abs(data.motion.rates[:, i]) > FAST_STRUT
        rms = lambda x: float(np.sqrt(np.mean(x**2))) if x.size else ""  # noqa: E731  (no samples: empty cell)
        force_rms = rms(measured[:, i])
        rows.append({
            "measurement": data.label, "route": data.motion.route, "actuator": i + 1,
            "rms_force_N": force_rms,
            "rms_residual_N": rms(measured[:, i] - identified[:, i]),
            "residual_ratio": rms(measured[:, i] - identified[:, i]) / force_rms,
            "rms_residual_nominal_N": rms(measured[:, i] - nominal[:, i]),
            "residual_ratio_nominal": rms(measured[:, i] - nominal[:, i]) / force_rms,
            "rms_residual_fast_N": rms((measured[:, i] - identified[:, i])[fast]),
            "fast_samples": int(fast.sum()),
        })
    return rows


def write_outputs(target: Path, command_line: list[str], provenance: Provenance, preset: MachinePreset,
                  base: BaseParameters, estimate: Estimate, nominal_base: np.ndarray, validation: list[dict],
                  signals: list[ValidationSignals]) -> None:
    """The parameter artefact and its CSV tables beside it, all or none of them."""
    table = pd.DataFrame({
        "name": base.names, "value": estimate.params, "std": estimate.std, "relative_std": estimate.relative_std,
        "unit": base.units, "nominal_value": nominal_base, "definition": base.definitions()})
    stem = target.with_suffix("")
    with output_group():
        atomic_write_csv(stem.with_name(stem.name + ".csv"), table)
        if validation:
            atomic_write_csv(stem.with_name(stem.name + "_validation.csv"), pd.DataFrame(validation))
        write_parameter_artefact(target, command_line, provenance, preset, base, estimate, nominal_base, signals)


def write_parameter_artefact(target: Path, command_line: list[str], provenance: Provenance, preset: MachinePreset,
                             base: BaseParameters, estimate: Estimate, nominal_base: np.ndarray,
                             signals: list[ValidationSignals] = ()) -> None:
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
                  hac_bandwidth=int(estimate.hac_bandwidth), weights=estimate.weights,
                  model_structure=base.structure.describe(), per_leg=base.structure.per_leg,
                  cardan_friction=base.structure.cardan_friction, strut_stiffness=base.structure.strut_stiffness,
                  base_count=base.count, smallest_kept_singular_ratio=base.smallest_kept_ratio)
        for k, item in enumerate(signals):
            group = f"validation/{k}"
            out.dataset(f"{group}/time", item.time, "s", "evaluation times of the validation motion")
            out.dataset(f"{group}/measured_forces", item.measured, "N", "measured strut forces")
            out.dataset(f"{group}/identified_forces", item.identified, "N", "strut forces of the identified model")
            out.dataset(f"{group}/nominal_forces", item.nominal, "N", "strut forces of the nominal (CAD) model")
            out.attrs(group, measurement=item.label)
        write_machine_identity(out, preset)
