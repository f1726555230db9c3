"""Optimal excitation trajectories (eqs. 9-11): a Fourier series per pose coordinate whose base
regressor, stacked over the motion, has the smallest condition number (or the largest
log-determinant), subject to every limit of the machine.

Decision variables: the offset (6, the pose the motion oscillates about) and the sine and cosine
coefficients (6 x n each) at a fixed fundamental, 12 n + 6 numbers (the paper's 12 n + 7 with the
frequency, which the config fixes). The criterion uses the nominal model's geometry and one period
of the pure series (the fades of the trajectory only scale it); the columns of the base regressor
are scaled to unit RMS, so the condition number does not depend on the parameters' units. Every
constraint is evaluated on a grid over a period as its worst margin, normalised by its limit; the
result is checked again on the final trajectory, fades included, at the controller's sample rate.

Optimiser: random candidates from the start box, each scaled up to the largest feasible amplitude
(bisection); the best ones refined by SLSQP with the margins as inequality constraints; the
feasible result with the best criterion wins.
"""
from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from pkmctl.config import ExcitationSpec
from pkmctl.errors import PkmUserError
from pkmctl.identification.base import BaseParameters
from pkmctl.identification.regressor import regressor
from pkmctl.machine.dynamics import inverse_dynamics
from pkmctl.machine.kinematics import inverse_kinematics, pose_rates_to_twist, rotation_matrix, strut_accelerations
from pkmctl.machine.model import MachineModel
from pkmctl.trajectory import FourierSpec, fourier_basis
from pkmctl.machine.machine import Machine


@dataclass
class DesignProblem:
    """The optimisation problem of one excitation design (see the module docstring)."""

    machine: Machine
    model: MachineModel
    base: BaseParameters
    spec: ExcitationSpec
    grid: np.ndarray = field(init=False)  # (G,) s, one period
    _cache: OrderedDict = field(default_factory=OrderedDict, init=False, repr=False)

    def __post_init__(self) -> None:
        period = 1.0 / self.spec.fundamental_hz
        self.grid = np.arange(self.spec.grid_points) * period / self.spec.grid_points
        self.basis = fourier_basis(self.grid, self.spec.fundamental_hz, self.spec.harmonics)

    @property
    def size(self) -> int:
        return 6 + 12 * self.spec.harmonics

    def unpack(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(offset (6,), a (6, n), b (6, n))."""
        n = self.spec.harmonics
        return theta[:6], theta[6:6 + 6 * n].reshape(6, n), theta[6 + 6 * n:].reshape(6, n)

    def series(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pose and its two derivatives (G, 6) on the grid."""
        offset, a, b = self.unpack(theta)
        coeff = np.vstack([offset[None], a.T, b.T])  # rows: constant, sines, cosines
        return tuple(basis @ coeff for basis in self.basis)

    def evaluate(self, theta: np.ndarray) -> tuple[float, np.ndarray]:
        """(criterion, margins) of a design; margins >= 0 where every limit holds. The last
        2 size + 2 designs are kept: SLSQP differences the objective and then the constraints at the
        same points, and each design is evaluated once."""
        key = theta.tobytes()
        if key in self._cache:
            self._cache.move_to_end(key)
        else:
            pose, pose_dot, pose_ddot = self.series(theta)
            self._cache[key] = (self._criterion(pose, pose_dot, pose_ddot),
                                motion_margins(self.machine, self.model, self.spec, pose, pose_dot, pose_ddot))
            if len(self._cache) > 2 * self.size + 2:
                self._cache.popitem(last=False)
        return self._cache[key]

    def _criterion(self, pose, pose_dot, pose_ddot) -> float:
        twist, twist_dot = pose_rates_to_twist(pose, pose_dot, pose_ddot)
        a_base = self.base.base_regressor(regressor(self.model, self.base.structure, pose, twist, twist_dot))
        stacked = a_base.reshape(-1, a_base.shape[-1])
        scale = np.sqrt(np.mean(stacked**2, axis=0))
        if not np.all(scale > 0):
            return 1e12
        singular = singular_values(stacked / scale)
        if singular[-1] <= 0:
            return 1e12
        if self.spec.criterion == "condition":
            return float(np.log(singular[0] / singular[-1]))
        return float(-np.sum(np.log(singular / singular[0])))


GRAM_CONDITION_MAX = 1e6  # above it the Gram matrix's eigenvalues lose too many digits: SVD instead


def singular_values(a: np.ndarray) -> np.ndarray:
    """Singular values of a tall a (M, P), largest first: the square roots of the eigenvalues of
    a^T a (P x P, a fraction of an SVD's cost for M >> P), relative error about eps cond^2; by
    SVD where the condition number exceeds GRAM_CONDITION_MAX."""
    eig = np.linalg.eigvalsh(a.T @ a)[::-1]
    if eig[-1] > 0 and eig[0] <= GRAM_CONDITION_MAX**2 * eig[-1]:
        return np.sqrt(eig)
    return np.linalg.svd(a, compute_uv=False)


SAFETY_MARGIN = 0.01  # normalised margin the optimiser keeps, for the denser check of the final trajectory
MARGIN_NAMES = ("stroke_min", "stroke_max", "cardan", "ball_joint", "jacobian_condition", "strut_speed",
                "strut_acceleration", "force", "tilt", "box_x", "box_y", "box_z")


def motion_margins(machine: Machine, model: MachineModel, spec: ExcitationSpec, pose: np.ndarray,
                   pose_dot: np.ndarray, pose_ddot: np.ndarray) -> np.ndarray:
    """Worst normalised margin of each limit (MARGIN_NAMES) over the samples; >= 0 is feasible."""
    lim = machine.limits
    twist, twist_dot = pose_rates_to_twist(pose, pose_dot, pose_ddot)
    kin = inverse_kinematics(pose, model)
    rates = kin.rates(twist)
    accel = strut_accelerations(kin, twist, twist_dot)
    lo, hi = lim.stroke[0] + spec.stroke_margin, lim.stroke[1] - spec.stroke_margin
    span = lim.stroke[1] - lim.stroke[0]
    forces = inverse_dynamics(model, pose, twist, twist_dot) + model.viscous * rates + model.coulomb * np.sign(rates)
    normal = rotation_matrix(pose[:, 3:])[:, :, 2]
    tilt = np.arccos(np.clip(normal[:, 2], -1.0, 1.0))
    box = np.array([spec.box.x, spec.box.y, spec.box.z])
    half = 0.5 * (box[:, 1] - box[:, 0])
    centre = 0.5 * (box[:, 1] + box[:, 0])
    with np.errstate(invalid="ignore"):
        cond = np.linalg.cond(kin.jacobian)
    margins = [
        (kin.lengths - lo).min() / span,
        (hi - kin.lengths).min() / span,
        1.0 - np.abs(kin.cardan_angles).max() / np.radians(lim.cardan_max_deg),
        1.0 - kin.ball_angles.max() / np.radians(lim.ball_max_deg),
        1.0 - np.nanmax(cond) / lim.jacobian_condition_max if np.isfinite(cond).all() else -1.0,
        1.0 - np.abs(rates).max() / lim.velocity_max,
        1.0 - np.abs(accel).max() / lim.acceleration_max,
        1.0 - np.abs(forces).max() / (spec.force_margin * lim.force_max),
        1.0 - tilt.max() / np.radians(spec.tilt_max_deg),
        *(1.0 - np.abs(pose[:, k] - centre[k]).max() / half[k] for k in range(3)),
    ]
    return np.array(margins)


@dataclass(frozen=True)
class DesignResult:
    """The optimised design and how it was found."""

    spec: FourierSpec
    criterion: float  # log of the condition number (or -log det)
    condition_number: float
    margins: np.ndarray  # (len(MARGIN_NAMES),) on the optimiser's grid
    history: list[tuple[int, int, float]]  # (run, iteration, condition number)
    random_condition_numbers: np.ndarray  # random feasible designs of the same size


def design_vector(spec: FourierSpec) -> np.ndarray:
    """The decision vector (offset, a, b) of a Fourier trajectory."""
    return np.concatenate([np.asarray(spec.offset), np.asarray(spec.a).ravel(), np.asarray(spec.b).ravel()])


def condition_number(problem: DesignProblem, spec: FourierSpec) -> float:
    """Condition number of the column-scaled base regressor of a Fourier trajectory's series."""
    value = problem.evaluate(design_vector(spec))[0]
    return float(np.exp(value)) if problem.spec.criterion == "condition" else float("nan")


def fourier_spec(problem: DesignProblem, theta: np.ndarray) -> FourierSpec:
    spec = problem.spec
    offset, a, b = problem.unpack(theta)
    return FourierSpec(kind="fourier", fundamental_hz=spec.fundamental_hz, a=a.tolist(), b=b.tolist(),
                       offset=offset.tolist(), periods=spec.periods, fade_time=spec.fade_time,
                       sample_time=spec.sample_time, rest_before=spec.rest_before, rest_after=spec.rest_after)


def random_design(problem: DesignProblem, rng: np.random.Generator) -> np.ndarray:
    """Coefficients uniform in the start box (amplitude per coordinate divided by the harmonic
    number), the offset at the box's centre."""
    n = problem.spec.harmonics
    amp = np.asarray(problem.spec.start_amplitude)[:, None] / np.arange(1, n + 1)[None, :]
    a = rng.uniform(-1, 1, (6, n)) * amp
    b = rng.uniform(-1, 1, (6, n)) * amp
    offset = np.asarray(problem.model.home_pose, dtype=float)
    return np.concatenate([offset, a.ravel(), b.ravel()])


def scale_to_feasible(problem: DesignProblem, theta: np.ndarray, top: float = 8.0) -> tuple[np.ndarray, float]:
    """The design with its coefficients scaled by the largest factor in (0, top] that keeps every
    margin >= 0 (bisection); factor 0 if even tiny motion is infeasible."""
    offset = theta[:6]

    def scaled(s: float) -> np.ndarray:
        return np.concatenate([offset, s * theta[6:]])

    if problem.evaluate(scaled(top))[1].min() >= 0:
        return scaled(top), top
    lo, hi = 0.0, top
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if problem.evaluate(scaled(mid))[1].min() >= 0:
            lo = mid
        else:
            hi = mid
    return scaled(lo), lo


def optimise(problem: DesignProblem, progress: Callable[[str], None] | None = None) -> DesignResult:
    """Multi-start, then SLSQP; raises PkmUserError naming the constraint when nothing is feasible."""
    spec = problem.spec
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed))
    rest = np.concatenate([problem.model.home_pose, np.zeros(12 * spec.harmonics)])
    rest_margins = problem.evaluate(rest)[1]
    if rest_margins.min() < 0:
        worst = int(np.argmin(rest_margins))
        raise PkmUserError(f"no excitation is feasible: at rest at the home pose the constraint "
                           f"'{MARGIN_NAMES[worst]}' is already violated (margin {rest_margins[worst]:.3g})")
    candidates = []
    for _ in range(spec.starts):
        theta, factor = scale_to_feasible(problem, random_design(problem, rng))
        if factor > 0:
            candidates.append((problem.evaluate(theta)[0], theta))
    random_conds = np.exp([c for c, _ in candidates]) if spec.criterion == "condition" else np.array([])
    if not candidates:
        raise PkmUserError("no random start design could be made feasible: every amplitude violates a limit; "
                           "widen the box or the margins")
    candidates.sort(key=lambda item: item[0])
    history: list[tuple[int, int, float]] = []
    best = candidates[0]
    for run, (_, start) in enumerate(candidates[:spec.refine]):
        scale = np.maximum(np.abs(start), 1e-3)  # optimise in units of the start's magnitudes
        iteration = [0]

        def objective(x: np.ndarray) -> float:
            return problem.evaluate(x * scale)[0]

        def record(x: np.ndarray) -> None:
            iteration[0] += 1
            value = problem.evaluate(x * scale)[0]
            history.append((run, iteration[0], float(np.exp(value))))
            if progress:
                progress(f"run {run + 1}/{spec.refine}, iteration {iteration[0]}: condition number {np.exp(value):.2f}")

        result = minimize(objective, start / scale, method="SLSQP", callback=record,
                          constraints=[{"type": "ineq",
                                        "fun": lambda x: problem.evaluate(x * scale)[1] - SAFETY_MARGIN}],
                          options={"maxiter": spec.max_iterations, "ftol": 1e-6})
        theta, factor = scale_to_feasible(problem, result.x * scale, top=1.0)  # undo tiny violations
        value = problem.evaluate(theta)[0]
        if factor > 0 and value < best[0]:
            best = (value, theta)
    value, margins = problem.evaluate(best[1])
    return DesignResult(fourier_spec(problem, best[1]), value, float(np.exp(value)), margins, history, random_conds)
