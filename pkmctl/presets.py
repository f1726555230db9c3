"""The machine presets pkmctl ships (`configs/machines/*.yaml`, installed as `pkmctl.defaults`):
`load_preset` gives one as a validated `MachinePreset`, `build_machine` makes it a `Machine`."""
from __future__ import annotations

from pathlib import Path

import numpy as np

import pkmctl
from pkmctl.config import MachinePreset
from pkmctl.configio import config_to_canonical_yaml, load_config, sha256_text
from pkmctl.errors import PkmUserError
from pkmctl.machine.machine import (Controller, DecoupledAxisController, Limits, Machine, MechanismTruth, Safety,
                                    Sensors)
from pkmctl.machine.model import MachineModel, cardan_axes, joint_points
from pkmctl.plant.actuators import kind_module


def defaults_folder() -> Path:
    """The default configs: shipped in the package (pkmctl/defaults/, from the wheel), or, in an
    editable install, the checkout's configs/ folder."""
    package = Path(pkmctl.__file__).resolve().parent
    for folder in (package / "defaults", package.parent / "configs"):
        if (folder / "campaign.mk").is_file():
            return folder
    raise PkmUserError("the default configs are not installed with this pkmctl (no pkmctl.defaults package and "
                       "no configs/ folder beside the package); reinstall pkmctl")


def shipped_presets() -> list[str]:
    """Names of the presets shipped with pkmctl (`palida`, ...)."""
    return sorted(p.stem for p in (defaults_folder() / "machines").glob("*.yaml"))


def load_preset(preset: str | Path) -> MachinePreset:
    """A machine preset: a shipped one by name (`"palida"`, the embedded hexapod) or a YAML file.
    Raises PkmConfigError with every problem of the file, located.

    >>> import pkmctl
    >>> pkmctl.load_preset("palida").controller.sample_time
    0.001
    """
    if isinstance(preset, str) and "/" not in preset and not preset.endswith((".yaml", ".yml")):
        names = shipped_presets()
        if preset not in names:
            raise ValueError(f"no shipped preset {preset!r}; shipped: {', '.join(names)} (or give a YAML file)")
        return load_config(defaults_folder() / "machines" / f"{preset}.yaml", MachinePreset)
    return load_config(Path(preset), MachinePreset)


def build_machine(preset: MachinePreset) -> Machine:
    """The `Machine` of a validated preset: its nominal model, the truth (mechanism effects, the
    leg spread drawn from the truth seed, the actuators of the preset's kind), limits, sensors and
    controller, as plain objects.

    >>> import pkmctl
    >>> pkmctl.build_machine(pkmctl.load_preset("palida")).actuator.kind
    'direct_drive'
    """
    model = nominal_model(preset)
    truth = preset.truth
    spread_rng = np.random.default_rng(np.random.SeedSequence(truth.seed).spawn(1)[0])
    spread = truth.leg_spread
    limits = preset.limits
    return Machine(
        name=preset.name,
        identity=sha256_text(config_to_canonical_yaml(preset)),
        model=model,
        limits=Limits(stroke=(float(limits.stroke[0]), float(limits.stroke[1])), cardan_max_deg=limits.cardan_max_deg,
                      ball_max_deg=limits.ball_max_deg, force_max=limits.force_max, velocity_max=limits.velocity_max,
                      acceleration_max=limits.acceleration_max, jacobian_condition_max=limits.jacobian_condition_max,
                      leg_clearance=limits.leg_clearance,
                      platform_box=None if limits.platform_box is None else tuple(
                          (float(lo), float(hi)) for lo, hi in (limits.platform_box.x, limits.platform_box.y,
                                                                limits.platform_box.z))),
        sensors=Sensors(**preset.sensors.model_dump()),
        controller=_controller(preset.controller),
        actuator=kind_module(preset.actuator.kind).from_preset(preset),
        truth=MechanismTruth(
            seed=truth.seed, leg_spread=spread.enabled and spread.fraction > 0,
            spread_model=model.with_leg_spread(spread.fraction, spread_rng),
            cardan_friction=truth.cardan_friction.enabled, cardan_viscous=truth.cardan_friction.viscous,
            random_force=truth.random_force.enabled, random_force_rms=truth.random_force.rms,
            random_force_bandwidth_hz=truth.random_force.bandwidth),
        safety=_safety(preset.safety),
    )


def _safety(config) -> Safety | None:
    """The control unit's monitors and controlled stop (None: a machine without them)."""
    if config is None:
        return None
    m = config.monitors
    return Safety(**{name: getattr(m, name) for name in type(m).model_fields if name != "chamber_pressure"},
                  chamber_pressure=None if m.chamber_pressure is None else tuple(m.chamber_pressure),
                  **config.stop.model_dump())


def _controller(config) -> Controller:
    """The machine's controller: PD gains, or the decoupled hydraulic axis controller."""
    if config.decoupled is None:
        return Controller(sample_time=config.sample_time, kp=config.pd.kp, kd=config.pd.kd,
                          derivative_cutoff_hz=config.pd.derivative_cutoff_hz)
    d = config.decoupled
    return Controller(sample_time=config.sample_time, kp=0.0, kd=0.0, derivative_cutoff_hz=d.rate_cutoff_hz,
                      decoupled=DecoupledAxisController(
                          position_gain=d.position_gain, pressure_gain=d.pressure_gain,
                          pressure_highpass_hz=d.pressure_highpass_hz, delay_samples=d.delay_samples,
                          feedforward=d.feedforward, flow_linearisation=d.flow_linearisation))


def platform_with_specimen(preset: MachinePreset) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass kg, COM m (platform frame) and inertia about that COM kg m^2 of the platform with the
    preset's specimen fixed on it (parallel-axis theorem); the platform alone without a specimen."""
    m_p = float(preset.platform.mass)
    c_p = np.asarray(preset.platform.com, dtype=float)
    i_p = np.asarray(preset.platform.inertia, dtype=float)
    spec = preset.specimen
    if spec is None or spec.mass == 0:
        return m_p, c_p, i_p
    m_s, c_s, i_s = float(spec.mass), np.asarray(spec.com, dtype=float), np.asarray(spec.inertia, dtype=float)
    mass = m_p + m_s
    com = (m_p * c_p + m_s * c_s) / mass

    def shift(m, d):
        return m * (d @ d * np.eye(3) - np.outer(d, d))

    return mass, com, i_p + shift(m_p, c_p - com) + i_s + shift(m_s, c_s - com)


def nominal_model(preset: MachinePreset) -> MachineModel:
    """The preset's nominal (CAD) machine: identical legs, no spread."""
    geometry = preset.geometry
    base, plat = joint_points(geometry.base_radius, geometry.base_pair_centres_deg, geometry.base_pair_spread_deg,
                              geometry.platform_radius, geometry.platform_pair_centres_deg,
                              geometry.platform_pair_spread_deg)
    home = np.asarray(geometry.home_pose, dtype=float)
    ones = np.ones(6)
    axes, u_home = cardan_axes(base, plat, home)
    platform_mass, platform_com, platform_inertia = platform_with_specimen(preset)
    return MachineModel(
        base_points=base,
        platform_points=plat,
        cardan_axes=axes,
        home_directions=u_home,
        home_pose=home,
        gravity=np.array([0.0, 0.0, -preset.gravity]),
        platform_mass=platform_mass,
        platform_com=platform_com,
        platform_inertia=platform_inertia,
        stator_mass=preset.stator.mass * ones,
        stator_com=preset.stator.com_distance * ones,
        stator_inertia=np.repeat(np.asarray(preset.stator.inertia, dtype=float)[None], 6, axis=0),
        slider_mass=preset.slider.mass * ones,
        slider_com=preset.slider.com_from_tip * ones,
        slider_inertia=np.repeat(np.asarray(preset.slider.inertia, dtype=float)[None], 6, axis=0),
        viscous=preset.friction.viscous * ones,
        coulomb=preset.friction.coulomb * ones,
    )
