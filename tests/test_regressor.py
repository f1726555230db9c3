"""The parameter-linear model: A p equals the inverse dynamics, and its base parameters."""
import numpy as np
import pytest

from pkmctl.identification.base import base_parameters
from pkmctl.identification.regressor import ModelStructure, regressor, standard_parameters
from pkmctl.machine.dynamics import inverse_dynamics
from pkmctl.machine.kinematics import inverse_kinematics

STRUCTURES = [ModelStructure(), ModelStructure(per_leg=True, cardan_friction=True, strut_stiffness=True)]


def random_motion(model, n, seed):
    rng = np.random.default_rng(seed)
    pose = model.home_pose + rng.uniform(-1, 1, (n, 6)) * [0.08, 0.08, 0.08, 0.15, 0.15, 0.15]
    return pose, rng.normal(size=(n, 6)) * 0.5, rng.normal(size=(n, 6)) * 10


@pytest.mark.parametrize("structure", STRUCTURES, ids=lambda s: s.describe())
def test_regressor_times_true_parameters_is_inverse_dynamics(nominal, structure):
    pose, twist, twist_dot = random_motion(nominal, 300, 1)
    cardan = 0.05 if structure.cardan_friction else 0.0
    rates = inverse_kinematics(pose, nominal).rates(twist)
    forces = (inverse_dynamics(nominal, pose, twist, twist_dot, cardan) + nominal.viscous * rates
              + nominal.coulomb * np.sign(rates))
    modelled = regressor(nominal, structure, pose, twist, twist_dot) @ standard_parameters(nominal, structure, cardan)
    assert np.abs(modelled - forces).max() <= 1e-9 * np.abs(forces).max()


def test_per_leg_regressor_matches_a_spread_machine(truth):
    structure = ModelStructure(per_leg=True)
    pose, twist, twist_dot = random_motion(truth, 200, 2)
    rates = inverse_kinematics(pose, truth).rates(twist)
    forces = inverse_dynamics(truth, pose, twist, twist_dot) + truth.viscous * rates + truth.coulomb * np.sign(rates)
    modelled = regressor(truth, structure, pose, twist, twist_dot) @ standard_parameters(truth, structure)
    assert np.abs(modelled - forces).max() <= 1e-9 * np.abs(forces).max()
    with pytest.raises(ValueError, match="identical legs"):
        standard_parameters(truth, ModelStructure())


def test_base_parameter_count_follows_the_derivation(nominal, preset):
    # Derivation in pkmctl/identification/base.py: platform 10, stator and slider first moments
    # 3 + 3, summed leg inertias 6 -> 22 rigid-body parameters; + 6 viscous + 6 Coulomb = 34.
    base = base_parameters(nominal, preset.limits, ModelStructure())
    assert base.count == 22 + 12
    definitions = dict(zip(base.names, base.definitions()))
    assert definitions["m_plat"] == "m_plat + 6*m_slid"
    assert "m_stat" not in base.names and "m_stat" not in " ".join(base.definitions())
    r2 = np.sum(preset.geometry.platform_radius ** 2)
    assert definitions["Ixx_plat"] == f"Ixx_plat + {3 * r2:.6g}*m_slid"
    assert definitions["Izz_slid"] == "Izz_slid + Izz_stat"


@pytest.mark.parametrize("seed,tol", [(1, 1e-6), (2, 1e-10), (3, 1e-8)])
def test_rank_decision_is_stable(nominal, preset, seed, tol):
    base = base_parameters(nominal, preset.limits, ModelStructure(), seed=seed, tol=tol)
    assert base.count == 34
    assert base.rank_gap > 1e8, "no clear gap between kept and dropped singular values"


def test_base_regressor_reproduces_the_standard_model(nominal, preset):
    structure = ModelStructure()
    base = base_parameters(nominal, preset.limits, structure)
    pose, twist, twist_dot = random_motion(nominal, 100, 4)
    a_std = regressor(nominal, structure, pose, twist, twist_dot)
    p_std = standard_parameters(nominal, structure)
    np.testing.assert_allclose(base.base_regressor(a_std) @ base.from_standard(p_std), a_std @ p_std,
                               atol=1e-10 * np.abs(a_std @ p_std).max())


def test_stiffness_columns_are_the_extension_from_home(nominal):
    """With strut stiffness the last six columns are k_i's: strut i's length minus its home length (m)."""
    structure = ModelStructure(strut_stiffness=True)
    rng = np.random.default_rng(3)
    pose = nominal.home_pose + rng.uniform(-0.05, 0.05, (4, 6))
    a = regressor(nominal, structure, pose, np.zeros((4, 6)), np.zeros((4, 6)))
    extension = (inverse_kinematics(pose, nominal).lengths
                 - inverse_kinematics(nominal.home_pose[None], nominal).lengths)
    assert structure.names()[-6:] == [f"k_{i}" for i in range(1, 7)]
    np.testing.assert_allclose(np.einsum("nii->ni", a[:, :, -6:]), extension)
    np.testing.assert_array_equal(a[:, :, -6:] * (1 - np.eye(6)), 0.0)


def test_limits_that_leave_no_room_are_refused_not_looped_on(nominal, preset):
    """A preset whose joint limits admit no random pose about home: a clear error, at once."""
    import time

    from pkmctl.config import MachinePreset
    from pkmctl.errors import PkmUserError

    data = preset.model_dump()
    data["limits"]["ball_max_deg"] = 1.0
    tight = MachinePreset.model_validate(data)
    start = time.perf_counter()
    with pytest.raises(PkmUserError, match="admit only 0 of"):
        base_parameters(nominal, tight.limits, ModelStructure())
    assert time.perf_counter() - start < 10
