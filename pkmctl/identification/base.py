"""Base (minimal) parameters of the identification model, computed numerically.

The standard regressor is stacked over many random admissible states (poses inside the workspace,
random twists and accelerations), its columns are normalised, and a QR factorisation taken in a
fixed priority order (platform, slider, stator, friction): a column whose diagonal R entry is below
`tol` times the largest is a combination of the columns before it and is dropped. The kept columns
are the base parameters' columns; each dropped column's coefficients on them (R11^-1 R12) regroup
the standard parameters into base parameters, printed as readable combinations
(docs/machine-model.md, Base parameters).

Derivation for the default machine with symmetric legs (the count the tests check, 22 + 12):
- platform: all 10 parameters stay;
- stator (origin at its fixed cardan centre, no work done by its force): its mass drops out; its
  first moments (3) act through gravity only and stay;
- slider (origin at the ball joint, which moves with the platform): its mass is a point mass at
  each platform joint b_i and merges into the platform's mass and its inertia (the six joints lie
  on a circle of radius r_p in the platform plane, so m_slid adds 6 m_slid to m_plat,
  3 r_p^2 m_slid to Ixx_plat and Iyy_plat and 6 r_p^2 m_slid to Izz_plat; sum b_i = 0 adds no first
  moment); its first moments (3) stay;
- stator and slider turn with the same angular velocity, so their 6 inertia parameters add
  (I_stat + I_slid, 6 base parameters);
giving 10 + 3 + 3 + 6 = 22 rigid-body base parameters, and 12 with viscous and Coulomb friction of
each strut: 34. The structure of the truth plant (diagonal inertias, COMs on the strut) does not
enter: the regressor's columns do.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from pkmctl.errors import PkmUserError
from pkmctl.identification.regressor import ModelStructure, regressor
from pkmctl.machine.kinematics import inverse_kinematics
from pkmctl.machine.model import MachineModel

COEFFICIENT_ZERO = 1e-9  # coefficients below this (relative) are printed as absent


@dataclass(frozen=True)
class BaseParameters:
    """Base parameters p_b = p[base] + K p[dependent] of a model structure.

    base_columns (B,) and dependent_columns (D,) index the standard parameters; grouping (B, D) is K.
    singular_values of the normalised stacked regressor, and the gap between the last kept and the
    first dropped one, document the rank decision (the gap is a ratio to round-off: for diagnosis
    on this machine only, never stored)."""

    structure: ModelStructure
    standard_names: list[str]
    standard_units: list[str]
    base_columns: np.ndarray
    dependent_columns: np.ndarray
    grouping: np.ndarray
    singular_values: np.ndarray
    rank_gap: float

    @property
    def smallest_kept_ratio(self) -> float:
        """The last kept singular value over the largest (1): how far the kept columns are from
        dependent. Unlike `rank_gap`, whose denominator is round-off, it is the same on any CPU."""
        return float(self.singular_values[self.count - 1] / self.singular_values[0])

    @property
    def count(self) -> int:
        return len(self.base_columns)

    @property
    def names(self) -> list[str]:
        return [self.standard_names[c] for c in self.base_columns]

    @property
    def units(self) -> list[str]:
        return [self.standard_units[c] for c in self.base_columns]

    def from_standard(self, standard: np.ndarray) -> np.ndarray:
        """Base parameter values (B,) of a standard parameter vector (P,)."""
        return standard[self.base_columns] + self.grouping @ standard[self.dependent_columns]

    def base_regressor(self, standard_regressor: np.ndarray) -> np.ndarray:
        """The base regressor (..., B): the kept columns of the standard one."""
        return standard_regressor[..., self.base_columns]

    def definitions(self) -> list[str]:
        """Each base parameter as a readable combination of standard parameters."""
        out = []
        for row, col in enumerate(self.base_columns):
            terms = [self.standard_names[col]]
            for k, dep in enumerate(self.dependent_columns):
                coeff = self.grouping[row, k]
                if abs(coeff) > COEFFICIENT_ZERO:
                    sign = "-" if coeff < 0 else "+"
                    mag = abs(coeff)
                    factor = "" if abs(mag - 1.0) < 1e-9 else f"{mag:.6g}*"
                    terms.append(f"{sign} {factor}{self.standard_names[dep]}")
            out.append(" ".join(terms))
        return out


MAX_DRAWS = 50  # batches of random poses tried for the admissible states of the rank decision


def priority_order(structure: ModelStructure) -> np.ndarray:
    """Standard columns in the order of preference for base parameters: platform, sliders,
    stators, then friction and the rest."""
    names = structure.names()
    rank = lambda n: (0 if n.endswith("_plat") else 1 if "_slid" in n else 2 if "_stat" in n else 3)  # noqa: E731
    return np.array(sorted(range(len(names)), key=lambda i: (rank(names[i]), i)))


def random_admissible_states(model: MachineModel, limits, n: int, rng: np.random.Generator
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n random poses inside the workspace with random twists and accelerations. Raises
    PkmUserError when the limits leave (almost) no room about the home pose."""
    poses = []
    scale = np.array([0.1, 0.1, 0.1, 0.25, 0.25, 0.25])
    for _ in range(MAX_DRAWS):
        if sum(len(p) for p in poses) >= n:
            break
        cand = model.home_pose + rng.uniform(-1, 1, (4 * n, 6)) * scale
        with np.errstate(all="ignore"):
            poses.append(cand[_inside(inverse_kinematics(cand, model), limits)])
    else:
        found = sum(len(p) for p in poses)
        if found < n:
            raise PkmUserError(f"the machine's limits admit only {found} of {4 * n * MAX_DRAWS} random poses about the "
                               f"home pose (within 0.1 m and 0.25 rad), {n} are needed to find the base parameters: "
                               "are the stroke, cardan and ball-joint limits of the preset right?")
    pose = np.concatenate(poses)[:n]
    return pose, rng.normal(size=(n, 6)) * [0.5, 0.5, 0.5, 1, 1, 1], rng.normal(size=(n, 6)) * [10, 10, 10, 20, 20, 20]


def _inside(kin, limits) -> np.ndarray:
    lo, hi = limits.stroke
    return ((kin.lengths >= lo) & (kin.lengths <= hi)).all(axis=1) & (
        np.abs(kin.cardan_angles) <= np.radians(limits.cardan_max_deg)).all(axis=(1, 2)) & (
        kin.ball_angles <= np.radians(limits.ball_max_deg)).all(axis=1)


def base_parameters(model: MachineModel, limits, structure: ModelStructure, seed: int = 0,
                    n_states: int = 400, tol: float = 1e-8) -> BaseParameters:
    """Base parameters of `structure` on the geometry of `model` (see the module docstring)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    pose, twist, twist_dot = random_admissible_states(model, limits, n_states, rng)
    stacked = regressor(model, structure, pose, twist, twist_dot).reshape(-1, len(structure.names()))
    norms = np.linalg.norm(stacked, axis=0)
    norms[norms == 0] = 1.0  # a parameter with no effect at all (the stator mass) is dropped below
    order = priority_order(structure)
    normalised = stacked[:, order] / norms[order]
    _, r = scipy.linalg.qr(normalised, mode="economic")
    diag = np.abs(np.diag(r))
    keep = diag > tol * diag.max()
    base_pos, dep_pos = np.flatnonzero(keep), np.flatnonzero(~keep)
    # K in the normalised columns: A_dep = A_base K, from R11 K = R12; then undo the normalisation.
    r11 = r[np.ix_(base_pos, base_pos)]
    r12 = r[np.ix_(base_pos, dep_pos)]
    k_norm = scipy.linalg.solve_triangular(r11, r12) if dep_pos.size else np.zeros((base_pos.size, 0))
    base_cols, dep_cols = order[base_pos], order[dep_pos]
    grouping = k_norm * norms[base_cols][:, None] ** -1 * norms[dep_cols][None, :]
    singular = np.linalg.svd(normalised, compute_uv=False)
    rank = base_pos.size
    gap = float(singular[rank - 1] / singular[rank]) if rank < len(singular) else float("inf")
    return BaseParameters(structure, structure.names(), structure.units(), base_cols, dep_cols, grouping,
                          singular, gap)
