"""The compiled small-matrix routines against LAPACK (numpy.linalg), the independent computation."""
import numpy as np
import pytest

from pkmctl.machine.small_linalg import condition_numbers, lu_factor, lu_solve_columns


def test_condition_numbers_equal_lapacks_over_twelve_decades():
    rng = np.random.default_rng(7)
    u, _, vt = np.linalg.svd(rng.standard_normal((240, 6, 6)))
    spread = np.logspace(0, 12, 240)  # condition numbers 1 .. 1e12 by construction
    singular = np.exp(np.linspace(0.0, 1.0, 6)[None, :] * -np.log(spread)[:, None])
    matrices = np.concatenate([u * singular[:, None, :] @ vt, rng.standard_normal((500, 6, 6))])
    found, lapack = condition_numbers(matrices), np.linalg.cond(matrices)
    assert np.allclose(found[:240], spread, rtol=1e-3)  # the construction, not only LAPACK
    well = lapack < 1e3
    assert well.sum() > 300
    assert np.max(np.abs(found[well] / lapack[well] - 1)) < 1e-11
    assert np.max(np.abs(found / lapack - 1)) < 1e-4  # to 1e12: both lose digits like eps cond


def test_condition_numbers_of_singular_and_broken_matrices_and_shapes():
    rng = np.random.default_rng(3)
    twin = rng.standard_normal((6, 6))
    twin[:, 4] = 0.0
    nan = np.eye(6)
    nan[2, 3] = np.nan
    found = condition_numbers(np.stack([np.zeros((6, 6)), twin, nan, np.eye(6), np.diag([1.0, 2, 3, 4, 5, 6])]))
    assert found[0] == np.inf and found[1] == np.inf and np.isnan(found[2])
    assert found[3:] == pytest.approx([1.0, 6.0], rel=1e-14)
    stacked = rng.standard_normal((4, 5, 3, 3))
    assert condition_numbers(stacked).shape == (4, 5)
    assert np.allclose(condition_numbers(stacked), np.linalg.cond(stacked), rtol=1e-8)


def test_lu_solves_what_numpy_solves():
    rng = np.random.default_rng(11)
    a, b = rng.standard_normal((6, 6)), rng.standard_normal((6, 9))
    lu, piv, x = a.copy(), np.empty(6, dtype=np.int64), b.copy()
    lu_factor(lu, piv)
    lu_solve_columns(lu, piv, x)
    assert np.allclose(x, np.linalg.solve(a, b), rtol=1e-12, atol=1e-12)
