"""Hydraulic cylinders behind servo valves (the HSP's actuator): symmetric double-rod cylinders, one
critically lapped four-edge valve each (docs/hsp.md, docs/actuators.md).

Sign and unit conventions: pressures are absolute, in Pa; chamber A is the one whose pressure pushes
the strut out, so the load pressure p_L = p_A - p_B > 0 extends the strut; the valve command u is
normalised to [-1, 1], positive opening supply to chamber A (extending). The piston position is
y = l - l_home (m), the piston being in the middle of its stroke at the home pose.

Continuous state x (24,) per machine: spool positions x_v (6,) (normalised opening), their rates
(6,) 1/s, p_A (6,) Pa, p_B (6,) Pa. Discrete state hold (2,): the time of the sample (s) and the
supply pressure held over it (Pa).

    x_v'' = w_v^2 (u - x_v) - 2 zeta w_v x_v'
    Q_A = K [a_PA s(p_s - p_A) - a_AT s(p_A - p_T)],   Q_B = K [a_PB s(p_s - p_B) - a_BT s(p_B - p_T)]
    a_PA = a_BT = max(x, 0) + x_0,  a_AT = a_PB = max(-x, 0) + x_0,   x = clip(x_v, -1, 1)
    s(dp) = dp / (dp^2 + dp_lin^2)^(1/4)      (sqrt(dp) above dp_lin, linear below: smooth at 0)
    p_A' = beta(p_A) / V_A (Q_A - A y' - C_i (p_A - p_B)),   V_A = V_0 + A (h + y)
    p_B' = beta(p_B) / V_B (Q_B + A y' + C_i (p_A - p_B)),   V_B = V_0 + A (h - y)
    beta(p) = beta_0 (1 - exp(-(p - p_v) / p_knee))   for p > p_v (vapour pressure)
    F = A (p_A - p_B) - b y' - F_c tanh(y' / v_s)

K is the flow gain of one edge at full opening (rated flow at half the rated valve drop), x_0 the
null leakage as an opening of every edge, C_i the internal leakage. Below the vapour pressure
(reached only by an integration step's overshoot: beta -> 0 there) a chamber relaxes back to it.
Effects: coulomb (seal friction's dry part), valve_frequency_error, bulk_modulus_spread, leakage
(internal and null), supply_ripple; each switchable. Faults (`HydraulicFaults`, docs/safety.md),
timed by the sample's time: a spool stuck at an opening, the supply falling, a chamber vented to
the tank through an orifice (a broken hose).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numba as nb
import numpy as np

from pkmctl.plant.actuators import register_kind

KIND = "hydraulic"
EFFECTS = ("coulomb", "valve_frequency_error", "bulk_modulus_spread", "leakage", "supply_ripple")
PRESSURE_A, PRESSURE_B = 12, 18  # where p_A and p_B start in x
VAPOUR_RELAXATION = 2.0e3  # 1/s, how fast a chamber below vapour pressure returns to it
_JIT = dict(cache=True, nogil=True, error_model="numpy")


class HydraulicParams(NamedTuple):
    """The kernel's numbers of six cylinders and valves (SI; an effect off has its value 0)."""

    area: float  # m^2, piston annulus (both sides)
    half_stroke: float  # m
    dead_volume: float  # m^3 per chamber
    bulk: np.ndarray  # (6,) Pa, effective bulk modulus per cylinder
    knee: float  # Pa
    vapour: float  # Pa, absolute
    supply: float  # Pa, absolute
    tank: float  # Pa, absolute
    ripple_amplitude: float  # Pa
    ripple_frequency: float  # Hz
    valve_omega: float  # rad/s
    valve_damping: float
    flow_gain: float  # m^3/(s sqrt(Pa)) per edge at full opening
    linear_below: float  # Pa
    null_opening: float  # normalised opening of every edge at null
    internal_leakage: float  # m^3/(s Pa)
    viscous: np.ndarray  # (6,) N s/m
    coulomb: np.ndarray  # (6,) N
    sign_velocity: float  # m/s
    dry_friction: bool
    home_lengths: np.ndarray  # (6,) m, the piston's middle
    stuck_strut: int = -1  # 0-based; -1: no stuck valve
    stuck_opening: float = 0.0
    stuck_start: float = 0.0  # s
    stuck_end: float = 0.0  # s
    drop_time: float = math.inf  # s, the supply starts to fall
    drop_pressure: float = 0.0  # Pa, absolute, where it ends
    drop_ramp: float = 1.0  # s
    vent_strut: int = -1  # 0-based; -1: no broken hose
    vent_chamber: int = 0  # 0: A, 1: B
    vent_time: float = math.inf  # s
    vent_opening: float = 0.0  # times one valve edge at full opening


@dataclass(frozen=True)
class HydraulicFaults:
    """Faults of the cylinders and their supply (SI; struts 0-based, -1: none): a spool stuck at
    `stuck_opening` over [stuck_start, stuck_end) s; the supply falling linearly from `drop_time`
    to `drop_pressure` Pa (absolute) over `drop_ramp` s; chamber `vent_chamber` (0: A, 1: B) of
    `vent_strut` vented to the tank from `vent_time` through `vent_opening` valve edges."""

    stuck_strut: int = -1
    stuck_opening: float = 0.0
    stuck_start: float = 0.0
    stuck_end: float = 0.0
    drop_time: float = math.inf
    drop_pressure: float = 0.0
    drop_ramp: float = 1.0
    vent_strut: int = -1
    vent_chamber: int = 0
    vent_time: float = math.inf
    vent_opening: float = 0.0

    @classmethod
    def from_config(cls, faults) -> "HydraulicFaults":
        """The faults of a `FaultsConfig` (its stuck valve, supply drop and broken hose)."""
        out = {}
        if (f := faults.stuck_valve) is not None:
            out.update(stuck_strut=f.strut - 1, stuck_opening=f.opening, stuck_start=f.time, stuck_end=f.time + f.duration)
        if (f := faults.supply_drop) is not None:
            out.update(drop_time=f.time, drop_pressure=f.pressure, drop_ramp=f.ramp_time)
        if (f := faults.broken_hose) is not None:
            out.update(vent_strut=f.strut - 1, vent_chamber="AB".index(f.chamber), vent_time=f.time,
                       vent_opening=f.opening)
        return cls(**out)


@dataclass(frozen=True)
class Hydraulic:
    """Six hydraulic cylinders and their valves, nominal numbers and truth effects (SI units)."""

    bore: float  # m
    rod: float  # m
    half_stroke: float  # m
    dead_volume: float  # m^3
    bulk_modulus: float  # Pa
    bulk_spread: np.ndarray  # (6,) relative deviation of each cylinder's bulk modulus, from the seed
    bulk_spread_fraction: float
    bulk_knee_pressure: float  # Pa
    vapour_pressure: float  # Pa
    supply_pressure: float  # Pa
    return_pressure: float  # Pa
    internal_leakage: float  # m^3/(s Pa)
    valve_frequency_hz: float
    valve_damping: float
    valve_frequency_error: float  # fraction
    rated_flow: float  # m^3/s
    rated_pressure_drop: float  # Pa
    linear_below: float  # Pa
    null_leakage: float
    ripple_amplitude: float  # Pa
    ripple_frequency: float  # Hz
    viscous: np.ndarray  # (6,) N s/m
    coulomb: np.ndarray  # (6,) N
    sign_smoothing_velocity: float  # m/s
    enabled: frozenset[str]
    faults: HydraulicFaults = field(default_factory=HydraulicFaults)

    kind = KIND
    EFFECTS = EFFECTS
    hold_size = 2  # time of the sample s, supply pressure Pa
    state_size = 24
    command_max = 1.0  # the normalised valve command's limit: the kernel clips the command there
    command_units = "1"
    supply_hold_index = 1  # where the supply pressure is in hold (the safety monitor reads it)
    FAULTS = ("stuck_valve", "supply_drop", "broken_hose")  # the faults it takes (`with_faults`)
    pressure_a_index, pressure_b_index = PRESSURE_A, PRESSURE_B  # where a law finds p_A, p_B in x
    STATE_FIELDS = (  # the blocks of 6 of x as a measurement artefact stores them: name, units, long name
        ("spool_position", "1", "valve spool opening, normalised, positive opens supply to chamber A"),
        ("spool_rate", "1/s", "rate of the valve spool opening"),
        ("pressure_a", "Pa", "chamber A pressure, true; absolute pressure in Pa; load pressure p_L = p_A - p_B, "
                             "positive when it pushes the strut out"),
        ("pressure_b", "Pa", "chamber B pressure, true; absolute pressure in Pa; load pressure p_L = p_A - p_B, "
                             "positive when it pushes the strut out"),
    )

    @property
    def area(self) -> float:
        """Piston area m^2 on either side (bore minus rod)."""
        return float(np.pi / 4 * (self.bore**2 - self.rod**2))

    @property
    def flow_gain(self) -> float:
        """K, m^3/(s sqrt(Pa)): one edge's flow per sqrt of its drop at full opening."""
        return float(self.rated_flow / np.sqrt(0.5 * self.rated_pressure_drop))

    def speed_at_load(self, load_pressure: float = 0.0) -> float:
        """Piston speed m/s at full opening against the load pressure p_L Pa (steady state)."""
        drop = 0.5 * (self.supply_pressure - self.return_pressure - abs(load_pressure))
        return float(self.flow_gain * np.sqrt(max(drop, 0.0)) / self.area)

    def bulk_at(self, pressure) -> np.ndarray:
        """The nominal effective bulk modulus (Pa) at absolute pressure(s) Pa."""
        p = np.asarray(pressure, dtype=float)
        return self.bulk_modulus * np.where(p > self.vapour_pressure,
                                            1.0 - np.exp(-(p - self.vapour_pressure) / self.bulk_knee_pressure), 0.0)

    def volumes(self, piston) -> tuple[np.ndarray, np.ndarray]:
        """Chamber volumes V_A, V_B (m^3) at piston position(s) y = l - l_home (m)."""
        y = np.asarray(piston, dtype=float)
        return (self.dead_volume + self.area * (self.half_stroke + y),
                self.dead_volume + self.area * (self.half_stroke - y))

    def hydraulic_stiffness(self, piston, pressure_a, pressure_b, bulk=None) -> np.ndarray:
        """K_h = A^2 (beta(p_A) / V_A + beta(p_B) / V_B), N/m: the stiffness of the trapped oil
        column with the valve closed (nominal bulk modulus, or `bulk` (Pa) per chamber pair)."""
        v_a, v_b = self.volumes(piston)
        b_a = self.bulk_at(pressure_a) if bulk is None else bulk
        b_b = self.bulk_at(pressure_b) if bulk is None else bulk
        return self.area**2 * (b_a / v_a + b_b / v_b)

    def mean_pressure(self) -> float:
        """(p_s + p_T) / 2 Pa: both chambers' pressure at rest without load, valve at null."""
        return 0.5 * (self.supply_pressure + self.return_pressure)

    def initial_state(self, static_forces: np.ndarray) -> np.ndarray:
        """x (24,) at rest carrying static_forces (6,) N: spools at null, p_A, p_B about the mean
        pressure with A (p_A - p_B) the force."""
        x = np.zeros(self.state_size)
        p_l = np.asarray(static_forces, dtype=float) / self.area
        x[PRESSURE_A:PRESSURE_A + 6] = self.mean_pressure() + 0.5 * p_l
        x[PRESSURE_B:PRESSURE_B + 6] = self.mean_pressure() - 0.5 * p_l
        return x

    def with_faults(self, faults) -> "Hydraulic":
        """These cylinders with the stuck valve, supply drop and broken hose of `faults` (FaultsConfig)."""
        return replace(self, faults=HydraulicFaults.from_config(faults))

    def with_effects(self, effects: dict[str, bool]) -> "Hydraulic":
        on = {name for name, value in effects.items() if value}
        return replace(self, enabled=(self.enabled - set(effects)) | on)

    def kernel_params(self, home_lengths: np.ndarray) -> HydraulicParams:
        on = self.enabled
        spread = self.bulk_spread if "bulk_modulus_spread" in on else np.zeros(6)
        error = self.valve_frequency_error if "valve_frequency_error" in on else 0.0
        leak = "leakage" in on
        return HydraulicParams(
            area=self.area, half_stroke=float(self.half_stroke), dead_volume=float(self.dead_volume),
            bulk=_c(self.bulk_modulus * (1.0 + spread)), knee=float(self.bulk_knee_pressure),
            vapour=float(self.vapour_pressure), supply=float(self.supply_pressure), tank=float(self.return_pressure),
            ripple_amplitude=float(self.ripple_amplitude) if "supply_ripple" in on else 0.0,
            ripple_frequency=float(self.ripple_frequency),
            valve_omega=float(2 * np.pi * self.valve_frequency_hz * (1.0 + error)), valve_damping=float(self.valve_damping),
            flow_gain=self.flow_gain, linear_below=float(self.linear_below),
            null_opening=float(self.null_leakage) if leak else 0.0,
            internal_leakage=float(self.internal_leakage) if leak else 0.0,
            viscous=_c(self.viscous), coulomb=_c(self.coulomb) if "coulomb" in on else np.zeros(6),
            sign_velocity=float(self.sign_smoothing_velocity), dry_friction="coulomb" in on,
            home_lengths=_c(home_lengths),  # the faults: HydraulicFaults' fields, named as the tuple's last ones
            **{name: type(value)(getattr(self.faults, name)) for name, value in HydraulicParams._field_defaults.items()})


def from_preset(preset) -> Hydraulic:
    """The cylinders of a validated preset (`actuator`, `friction` as seal friction, the truth effects)."""
    a, truth = preset.actuator, preset.truth
    rng = np.random.default_rng(np.random.SeedSequence(truth.seed).spawn(3)[2])
    fraction = truth.bulk_modulus_spread.fraction
    return Hydraulic(
        bore=a.bore, rod=a.rod, half_stroke=a.half_stroke, dead_volume=a.dead_volume, bulk_modulus=a.bulk_modulus,
        bulk_spread=rng.uniform(-fraction, fraction, size=6), bulk_spread_fraction=fraction,
        bulk_knee_pressure=a.bulk_knee_pressure, vapour_pressure=a.vapour_pressure,
        supply_pressure=a.supply_pressure, return_pressure=a.return_pressure, internal_leakage=a.internal_leakage,
        valve_frequency_hz=a.valve.frequency_hz, valve_damping=a.valve.damping,
        valve_frequency_error=truth.valve_frequency_error.fraction, rated_flow=a.valve.rated_flow,
        rated_pressure_drop=a.valve.rated_pressure_drop, linear_below=a.valve.linear_below,
        null_leakage=a.valve.null_leakage, ripple_amplitude=truth.supply_ripple.amplitude,
        ripple_frequency=truth.supply_ripple.frequency,
        viscous=preset.friction.viscous * np.ones(6), coulomb=preset.friction.coulomb * np.ones(6),
        sign_smoothing_velocity=truth.coulomb.sign_smoothing_velocity,
        enabled=frozenset(name for name in EFFECTS if getattr(truth, name).enabled))


def _c(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


# --- the compiled laws ----------------------------------------------------------------------------

@nb.njit(**_JIT)
def smooth_root(dp, linear_below):
    """sign(dp) sqrt(|dp|) made smooth at 0: dp / (dp^2 + dp_lin^2)^(1/4) (Pa^(1/2))."""
    return dp / np.sqrt(np.sqrt(dp * dp + linear_below * linear_below))


@nb.njit(**_JIT)
def chamber_rate(p, net_flow, volume, bulk, knee, vapour):
    """dp/dt (Pa/s) of a chamber at absolute pressure p with net inflow m^3/s and volume m^3."""
    if p > vapour:
        return bulk * (1.0 - np.exp(-(p - vapour) / knee)) * net_flow / volume
    return VAPOUR_RELAXATION * (vapour - p)


@nb.njit(**_JIT)
def valve_flows(p, opening, p_a, p_b, supply):
    """Flows into chamber A and into chamber B (m^3/s) at spool opening (normalised)."""
    x = min(max(opening, -1.0), 1.0)
    pos = max(x, 0.0) + p.null_opening
    neg = max(-x, 0.0) + p.null_opening
    lin = p.linear_below
    q_a = p.flow_gain * (pos * smooth_root(supply - p_a, lin) - neg * smooth_root(p_a - p.tank, lin))
    q_b = p.flow_gain * (neg * smooth_root(supply - p_b, lin) - pos * smooth_root(p_b - p.tank, lin))
    return q_a, q_b


@nb.njit(**_JIT)
def seal_friction(v, viscous, coulomb, v_sign, dry):
    f = viscous * v
    if dry:
        f += coulomb * np.tanh(v / v_sign)
    return f


@nb.njit(**_JIT)
def supply_at(p, t):
    """The supply pressure Pa at t s: its ripple, and its fall after a supply drop."""
    supply = p.supply
    if t > p.drop_time:
        supply -= (p.supply - p.drop_pressure) * min((t - p.drop_time) / p.drop_ramp, 1.0)
    if p.ripple_amplitude == 0.0:
        return supply
    return supply + p.ripple_amplitude * np.sin(2.0 * np.pi * p.ripple_frequency * t)


class _Implementation:
    """The seam functions of the hydraulic cylinders (see pkmctl.plant.actuators)."""

    @staticmethod
    def hold_start(p, hold, x, f_cmd):
        hold[0] = 0.0
        hold[1] = supply_at(p, 0.0)

    @staticmethod
    def substep_begin(p, hold, t0, dt, weights):
        return None

    @staticmethod
    def strut_force(p, hold, x, f_cmd, weights, stage, lengths, rates, out):
        for i in range(6):
            out[i] = p.area * (x[PRESSURE_A + i] - x[PRESSURE_B + i]) - seal_friction(
                rates[i], p.viscous[i], p.coulomb[i], p.sign_velocity, p.dry_friction)

    @staticmethod
    def state_derivative(p, hold, x, f_cmd, lengths, rates, out):
        w, z = p.valve_omega, p.valve_damping
        area, t = p.area, hold[0]
        for i in range(6):
            xv, xv_dot = x[i], x[6 + i]
            p_a, p_b = x[PRESSURE_A + i], x[PRESSURE_B + i]
            out[i] = xv_dot
            out[6 + i] = w * w * (f_cmd[i] - xv) - 2.0 * z * w * xv_dot
            if i == p.stuck_strut and p.stuck_start <= t < p.stuck_end:
                out[i], out[6 + i] = 0.0, 0.0  # the spool stuck: its state holds, its flow is the stuck opening's
                xv = p.stuck_opening
            q_a, q_b = valve_flows(p, xv, p_a, p_b, hold[1])
            if i == p.vent_strut and t >= p.vent_time:
                if p.vent_chamber == 0:
                    q_a -= p.flow_gain * p.vent_opening * smooth_root(p_a - p.tank, p.linear_below)
                else:
                    q_b -= p.flow_gain * p.vent_opening * smooth_root(p_b - p.tank, p.linear_below)
            leak = p.internal_leakage * (p_a - p_b)
            y = lengths[i] - p.home_lengths[i]
            v = rates[i]
            v_a = p.dead_volume + area * (p.half_stroke + y)
            v_b = p.dead_volume + area * (p.half_stroke - y)
            out[PRESSURE_A + i] = chamber_rate(p_a, q_a - area * v - leak, v_a, p.bulk[i], p.knee, p.vapour)
            out[PRESSURE_B + i] = chamber_rate(p_b, q_b + area * v + leak, v_b, p.bulk[i], p.knee, p.vapour)

    @staticmethod
    def sample_end(p, hold, x, f_cmd, sample_time):
        hold[0] += sample_time
        hold[1] = supply_at(p, hold[0])

    @staticmethod
    def sensed_force(p, hold, x, f_cmd, sample_time, out):
        for i in range(6):
            out[i] = p.area * (x[PRESSURE_A + i] - x[PRESSURE_B + i])

    @staticmethod
    def rate_slopes(p, rates, out):
        if not p.dry_friction:
            return False
        for i in range(6):
            x = min(abs(rates[i]) / p.sign_velocity, 30.0)
            out[i] = np.sqrt(p.viscous[i] + p.coulomb[i] / p.sign_velocity / np.cosh(x) ** 2)
        return True


register_kind(HydraulicParams, _Implementation)
