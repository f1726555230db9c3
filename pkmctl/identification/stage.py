"""The identification stage as a library function: runs in, base parameters with their
uncertainty and validation out. No files are read or written here (`pkmctl identify` does that).

Example (records from `pkmctl.read_measurement`, `pkmctl.MeasurementRecord.from_simulation`, or
`MeasurementRecord`s of your own arrays; a whole example in docs/library.md)::

    import pkmctl
    machine = pkmctl.build_machine(pkmctl.load_preset("palida"))
    result = pkmctl.identify(machine, [pkmctl.LoggedRun("run 1", record)],
                             [pkmctl.LoggedRun("circle", other)],
                             derivatives=pkmctl.DerivativeConfig(route="zero_phase"))
    result.estimate.params, result.estimate.std, result.validation_table

Each run takes the Fourier route when it carries the excitation it followed and the route asks for
it, the zero-phase route otherwise (for a fitted run, the Fourier route without an excitation is an
error). On the zero-phase route the measured forces and the regressor are low-passed alike
(`parallel_filter`), the covariance sums the scores in blocks (`score_block`), and a run whose
controller reference lengths are known is solved by instrumental variables (`reference_instruments`).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pkmctl.config import (BaseParameterConfig, CoulombExclusionConfig, DerivativeConfig, EstimatorConfig,
                           IdentifyConfig, ModelConfig)
from pkmctl.control.feedforward import IdentifiedModel
from pkmctl.errors import PkmUserError
from pkmctl.identification.base import BaseParameters, base_parameters
from pkmctl.identification.derivatives import noise_floor_rms, zero_phase_derivatives
from pkmctl.identification.estimation import Estimate, coulomb_exclusion_mask, fit
from pkmctl.identification.instruments import reference_instruments
from pkmctl.identification.motion import MotionEstimate, estimate_motion, parallel_filter, score_block
from pkmctl.identification.regressor import ModelStructure, regressor, standard_parameters
from pkmctl.machine.kinematics import inverse_kinematics, workspace_violations
from pkmctl.machine.machine import Machine
from pkmctl.machine.model import MachineModel
from pkmctl.layouts.measurement import MeasurementRecord
from pkmctl.layouts.trajectory import FourierExcitation

__all__ = ["Identification", "LoggedRun", "ValidationSignals", "identification_basis", "identify",
           "require_samples", "run_motion"]

MOVING_SPEED = IdentifyConfig.model_fields["moving_speed"].default  # m/s, the config's default
MAX_LIMIT_WARNINGS = 6  # limit crossings of a measured motion named one by one
NOISE_RATIO_WARNED = 2.0  # measured / stated length noise beyond which (or below whose inverse) a warning


@dataclass(frozen=True)
class LoggedRun:
    """One run: its measurement (time (N,) s, lengths and forces (N, 6) m and N, optionally the
    controller's reference lengths), the Fourier excitation it followed if known (its window in the
    measurement's own time), and a label naming it in messages and tables."""

    label: str
    measurement: MeasurementRecord
    excitation: FourierExcitation | None = None


@dataclass(frozen=True)
class ValidationSignals:
    """Measured and modelled forces (M, 6) N of one validation run at its evaluation times (M,) s,
    with the identified and with the nominal base parameters (the Coulomb force at rest predicted
    as `at_rest_unknown_sign` says); `moving` (M, 6) bool where the strut moves faster than
    moving_speed; `route` the derivative route taken."""

    label: str
    route: str
    time: np.ndarray
    measured: np.ndarray
    identified: np.ndarray
    nominal: np.ndarray
    moving: np.ndarray


@dataclass(frozen=True)
class Identification:
    """The result of `identify`: the base parameters' definition, the estimate (values, std,
    covariance, residuals), the nominal (CAD) base parameters (B,), the validation signals and
    their table (one row per run and strut, RMS figures in N), the warnings (one line each), and
    the moving-speed threshold (m/s) of the validation figures."""

    base: BaseParameters
    estimate: Estimate
    nominal: np.ndarray
    validation: tuple[ValidationSignals, ...]
    validation_table: tuple[dict, ...]
    warnings: tuple[str, ...]
    moving_speed: float

    @property
    def model(self) -> IdentifiedModel:
        """The identified model as feedforward takes it (`pkmctl.feedforward`)."""
        base = self.base
        return IdentifiedModel(base.structure, list(base.names), base.base_columns, base.dependent_columns,
                               base.grouping, self.estimate.params, self.nominal)


@dataclass(frozen=True)
class _Prepared:
    run: LoggedRun
    motion: MotionEstimate
    regressor: np.ndarray  # (M, 6, B) base regressor at the motion's rows
    threshold: np.ndarray  # (6,) m/s below which the Coulomb sign is uncertain


def structure_of(model: ModelConfig) -> ModelStructure:
    return ModelStructure(per_leg=model.legs == "per_leg", cardan_friction=model.cardan_friction,
                          strut_stiffness=model.strut_stiffness)


def identification_basis(machine: Machine, model: ModelConfig = ModelConfig(),
                         base: BaseParameterConfig = BaseParameterConfig()) -> BaseParameters:
    """The base parameters (identifiable combinations) of the model structure on this machine."""
    return base_parameters(machine.model, machine.limits, structure_of(model), seed=base.seed,
                           n_states=base.states, tol=base.tolerance)


def require_samples(label: str, samples: int, basis: BaseParameters) -> None:
    """A run with fewer than twice as many samples as base parameters is refused (PkmUserError)."""
    if samples < 2 * basis.count:
        raise PkmUserError(f"{label}: {samples} samples are too few to identify {basis.count} "
                           f"base parameters (at least {2 * basis.count} needed)")


def identify(machine: Machine, runs: Sequence[LoggedRun], validation: Sequence[LoggedRun] = (), *,
             model: ModelConfig = ModelConfig(), derivatives: DerivativeConfig = DerivativeConfig(),
             estimator: EstimatorConfig = EstimatorConfig(),
             coulomb_exclusion: CoulombExclusionConfig = CoulombExclusionConfig(),
             base: BaseParameterConfig = BaseParameterConfig(), moving_speed: float = MOVING_SPEED,
             basis: BaseParameters | None = None) -> Identification:
    """Base parameters of the rigid-body and friction model by least squares (or instrumental
    variables) from `runs`, validated on `validation`; the options are the identify config's
    sections, with its defaults. `basis` reuses base parameters already computed for these options.
    Raises PkmUserError for data that cannot be identified (too few samples, unexcited parameters,
    non-finite values) and ValueError for a fitted run on the Fourier route without an excitation."""
    if not runs:
        raise ValueError("identify needs at least one run to fit")
    if not np.isfinite(moving_speed) or moving_speed <= 0:
        raise ValueError(f"moving_speed must be a positive speed in m/s, got {moving_speed!r}")
    bodies = machine.model
    basis = basis or identification_basis(machine, model, base)
    warnings: list[str] = []
    fitted = [_prepare(machine, bodies, basis, run, derivatives, coulomb_exclusion, False, warnings) for run in runs]
    rows_x, rows_y, rows_q = [], [], []
    for item in fitted:
        inner = item.motion.interior
        keep = coulomb_exclusion_mask(item.motion.rates[inner], item.threshold, 1.0)
        rows_x.append(parallel_filter(item.regressor, item.motion)[inner][keep])
        rows_y.append(parallel_filter(item.motion.forces, item.motion)[inner][keep])
        q = reference_instruments(bodies, basis, item.motion, item.run.measurement.time,
                                  item.run.measurement.reference_lengths)
        rows_q.append(None if q is None else q[inner][keep])
    instruments = None if any(q is None for q in rows_q) else np.concatenate(rows_q)
    estimate = fit(np.concatenate(rows_x), np.concatenate(rows_y), weights=estimator.weights,
                   hac_bandwidth=estimator.hac_bandwidth, names=basis.names,
                   rank_tol=1.0 / estimator.max_condition, score_block=score_block([f.motion for f in fitted]),
                   instruments=instruments)
    nominal = basis.from_standard(standard_parameters(bodies, basis.structure))
    signals = []
    for run in validation:
        item = _prepare(machine, bodies, basis, run, derivatives, coulomb_exclusion, True, warnings)
        inner = item.motion.interior
        honest = parallel_filter(at_rest_unknown_sign(item.regressor, basis, item.motion.rates, item.threshold),
                                 item.motion)[inner]
        signals.append(ValidationSignals(run.label, item.motion.route, item.motion.time[inner],
                                         parallel_filter(item.motion.forces, item.motion)[inner],
                                         honest @ estimate.params, honest @ nominal,
                                         np.abs(item.motion.rates[inner]) > moving_speed))
    table = tuple(row for item in signals for row in validation_rows(item, moving_speed))
    return Identification(basis, estimate, nominal, tuple(signals), table, tuple(warnings), float(moving_speed))


def _prepare(machine: Machine, bodies: MachineModel, basis: BaseParameters, run: LoggedRun,
             derivatives: DerivativeConfig, exclusion: CoulombExclusionConfig, validation: bool,
             warnings: list[str]) -> _Prepared:
    """The motion estimate, base regressor and Coulomb sign threshold of one run; its warnings."""
    require_samples(run.label, len(run.measurement.time), basis)
    motion, threshold = run_motion(machine, bodies, run, derivatives, exclusion, validation, warnings)
    a_std = regressor(bodies, basis.structure, motion.pose, motion.twist, motion.twist_dot)
    return _Prepared(run, motion, basis.base_regressor(a_std), threshold)


def run_motion(machine: Machine, bodies: MachineModel, run: LoggedRun, derivatives: DerivativeConfig,
               exclusion: CoulombExclusionConfig, validation: bool, warnings: list[str]
               ) -> tuple[MotionEstimate, np.ndarray]:
    """The motion estimate of one run by the derivative route (the zero-phase one for a validation
    run without its excitation) and the strut speeds (6,) m/s below which its Coulomb sign is
    uncertain; its warnings appended to `warnings`."""
    meas = run.measurement
    route = derivatives.route
    if route == "fourier" and run.excitation is None:
        if not validation:
            raise ValueError(f"{run.label}: the Fourier route needs the excitation the run followed")
        route = "zero_phase"
    noise = length_noise(machine)
    motion = estimate_motion(bodies, meas.time, meas.lengths, meas.forces, route, excitation=run.excitation,
                             harmonics=derivatives.harmonics, cutoff_hz=derivatives.cutoff_hz, length_noise=noise)
    warnings += limit_warnings(run.label, machine, bodies, motion)
    if motion.route == "zero_phase" and derivatives.cutoff_hz is None:
        warnings += noise_warnings(run.label, machine, meas)
    _, rates, _ = zero_phase_derivatives(meas.time, meas.lengths, None, noise_rms=noise)
    jitter = np.sqrt(np.mean((rates[motion.rows] - motion.rates) ** 2, axis=0))
    return motion, np.maximum(exclusion.min_speed, exclusion.factor * jitter)


def limit_warnings(label: str, machine: Machine, bodies: MachineModel, motion: MotionEstimate) -> list[str]:
    """One line per limit that the measured motion crossed (first crossing per limit and strut)."""
    found = workspace_violations(inverse_kinematics(motion.pose, bodies), machine.limits)
    lines = [f"{label}: the measured motion crosses a limit of machine {machine.name!r} at "
             f"{violation.describe(motion.time)}; the data are used as measured"
             for violation in found[:MAX_LIMIT_WARNINGS]]
    if len(found) > MAX_LIMIT_WARNINGS:
        lines.append(f"{label}: and {len(found) - MAX_LIMIT_WARNINGS} more limit crossings")
    return lines


def noise_warnings(label: str, machine: Machine, meas: MeasurementRecord) -> list[str]:
    """A line when the measured lengths' noise floor is not the one the preset states: the
    zero-phase cutoff is chosen for the stated noise (too high for noisier sensors: a fit off by
    tens of sigma)."""
    if len(meas.time) < 64:
        return []
    measured = float(np.median(noise_floor_rms(meas.time, meas.lengths)))
    stated = length_noise(machine)
    if 1.0 / NOISE_RATIO_WARNED <= measured / stated <= NOISE_RATIO_WARNED:
        return []
    return [f"{label}: the measured strut lengths' noise floor is {measured:.3g} m RMS (white "
            f"equivalent, above half the Nyquist frequency), {measured / stated:.2g} times what machine "
            f"{machine.name!r} states ({stated:.3g} m: sensors.length_noise_rms x noise_level, with the "
            "quantisation); the zero-phase cutoff is chosen for the stated figure: correct the preset, or give "
            "derivatives.cutoff_hz"]


def length_noise(machine: Machine) -> float:
    """RMS (m) of the strut-length noise the preset states, quantisation included."""
    s = machine.sensors
    return float(np.hypot(s.length_noise_rms * s.noise_level, s.length_quantisation / np.sqrt(12)))


def at_rest_unknown_sign(base_regressor: np.ndarray, basis: BaseParameters, rates: np.ndarray,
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
        if name in basis.names:
            out[:, strut, basis.names.index(name)] *= scale[:, strut]
    return out


def validation_rows(item: ValidationSignals, moving_speed: float) -> list[dict]:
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
            "measurement": item.label, "route": item.route, "actuator": i + 1,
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
