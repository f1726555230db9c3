"""Identification recovers known truths when the plant is reduced to the identification model."""
from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest
from ruamel.yaml import YAML

from pkmctl.commands import design_trajectory, identify, simulate
from pkmctl.config import MachinePreset
from pkmctl.identification.base import base_parameters
from pkmctl.identification.estimation import fit
from pkmctl.identification.regressor import ModelStructure, regressor, standard_parameters
from pkmctl.presets import nominal_model
from pkmctl.plant.simulate import EFFECTS

from tests.helpers import dump_yaml as write_yaml

ROOT = Path(__file__).resolve().parents[1]
MODEL_ONLY = {name: name == "coulomb" for name in EFFECTS}  # the plant reduced to the model (eq. 2)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """Excitation and validation runs of the plant reduced to the model, noise-free, on disk."""
    folder = tmp_path_factory.mktemp("identify")
    shutil.copy(ROOT / "configs/machines/palida.yaml", folder / "palida.yaml")
    excitation = YAML(typ="safe").load(ROOT / "configs/campaign/excitation.yaml")["trajectory"]
    circle = YAML(typ="safe").load(ROOT / "configs/campaign/validation_circle.yaml")["trajectory"]
    for name, spec in (("excitation", excitation), ("circle", circle)):
        cfg = write_yaml(folder / f"{name}.yaml", {"machine": "palida.yaml", "trajectory": spec})
        design_trajectory.run(cfg, folder / f"{name}.h5", ["test"])
        sim = write_yaml(folder / f"sim_{name}.yaml", {
            "machine": "palida.yaml", "trajectory": f"{name}.h5", "seed": 3, "noise_level": 0.0,
            "nominal_feedforward": True, "effects": MODEL_ONLY})
        simulate.run(sim, folder / f"{name}_run.h5", None, ["test"], True)
    return folder


def truth_base(preset: MachinePreset) -> tuple[np.ndarray, object]:
    model = nominal_model(preset)
    base = base_parameters(model, preset.limits, ModelStructure())
    return base.from_standard(standard_parameters(model, ModelStructure())), base


def test_true_states_and_noise_free_forces_return_the_base_parameters(campaign, preset):
    """(a) of the issue: the estimator on the true states of a simulation (this test only)."""
    p_true, base = truth_base(preset)
    with h5py.File(campaign / "excitation_run.h5") as f:
        pose, twist, twist_dot = (f[f"truth/{k}"][()] for k in ("pose", "twist", "twist_dot"))
        forces = f["measured/commanded_forces"][()]  # no lag and no force noise: the applied force
    a_base = base.base_regressor(regressor(nominal_model(preset), ModelStructure(), pose, twist, twist_dot))
    # The plant's dry friction is tanh-smoothed; the model's is a sign: fit where every strut moves.
    # The viscous columns of the regressor are the strut speeds.
    speeds = a_base[:, range(6), [base.names.index(f"fv_{i}") for i in range(1, 7)]]
    moving = np.all(np.abs(speeds) > 0.02, axis=1)
    estimate = fit(a_base[moving], forces[moving], names=base.names)
    error = np.abs(estimate.params - p_true)
    zero = np.abs(p_true) < 1e-12  # first moments and products of inertia that vanish
    assert np.all(np.where(zero, error <= 1e-9, error <= 1e-6 * np.abs(p_true))), dict(zip(base.names, error))


def identify_config(folder: Path, **extra) -> Path:
    data = {"machine": "palida.yaml", "output": "params.h5",
            "measurements": [{"measurement": "excitation_run.h5", "trajectory": "excitation.h5"}],
            "validation": [{"measurement": "circle_run.h5", "trajectory": "circle.h5"}],
            "derivatives": {"route": "zero_phase", "cutoff_hz": 400.0},
            "coulomb_exclusion": {"min_speed": 0.005}}
    data.update(extra)
    return write_yaml(folder / "identify.yaml", data)


def test_whole_route_predicts_a_validation_motion(campaign, preset):
    """(b) of the issue: noise-free measured lengths and forces through the whole route."""
    target, result = identify.run(identify_config(campaign), None, ["test"])
    table = pd.read_csv(target.with_name("params_validation.csv"))
    with h5py.File(campaign / "circle_run.h5") as f:
        largest = np.abs(f["measured/forces"][()]).max()
    assert (table["rms_residual_moving_N"] <= 1e-3 * largest).all(), table[["actuator", "rms_residual_moving_N"]]
    params = pd.read_csv(target.with_suffix(".csv"))
    assert list(params["name"]) == result.base.names and (params["std"] > 0).all()


def test_identify_never_reads_the_ground_truth(campaign, preset, tmp_path):
    for name in ("excitation.h5", "circle.h5", "palida.yaml"):
        shutil.copy(campaign / name, tmp_path / name)
    for run in ("excitation_run.h5", "circle_run.h5"):
        shutil.copy(campaign / run, tmp_path / run)
        with h5py.File(tmp_path / run, "r+") as f:
            del f["truth"]
    with_truth = identify.run(identify_config(campaign), campaign / "a.h5", ["test"])[1].estimate
    without = identify.run(identify_config(tmp_path), tmp_path / "b.h5", ["test"])[1].estimate
    np.testing.assert_array_equal(with_truth.params, without.params)
    np.testing.assert_array_equal(with_truth.covariance, without.covariance)
