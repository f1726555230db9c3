"""Optimal excitation design: feasible on the final trajectory, better than random designs, and a
clear error for an impossible constraint set."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from ruamel.yaml import YAML

from pkmctl.commands import design_trajectory
from pkmctl.errors import PkmUserError
from pkmctl.trajectory.motion import check_motion
from pkmctl.layouts.trajectory import read_trajectory

ROOT = Path(__file__).resolve().parents[1]
SMALL = {"kind": "excitation", "fundamental_hz": 0.5, "harmonics": 2, "periods": 2, "starts": 6, "refine": 1,
         "max_iterations": 8, "grid_points": 60, "seed": 1}


def design(folder: Path, **changes) -> Path:
    shutil.copy(ROOT / "configs/machines/palida.yaml", folder / "palida.yaml")
    YAML(typ="safe", pure=True).dump({"machine": "palida.yaml", "trajectory": {**SMALL, **changes}},
                                     folder / "design.yaml")
    return design_trajectory.run(folder / "design.yaml", folder / "exc.h5", ["test"])[0]


@pytest.fixture(scope="module")
def designed(tmp_path_factory):
    return design(tmp_path_factory.mktemp("excitation"))


def test_design_is_feasible_at_the_sample_rate_and_beats_random_designs(designed, machine):
    record = read_trajectory(designed, machine)
    check_motion(machine, record, 0.9)  # raises if any limit is crossed on the 1 kHz samples
    assert record.excitation is not None and record.excitation.harmonics == 2
    summary = pd.read_csv(designed.with_name("exc_design_summary.csv")).set_index("quantity")["value"]
    margins = summary[[q for q in summary.index if q.startswith("margin_")]]
    assert (margins >= 0).all(), margins
    assert summary["condition_number"] < summary["random_feasible_median_condition_number"]
    history = pd.read_csv(designed.with_name("exc_design.csv"))
    assert len(history) >= 1 and np.isfinite(history["condition_number"]).all()


def test_design_is_reproducible(designed, tmp_path, machine):
    again = read_trajectory(design(tmp_path), machine)
    np.testing.assert_array_equal(read_trajectory(designed, machine).pose, again.pose)


@pytest.mark.parametrize(("changes", "named"), [
    ({"force_margin": 0.02}, "force"),                    # the weight alone needs more than 4 N
    ({"box": {"x": [-0.1, 0.1], "y": [-0.1, 0.1], "z": [1.2, 1.3]}}, "box_z"),  # box outside the stroke
])
def test_impossible_constraints_are_named(tmp_path, changes, named):
    with pytest.raises(PkmUserError, match=named):
        design(tmp_path, **changes)
    assert not (tmp_path / "exc.h5").exists()


def test_designs_evaluated_together_equal_each_alone(machine):
    """The vectorised pass over K designs (SLSQP's finite differences) gives every design the
    criterion and margins it gets alone, in its own order, whatever else is in the batch."""
    from pkmctl.config import ExcitationSpec
    from pkmctl.identification import excitation as ex
    from pkmctl.trajectory.design import excitation_problem

    spec = ExcitationSpec(**{**SMALL, "criterion": "condition"})
    rng = np.random.default_rng(5)
    designs = [ex.random_design(excitation_problem(machine, spec), rng) for _ in range(5)]
    designs[3] = designs[3] * np.r_[np.ones(6), np.full(len(designs[3]) - 6, 6.0)]  # infeasible: big motion
    together = excitation_problem(machine, spec)
    together.evaluate_many(designs)
    for theta in designs:
        alone = excitation_problem(machine, spec).evaluate(theta)
        joint = together.evaluate(theta)
        assert joint[0] == pytest.approx(alone[0], rel=1e-12)
        np.testing.assert_allclose(joint[1], alone[1], rtol=1e-12, atol=1e-12)
        pose, pose_dot, pose_ddot = together.series(theta)
        np.testing.assert_allclose(alone[1], ex.motion_margins(machine, machine.model, spec, pose, pose_dot, pose_ddot),
                                   rtol=1e-12, atol=1e-12)
    margins = np.array([together.evaluate(t)[1] for t in designs])
    assert margins[3].min() < 0 < margins[[0, 1, 2, 4]].min(axis=1).max()  # the batch mixes kinds of design


def test_the_starts_bisected_together_get_the_factor_each_gets_alone(machine):
    """More starts than one batch (BISECTION_BATCH): each is scaled by the factor its own bisection
    finds, and a start infeasible at any amplitude gets 0."""
    from pkmctl.config import ExcitationSpec
    from pkmctl.identification import excitation as ex
    from pkmctl.trajectory.design import excitation_problem

    spec = ExcitationSpec(**{**SMALL, "criterion": "condition"})
    problem = excitation_problem(machine, spec)
    rng = np.random.default_rng(9)
    starts = np.array([ex.random_design(problem, rng) for _ in range(ex.BISECTION_BATCH + 5)])
    starts[-1, :6] += [0.0, 0.0, 5.0, 0.0, 0.0, 0.0]  # an offset 5 m up: no amplitude is feasible
    scaled, factors = ex.scale_to_feasible(problem, starts)
    assert factors[-1] == 0.0 and np.all(factors[:-1] > 0)
    for k in (0, ex.BISECTION_BATCH - 1, ex.BISECTION_BATCH):
        (alone,), (factor,) = ex.scale_to_feasible(excitation_problem(machine, spec), starts[k])
        assert factor == factors[k]
        np.testing.assert_array_equal(alone, scaled[k])
        assert problem.evaluate(alone)[1].min() >= 0
