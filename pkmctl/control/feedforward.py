"""Model-based feedforward: the strut forces the identified model predicts for a desired motion.

F_ff = A_base(x_d, theta_dot_d, theta_ddot_d) p, with the desired motion's analytic velocities and
accelerations (no differentiation of measurements). Variants: `rigid_body` (the friction and strut
stiffness parameters set to zero), `rigid_body_friction` (all parameters), `nominal` (the preset's CAD base
parameters). The Coulomb sign is sign(l_dot_d), or tanh(l_dot_d / v) with a smoothing velocity v.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pkmctl.errors import PkmUserError
from pkmctl.identification.regressor import ModelStructure, regressor, standard_parameters
from pkmctl.machine.model import MachineModel
from pkmctl.layouts.trajectory import TrajectoryRecord
from pkmctl.machine.machine import Machine

VARIANTS = ("rigid_body", "rigid_body_friction", "nominal")
FRICTION_PREFIXES = ("fv_", "fc_", "k_")  # friction and strut stiffness


@dataclass(frozen=True)
class IdentifiedModel:
    """What feedforward needs of a parameter artefact: structure, base columns, values."""

    structure: ModelStructure
    names: list[str]
    base_columns: np.ndarray  # (B,) indices into the standard parameters
    dependent_columns: np.ndarray  # (D,) standard parameters regrouped into the base ones
    grouping: np.ndarray  # (B, D): base = standard[base_columns] + grouping @ standard[dependent_columns]
    estimate: np.ndarray  # (B,)
    nominal: np.ndarray  # (B,) the preset's CAD base parameters

    def from_standard(self, standard: np.ndarray) -> np.ndarray:
        return standard[self.base_columns] + self.grouping @ standard[self.dependent_columns]

    def values(self, variant: str) -> np.ndarray:
        if variant == "nominal":
            return self.nominal
        params = self.estimate.copy()
        if variant == "rigid_body":
            params[[i for i, n in enumerate(self.names) if n.startswith(FRICTION_PREFIXES)]] = 0.0
        return params


def feedforward_forces(model: MachineModel, identified: IdentifiedModel, params: np.ndarray, pose: np.ndarray,
                       twist: np.ndarray, twist_dot: np.ndarray, sign_smoothing: float = 0.0) -> np.ndarray:
    """Strut forces (N, 6) N of the base parameters `params` along a desired motion (N, 6) each."""
    a_std = regressor(model, identified.structure, pose, twist, twist_dot)
    if sign_smoothing > 0:
        structure = identified.structure
        first_fc = structure.n_rigid + 6
        for i in range(6):  # replace sign(l_dot) by tanh(l_dot / v) in the Coulomb columns
            rates = a_std[:, i, structure.n_rigid + i]
            a_std[:, i, first_fc + i] = np.tanh(rates / sign_smoothing)
    return a_std[..., identified.base_columns] @ params


def mean_leg_base_parameters(truth: MachineModel, identified: IdentifiedModel, machine: Machine) -> np.ndarray:
    """Base parameters of the identification model that fits a truth plant best by construction:
    its legs replaced by their mean (masses, COM offsets, inertias) and the nominal friction. Only
    a simulation knows these; they measure how close identified parameters come."""
    legs = {name: np.repeat(getattr(truth, name).mean(axis=0, keepdims=True), 6, axis=0)
            for name in ("stator_mass", "stator_com", "stator_inertia", "slider_mass", "slider_com", "slider_inertia")}
    mean = replace(machine.model, **legs)
    cardan = machine.truth.cardan_viscous if identified.structure.cardan_friction else 0.0
    return identified.from_standard(standard_parameters(mean, identified.structure, cardan))


def feedforward(machine: Machine, trajectory: TrajectoryRecord, identified: IdentifiedModel,
                variant: str = "rigid_body_friction", sign_smoothing: float = 0.0) -> np.ndarray:
    """The feedforward stage: strut forces (N, 6) N of the identified model (`variant`: which
    parameters and terms, as `IdentifiedModel.values`) along a trajectory record (pose, twist,
    twist_dot (N, 6) at its times), the Coulomb sign smoothed over `sign_smoothing` m/s (0: sharp).
    Forces beyond the machine's actuator limit are refused (PkmUserError), naming where.

    Example: ``forces = pkmctl.feedforward(machine, pkmctl.read_trajectory(path, machine),
    pkmctl.read_identified(parameters_path, machine))``, or with the `.model` of an
    `Identification` (docs/library.md)."""
    forces = feedforward_forces(machine.model, identified, identified.values(variant), trajectory.pose,
                                trajectory.twist, trajectory.twist_dot, sign_smoothing)
    limit = machine.limits.force_max
    excess = np.abs(forces) > limit
    if excess.any():
        n, strut = np.argwhere(excess)[0]
        raise PkmUserError(f"the feedforward needs {forces[n, strut]:.1f} N on strut {strut + 1} at sample {n} "
                           f"(t = {trajectory.time[n]:.4f} s), beyond the {limit:g} N force limit "
                           f"({int(excess.sum())} strut-samples in all)")
    return forces


