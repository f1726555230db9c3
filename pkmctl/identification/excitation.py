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

from pkmctl.config import ExcitationSpec
from pkmctl.errors import PkmUserError
from pkmctl.identification.base import BaseParameters
from pkmctl.identification.regressor import regressor
from pkmctl.machine.dynamics import inverse_dynamics
from pkmctl.machine.kinematics import inverse_kinematics, pose_rates_to_twist, rotation_matrix, strut_accelerations
from pkmctl.machine.model import MachineModel
from pkmctl.machine.small_linalg import condition_numbers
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
        """Pose and its two derivatives on the grid: (G, 6) for one design (size,), (K, G, 6) for
        K designs (K, size)."""
        thetas = np.atleast_2d(theta)
        n = self.spec.harmonics
        offset, a, b = thetas[:, None, :6], thetas[:, 6:6 + 6 * n], thetas[:, 6 + 6 * n:]
        # rows: constant, sines, cosines; a and b are (6, n) per design, row-major
        coeff = np.concatenate([offset, a.reshape(-1, 6, n).transpose(0, 2, 1),
                                b.reshape(-1, 6, n).transpose(0, 2, 1)], axis=1)  # (K, 2n + 1, 6)
        out = tuple(np.matmul(basis[None], coeff) for basis in self.basis)
        return out if theta.ndim == 2 else tuple(x[0] for x in out)

    def evaluate(self, theta: np.ndarray) -> tuple[float, np.ndarray]:
        """(criterion, margins) of a design; margins >= 0 where every limit holds."""
        self.evaluate_many([theta])
        return self._cache[theta.tobytes()]

    def evaluate_many(self, thetas: list[np.ndarray]) -> None:
        """Evaluate the designs not yet known, all in one vectorised pass, into the cache of the
        last 2 size + 2 designs (SLSQP differences the objective, then the constraints, at the
        same points: each is evaluated once, and the objective's points together)."""
        new = list({t.tobytes(): t for t in thetas if t.tobytes() not in self._cache}.values())
        if new:
            pose, pose_dot, pose_ddot = self.series(np.array(new))
            twist, twist_dot = pose_rates_to_twist(*(x.reshape(-1, 6) for x in (pose, pose_dot, pose_ddot)))
            criteria = self._criteria(pose.reshape(-1, 6), twist, twist_dot, len(new))
            margins = _margins(self.machine, self.model, self.spec, pose, twist.reshape(pose.shape),
                               twist_dot.reshape(pose.shape))
            for theta, criterion, margin in zip(new, criteria, margins):
                self._cache[theta.tobytes()] = (float(criterion), margin)
        for theta in thetas:
            self._cache.move_to_end(theta.tobytes())
        while len(self._cache) > max(2 * self.size + 2, len(thetas)):
            self._cache.popitem(last=False)

    def _criteria(self, pose, twist, twist_dot, count: int) -> np.ndarray:
        """(count,): the criterion of each of `count` designs from their stacked grid samples.

        From the eigenvalues of the column-scaled Gram matrix A^T A (B x B, one BLAS-3 product per
        design) rather than an SVD of A (6 G x B): a quarter of the time. Its relative round-off in
        the smallest eigenvalue is eps cond(A)^2; a design whose cond(A)^2 passes GRAM_COND_MAX gets the
        SVD of A instead. A design with a column of zeros or of non-finite values gets 1e12."""
        a_base = self.base.base_regressor(regressor(self.model, self.base.structure, pose, twist, twist_dot))
        stacked = a_base.reshape(count, -1, a_base.shape[-1])  # (K, 6 G, B)
        scale = np.sqrt(np.mean(stacked**2, axis=1))
        out = np.full(count, 1e12)
        usable = np.flatnonzero(np.all((scale > 0) & np.isfinite(scale), axis=1))
        scaled = stacked[usable] / scale[usable, None, :]
        eigen = np.linalg.eigvalsh(np.matmul(scaled.transpose(0, 2, 1), scaled))  # (K', B), ascending
        for k, values, matrix in zip(usable, eigen, scaled):
            if values[0] > values[-1] / GRAM_COND_MAX:
                squared = values  # singular values squared
            else:
                singular = np.linalg.svd(matrix, compute_uv=False)
                if singular[-1] <= 0:
                    continue
                squared = singular[::-1] ** 2
            if self.spec.criterion == "condition":
                out[k] = 0.5 * np.log(squared[-1] / squared[0])
            else:
                out[k] = -0.5 * np.sum(np.log(squared / squared[-1]))
        return out


# cond(A)^2 up to which the Gram matrix's eigenvalues give the criterion: their round-off, eps 1e6 ~ 2e-10
# relative, stays far below the change SLSQP's finite differences make (about 1e-8); beyond, the SVD
GRAM_COND_MAX = 1e6


BISECTION_BATCH = 32  # designs evaluated together in the starts' bisections
SAFETY_MARGIN = 0.01  # normalised margin the optimiser keeps, for the denser check of the final trajectory
MARGIN_NAMES = ("stroke_min", "stroke_max", "cardan", "ball_joint", "jacobian_condition", "strut_speed",
                "strut_acceleration", "force", "tilt", "box_x", "box_y", "box_z")


def motion_margins(machine: Machine, model: MachineModel, spec: ExcitationSpec, pose: np.ndarray,
                   pose_dot: np.ndarray, pose_ddot: np.ndarray) -> np.ndarray:
    """Worst normalised margin of each limit (MARGIN_NAMES) over the samples (N, 6); >= 0 is feasible."""
    twist, twist_dot = pose_rates_to_twist(pose, pose_dot, pose_ddot)
    return _margins(machine, model, spec, pose[None], twist[None], twist_dot[None])[0]


def _margins(machine: Machine, model: MachineModel, spec: ExcitationSpec, pose: np.ndarray, twist: np.ndarray,
             twist_dot: np.ndarray) -> np.ndarray:
    """(K, len(MARGIN_NAMES)): the margins of K motions, each (G, 6) samples of pose, twist and its
    derivative, computed on all K G samples at once."""
    count, grid = pose.shape[:2]
    flat = [x.reshape(-1, 6) for x in (pose, twist, twist_dot)]
    lim = machine.limits
    kin = inverse_kinematics(flat[0], model)
    rates = kin.rates(flat[1])
    accel = strut_accelerations(kin, flat[1], flat[2])
    lo, hi = lim.stroke[0] + spec.stroke_margin, lim.stroke[1] - spec.stroke_margin
    span = lim.stroke[1] - lim.stroke[0]
    forces = inverse_dynamics(model, *flat) + model.viscous * rates + model.coulomb * np.sign(rates)
    tilt = np.arccos(np.clip(rotation_matrix(flat[0][:, 3:])[:, 2, 2], -1.0, 1.0))
    box = np.array([spec.box.x, spec.box.y, spec.box.z])
    half = 0.5 * (box[:, 1] - box[:, 0])
    centre = 0.5 * (box[:, 1] + box[:, 0])
    cond = condition_numbers(kin.jacobian).reshape(count, grid)
    with np.errstate(invalid="ignore"):
        conditioning = np.where(np.isfinite(cond).all(axis=1), 1.0 - cond.max(axis=1) / lim.jacobian_condition_max, -1.0)

    def worst(values: np.ndarray, reduce=np.max) -> np.ndarray:
        return reduce(values.reshape(count, -1), axis=1)

    margins = [
        worst(kin.lengths - lo, np.min) / span,
        worst(hi - kin.lengths, np.min) / span,
        1.0 - worst(np.abs(kin.cardan_angles)) / np.radians(lim.cardan_max_deg),
        1.0 - worst(kin.ball_angles) / np.radians(lim.ball_max_deg),
        conditioning,
        1.0 - worst(np.abs(rates)) / lim.velocity_max,
        1.0 - worst(np.abs(accel)) / lim.acceleration_max,
        1.0 - worst(np.abs(forces)) / (spec.force_margin * lim.force_max),
        1.0 - worst(tilt) / np.radians(spec.tilt_max_deg),
        *(1.0 - worst(np.abs(pose[..., k] - centre[k])) / half[k] for k in range(3)),
    ]
    return np.stack(margins, axis=1)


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


def scale_to_feasible(problem: DesignProblem, thetas: np.ndarray, top: float = 8.0) -> tuple[np.ndarray, np.ndarray]:
    """Designs (K, size) with their coefficients scaled by the largest factor in (0, top] that keeps
    every margin >= 0 (bisection, the K designs evaluated together at each step); factor 0 where
    even tiny motion is infeasible. Returns the scaled designs (K, size) and their factors (K,)."""
    thetas = np.atleast_2d(thetas)

    def scaled(factors: np.ndarray) -> np.ndarray:
        return np.concatenate([thetas[:, :6], factors[:, None] * thetas[:, 6:]], axis=1)

    def feasible(factors: np.ndarray) -> np.ndarray:
        found = []
        for batch in np.array_split(scaled(factors), -(-len(thetas) // BISECTION_BATCH)):  # a batch's memory
            problem.evaluate_many(list(batch))  # each read back below from the cache, which holds the batch
            found += [problem.evaluate(theta)[1].min() >= 0 for theta in batch]
        return np.array(found)

    hi = np.full(len(thetas), top)
    lo = np.where(feasible(hi), top, 0.0)  # feasible at the top: bisected within [top, top] (cached)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        ok = feasible(mid)
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    return scaled(lo), lo


def optimise(problem: DesignProblem, progress: Callable[[str], None] | None = None) -> DesignResult:
    """Multi-start, then SLSQP; raises PkmUserError naming the constraint when nothing is feasible."""
    from scipy.optimize import minimize  # here: its import costs half a second every command would pay
    spec = problem.spec
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed))
    rest = np.concatenate([problem.model.home_pose, np.zeros(12 * spec.harmonics)])
    rest_margins = problem.evaluate(rest)[1]
    if rest_margins.min() < 0:
        worst = int(np.argmin(rest_margins))
        raise PkmUserError(f"no excitation is feasible: at rest at the home pose the constraint "
                           f"'{MARGIN_NAMES[worst]}' is already violated (margin {rest_margins[worst]:.3g})")
    starts, factors = scale_to_feasible(problem, np.array([random_design(problem, rng) for _ in range(spec.starts)]))
    candidates = [(problem.evaluate(theta)[0], theta) for theta, factor in zip(starts, factors) if factor > 0]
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

        def together(function, points) -> list:
            """SLSQP's map over the points of its finite differences: evaluated in one pass."""
            points = list(points)
            problem.evaluate_many([x * scale for x in points])
            return [function(x) for x in points]

        result = minimize(objective, start / scale, method="SLSQP", callback=record,
                          constraints=[{"type": "ineq",
                                        "fun": lambda x: problem.evaluate(x * scale)[1] - SAFETY_MARGIN}],
                          options={"maxiter": spec.max_iterations, "ftol": 1e-6, "workers": together})
        (theta,), (factor,) = scale_to_feasible(problem, result.x * scale, top=1.0)  # undo tiny violations
        value = problem.evaluate(theta)[0]
        if factor > 0 and value < best[0]:
            best = (value, theta)
    value, margins = problem.evaluate(best[1])
    return DesignResult(fourier_spec(problem, best[1]), value, float(np.exp(value)), margins, history, random_conds)
