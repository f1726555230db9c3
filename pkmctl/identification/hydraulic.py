"""Identification of the hydraulic actuators from the chamber-pressure equations (docs/hsp.md,
Actuator identification). Pure numerics: records in, a result object out; no I/O.

Per cylinder, with the piston position y = l - l_home (m), the chamber pressures p_A, p_B (Pa,
absolute), their rates, and the spool opening x (normalised; the valve commands through the
valve's second order, `spool_openings`), the truth model's two chamber equations
(`pkmctl.plant.actuators.hydraulic`) read, with beta(p) = beta_0 g(p) and g the known low-pressure
fall-off:

    A y'  = K phi_A + K x_0 psi_A - (1 / beta_0) V_A p_A' / g(p_A) - C_i (p_A - p_B)
   -A y'  = K phi_B + K x_0 psi_B - (1 / beta_0) V_B p_B' / g(p_B) + C_i (p_A - p_B)

    phi_A = max(x, 0) s(p_s - p_A) - max(-x, 0) s(p_A - p_T),   psi_A = s(p_s - p_A) - s(p_A - p_T)
    phi_B = max(-x, 0) s(p_s - p_B) - max(x, 0) s(p_B - p_T),   psi_B = s(p_s - p_B) - s(p_B - p_T)

linear in theta = (K, K x_0, 1 / beta_0, C_i): flow gain, null leakage flow, compliance, internal
leakage (A, the volumes, p_s, p_T and g are the preset's geometry and supply). Each sample gives two
rows (the two chambers), fitted by `pkmctl.identification.estimation.fit` with its honest HAC
covariance, both sides low-passed alike (parallel filtering) at `cutoff_hz` (the zero-phase route:
the displaced flow is the five-point difference of the low-passed piston position, and the
compressibility column V p' / g(p) is d/dt (V G(p)) - V' G(p) of the low-passed V G(p), G the
integral of 1 / g, so that no raw pressure is differentiated). The valve's natural frequency is a
separable nonlinear parameter (the flow lags with the spool; its damping is taken as the preset's):
it is searched for the least residual, then its Gauss-Newton column is added to the final fit, so
that its uncertainty is in the covariance.

The seal friction and the moving mass are in the force equation, A (p_A - p_B) = mechanism +
b y' + F_c sign(y') (`identify_force_equation`): PaLiDA's regressor and estimator on the measured
forces, with the legs' bodies taken from the nominal model (on the HSP their parameters are nearly
confounded with the platform's mass: identified with them, m_plat had a sigma of 5 %).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import optimize
from scipy import signal as sps

from pkmctl.config import ChamberFitConfig, CoulombExclusionConfig, DerivativeConfig
from pkmctl.errors import PkmUserError
from pkmctl.identification.derivatives import zero_phase_lowpass
from pkmctl.identification.estimation import Estimate, coulomb_exclusion_mask, column_scaling, fit
from pkmctl.identification.motion import parallel_filter, score_block
from pkmctl.identification.regressor import ModelStructure, regressor, standard_parameters
from pkmctl.identification.stage import LoggedRun, run_motion
from pkmctl.layouts.measurement import HydraulicRecord
from pkmctl.machine.machine import Machine

__all__ = ["ActuatorIdentification", "ForceEquation", "chamber_regressor", "identify_actuators",
           "identify_force_equation", "spool_openings", "validate_actuators"]

#: The fit's parameters: K, K x_0 (m^3/(s sqrt(Pa))), 1 / beta_0 (1/Pa), C_i (m^3/(s Pa)), and the valve
#: frequency's relative step from the searched one (1).
NAMES = ("flow_gain", "null_flow", "compliance", "internal_leakage", "valve_frequency_step")
_STEP = 1e-3  # relative step of the valve frequency for its Gauss-Newton column


@dataclass(frozen=True)
class ActuatorIdentification:
    """The result of `identify_actuators`, per cylinder (6,) in SI units: flow gain K (m^3/(s
    sqrt(Pa)), one edge at full opening), effective bulk modulus beta_0 (Pa), the valve's natural
    frequency (Hz), null leakage x_0 (fraction of full opening) and internal leakage C_i (m^3/(s Pa)),
    each with its standard deviation; a leakage coefficient the runs cannot tell is NaN (its std the
    one the fit gave). `estimates` the fits (one per cylinder: params in `NAMES`' order, covariance,
    residuals (M, 2) m^3/s of the two chambers); `warnings` one line each."""

    flow_gain: np.ndarray
    flow_gain_std: np.ndarray
    bulk_modulus: np.ndarray
    bulk_modulus_std: np.ndarray
    valve_frequency_hz: np.ndarray
    valve_frequency_std: np.ndarray
    null_leakage: np.ndarray
    null_leakage_std: np.ndarray
    internal_leakage: np.ndarray
    internal_leakage_std: np.ndarray
    estimates: tuple[Estimate, ...]
    warnings: tuple[str, ...]

    def table(self) -> list[dict]:
        """One row per cylinder: each estimate and its std, units in the column names; an
        unidentifiable leakage coefficient an empty cell."""
        columns = (("flow_gain_m3_per_s_sqrtPa", self.flow_gain, self.flow_gain_std),
                   ("bulk_modulus_Pa", self.bulk_modulus, self.bulk_modulus_std),
                   ("valve_frequency_Hz", self.valve_frequency_hz, self.valve_frequency_std),
                   ("null_leakage_opening", self.null_leakage, self.null_leakage_std),
                   ("internal_leakage_m3_per_s_Pa", self.internal_leakage, self.internal_leakage_std))
        cell = lambda v: "" if np.isnan(v) else float(v)  # noqa: E731
        return [{"cylinder": i + 1, **{name: cell(value[i]) for name, value, _ in columns},
                 **{f"{name}_std": float(std[i]) for name, _, std in columns}}
                for i in range(6)]


def spool_openings(commands: np.ndarray, sample_time: float, frequency_hz: float, damping: float) -> np.ndarray:
    """Spool openings (N, k) at the samples, from valve commands (N, k) held over each sample (zero-order
    hold) through x'' = w^2 (u - x) - 2 zeta w x', w = 2 pi frequency_hz, from rest at null."""
    w = 2.0 * np.pi * frequency_hz
    num, den, _ = sps.cont2discrete(([w * w], [1.0, 2.0 * damping * w, w * w]), sample_time, "zoh")
    return sps.lfilter(np.ravel(num), den, commands, axis=0)


def chamber_regressor(actuator, piston: np.ndarray, piston_rate: np.ndarray, pressure_a: np.ndarray,
                      pressure_b: np.ndarray, rate_a: np.ndarray, rate_b: np.ndarray, opening: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The chamber equations of one cylinder (module docstring) at N instants: X (N, 2, 4) in the
    columns of theta = (K, K x_0, 1 / beta_0, C_i) and y (N, 2) = (A y', -A y') m^3/s. Inputs (N,) in
    SI units: piston position m and rate m/s, absolute chamber pressures Pa and their rates Pa/s, the
    spool opening (normalised); `actuator` the machine's `Hydraulic` (geometry, supply, orifice)."""
    act = actuator
    lin, p_s, p_t = act.linear_below, act.supply_pressure, act.return_pressure
    root = lambda dp: dp / np.sqrt(np.sqrt(dp * dp + lin * lin))  # noqa: E731  (the orifice's smoothed root)
    x = np.clip(opening, -1.0, 1.0)
    pos, neg = np.maximum(x, 0.0), np.maximum(-x, 0.0)
    v_a, v_b = act.volumes(piston)
    g_a, g_b = (act.bulk_at(p) / act.bulk_modulus for p in (pressure_a, pressure_b))
    if not (np.all(g_a > 0) and np.all(g_b > 0)):
        raise PkmUserError("a chamber pressure is at or below the vapour pressure: the bulk modulus vanishes there")
    load = pressure_a - pressure_b
    in_a, out_a = root(p_s - pressure_a), root(pressure_a - p_t)
    in_b, out_b = root(p_s - pressure_b), root(pressure_b - p_t)
    rows_a = np.stack([pos * in_a - neg * out_a, in_a - out_a, -v_a * rate_a / g_a, -load], axis=-1)
    rows_b = np.stack([neg * in_b - pos * out_b, in_b - out_b, -v_b * rate_b / g_b, load], axis=-1)
    flow = act.area * piston_rate
    return np.stack([rows_a, rows_b], axis=1), np.stack([flow, -flow], axis=1)


@dataclass(frozen=True)
class _Signals:
    """One run's filtered rows of one cylinder, the flow columns still to be made (they depend on the
    valve frequency)."""

    commands: np.ndarray  # (N,)
    x: np.ndarray  # (M, 2, 4) the filtered regressor, its flow column (0) made by `_with_flow`
    y: np.ndarray  # (M, 2)
    raw: tuple  # the chamber signals for the flow column


def identify_actuators(machine: Machine, runs: Sequence[HydraulicRecord], *,
                       options: ChamberFitConfig = ChamberFitConfig()) -> ActuatorIdentification:
    """Flow gain, bulk modulus, valve frequency and leakage of each cylinder from `runs` (motion
    and blocked-piston records of `machine`), by the chamber equations (module docstring). A
    leakage coefficient whose std exceeds `options.leakage_max_relative_std` times its estimate is
    reported unidentifiable (NaN, a warning): normal motion cannot separate it; a blocked-piston
    test can (`pkmctl.blocked_piston_test`). Raises PkmUserError for runs that cannot be used."""
    act = machine.actuator
    if getattr(act, "kind", None) != "hydraulic":
        raise PkmUserError(f"machine {machine.name!r} has no hydraulic actuators to identify")
    if not runs:
        raise ValueError("identify_actuators needs at least one run")
    h = machine.controller.sample_time
    for k, run in enumerate(runs):
        n = len(run.time)
        shapes = {name: np.shape(getattr(run, name)) for name in ("lengths", "valve_commands", "pressure_a", "pressure_b")}
        if any(shape != (n, 6) for shape in shapes.values()):
            raise PkmUserError(f"run {k + 1}: every signal must have shape ({n}, 6) for its {n} sample times; got "
                               + ", ".join(f"{name} {shape}" for name, shape in shapes.items()))
        if n < 4 * int(np.ceil(1.0 / (options.cutoff_hz * h))) + 16:
            raise PkmUserError(f"run {k + 1}: {len(run.time)} samples are too few for a low-pass at "
                               f"{options.cutoff_hz:g} Hz")
        if not np.allclose(np.diff(run.time), h, rtol=1e-6, atol=0.0):
            raise PkmUserError(f"run {k + 1}: not sampled at the controller's sample time {h} s")
    nominal_hz = act.valve_frequency_hz
    block = max(1, int(round(1.0 / (16.0 * options.cutoff_hz * h))))
    results, warnings = [], []
    for i in range(6):
        rows = [_rows(act, machine.home_lengths[i], run, i, h, options.cutoff_hz) for run in runs]

        def stacked(scale: float) -> tuple[np.ndarray, np.ndarray]:
            xs = [_with_flow(act, r, h, nominal_hz * scale, options.cutoff_hz) for r in rows]
            return np.concatenate(xs), np.concatenate([r.y for r in rows])

        def residual(scale: float) -> float:
            x, y = stacked(scale)
            theta = np.linalg.lstsq(x.reshape(-1, 4) / _scale(x), y.ravel(), rcond=None)[0]
            return float(np.sum((y.ravel() - x.reshape(-1, 4) @ (theta / _scale(x))) ** 2))

        r = options.valve_frequency_range
        scale = optimize.minimize_scalar(residual, bounds=(1.0 - r, 1.0 + r), method="bounded",
                                         options={"xatol": 1e-5}).x
        if abs(scale - 1.0) > 0.99 * r:
            warnings.append(f"cylinder {i + 1}: the valve frequency {nominal_hz * scale:.4g} Hz is at the end of "
                            f"its search range (nominal {nominal_hz:g} Hz -+ {100 * r:g} %): widen "
                            "chamber.valve_frequency_range, or check the valve commands")
        x, y = stacked(scale)
        theta = np.linalg.lstsq(x.reshape(-1, 4) / _scale(x), y.ravel(), rcond=None)[0] / _scale(x)
        up, down = stacked(scale * (1 + _STEP))[0], stacked(scale * (1 - _STEP))[0]
        sensitivity = (up - down) @ theta / (2 * _STEP)  # d(X theta) / d(relative frequency)
        estimate = fit(np.concatenate([x, sensitivity[..., None]], axis=-1), y, names=list(NAMES),
                       score_block=block)
        results.append((estimate, scale))
    return _result(act, nominal_hz, results, options, warnings)


def validate_actuators(machine: Machine, identified: ActuatorIdentification, runs: Sequence[HydraulicRecord], *,
                       options: ChamberFitConfig = ChamberFitConfig()) -> list[dict]:
    """The chamber equations' residuals on other runs, per run and cylinder: RMS (m^3/s) of the
    displaced flow A y' and of its residual with the identified parameters (a leakage coefficient not
    identified taken as the preset's) and with the nominal ones (the preset's: valve frequency, bulk modulus,
    leakage), both sides filtered as in the fit."""
    act, h = machine.actuator, machine.controller.sample_time
    rows = []
    for k, run in enumerate(runs):
        for i in range(6):
            signals = _rows(act, machine.home_lengths[i], run, i, h, options.cutoff_hz)
            rms = lambda a: float(np.sqrt(np.mean(a**2)))  # noqa: E731
            row = {"run": k + 1, "cylinder": i + 1, "rms_flow_m3_s": rms(signals.y)}
            for label, frequency, theta in (
                    ("identified", identified.valve_frequency_hz[i],
                     [identified.flow_gain[i], identified.flow_gain[i] * _or(identified.null_leakage[i], act.null_leakage),
                      1.0 / identified.bulk_modulus[i], _or(identified.internal_leakage[i], act.internal_leakage)]),
                    ("nominal", act.valve_frequency_hz, [act.flow_gain, act.flow_gain * act.null_leakage,
                                                         1.0 / act.bulk_modulus, act.internal_leakage])):
                x = _with_flow(act, signals, h, frequency, options.cutoff_hz)
                row[f"rms_residual_{label}_m3_s"] = rms(signals.y - x @ np.asarray(theta))
            rows.append(row)
    return rows


def _or(value: float, fallback: float) -> float:
    return fallback if np.isnan(value) else float(value)


def _scale(x: np.ndarray) -> np.ndarray:
    s = column_scaling(x)
    return np.where(s > 0, s, 1.0)


def _rows(act, home: float, run: HydraulicRecord, i: int, h: float, cutoff: float) -> _Signals:
    """Cylinder i's chamber rows of one run, low-passed at `cutoff`, without their ends. The
    compressibility column is made from the filtered signals: V p' / g(p) = d/dt (V G(p)) - V' G(p),
    G(p) = int dp / g(p), so that only low-passed signals are differentiated (differences of the raw
    pressures, sharp where the seals' friction reverses, biased beta by two sigma)."""
    piston = run.lengths[:, i] - home
    if run.blocked:  # clamped: the position's noise is not motion
        piston = np.full_like(piston, np.median(piston))
    p_a, p_b = run.pressure_a[:, i], run.pressure_b[:, i]
    if not np.all(np.isfinite(np.c_[piston, p_a, p_b, run.valve_commands[:, i]])):
        raise PkmUserError(f"cylinder {i + 1}: the run has NaN or inf in its lengths, pressures or valve commands")
    low = lambda signal: zero_phase_lowpass(signal, h, cutoff)  # noqa: E731
    zero = np.zeros_like(piston)
    rate = _rate(piston, h)
    x, _ = chamber_regressor(act, piston, rate, p_a, p_b, zero, zero, zero)
    x = low(x)
    v_a, v_b = act.volumes(piston)
    g_a, g_b = _integrated_compliance(act, p_a), _integrated_compliance(act, p_b)
    x[:, 0, 2] = -(_rate(low(v_a * g_a), h) - act.area * low(g_a * rate))
    x[:, 1, 2] = -(_rate(low(v_b * g_b), h) + act.area * low(g_b * rate))
    flow = act.area * _rate(low(piston), h)
    inner = _interior(len(piston), h, cutoff)
    return _Signals(run.valve_commands[:, i], x[inner], np.stack([flow, -flow], axis=1)[inner], (piston, p_a, p_b))


def _integrated_compliance(act, pressure: np.ndarray) -> np.ndarray:
    """G(p) = int dp / g(p) (Pa), g(p) = 1 - exp(-(p - p_v) / p_knee): (p - p_v) + p_knee ln(1 - exp(-(p - p_v) / p_knee))."""
    knee = act.bulk_knee_pressure
    u = (pressure - act.vapour_pressure) / knee
    if not np.all(u > 0):
        raise PkmUserError("a chamber pressure is at or below the vapour pressure: the bulk modulus vanishes there")
    return knee * (u + np.log(-np.expm1(-u)))


def _rate(signal: np.ndarray, h: float) -> np.ndarray:
    """d/dt of a signal (N,) sampled every h s: the five-point central difference (error (w h)^4 / 30:
    3e-5 at 80 Hz and 5 kHz, where the three-point one's (w h)^2 / 6 biased the fit by several sigma),
    the three-point one at the two ends on either side (cut off with the filter's ends)."""
    out = np.gradient(signal, h)
    out[2:-2] = (signal[:-4] - 8.0 * signal[1:-3] + 8.0 * signal[3:-1] - signal[4:]) / (12.0 * h)
    return out


def _interior(n: int, h: float, cutoff: float) -> slice:
    edge = int(np.ceil(2.0 / (cutoff * h)))
    return slice(edge, n - edge)


def _with_flow(act, rows: _Signals, h: float, frequency_hz: float, cutoff: float) -> np.ndarray:
    """The rows with their flow column (column 0) at the valve frequency `frequency_hz`."""
    piston, p_a, p_b = rows.raw
    opening = spool_openings(rows.commands, h, frequency_hz, act.valve_damping)
    zero = np.zeros_like(piston)
    x = chamber_regressor(act, piston, zero, p_a, p_b, zero, zero, opening)[0][..., 0]
    out = rows.x.copy()
    out[..., 0] = zero_phase_lowpass(x, h, cutoff)[_interior(len(piston), h, cutoff)]
    return out


def _result(act, nominal_hz: float, results: list, options: ChamberFitConfig, warnings: list[str]
            ) -> ActuatorIdentification:
    """The physical parameters (delta method for the derived ones) and the leakage decision."""
    out = {key: np.full(6, np.nan) for key in ("k", "k_std", "b", "b_std", "f", "f_std", "x0", "x0_std", "ci", "ci_std")}
    for i, (est, scale) in enumerate(results):
        p, c, s = est.params, est.covariance, est.std
        out["k"][i], out["k_std"][i] = p[0], s[0]
        out["b"][i], out["b_std"][i] = 1.0 / p[2], s[2] / p[2] ** 2
        out["f"][i], out["f_std"][i] = nominal_hz * (scale + p[4]), nominal_hz * s[4]
        grad = np.array([-p[1] / p[0] ** 2, 1.0 / p[0]])  # x_0 = (K x_0) / K
        x0_std = float(np.sqrt(grad @ c[np.ix_([0, 1], [0, 1])] @ grad))
        out["x0_std"][i], out["ci_std"][i] = x0_std, s[3]
        for key, value, std, label in (("x0", p[1] / p[0], x0_std, "null leakage"),
                                       ("ci", p[3], s[3], "internal leakage")):
            if std <= options.leakage_max_relative_std * abs(value):
                out[key][i] = value
            else:
                warnings.append(f"cylinder {i + 1}: {label} is not identifiable from these runs (estimate "
                                f"{value:.3g}, std {std:.3g}, more than {options.leakage_max_relative_std:g} of it): "
                                "not estimated; a blocked-piston test identifies it")
    return ActuatorIdentification(out["k"], out["k_std"], out["b"], out["b_std"], out["f"], out["f_std"],
                                  out["x0"], out["x0_std"], out["ci"], out["ci_std"],
                                  tuple(est for est, _ in results), tuple(warnings))


@dataclass(frozen=True)
class ForceEquation:
    """The result of `identify_force_equation`: the estimate of the platform's 10 standard
    parameters (with the specimen; kg, kg m, kg m^2), the seal friction per strut (viscous N s/m,
    Coulomb N) and the cardan friction (N m s/rad) in `names`' order, and the nominal values."""

    names: tuple[str, ...]
    estimate: Estimate
    nominal: np.ndarray

    def value(self, name: str) -> tuple[float, float]:
        """A parameter's estimate and its std."""
        j = self.names.index(name)
        return float(self.estimate.params[j]), float(self.estimate.std[j])


def identify_force_equation(machine: Machine, runs: Sequence[LoggedRun], *,
                            derivatives: DerivativeConfig = DerivativeConfig(route="zero_phase"),
                            coulomb_exclusion: CoulombExclusionConfig = CoulombExclusionConfig(),
                            cardan_friction: bool = True) -> ForceEquation:
    """The platform's parameters and each strut's seal friction by least squares on the force
    equation, the legs' bodies known (nominal): measured force minus the legs' nominal forces
    against the platform's and the friction columns of PaLiDA's regressor (the same motion
    estimate, parallel filter, Coulomb exclusion and HAC covariance as `pkmctl.identify`)."""
    if not runs:
        raise ValueError("identify_force_equation needs at least one run")
    bodies = machine.model
    structure = ModelStructure(cardan_friction=cardan_friction)
    names = structure.names()
    legs = [k for k, name in enumerate(names) if name.endswith(("_stat", "_slid"))]
    rest = [k for k in range(len(names)) if k not in legs]
    standard = standard_parameters(bodies, structure)
    rows_x, rows_y, motions = [], [], []
    for run in runs:
        motion, threshold = run_motion(machine, bodies, run, derivatives, coulomb_exclusion, False, [])
        a = regressor(bodies, structure, motion.pose, motion.twist, motion.twist_dot)
        inner = motion.interior
        keep = coulomb_exclusion_mask(motion.rates[inner], threshold, 1.0)
        rows_y.append(parallel_filter(motion.forces - a[:, :, legs] @ standard[legs], motion)[inner][keep])
        rows_x.append(parallel_filter(a[:, :, rest], motion)[inner][keep])
        motions.append(motion)
    kept = [names[k] for k in rest]
    estimate = fit(np.concatenate(rows_x), np.concatenate(rows_y), names=kept, score_block=score_block(motions))
    return ForceEquation(tuple(kept), estimate, standard[rest])
