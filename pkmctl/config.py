"""pydantic models of every pkmctl config (SI units throughout).

The machine preset (`configs/machines/*.yaml`) is `MachinePreset`; the stage configs name a preset
file and their own settings. Every model forbids unknown keys, so a misspelled key is an error.
"""
from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_serializer, model_validator

from pkmctl.machine.kinematics import strut_lengths
from pkmctl.machine.model import joint_points
from pkmctl.trajectory.spec import CircleSpec, FourierSpec, RoadSpec, SineSweepSpec, SquareSpec, check_sample_count

PositiveFloat = Annotated[float, Field(gt=0)]
Seed = Annotated[int, Field(ge=0, lt=2**63)]  # stored as a 64-bit attribute in artefacts
NonNegFloat = Annotated[float, Field(ge=0)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Matrix3 = Annotated[list[Vec3], Field(min_length=3, max_length=3)]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class OmitsAbsentSections(Strict):
    """A model whose sections in `omitted_at_default` (added for a second machine) are left out of
    its dump while they hold their default (None, or an effect switched off), so that a preset
    which does not use them keeps its canonical form, and with it its identity (the sha256 that
    every artefact records)."""

    omitted_at_default: ClassVar[tuple[str, ...]] = ()

    @model_serializer(mode="wrap")
    def _omit_absent(self, handler):
        data = handler(self)
        for name in self.omitted_at_default:
            if name in data and getattr(self, name) == type(self).model_fields[name].get_default(call_default_factory=True):
                del data[name]
        return data


def _check_inertia(value: list[list[float]]) -> list[list[float]]:
    """Inertia about the COM (kg m^2): symmetric, positive definite, triangle inequality."""
    inertia = np.asarray(value, dtype=float)
    if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-12 * max(1.0, np.abs(inertia).max())):
        raise ValueError("inertia must be symmetric")
    principal = np.linalg.eigvalsh(inertia)
    if principal.min() <= 0:
        raise ValueError(f"inertia must be positive definite (principal moments {principal.tolist()})")
    a, b, c = principal
    if a + b < c * (1 - 1e-12):
        raise ValueError(
            f"principal moments {principal.tolist()} violate the triangle inequality I1 + I2 >= I3"
        )
    return value


def _check_ordered(value: list[float]) -> list[float]:
    """An interval [min, max] with min < max."""
    if value[0] >= value[1]:
        raise ValueError("must be [min, max] with min < max")
    return value


class GeometryConfig(Strict):
    """Joint layout: pairs of points on two circles (radii in m, angles in deg)."""

    base_radius: PositiveFloat
    base_pair_centres_deg: Annotated[list[float], Field(min_length=3, max_length=3)]
    base_pair_spread_deg: Annotated[float, Field(gt=0, lt=120)]
    platform_radius: PositiveFloat
    platform_pair_centres_deg: Annotated[list[float], Field(min_length=3, max_length=3)]
    platform_pair_spread_deg: Annotated[float, Field(gt=0, lt=120)]
    home_pose: Annotated[list[float], Field(min_length=6, max_length=6)]


class PlatformConfig(Strict):
    mass: PositiveFloat
    com: Vec3
    inertia: Matrix3

    _inertia = field_validator("inertia")(_check_inertia)


class StatorConfig(Strict):
    """Stator: COM at `com_distance` m from the cardan centre along the strut."""

    mass: PositiveFloat
    com_distance: NonNegFloat
    inertia: Matrix3

    _inertia = field_validator("inertia")(_check_inertia)


class SliderConfig(Strict):
    """Slider: COM at `com_from_tip` m back from the platform joint along the strut."""

    mass: PositiveFloat
    com_from_tip: NonNegFloat
    inertia: Matrix3

    _inertia = field_validator("inertia")(_check_inertia)


Interval = Annotated[list[float], Field(min_length=2, max_length=2)]


class WorkspaceBox(Strict):
    """Ranges (m) of the platform origin's x, y and z."""

    x: Interval = [-0.15, 0.15]
    y: Interval = [-0.15, 0.15]
    z: Interval = [0.55, 0.80]

    _ordered = field_validator("x", "y", "z")(_check_ordered)


class LimitsConfig(OmitsAbsentSections):
    stroke: Annotated[list[PositiveFloat], Field(min_length=2, max_length=2)]
    cardan_max_deg: Annotated[float, Field(gt=0, lt=90)]
    ball_max_deg: Annotated[float, Field(gt=0, lt=90)]
    force_max: PositiveFloat
    velocity_max: PositiveFloat
    acceleration_max: PositiveFloat
    jacobian_condition_max: Annotated[float, Field(gt=1)]
    leg_clearance: PositiveFloat | None = Field(None, description=(
        "smallest distance (m) between the axes of two legs (segment to segment, cardan centre to ball "
        "joint): the legs' diameter and a margin; checked on every pose of a reference before a run"))
    platform_box: WorkspaceBox | None = Field(None, description=(
        "the box (m) the platform origin must stay in; checked on every pose of a reference before a run"))

    omitted_at_default: ClassVar[tuple[str, ...]] = ("leg_clearance", "platform_box")

    _ordered = field_validator("stroke")(_check_ordered)


class FrictionConfig(Strict):
    viscous: NonNegFloat
    coulomb: NonNegFloat


class Switch(Strict):
    enabled: bool = True


class LegSpreadConfig(Switch):
    fraction: Annotated[float, Field(ge=0, lt=0.5)] = 0.03


class CoulombConfig(Switch):
    """Dry friction of the struts (the preset's `friction.coulomb`); its sign smoothed as
    tanh(v / sign_smoothing_velocity)."""

    sign_smoothing_velocity: PositiveFloat = 5e-4


class StribeckConfig(Switch):
    """Static friction `static` N falling to the Coulomb level, exp(-(v / stribeck_velocity)^2)."""

    static: NonNegFloat = 12.0
    stribeck_velocity: PositiveFloat = 5e-3


class RippleComponent(Strict):
    amplitude: NonNegFloat
    period: PositiveFloat


class RippleConfig(Switch):
    components: list[RippleComponent] = []


class CurrentLoopConfig(Switch):
    time_constant: PositiveFloat = 3e-4


class CardanFrictionConfig(Switch):
    viscous: NonNegFloat = 0.05


class CableDragConfig(Switch):
    stiffness: NonNegFloat = 30.0


class RandomForceConfig(Switch):
    rms: NonNegFloat = 0.5
    bandwidth: PositiveFloat = 20.0


class ValveFrequencyErrorConfig(Switch):
    """Hydraulic valves: the true valve's natural frequency is the nominal one times (1 + fraction)."""

    enabled: bool = False
    fraction: Annotated[float, Field(gt=-0.5, lt=0.5)] = 0.05


class BulkModulusSpreadConfig(Switch):
    """Hydraulic cylinders: the effective bulk modulus of each cylinder drawn once from the truth
    seed, uniform within +-fraction of the nominal."""

    enabled: bool = False
    fraction: Annotated[float, Field(ge=0, lt=0.5)] = 0.05


class LeakageConfig(Switch):
    """Hydraulic cylinders: internal leakage across the piston and the valve's null leakage (their
    coefficients are the actuator's); off, both are zero."""

    enabled: bool = False


class SupplyRippleConfig(Switch):
    """Hydraulic supply: the supply pressure p_s + amplitude sin(2 pi frequency t) (Pa, Hz), held
    over each controller sample."""

    enabled: bool = False
    amplitude: NonNegFloat = 2.0e5
    frequency: PositiveFloat = 150.0


class TruthConfig(OmitsAbsentSections):
    """Effects of the truth plant beyond the identification model; each behind its switch. The
    direct drives' effects (stribeck, force_ripple, current_loop, cable_drag) default to off for a
    machine without them; the hydraulic ones (valve_frequency_error, bulk_modulus_spread, leakage,
    supply_ripple) are left out of a preset's canonical form while off at their defaults."""

    seed: Seed
    leg_spread: LegSpreadConfig
    stribeck: StribeckConfig = StribeckConfig(enabled=False)
    force_ripple: RippleConfig = RippleConfig(enabled=False)
    current_loop: CurrentLoopConfig = CurrentLoopConfig(enabled=False)
    cardan_friction: CardanFrictionConfig
    cable_drag: CableDragConfig = CableDragConfig(enabled=False)
    random_force: RandomForceConfig
    coulomb: CoulombConfig
    valve_frequency_error: ValveFrequencyErrorConfig = ValveFrequencyErrorConfig()
    bulk_modulus_spread: BulkModulusSpreadConfig = BulkModulusSpreadConfig()
    leakage: LeakageConfig = LeakageConfig()
    supply_ripple: SupplyRippleConfig = SupplyRippleConfig()

    omitted_at_default: ClassVar[tuple[str, ...]] = ("valve_frequency_error", "bulk_modulus_spread", "leakage", "supply_ripple")


class SensorConfig(OmitsAbsentSections):
    """Strut length (or piston position) sensors, the force estimate, and for a hydraulic machine
    the chamber pressure transducers (`pressure_noise_rms` Pa, white, on both chambers)."""

    length_noise_rms: NonNegFloat
    length_quantisation: NonNegFloat
    force_noise_rms: NonNegFloat
    noise_level: NonNegFloat = 1.0
    pressure_noise_rms: NonNegFloat | None = None

    omitted_at_default: ClassVar[tuple[str, ...]] = ("pressure_noise_rms",)


class PDConfig(Strict):
    kp: PositiveFloat
    kd: NonNegFloat
    derivative_cutoff_hz: PositiveFloat


class DecoupledControllerConfig(Strict):
    """The decoupled single-axis controller of a hydraulic cylinder (per cylinder, on its own piston
    position and chamber pressures; docs/hsp.md): the normalised valve command

        u = kx e - kp HP(p_L - p_L,ref) + (v_ref + F_dot_ref / K_h) / v_0

    delayed by `delay_samples` samples of computing time, with kx = position_gain / v_0 (1/m; v_0
    the piston speed per unit command at no load), kp = pressure_gain (1/Pa) on the load pressure
    through a first-order high-pass at pressure_highpass_hz, and the feedforward `none`, `velocity`
    (v_ref / v_0, the paper's) or `full` (also the reference force as the pressure feedback's
    reference and the compressibility flow F_dot_ref / K_h). `flow_linearisation` divides the
    command by sqrt(max(1 - sign(u) p_L / (p_s - p_T), 0.1))."""

    position_gain: PositiveFloat = 115.0
    pressure_gain: NonNegFloat = 2.0e-8
    pressure_highpass_hz: PositiveFloat = 10.0
    delay_samples: Annotated[int, Field(ge=0, le=10)] = 1
    feedforward: Literal["none", "velocity", "full"] = "full"
    flow_linearisation: bool = False
    rate_cutoff_hz: PositiveFloat = Field(500.0, description="low-pass of the measured position's difference (Hz)")


class ControllerConfig(OmitsAbsentSections):
    """The sampled controller: decentralised PD (`pd`, direct drives) or the decoupled hydraulic
    axis controller (`decoupled`), exactly one of them."""

    sample_time: PositiveFloat
    pd: PDConfig | None = None
    decoupled: DecoupledControllerConfig | None = None

    omitted_at_default: ClassVar[tuple[str, ...]] = ("pd", "decoupled")

    @model_validator(mode="after")
    def _one_law(self) -> "ControllerConfig":
        if (self.pd is None) == (self.decoupled is None):
            raise ValueError("give exactly one of pd (direct drives) and decoupled (hydraulic cylinders)")
        return self


class ActuatorConfig(Strict):
    """The actuator kind of a machine (`kind`, one module of pkmctl/plant/actuators); a kind's own
    numbers are in its subclass."""


class DirectDriveConfig(ActuatorConfig):
    """Linear direct drives (PaLiDA): their friction is the preset's `friction`, their effects the
    drive effects of `truth` (coulomb, stribeck, force_ripple, current_loop, cable_drag)."""

    kind: Literal["direct_drive"] = "direct_drive"


class ValveConfig(Strict):
    """A servo valve, critically lapped: spool position a second-order system of the normalised
    command in [-1, 1] (`frequency_hz`, `damping`), rated flow `rated_flow` m^3/s at the total
    pressure drop `rated_pressure_drop` Pa (two edges), the orifice's square root made linear below
    `linear_below` Pa, and a null leakage equal to an opening of `null_leakage` on every edge."""

    frequency_hz: PositiveFloat
    damping: PositiveFloat
    rated_flow: PositiveFloat
    rated_pressure_drop: PositiveFloat
    linear_below: PositiveFloat = 1.0e5
    null_leakage: Annotated[float, Field(ge=0, lt=0.1)] = 0.003


class HydraulicConfig(ActuatorConfig):
    """Symmetric double-rod hydraulic cylinders, each behind its servo valve (docs/hsp.md): piston
    `bore` and `rod` diameters (m), `half_stroke` m each side of the piston's middle, which is the
    strut length at the home pose, `dead_volume` m^3 per chamber, effective bulk modulus
    `bulk_modulus` Pa falling at low pressure as 1 - exp(-(p - p_vapour) / bulk_knee_pressure),
    supply and return pressures (Pa, absolute), internal leakage m^3/(s Pa). Seal friction is the
    preset's `friction` (viscous, and Coulomb under truth.coulomb)."""

    kind: Literal["hydraulic"] = "hydraulic"
    bore: PositiveFloat
    rod: PositiveFloat
    half_stroke: PositiveFloat
    dead_volume: PositiveFloat
    bulk_modulus: PositiveFloat
    bulk_knee_pressure: PositiveFloat = 5.0e5
    vapour_pressure: PositiveFloat = 6.3e3
    supply_pressure: PositiveFloat
    return_pressure: PositiveFloat
    internal_leakage: NonNegFloat = 2.0e-13
    valve: ValveConfig

    @model_validator(mode="after")
    def _physical(self) -> "HydraulicConfig":
        if self.rod >= self.bore:
            raise ValueError("the rod must be thinner than the bore")
        if not self.vapour_pressure < self.return_pressure < self.supply_pressure:
            raise ValueError("need vapour_pressure < return_pressure < supply_pressure (Pa, absolute)")
        return self


def _actuator_union():
    kinds = ActuatorConfig.__subclasses__()
    return kinds[0] if len(kinds) == 1 else Annotated[Union[tuple(kinds)], Field(discriminator="kind")]


ActuatorSpec = _actuator_union()


class SpecimenConfig(Strict):
    """A specimen fixed on the platform's table (a test stand's load): mass kg (0 to 100), its COM
    in the platform frame (m) and its inertia about its COM (kg m^2); added to the platform's body."""

    mass: Annotated[float, Field(ge=0, le=100)]
    com: Vec3
    inertia: Matrix3

    @field_validator("inertia")
    @classmethod
    def _inertia_ok(cls, value):
        return value if np.allclose(value, 0.0) else _check_inertia(value)


class MonitorsConfig(Strict):
    """The safety monitors of the control unit (docs/safety.md), each a threshold that trips a
    controlled stop; null: not watched. Evaluated at every controller sample on what the controller
    measures."""

    strut_path_error: PositiveFloat | None = Field(3e-3, description="m, |reference - measured strut length|")
    platform_position_error: PositiveFloat | None = Field(3e-3, description=(
        "m, the norm of the position part of the strut errors mapped through the reference's inverse Jacobian"))
    platform_angle_error: PositiveFloat | None = Field(0.01, description=(
        "rad, the norm of the rotation part of the strut errors mapped through the reference's inverse Jacobian"))
    strut_speed: PositiveFloat | None = Field(1.1, description="m/s, |the measured strut rate| (the controller's filter)")
    valve_saturation_time: PositiveFloat | None = Field(0.01, description=(
        "s, the longest a strut's command may stay at its limit (valve fully open) without a break"))
    chamber_pressure: Interval | None = Field(None, description=(
        "[min, max] Pa absolute of every measured chamber pressure (hydraulic cylinders)"))
    supply_pressure_min: PositiveFloat | None = Field(None, description=(
        "Pa absolute, the lowest supply pressure (hydraulic supply)"))

    @field_validator("chamber_pressure")
    @classmethod
    def _pressures_ordered(cls, value):
        return value if value is None else _check_ordered(value)


class StopConfig(Strict):
    """The controlled stop a tripped monitor starts: each strut's reference decelerates from its
    state at the trip at `deceleration`, holds for `dwell`, then moves to the home pose's strut
    lengths (a quintic, within `deceleration` and `return_speed`). The stop is complete when every
    measured strut is within `home_tolerance` of home and slower than `rest_speed`; it must be within
    `time_limit` of the trip."""

    deceleration: PositiveFloat = Field(20.0, description="m/s^2 per strut")
    dwell: NonNegFloat = Field(0.05, description="s held at rest before the return")
    return_speed: PositiveFloat = Field(0.1, description="m/s per strut, the return's top speed")
    home_tolerance: PositiveFloat = Field(1e-3, description="m")
    rest_speed: PositiveFloat = Field(0.02, description="m/s")
    time_limit: Annotated[float, Field(gt=0, le=60)] = Field(1.0, description="s from the trip")


class SafetyConfig(Strict):
    """The control unit's safety functions: its monitors and the controlled stop."""

    monitors: MonitorsConfig = MonitorsConfig()
    stop: StopConfig = StopConfig()


class MachinePreset(OmitsAbsentSections):
    """A hexapod: geometry, bodies, limits, friction, actuators, truth effects, sensors and PD gains."""

    name: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")]
    description: Annotated[str, Field(max_length=500)] = ""
    gravity: NonNegFloat = 9.81
    geometry: GeometryConfig
    platform: PlatformConfig
    specimen: SpecimenConfig | None = None
    stator: StatorConfig
    slider: SliderConfig
    limits: LimitsConfig
    friction: FrictionConfig
    actuator: ActuatorSpec = DirectDriveConfig()
    truth: TruthConfig
    sensors: SensorConfig
    controller: ControllerConfig
    safety: SafetyConfig | None = Field(None, description="safety monitors and the controlled stop (docs/safety.md)")

    omitted_at_default: ClassVar[tuple[str, ...]] = ("specimen", "safety")

    @model_validator(mode="after")
    def _controller_fits_actuator(self) -> "MachinePreset":
        hydraulic = self.actuator.kind == "hydraulic"
        if hydraulic != (self.controller.decoupled is not None):
            raise ValueError("hydraulic actuators need controller.decoupled; direct drives controller.pd")
        if hydraulic and self.sensors.pressure_noise_rms is None:
            raise ValueError("hydraulic actuators need sensors.pressure_noise_rms (Pa)")
        return self

    @model_validator(mode="after")
    def _home_inside_stroke(self) -> "MachinePreset":
        g = self.geometry
        base, plat = joint_points(g.base_radius, g.base_pair_centres_deg, g.base_pair_spread_deg, g.platform_radius,
                                  g.platform_pair_centres_deg, g.platform_pair_spread_deg)
        lengths = strut_lengths(np.asarray(self.geometry.home_pose, dtype=float)[None, :], base, plat)[0]
        lo, hi = self.limits.stroke
        bad = [i + 1 for i, length in enumerate(lengths) if not lo <= length <= hi]
        if bad:
            raise ValueError(
                f"at the home pose struts {bad} have lengths {np.round(lengths, 4).tolist()} m, "
                f"outside the stroke [{lo}, {hi}] m"
            )
        if self.slider.com_from_tip > lo:
            raise ValueError("slider.com_from_tip must not exceed the shortest strut length")
        return self


# --- stage configs ------------------------------------------------------------------------------
# Paths are kept as written (relative to the config file) and resolved where they are used, so that
# provenance never records a path of the machine that ran the command.

ConfigPath = Annotated[str, Field(min_length=1, max_length=4096)]


class ExcitationSpec(Strict):
    """An optimised Fourier excitation (eqs. 9-11): `harmonics` harmonics of `fundamental_hz` per
    pose coordinate about an offset, minimising the condition number of the column-scaled base
    regressor (`criterion: condition`) or maximising its log-determinant (`log_det`), inside every
    limit of the machine, the force limit times `force_margin`, the stroke shrunk by
    `stroke_margin` m at both ends, the platform tilt below `tilt_max_deg` and the origin inside
    `box`. Random starts: sine and cosine coefficients uniform in +-start_amplitude / l for
    harmonic l (m, m, m, rad, rad, rad), each scaled up to the largest feasible amplitude."""

    kind: Literal["excitation"] = "excitation"
    fundamental_hz: PositiveFloat = 0.4
    harmonics: Annotated[int, Field(ge=1, le=20)] = 5
    periods: Annotated[int, Field(ge=1, le=1000)] = 4
    fade_time: PositiveFloat = 0.5
    sample_time: PositiveFloat = 0.001
    rest_before: NonNegFloat = 0.2
    rest_after: NonNegFloat = 0.2
    criterion: Literal["condition", "log_det"] = "condition"
    force_margin: Annotated[float, Field(gt=0, le=1)] = 0.8
    stroke_margin: NonNegFloat = 0.01
    tilt_max_deg: Annotated[float, Field(gt=0, lt=90)] = 25.0
    box: WorkspaceBox = WorkspaceBox()
    start_amplitude: Annotated[list[NonNegFloat], Field(min_length=6, max_length=6)] = [0.05, 0.05, 0.05, 0.15, 0.15, 0.3]
    starts: Annotated[int, Field(ge=1, le=1000)] = 20
    refine: Annotated[int, Field(ge=1, le=20)] = 2
    max_iterations: Annotated[int, Field(ge=1, le=10000)] = 60
    grid_points: Annotated[int, Field(ge=20, le=100000)] = 200
    seed: Seed = 0

    @model_validator(mode="after")
    def _sample_count(self) -> "ExcitationSpec":
        check_sample_count(self.rest_before + 2 * self.fade_time + self.periods / self.fundamental_hz
                           + self.rest_after, self.sample_time)
        return self


class DesignTrajectoryConfig(Strict):
    """`pkmctl design-trajectory`: a task or Fourier trajectory, checked against the machine."""

    machine: ConfigPath = Field(description="machine preset YAML, relative to this config")
    trajectory: Annotated[Union[CircleSpec, SquareSpec, FourierSpec, SineSweepSpec, RoadSpec, ExcitationSpec],
                          Field(discriminator="kind")]
    output: ConfigPath | None = Field(None, description="trajectory artefact to write (HDF5)")
    force_margin: Annotated[float, Field(gt=0, le=1)] = Field(
        0.9, description="fraction of the force limit the nominal model's forces may use")


class FeedbackConfig(Strict):
    """The feedback law: decentralised PD on measured strut length (gains from the preset), or
    computed-force feedback, the PD scaled by the nominal strut-space mass matrix along the reference
    with the nominal rigid-body forces fed forward (natural frequency `bandwidth_hz`, `damping`)."""

    law: Literal["pd", "computed_force"] = "pd"
    bandwidth_hz: PositiveFloat = 20.0
    damping: PositiveFloat = 0.7


class IntegratorConfig(Strict):
    """RK4 between samples: `substeps` per sample, multiplied where the smoothed dry friction makes
    the dynamics stiff (`adaptive`), so that RK4 stays stable."""

    substeps: Annotated[int, Field(ge=1, le=1000)] = 1
    adaptive: bool = True


def truth_effect_names() -> tuple[str, ...]:
    """Every truth effect a run can switch: the switches of `TruthConfig`, the one place they are named."""
    return tuple(name for name, field in TruthConfig.model_fields.items()
                 if isinstance(field.annotation, type) and issubclass(field.annotation, Switch))


EffectName = Literal[truth_effect_names()]


Strut = Annotated[int, Field(ge=1, le=6, description="strut number, 1 to 6")]
FaultTime = Annotated[float, Field(ge=0, le=1000, description="s from the start of the run")]


class StuckValveFault(Strict):
    """A valve's spool stuck at `opening` (normalised, positive opens supply to chamber A) from
    `time` for `duration` s, whatever its command."""

    strut: Strut
    time: FaultTime
    opening: Annotated[float, Field(ge=-1, le=1)] = 0.5
    duration: PositiveFloat = Field(0.05, description="s")


class SupplyDropFault(Strict):
    """The supply pressure falling linearly to `pressure` (Pa absolute) over `ramp_time` s from `time`."""

    time: FaultTime
    pressure: PositiveFloat = Field(8.0e6, description="Pa absolute")
    ramp_time: PositiveFloat = Field(0.01, description="s")


class SensorFault(Strict):
    """A strut's position sensor from `time` for `duration` s: `dropout` reads 0 (the signal lost),
    `frozen` keeps its last reading."""

    strut: Strut
    time: FaultTime
    mode: Literal["dropout", "frozen"] = "dropout"
    duration: PositiveFloat = Field(0.01, description="s")


class BrokenHoseFault(Strict):
    """A broken hose: chamber `chamber` of a strut vented to the tank from `time` on, through an
    orifice of `opening` times one valve edge at full opening."""

    strut: Strut
    time: FaultTime
    chamber: Literal["A", "B"] = "A"
    opening: Annotated[float, Field(gt=0, le=10)] = 1.0


class FaultsConfig(Strict):
    """Faults injected into a simulated run (each off unless given)."""

    stuck_valve: StuckValveFault | None = None
    supply_drop: SupplyDropFault | None = None
    sensor: SensorFault | None = None
    broken_hose: BrokenHoseFault | None = None


class SimulateConfig(OmitsAbsentSections):
    """`pkmctl simulate`: the closed loop of the truth plant on a trajectory artefact."""

    machine: ConfigPath
    trajectory: ConfigPath
    output: ConfigPath | None = None
    seed: Seed = Field(description="seed of the sensor noise and random force")
    feedback: FeedbackConfig = FeedbackConfig()
    feedforward: ConfigPath | None = Field(None, description="feedforward artefact (strut forces)")
    nominal_feedforward: bool = Field(False, description=(
        "feed forward the nominal (CAD) model's strut forces stored in the trajectory artefact "
        "(rigid body, viscous and Coulomb friction), e.g. for an excitation run"))
    reference_correction: ConfigPath | None = Field(None, description="correction artefact (strut lengths)")
    integrator: IntegratorConfig = IntegratorConfig()
    noise_level: NonNegFloat | None = Field(None, description="overrides the preset's sensors.noise_level")
    effects: dict[EffectName, bool] = Field(default_factory=dict, description="switch truth effects on or off")
    faults: FaultsConfig = Field(FaultsConfig(), description="faults injected into the run (docs/safety.md)")

    omitted_at_default: ClassVar[tuple[str, ...]] = ("faults",)

    @model_validator(mode="after")
    def _one_feedforward(self) -> "SimulateConfig":
        if self.nominal_feedforward and self.feedforward is not None:
            raise ValueError("give either feedforward (an artefact) or nominal_feedforward: true, not both")
        return self


class LoggedExcitation(Strict):
    """The Fourier excitation a logged run followed, for a measurement without its trajectory
    artefact: the fundamental (Hz), the harmonics, and the window [start, end) s, in the
    measurement's own time, of whole periods at full amplitude (after the fade-in)."""

    fundamental_hz: PositiveFloat
    harmonics: Annotated[int, Field(ge=1, le=200)]
    window_s: Interval

    _ordered = field_validator("window_s")(_check_ordered)


class MeasurementInput(Strict):
    """A measurement artefact and, optionally, what it ran: the trajectory artefact (its match with
    the measurement is checked) or, for a logged run without one, the Fourier excitation it followed.
    A measurement alone is enough for the zero-phase route and for validation."""

    measurement: ConfigPath
    trajectory: ConfigPath | None = None
    excitation: LoggedExcitation | None = None

    @model_validator(mode="after")
    def _one_description(self) -> "MeasurementInput":
        if self.trajectory is not None and self.excitation is not None:
            raise ValueError("give either trajectory (the artefact that was run) or excitation (what a logged "
                             "run followed), not both: the trajectory artefact holds its excitation")
        return self


class DesignedRun(Strict):
    """A measurement artefact and the trajectory artefact it ran (both required)."""

    measurement: ConfigPath
    trajectory: ConfigPath


class ModelConfig(Strict):
    """The identification model's structure (eqs. 1-5)."""

    legs: Literal["symmetric", "per_leg"] = "symmetric"
    cardan_friction: bool = False
    strut_stiffness: bool = Field(False, description=(
        "a stiffness per strut (N/m) about its home length: cables, hoses or springs"))


class DerivativeConfig(Strict):
    """How velocities and accelerations of the measured motion are obtained: `fourier` (a Fourier
    series of the excitation's form, `harmonics` of its fundamental, default the design's; needs a
    Fourier excitation) or `zero_phase` (filtered differences, cutoff `cutoff_hz` or chosen for the
    sensor noise). Validation motions that are not Fourier excitations use the zero-phase route."""

    route: Literal["fourier", "zero_phase"] = "fourier"
    harmonics: Annotated[int, Field(ge=1, le=200)] | None = None
    cutoff_hz: PositiveFloat | None = None


class EstimatorConfig(Strict):
    """Least squares (eqs. 6-7): ordinary, or weighted by each actuator's residual RMS; covariance
    by a Newey-West sandwich with `hac_bandwidth` lags (automatic when absent, 0 for i.i.d.; counted in
    blocks of summed scores when the rows were low-passed, see the artefact's `hac_score_block`)."""

    weights: Literal["ols", "wls"] = "ols"
    hac_bandwidth: Annotated[int, Field(ge=0)] | None = None
    max_condition: Annotated[float, Field(gt=1)] = Field(1000.0, description=(
        "condition number of the column-scaled regressor beyond which the data are said to leave "
        "parameters unexcited (the weakest combination is named) instead of being solved"))


class CoulombExclusionConfig(Strict):
    """Leave out samples where a strut moves slower than max(min_speed, factor x its speed jitter):
    near a velocity reversal the sign of the Coulomb force is uncertain (the speed jitters with the
    fed-back sensor noise, and a real machine's dry friction changes sign smoothly)."""

    factor: NonNegFloat = 3.0
    min_speed: NonNegFloat = 0.02


class ChamberFitConfig(Strict):
    """The hydraulic actuators' identification from the chamber-pressure equations
    (`pkmctl.identify_actuators`, docs/hsp.md, Actuator identification)."""

    cutoff_hz: Annotated[float, Field(gt=0, le=1000)] = Field(60.0, description=(
        "Hz: the zero-phase low-pass applied alike to the measured displaced flow and to every regressor column "
        "(parallel filtering), above the excitation's top line; the pressure noise it lets into the "
        "compressibility column biases the bulk modulus low by a share growing as its cube (0.025 % at 100 Hz, "
        "2 sigma of the HSP's multisine)"))
    valve_frequency_range: Annotated[float, Field(gt=0, lt=0.5)] = Field(0.2, description=(
        "the spool's natural frequency is searched within the nominal one times 1 -+ this fraction (a separable "
        "nonlinear parameter: the flow term lags with the valve)"))
    leakage_max_relative_std: Annotated[float, Field(gt=0, le=1)] = Field(0.1, description=(
        "a leakage coefficient is reported only where its standard deviation is at most this fraction of its "
        "estimate; otherwise it is unidentifiable from the runs (not estimated, NaN, with a warning)"))


class BlockedPistonConfig(Strict):
    """A blocked-piston leakage test: each piston clamped at `piston` m from mid stroke while its valve
    steps through `openings` (normalised command, each held `step_time` s); `pkmctl.blocked_piston_test`
    simulates it on the truth plant."""

    openings: Annotated[list[Annotated[float, Field(ge=-1, le=1)]], Field(min_length=2, max_length=100)] = Field(
        [0.0, 0.003, 0.008, 0.015, 0.0, -0.003, -0.008, -0.015, 0.0], description=(
            "valve commands (normalised) held in turn; small openings, comparable to the null leakage, so that "
            "the chamber pressures settle where the valve's flow equals the leakage, and some 25 bar short of "
            "supply and tank pressure (closer, the supply's unmeasured ripple biased the leakage by 5 %)"))
    step_time: Annotated[float, Field(gt=0, le=60)] = Field(0.6, description="s each opening is held")
    piston: Annotated[float, Field(ge=-0.09, le=0.09)] = Field(0.0, description="m, piston position y = l - l_home")
    seed: Seed = 0


class BaseParameterConfig(Strict):
    """Random admissible states for the numerical base parameters, and the rank tolerance."""

    seed: Seed = 0
    states: Annotated[int, Field(ge=50, le=100000)] = 400
    tolerance: Annotated[float, Field(gt=0, lt=1e-2)] = 1e-8


class IdentifyConfig(Strict):
    """`pkmctl identify`: base parameters from measurements, validated on others."""

    machine: ConfigPath
    measurements: Annotated[list[MeasurementInput], Field(min_length=1)]
    validation: list[MeasurementInput] = []
    output: ConfigPath | None = None
    model: ModelConfig = ModelConfig()
    derivatives: DerivativeConfig = DerivativeConfig()
    estimator: EstimatorConfig = EstimatorConfig()
    coulomb_exclusion: CoulombExclusionConfig = CoulombExclusionConfig()
    base: BaseParameterConfig = BaseParameterConfig()
    moving_speed: PositiveFloat = Field(0.01, description=(
        "m/s: validation residuals are also given over the samples where the strut moves faster than this "
        "(the headline figure); at rest the Coulomb force is anywhere within +-fc"))


class BlockedPistonTestConfig(Strict):
    """`pkmctl blocked-piston-test`: the blocked-piston leakage test on a hydraulic machine's truth
    plant (`pkmctl.blocked_piston_test`), written as a measurement artefact."""

    machine: ConfigPath
    output: ConfigPath | None = None
    test: BlockedPistonConfig = BlockedPistonConfig()
    noise_level: NonNegFloat | None = Field(None, description="overrides the preset's sensors.noise_level")
    effects: dict[EffectName, bool] = Field(default_factory=dict, description="switch truth effects on or off")


class ActuatorRunInput(Strict):
    """A measurement artefact of a hydraulic machine for `identify-actuators`: normal motion, or a
    blocked-piston test (`blocked`, also read from the artefact's piston_blocked attribute)."""

    measurement: ConfigPath
    blocked: bool = False


class IdentifyActuatorsConfig(Strict):
    """`pkmctl identify-actuators`: each hydraulic cylinder's flow gain, bulk modulus, valve
    frequency and leakage from the chamber-pressure equations (docs/hsp.md, Actuator identification)."""

    machine: ConfigPath
    measurements: Annotated[list[ActuatorRunInput], Field(min_length=1)]
    output: ConfigPath | None = None
    chamber: ChamberFitConfig = ChamberFitConfig()


class ImportMeasurementsConfig(Strict):
    """`pkmctl import-measurements`: a measurement CSV of a real machine (docs/measurement-csv.md)."""

    machine: ConfigPath = Field(description="machine preset YAML, relative to this config")
    csv: ConfigPath = Field(description="measurement CSV, relative to this config")
    output: ConfigPath | None = Field(None, description="measurement artefact to write (HDF5)")
    time_tolerance: Annotated[float, Field(gt=0, lt=0.5)] = Field(
        1e-6, description="relative deviation of each sample step from the machine's sample time allowed")
    max_gap_samples: Annotated[int, Field(ge=0)] = Field(
        0, description="missing samples allowed in one gap of the time column (0: none)")


FeedforwardVariant = Literal["rigid_body", "rigid_body_friction", "nominal"]


class FeedforwardConfig(Strict):
    """`pkmctl feedforward`: strut forces of the identified model along a desired motion."""

    machine: ConfigPath
    trajectory: ConfigPath
    parameters: ConfigPath = Field(description="parameter artefact written by identify")
    output: ConfigPath | None = None
    variant: FeedforwardVariant = Field("rigid_body_friction", description=(
        "rigid_body (friction and strut stiffness left out), rigid_body_friction, or nominal (the preset's CAD "
        "base parameters, for comparison)"))
    sign_smoothing_velocity: NonNegFloat = Field(0.0, description=(
        "m/s; the Coulomb term uses tanh(l_dot / this) instead of sign(l_dot) when > 0"))


class EvaluateFeedforwardConfig(Strict):
    """`pkmctl evaluate-feedforward`: simulate one trajectory with PD only and with each feedforward
    variant, and tabulate the tracking errors. `exact` feeds forward the base parameters of the
    plant's mean leg with its nominal friction, which only a simulation knows."""

    machine: ConfigPath
    trajectory: ConfigPath
    parameters: ConfigPath
    output: ConfigPath | None = None
    seed: Seed = 0
    variants: Annotated[list[Literal["pd", "rigid_body", "rigid_body_friction", "nominal", "exact"]],
                        Field(min_length=1)] = ["pd", "rigid_body", "rigid_body_friction", "nominal", "exact"]
    sign_smoothing_velocity: NonNegFloat = 0.0
    noise_level: NonNegFloat | None = None
    effects: dict[EffectName, bool] = Field(default_factory=dict)


class EvaluateActuatorFeedforwardConfig(Strict):
    """`pkmctl evaluate-actuator-feedforward`: simulate one trajectory on a hydraulic machine with each
    controller variant (`none`, `velocity`, `controller`: the preset's own feedforward, `actuator`: the
    identified actuator model, `full`: it and the identified mechanism's rigid bodies) and tabulate the
    tracking errors (docs/hsp.md, The HSP campaign)."""

    machine: ConfigPath
    trajectory: ConfigPath
    actuators: ConfigPath = Field(description="actuator table (CSV) written by identify-actuators")
    parameters: ConfigPath = Field(description="parameter artefact of the mechanism written by identify")
    output: ConfigPath | None = None
    seed: Seed = 0
    variants: Annotated[list[Literal["none", "velocity", "controller", "actuator", "full"]],
                        Field(min_length=1)] = ["none", "velocity", "controller", "actuator", "full"]
    sign_smoothing_velocity: NonNegFloat = Field(0.001, description=(
        "m/s; the identified Coulomb term uses tanh(l_dot / this) instead of sign(l_dot) when > 0"))
    noise_level: NonNegFloat | None = None
    effects: dict[EffectName, bool] = Field(default_factory=dict)


class LawConfig(Strict):
    """Base of the learning laws' options (one subclass per law, its `kind` the law's module under
    `pkmctl/control/laws/`): every law config in this module joins the `law` union."""

    def frequencies(self) -> list[tuple[str, float]]:
        """(key, Hz) of every frequency option set, each to be checked against the Nyquist frequency."""
        return []


class PhaseLeadLaw(LawConfig):
    """Phase-lead ILC (eqs. 20-22), tuned from the measured response: gain 1/|G(0)| unless given,
    the lead in `leads` that maximises the frequency where the Nyquist plot leaves the unit circle
    centred at +1, cutoff at half that frequency, a zero-phase Butterworth of `order`. `design`:
    `per_strut` (the paper's) or `coupled` (one cutoff for all struts, lowered until the coupled
    convergence factor is below 1 up to it). `form`: filter the error (`error`, the paper's) or the
    whole update (`q_filter`). `gain_fraction`: learn with this fraction of the tuned gain, the lead
    and cutoff kept as tuned at the full gain (a lower gain copies less of each trial's noise into
    the correction: about a / (2 - a) x the noise floor for a learning gain a = |L G|)."""

    kind: Literal["phase_lead"] = "phase_lead"
    gain: PositiveFloat | None = None
    gain_fraction: Annotated[float, Field(gt=0, le=1)] = 1.0
    leads: Annotated[list[Annotated[int, Field(ge=0, le=200)]], Field(min_length=2, max_length=2)] = [0, 30]
    design: Literal["per_strut", "coupled"] = "coupled"
    form: Literal["error", "q_filter"] = "error"
    order: Annotated[int, Field(ge=1, le=20)] = 10
    cutoff_hz: PositiveFloat | None = None

    def frequencies(self) -> list[tuple[str, float]]:
        return [] if self.cutoff_hz is None else [("law.cutoff_hz", self.cutoff_hz)]


class OrderRange(Strict):
    """Ranges [min, max] of the ARMAX orders and delay searched by BIC."""

    na: Annotated[list[Annotated[int, Field(ge=1, le=10)]], Field(min_length=2, max_length=2)] = [2, 4]
    nb: Annotated[list[Annotated[int, Field(ge=1, le=10)]], Field(min_length=2, max_length=2)] = [1, 3]
    nc: Annotated[list[Annotated[int, Field(ge=0, le=10)]], Field(min_length=2, max_length=2)] = [0, 1]
    delay: Annotated[list[Annotated[int, Field(ge=1, le=20)]], Field(min_length=2, max_length=2)] = [1, 2]


class WeightingConfig(Strict):
    """Frequency weighting of the contraction-mapping update (not the paper's law): L = Phi P^T W,
    W = high_fraction + (1 - high_fraction) |H|^2 with H the Butterworth low-pass of `order` at
    `corner_hz`, so learning above the corner (where |P| peaks at the strut-space modes) gets
    `high_fraction` of the low-frequency weight; the bound becomes 2 / ||W^{1/2} P||^2."""

    corner_hz: PositiveFloat
    high_fraction: Annotated[float, Field(gt=0, le=1)]
    order: Annotated[int, Field(ge=1, le=10)] = 2


class ContractionLaw(LawConfig):
    """Contraction-mapping ILC (eqs. 23-28): L = Phi P^T, Phi = gain_fraction x 2 / ||P||^2, with P
    per strut from ARMAX impulse responses (`design: per_strut`, orders chosen by BIC within
    `orders`), or the full 6 x 6 strut-to-strut impulse responses estimated as FIR filters of
    `impulse_length` taps from the same multisine data (`design: coupled`). `weighting`: an
    optional frequency weighting W of the update (L = Phi P^T W, Phi from 2 / ||W^{1/2} P||^2)."""

    kind: Literal["contraction_mapping"] = "contraction_mapping"
    design: Literal["per_strut", "coupled"] = "coupled"
    gain_fraction: Annotated[float, Field(gt=0)] = 0.5
    band_hz: PositiveFloat = Field(50.0, description=(
        "top of the learning band for the gate: above it |P| is small and 1 - Phi |P|^2 tends to 1"))
    orders: OrderRange = OrderRange()
    impulse_length: Annotated[int, Field(ge=10, le=100000)] = 300
    min_simulation_fit: Annotated[float, Field(ge=0, le=100)] = 50.0
    force: bool = Field(False, description="allow a gain beyond the bound 2 / ||P||^2")
    weighting: WeightingConfig | None = None

    def frequencies(self) -> list[tuple[str, float]]:
        out = [("law.band_hz", self.band_hz)]
        return out if self.weighting is None else out + [("law.weighting.corner_hz", self.weighting.corner_hz)]


class PlantMeasurementConfig(Strict):
    """Multisine excitation for the measured 6 x 6 response (one strut at a time), with a constant
    offset that measures G(0) (`dc_fraction`), around the task's
    motion or, with `trajectory`, around another trajectory artefact of the same machine (a longer
    or steadier motion: e.g. the circle for the square, whose dwells at rest let friction stick
    and swallow the small excitation)."""

    trajectory: ConfigPath | None = None
    period_s: PositiveFloat = 1.0
    top_hz: PositiveFloat = 450.0
    rms: PositiveFloat = 2e-5
    dc_fraction: Annotated[float, Field(ge=0.0, le=30.0, description=(
        "constant offset c added to each excited strut's reference with the multisine, in units of rms / sqrt(F) "
        "(F the number of excited multisine bins), so that the response's grid starts at 0 Hz with G(0) measured: "
        "1 gives bin 0 the power of one multisine bin, 10 (9.4 um at the defaults) keeps the DC that friction "
        "distorts out of the multisine to about 1 % of G(0); 0 adds no offset and the grid starts at 1 / period_s"))] = 10.0
    seed: Seed = 0


class NormOptimalLaw(LawConfig):
    """Norm-optimal ILC (Amann et al. 1996; not the paper's): each trial's change of correction
    minimises ||e_{j+1}||^2 + change_weight ||u_{j+1} - u_j||^2 for the model of the plant, the
    channel-to-channel FIR of `impulse_length` taps estimated from the multisine data:
    u_{j+1} = u_j + (P^T P + r I)^{-1} P^T e_j, solved by preconditioned conjugate gradients to the
    relative residual `tolerance` in at most `max_iterations` iterations. Per frequency the error
    shrinks by r / (|P|^2 + r) when P is the plant: a smaller `change_weight` learns faster and
    copies more of each trial's noise into the correction."""

    kind: Literal["norm_optimal"] = "norm_optimal"
    change_weight: PositiveFloat = Field(0.5, description=(
        "r / q: weight of the change of correction against that of the error (P is m/m, so 1 is neutral)"))
    band_hz: PositiveFloat = Field(50.0, description="top of the learning band for the gate")
    impulse_length: Annotated[int, Field(ge=10, le=100000)] = 300
    tolerance: Annotated[float, Field(gt=0, lt=1e-2)] = 1e-10
    max_iterations: Annotated[int, Field(ge=1, le=100000)] = 500

    def frequencies(self) -> list[tuple[str, float]]:
        return [("law.band_hz", self.band_hz)]


class DriveFileLaw(LawConfig):
    """Drive-file iteration (a road simulator's iteration, not the paper's): per trial
    u_{j+1} = u_j + gain_j F^{-1}[W(f) G^{-1}(f) E_j(f)] on the reference correction, G the measured
    k x k response inverted per frequency bin (Tikhonov-regularised: (G^H G + lambda^2 I)^{-1} G^H,
    lambda = regularisation x the largest singular value of G at that frequency), W a zero-phase
    raised-cosine cut-off (1 up to `cutoff_hz`, falling to 0 at cutoff_hz (1 + taper)). gain_j is
    `gain` while the step at `gain` is larger than `settle_fraction` of the correction (RMS over the
    trial and the channels), else `gain_after`. The design is refused when W reaches above the band
    where the measured response can be inverted (coherence at least `min_coherence` and every singular
    value of G at least `min_gain`)."""

    kind: Literal["drive_file"] = "drive_file"
    gain: Annotated[float, Field(gt=0, lt=1)] = Field(0.8, description="learning gain of the first trials (below 1)")
    gain_after: Annotated[float, Field(gt=0, lt=1)] = Field(0.3, description=(
        "learning gain once the step is below settle_fraction of the correction (at most gain)"))
    settle_fraction: Annotated[float, Field(gt=0, lt=1)] = Field(0.05, description=(
        "RMS of the step at `gain` against the RMS of the correction below which gain_after is used"))
    cutoff_hz: PositiveFloat = Field(50.0, description="W = 1 up to here (Hz); the top of the gate's band")
    taper: Annotated[float, Field(gt=0, le=0.45)] = Field(0.25, description=(
        "W falls as a raised cosine from cutoff_hz to cutoff_hz (1 + taper), 0 above"))
    regularisation: Annotated[float, Field(ge=0, lt=1)] = Field(0.01, description=(
        "lambda / largest singular value of G per frequency of the Tikhonov-regularised inverse"))
    min_gain: Annotated[float, Field(gt=0, lt=1)] = Field(0.05, description=(
        "smallest singular value of G (m/m) the inversion trusts: W must be 0 above the first frequency below it"))
    min_coherence: Annotated[float, Field(ge=0, le=1)] = Field(0.8, description=(
        "smallest diagonal coherence the inversion trusts: W must be 0 above the first frequency below it"))

    @model_validator(mode="after")
    def _gain_falls(self) -> "DriveFileLaw":
        if self.gain_after > self.gain:
            raise ValueError(f"gain_after ({self.gain_after}) must not exceed gain ({self.gain}): the gate checks gain")
        return self

    def frequencies(self) -> list[tuple[str, float]]:
        return [("law.cutoff_hz", self.cutoff_hz)]  # its taper's end: within the response's grid (the design)


def _law_union():
    """Every `LawConfig` subclass defined above, discriminated by `kind`."""
    laws = tuple(LawConfig.__subclasses__())
    return Annotated[Union[laws], Field(discriminator="kind")] if len(laws) > 1 else laws[0]


LawSpec = _law_union()


class GateConfig(Strict):
    """Refuse a design whose coupled convergence factor (largest spectral radius of I - G L over
    frequency) reaches 1 inside its learning band, unless forced."""

    force: bool = False


class LearningConfig(Strict):
    """How a learning run is made, files aside (the library's `pkmctl.learn` takes it): the law
    and its tuning, the response measurement, the gate, the trials. `measurement.trajectory` is a
    file, read by `pkmctl ilc-run`; the library takes that motion as an argument."""

    seed: Seed = Field(0, description="trial j uses noise seed seed + j")
    trials: Annotated[int, Field(ge=1, le=10000)] = 20
    freeze_after: Annotated[int, Field(ge=0)] | None = Field(None, description=(
        "learn in trials 0 .. freeze_after - 1 only: every later trial runs with the correction learned "
        "from those trials, unchanged (null: learn in every trial)"))
    law: LawSpec = Field(PhaseLeadLaw(), description="the learning law and its options, by `kind`")
    feedback: FeedbackConfig = FeedbackConfig()
    nominal_feedforward: bool = True
    measurement: PlantMeasurementConfig = PlantMeasurementConfig()
    gate: GateConfig = GateConfig()
    divergence_factor: Annotated[float, Field(gt=1)] = 3.0
    stroke_margin: NonNegFloat = 0.005
    noise_level: NonNegFloat | None = None
    effects: dict[EffectName, bool] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _frozen_trials_run(self) -> "LearningConfig":
        if self.freeze_after is not None and self.freeze_after >= self.trials:
            raise ValueError(f"freeze_after ({self.freeze_after}) must be below trials ({self.trials}): "
                             "no trial would run with the frozen correction")
        return self


class IlcConfig(LearningConfig):
    """`pkmctl ilc-run`: iterative learning control of the strut references over `trials` trials."""

    machine: ConfigPath
    trajectory: ConfigPath
    output: ConfigPath | None = None
    feedforward: ConfigPath | None = None

    @model_validator(mode="after")
    def _one_feedforward(self) -> "IlcConfig":
        if self.nominal_feedforward and self.feedforward is not None:
            raise ValueError("give either feedforward (an artefact) or nominal_feedforward: true, not both")
        if self.measurement.trajectory is not None and self.feedforward is not None:
            raise ValueError("measurement.trajectory cannot be combined with a feedforward artefact (made for the "
                             "task, not for the motion of the measurement); use nominal_feedforward: true")
        return self



class ControllerCsvConfig(Strict):
    """The controller CSV written for a real machine's controller to play (docs/controller-csv.md)."""

    signal: Literal["correction", "reference"] = Field("correction", description=(
        "correction: the strut reference correction to add to the controller's own reference (m); "
        "reference: the whole corrected strut reference (m)"))
    sample_time: Annotated[float, Field(gt=1e-6, le=1.0)] | None = Field(None, description=(
        "s: the controller's sample time, if not the machine preset's (ilc-step only: the signals are "
        "low-pass filtered when it is slower, resampled by a cubic spline, and the file says so)"))
    feedforward: bool = Field(False, description=(
        "add the feedforward strut forces (N) of the model along the desired motion (feedforward_i_N)"))


class ResponseExcitationConfig(Strict):
    """`pkmctl response-excitation`: the multisine runs that measure the 6 x 6 response on a real
    machine around a trajectory (run 0 without excitation, run i exciting strut i)."""

    machine: ConfigPath = Field(description="machine preset YAML, relative to this config")
    trajectory: ConfigPath = Field(description="trajectory artefact the runs follow")
    output: ConfigPath | None = Field(None, description="excitation artefact to write; <stem>_run<i>.csv beside it")
    measurement: PlantMeasurementConfig = PlantMeasurementConfig()
    csv: ControllerCsvConfig = ControllerCsvConfig()


class ResponseBuildConfig(Strict):
    """`pkmctl response-build`: the 6 x 6 response with its coherence from the imported measurements
    of the runs of a `response-excitation` artefact."""

    machine: ConfigPath = Field(description="machine preset YAML, relative to this config")
    excitation: ConfigPath = Field(description="excitation artefact written by response-excitation")
    runs: Annotated[list[ConfigPath], Field(min_length=7, max_length=7)] = Field(description=(
        "the 7 imported measurement artefacts: run 0 (no excitation), then runs 1-6 (strut i excited)"))
    output: ConfigPath | None = Field(None, description="response artefact to write")


class ResponseImportConfig(Strict):
    """`pkmctl response-import`: a 6 x 6 response measured elsewhere, from a CSV of frequency_Hz and
    the real and imaginary part and the coherence of every entry (docs/controller-csv.md)."""

    machine: ConfigPath = Field(description="machine preset YAML, relative to this config")
    csv: ConfigPath = Field(description="response CSV")
    output: ConfigPath | None = Field(None, description="response artefact to write")


class IlcDesignConfig(Strict):
    """`pkmctl ilc-design`: a learning law tuned on a measured response and gated, for trials of a
    trajectory."""

    machine: ConfigPath = Field(description="machine preset YAML, relative to this config")
    response: ConfigPath = Field(description="response artefact (response-build, response-import)")
    trajectory: ConfigPath = Field(description="trajectory artefact of the task to learn")
    output: ConfigPath | None = Field(None, description="design artefact to write")
    law: LawSpec = Field(PhaseLeadLaw(), description="the learning law and its options, by `kind`")
    gate: GateConfig = GateConfig()
    min_coherence: Annotated[float, Field(ge=0, le=1)] = Field(0.5, description=(
        "the least mean coherence of each diagonal entry of the response in the law's band (0: not checked)"))


class FloorConfig(Strict):
    """The noise floor of the trials: the error that does not repeat from trial to trial."""

    value_m: PositiveFloat | None = Field(None, description=(
        "m: the floor, if known; else from the twin run of trial 0, else unknown"))
    factor: Annotated[float, Field(ge=1)] = Field(1.2, description=(
        "the error has reached the floor when each strut's e_RMS is within this factor of its floor"))


class IlcStepConfig(Strict):
    """`pkmctl ilc-step`: one trial's imported measurement -> the next trial's correction (artefact
    and controller CSV) and the trial history extended (docs/real-machine.md)."""

    machine: ConfigPath = Field(description="machine preset YAML, relative to this config")
    design: ConfigPath = Field(description="design artefact written by ilc-design")
    trajectory: ConfigPath = Field(description="trajectory artefact of the task (the design's)")
    measurement: ConfigPath | None = Field(None, description="imported measurement of this trial (or --measurement)")
    correction: ConfigPath | None = Field(None, description=(
        "correction artefact this trial ran with (from the previous ilc-step); none for trial 0"))
    history: ConfigPath | None = Field(None, description="trial history of the previous step; none for trial 0")
    output: ConfigPath | None = Field(None, description=(
        "next correction artefact; <stem>.csv (controller CSV) and <stem>_history.h5 beside it"))
    parameters: ConfigPath | None = Field(None, description=(
        "parameter artefact (identify): forces of the identified model for the force check, else the nominal ones"))
    twin: ConfigPath | None = Field(None, description=(
        "trial 0 only: a second measurement without correction, for the noise floor (floor.value_m not given)"))
    floor: FloorConfig = FloorConfig()
    divergence_factor: Annotated[float, Field(gt=1)] = Field(3.0, description=(
        "stop when a trial's worst e_RMS exceeds this factor times trial 0's"))
    growing_trials: Annotated[int, Field(ge=0, le=100)] = Field(3, description=(
        "stop when the worst e_RMS grew by more than growth_margin in each of this many trials in a row, above "
        "the floor (0: never)"))
    growth_margin: Annotated[float, Field(ge=0, le=10)] = Field(0.05, description=(
        "1: the fraction by which the worst e_RMS must grow from one trial to the next to count as growing "
        "(noise at an unknown floor grows by a little as often as not)"))
    freeze_after: Annotated[int, Field(ge=0)] | None = Field(None, description=(
        "learn in trials 0 .. freeze_after - 1 only, as ilc-run's freeze_after: the step of a later trial "
        "writes the correction it was given (None: learn in every trial)"))
    max_offset_samples: Annotated[int, Field(ge=0, le=1000)] = Field(5, description=(
        "largest trigger offset between the logged and the played reference that is aligned (samples)"))
    stroke_margin: NonNegFloat = Field(0.005, description="m: the corrected reference stays this far inside the stroke")
    csv: ControllerCsvConfig = ControllerCsvConfig()


class LearningRunRef(Strict):
    """One `ilc-run` artefact in the report, with what it shows: its task (a label: `circle`,
    `square`), and optionally its loop (`decentralised`: PD; `decentralised_ff`: PD + feedforward;
    `centralised`: computed force), checked against the loop the artefact's own config ran."""

    artefact: ConfigPath
    task: Annotated[str, Field(min_length=1, max_length=60, pattern=r"^[A-Za-z0-9 _(),+.-]+$")]
    loop: Literal["decentralised", "decentralised_ff", "centralised"] | None = None


class NoiseRunRef(Strict):
    """One run of the noise study: an `ilc-run` artefact and its sensor-noise level (1 = nominal),
    checked against the level the artefact's own config ran."""

    artefact: ConfigPath
    level: NonNegFloat


class ReportConfig(Strict):
    """`pkmctl report`: a self-contained HTML report of a campaign, with its figures as PNG and PDF
    files, written into the folder `output` (created if its parent exists)."""

    machine: ConfigPath
    output: ConfigPath | None = None
    title: Annotated[str, Field(min_length=1, max_length=200)] = "Identification and learning control campaign"
    excitation: DesignedRun
    parameters: ConfigPath
    tracking: ConfigPath
    learning: Annotated[list[LearningRunRef], Field(min_length=1)]
    noise_study: list[NoiseRunRef] = Field(default_factory=list)
    long_runs: list[LearningRunRef] = Field(default_factory=list)
    actuator: Annotated[int, Field(ge=1, le=6, description="actuator of the time-history figure (the paper's 4)")] = 4
    sweeps: list[ConfigPath] = Field(default_factory=list, description=(
        "output folders of `pkmctl sweep` (or their table.h5), each shown as a figure and a table"))


class TrackingRef(Strict):
    """One tracking artefact in a hydraulic machine's report, with its task (a label)."""

    artefact: ConfigPath
    task: Annotated[str, Field(min_length=1, max_length=60, pattern=r"^[A-Za-z0-9 _(),+.-]+$")]


class HydraulicReportConfig(Strict):
    """`pkmctl report` of a hydraulic machine's campaign (the HSP's: docs/hsp.md, The HSP campaign):
    the report config of a machine whose actuators are hydraulic takes this form. The identified
    cylinders (`identify-actuators`' table), the tracking per controller variant of each task
    (`evaluate-actuator-feedforward`) and the learning runs (each task with drive-file iteration and
    the paper's two laws), written into the folder `output` (created if its parent exists)."""

    machine: ConfigPath
    output: ConfigPath | None = None
    title: Annotated[str, Field(min_length=1, max_length=200)] = "Hydraulic hexapod campaign"
    actuators: ConfigPath = Field(description="actuator table (CSV) written by identify-actuators")
    tracking: Annotated[list[TrackingRef], Field(min_length=1)]
    learning: Annotated[list[LearningRunRef], Field(min_length=1)]


SweepName = Annotated[str, Field(min_length=1, max_length=40, pattern=r"^[A-Za-z][A-Za-z0-9_]*$")]
SweepCommand = Literal["design-trajectory", "simulate", "identify", "feedforward", "evaluate-feedforward", "ilc-run"]
SweepValues = Annotated[list[Any], Field(min_length=1)]


class SweepStage(Strict):
    """One stage of every point: `command` run on its base `config` (relative to the sweep config)
    with the dotted keys of `set` replaced, and each key of `inputs` (`trajectory`,
    `measurements[0].measurement`) given the artefact of the named earlier stage of the same point."""

    name: SweepName
    command: SweepCommand
    config: ConfigPath
    set: dict[str, Any] = Field(default_factory=dict, description="dotted key -> value, the same in every point")
    inputs: dict[str, SweepName] = Field(default_factory=dict, description="dotted key -> earlier stage")


class SeedPoints(Strict):
    """`count` seeds `first`, `first` + 1, ... each set at every dotted key of `keys`."""

    keys: Annotated[list[str], Field(min_length=1)]
    count: Annotated[int, Field(ge=1, le=100000)]
    first: Seed = 0


class SweepPoints(Strict):
    """The points: every combination of the `grid` lists (the last key varying fastest), times
    the rows of the `zip` lists (all of one length), times the `seeds`; the keys are
    `<stage>.<dotted key>` (`learn.law.gain_fraction`)."""

    grid: dict[str, SweepValues] = Field(default_factory=dict)
    zip: dict[str, SweepValues] = Field(default_factory=dict)
    seeds: SeedPoints | None = None

    @model_validator(mode="after")
    def _some_points(self) -> "SweepPoints":
        if not self.grid and not self.zip and self.seeds is None:
            raise ValueError("give at least one of grid, zip, seeds")
        if len({len(v) for v in self.zip.values()}) > 1:
            raise ValueError("the zip lists must all have the same length, got "
                             + ", ".join(f"{k}: {len(v)}" for k, v in self.zip.items()))
        return self


SweepQuantity = Literal["e_rms_first", "e_rms_last", "noise_floor", "e_rms_last_over_floor", "gate_factor",
                        "estimate", "std", "normalised_error", "condition_number"]


class SweepFigure(Strict):
    """A column group of the sweep's table, read from the artefact of `stage` in each point:
    ilc-run: `e_rms_first`, `e_rms_last` (m, the worst strut's e_RMS of the true lengths in the
    first or last trial), `noise_floor` (m, the worst strut's), `e_rms_last_over_floor` (1, the
    largest ratio over struts), `gate_factor` (1, the coupled convergence factor); identify:
    `estimate`, `std` (one column per base parameter, in its unit), `normalised_error` (1,
    (estimate - nominal) / std per base parameter), `condition_number` (1)."""

    name: SweepName
    stage: SweepName
    quantity: SweepQuantity


class SweepConfig(Strict):
    """`pkmctl sweep`: a chain of stages run for every point on Dask, each point's artefacts named
    by the hash of its config and inputs in `output`/points/, and the table of `figures`
    (`output`/table.csv and table.h5) in point order."""

    output: ConfigPath = Field(description="folder of the sweep's artefacts and table, relative to this config")
    stages: Annotated[list[SweepStage], Field(min_length=1)]
    points: SweepPoints
    figures: list[SweepFigure] = Field(default_factory=list)
    scheduler: Annotated[str, Field(min_length=1, max_length=500)] | None = Field(None, description=(
        "address of a running Dask scheduler (tcp://host:8786); null: DASK_SCHEDULER_ADDRESS, else a local cluster"))
    workers: Annotated[int, Field(ge=1, le=1024)] | None = Field(None, description=(
        "workers of the local cluster (null: one per core)"))

    @model_validator(mode="after")
    def _stages_named_once(self) -> "SweepConfig":
        names = [s.name for s in self.stages]
        if len(set(names)) != len(names):
            raise ValueError(f"stage names must differ, got {names}")
        return self


STAGE_CONFIGS: dict[str, type[BaseModel]] = {
    "machine": MachinePreset,
    "design-trajectory": DesignTrajectoryConfig,
    "simulate": SimulateConfig,
    "identify": IdentifyConfig,
    "identify-actuators": IdentifyActuatorsConfig,
    "blocked-piston-test": BlockedPistonTestConfig,
    "import-measurements": ImportMeasurementsConfig,
    "feedforward": FeedforwardConfig,
    "evaluate-feedforward": EvaluateFeedforwardConfig,
    "evaluate-actuator-feedforward": EvaluateActuatorFeedforwardConfig,
    "ilc-run": IlcConfig,
    "ilc-design": IlcDesignConfig,
    "ilc-step": IlcStepConfig,
    "response-excitation": ResponseExcitationConfig,
    "response-build": ResponseBuildConfig,
    "response-import": ResponseImportConfig,
    "report": ReportConfig,
    "report-hydraulic": HydraulicReportConfig,
    "sweep": SweepConfig,
}
