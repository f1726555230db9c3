"""Feedforward from a parameter artefact: it helps tracking, and bad inputs are refused."""
from __future__ import annotations

from dataclasses import replace

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from ruamel.yaml import YAML

from pkmctl.commands import design_trajectory, feedforward, identify, simulate
from pkmctl.errors import PkmUserError
from pkmctl.plant.simulate import EFFECTS

from tests.helpers import dump_yaml as dump

ROOT = Path(__file__).resolve().parents[1]
MODEL_ONLY = {name: name == "coulomb" for name in EFFECTS}
@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    """A short excitation and circle on the plant reduced to the model, noise-free, identified."""
    folder = tmp_path_factory.mktemp("ff")
    shutil.copy(ROOT / "configs/machines/palida.yaml", folder / "palida.yaml")
    excitation = YAML(typ="safe").load(ROOT / "configs/campaign/excitation.yaml")["trajectory"]
    circle = {"kind": "circle", "centre": [0.0, 0.0, 0.65], "radius": 0.1, "path_speed": 0.5, "laps": 1,
              "ramp_time": 0.3}
    for name, spec in (("excitation", excitation), ("circle", circle)):
        design_trajectory.run(dump(folder / f"{name}.yaml", {"machine": "palida.yaml", "trajectory": spec}),
                              folder / f"{name}.h5", ["test"])
    simulate.run(dump(folder / "sim.yaml", {"machine": "palida.yaml", "trajectory": "excitation.h5", "seed": 1,
                                            "noise_level": 0.0, "nominal_feedforward": True, "effects": MODEL_ONLY}),
                 folder / "excitation_run.h5", None, ["test"], True)
    identify.run(dump(folder / "id.yaml", {
        "machine": "palida.yaml", "measurements": [{"measurement": "excitation_run.h5", "trajectory": "excitation.h5"}],
        "derivatives": {"route": "zero_phase", "cutoff_hz": 400.0}}), folder / "params.h5", ["test"])
    return folder


def ff_config(folder: Path, **changes) -> Path:
    return dump(folder / "ff.yaml", {"machine": "palida.yaml", "trajectory": "circle.h5", "parameters": "params.h5",
                                     **changes})


def tracking_rms(folder: Path, feedforward_file: str | None) -> np.ndarray:
    config = {"machine": "palida.yaml", "trajectory": "circle.h5", "seed": 2, "noise_level": 0.0, "effects": MODEL_ONLY}
    if feedforward_file:
        config["feedforward"] = feedforward_file
    out = folder / f"run_{feedforward_file or 'pd'}"
    simulate.run(dump(folder / "sim_ff.yaml", config), out, None, ["test"], True)
    with h5py.File(out) as f:
        error = f["truth/lengths"][()] - f["measured/reference_lengths"][()]
    return np.sqrt(np.mean(error**2, axis=0))


def test_identified_feedforward_cuts_the_tracking_error(chain):
    feedforward.run(ff_config(chain), chain / "ff.h5", ["test"])
    with h5py.File(chain / "ff.h5") as f:
        assert f.attrs["pkmctl_schema"] == "pkmctl.feedforward" and f["force"].attrs["units"] == "N"
    pd_only, with_ff = tracking_rms(chain, None), tracking_rms(chain, "ff.h5")
    assert np.all(with_ff < pd_only / 10), (pd_only, with_ff)


def test_rigid_body_only_leaves_out_friction(chain):
    feedforward.run(ff_config(chain, variant="rigid_body"), chain / "ff_rb.h5", ["test"])
    feedforward.run(ff_config(chain, variant="rigid_body_friction"), chain / "ff_all.h5", ["test"])
    with h5py.File(chain / "ff_rb.h5") as rb, h5py.File(chain / "ff_all.h5") as full, h5py.File(chain / "circle.h5") as t:
        difference = full["force"][()] - rb["force"][()]
        rates = t["length_rates"][()]
    moving = np.abs(rates) > 0.01
    # the difference is the friction: viscous (about 20 N s/m) plus Coulomb (about 8 N) along each strut
    assert np.all(np.sign(difference[moving]) == np.sign(rates[moving]))
    assert 5.0 < np.median(np.abs(difference[moving])) < 20.0


def test_forces_beyond_the_limit_are_refused(chain, tmp_path):
    heavy = tmp_path / "params.h5"
    shutil.copy(chain / "params.h5", heavy)
    with h5py.File(heavy, "r+") as f:
        names = [n.decode() if isinstance(n, bytes) else n for n in f["names"][()]]
        f["estimate"][names.index("m_plat")] *= 50.0
    for name in ("palida.yaml", "circle.h5"):
        shutil.copy(chain / name, tmp_path / name)
    with pytest.raises(PkmUserError, match=r"strut \d at sample \d+ .*beyond the 200 N force limit"):
        feedforward.run(ff_config(tmp_path), tmp_path / "ff.h5", ["test"])
    assert not (tmp_path / "ff.h5").exists()


def test_parameters_of_another_model_structure_are_refused(chain, tmp_path):
    foreign = tmp_path / "params.h5"
    shutil.copy(chain / "params.h5", foreign)
    with h5py.File(foreign, "r+") as f:
        f.attrs["per_leg"] = True  # claims a structure its parameters do not have
    for name in ("palida.yaml", "circle.h5"):
        shutil.copy(chain / name, tmp_path / name)
    with pytest.raises(PkmUserError, match="do not match the model structure"):
        feedforward.run(ff_config(tmp_path), tmp_path / "ff.h5", ["test"])
    assert not (tmp_path / "ff.h5").exists()


def test_parameters_of_another_machine_are_refused(chain, tmp_path):
    preset = YAML(typ="safe").load(ROOT / "configs/machines/palida.yaml")
    preset["platform"]["mass"] = 4.5
    dump(tmp_path / "palida.yaml", preset)
    for name in ("params.h5", "circle.h5"):
        shutil.copy(chain / name, tmp_path / name)
    with pytest.raises(PkmUserError, match="made for machine"):
        feedforward.run(ff_config(tmp_path), tmp_path / "ff.h5", ["test"])
    assert not (tmp_path / "ff.h5").exists()


def test_the_library_stage_predicts_the_nominal_forces_of_the_trajectory(chain):
    """`pkmctl.feedforward` with the nominal variant (the regressor times the CAD base parameters)
    gives the strut forces that design-trajectory computed by the machine's inverse dynamics (a
    second formulation) within 1e-6 of their scale; forces beyond a lowered limit are refused."""
    import pkmctl
    from pkmctl.config import MachinePreset
    from pkmctl.configio import load_config
    from pkmctl.layouts.trajectory import read_trajectory

    machine = pkmctl.build_machine(load_config(chain / "palida.yaml", MachinePreset))
    record = read_trajectory(chain / "circle.h5", machine)
    identified = pkmctl.read_identified(chain / "params.h5", machine)
    forces = pkmctl.feedforward(machine, record, identified, "nominal")
    scale = np.abs(record.nominal_forces).max()
    assert np.abs(forces - record.nominal_forces).max() <= 1e-6 * scale
    lowered = replace(machine, limits=replace(machine.limits, force_max=0.5 * scale))
    with pytest.raises(PkmUserError, match="beyond the .* N force limit"):
        pkmctl.feedforward(lowered, record, identified, "nominal")
