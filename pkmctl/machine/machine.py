"""`Machine`: one hexapod as plain objects (SI units), what the library's plant-side signatures take.

Built from a validated preset by `pkmctl.presets.build_machine`; nothing here knows the config
models. The model/data split: a `Machine` is immutable; a run's data (reference, signals) is
separate. Truth effects are switched by name with `with_effects`: the mechanism owns
`MECHANISM_EFFECTS`, the actuator kind the rest (its `EFFECTS`).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from pkmctl.machine.model import MachineModel


@dataclass(frozen=True)
class Limits:
    """Workspace and drive limits: stroke (min, max) m, hinge angles deg, force N, speed m/s,
    acceleration m/s^2, the largest admissible condition number of the strut Jacobian; where a
    machine states them, the smallest distance m between two legs' axes and the box ((min, max) m
    of x, y, z) of the platform origin."""

    stroke: tuple[float, float]
    cardan_max_deg: float
    ball_max_deg: float
    force_max: float
    velocity_max: float
    acceleration_max: float
    jacobian_condition_max: float
    leg_clearance: float | None = None
    platform_box: tuple[tuple[float, float], ...] | None = None


@dataclass(frozen=True)
class Sensors:
    """Strut length (Hall) sensors and the force estimate from motor current: noise RMS m and N,
    length quantisation step m, and `noise_level` scaling both noises (0: exact, unquantised)."""

    length_noise_rms: float
    length_quantisation: float
    force_noise_rms: float
    noise_level: float = 1.0
    pressure_noise_rms: float = 0.0  # Pa, per chamber pressure transducer (hydraulic actuators)


@dataclass(frozen=True)
class DecoupledAxisController:
    """The decoupled single-axis controller of each hydraulic cylinder (docs/hsp.md): position loop
    gain 1/s, load-pressure feedback gain 1/Pa through a high-pass at highpass_hz, the computing
    delay in samples, the feedforward ("none", "velocity" or "full") and the flow linearisation."""

    position_gain: float
    pressure_gain: float
    pressure_highpass_hz: float
    delay_samples: int
    feedforward: str
    flow_linearisation: bool


@dataclass(frozen=True)
class Controller:
    """The sampled controller: sample time s, decentralised PD gains kp N/m and kd N s/m, and the
    cut-off (Hz) of the first-order low-pass on the measured length's difference quotient; for
    hydraulic cylinders `decoupled`, their axis controller (kp = kd = 0)."""

    sample_time: float
    kp: float
    kd: float
    derivative_cutoff_hz: float
    decoupled: DecoupledAxisController | None = None


@dataclass(frozen=True)
class Safety:
    """The control unit's safety functions (docs/safety.md): monitors, each tripping beyond its
    threshold (None: not watched), and the controlled stop they start.

    Monitors: strut path error m (reference minus measured length), platform path error m and rad
    (the strut errors mapped through the reference's inverse Jacobian: position and rotation
    norms), measured strut speed m/s, valve (command) saturation lasting longer than s, measured
    chamber pressures outside (min, max) Pa absolute, supply pressure below Pa absolute.
    Stop: each strut's reference decelerates from its state at the trip at `deceleration` m/s^2
    and holds for `dwell` s, then moves to the home lengths on a quintic at most that
    deceleration and `return_speed` m/s; complete when every measured strut is within
    `home_tolerance` m of home and slower than `rest_speed` m/s, at most `time_limit` s after the
    trip."""

    strut_path_error: float | None
    platform_position_error: float | None
    platform_angle_error: float | None
    strut_speed: float | None
    valve_saturation_time: float | None
    chamber_pressure: tuple[float, float] | None
    supply_pressure_min: float | None
    deceleration: float
    dwell: float
    return_speed: float
    home_tolerance: float
    rest_speed: float
    time_limit: float


@dataclass(frozen=True)
class MechanismTruth:
    """Truth effects of the mechanism (not of the actuators): per-leg body spread (its model drawn
    once from the truth seed), viscous friction in the cardan joints (N m s/rad), and a random
    band-limited exogenous strut force (RMS N, bandwidth Hz)."""

    seed: int
    leg_spread: bool
    spread_model: MachineModel
    cardan_friction: bool
    cardan_viscous: float
    random_force: bool
    random_force_rms: float
    random_force_bandwidth_hz: float


MECHANISM_EFFECTS = ("leg_spread", "cardan_friction", "random_force")


class Actuator(Protocol):
    """What a Machine needs of its actuator kind (see `pkmctl.actuators` for the kernel seam)."""

    kind: str
    EFFECTS: tuple[str, ...]

    def with_effects(self, effects: dict[str, bool]) -> "Actuator": ...


@dataclass(frozen=True)
class Machine:
    """A hexapod: nominal model, truth (mechanism effects and the actuators), limits, sensors and
    controller. `truth_model` is the bodies the plant simulates (the spread legs when enabled)."""

    name: str
    identity: str  # sha256 of the preset's canonical content: what artefacts record and check
    model: MachineModel
    limits: Limits
    sensors: Sensors
    controller: Controller
    actuator: Actuator
    truth: MechanismTruth
    safety: Safety | None = None

    @property
    def truth_model(self) -> MachineModel:
        return self.truth.spread_model if self.truth.leg_spread else self.model

    @property
    def effects(self) -> tuple[str, ...]:
        """Every truth effect this machine can switch, by name."""
        return MECHANISM_EFFECTS + tuple(self.actuator.EFFECTS)

    def with_effects(self, effects: dict[str, bool] | None) -> "Machine":
        """This machine with the named truth effects switched on (True) or off (False)."""
        effects = dict(effects or {})
        unknown = sorted(set(effects) - set(self.effects))
        if unknown:
            raise ValueError(f"unknown truth effect(s) {unknown} of machine {self.name!r}; known: {list(self.effects)}")
        mechanism = {name: on for name, on in effects.items() if name in MECHANISM_EFFECTS}
        actuator = {name: on for name, on in effects.items() if name not in MECHANISM_EFFECTS}
        return replace(self, truth=replace(self.truth, **mechanism),
                       actuator=self.actuator.with_effects(actuator) if actuator else self.actuator)

    def with_noise_level(self, noise_level: float | None) -> "Machine":
        """This machine with its sensor noise scaled to `noise_level` (None: unchanged)."""
        if noise_level is None:
            return self
        return replace(self, sensors=replace(self.sensors, noise_level=float(noise_level)))

    @property
    def home_lengths(self) -> np.ndarray:
        """Strut lengths (6,) m of the truth model at its home pose."""
        from pkmctl.machine.kinematics import inverse_kinematics

        model = self.truth_model
        return inverse_kinematics(model.home_pose[None], model).lengths[0]
