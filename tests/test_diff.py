"""pkmctl diff: equal artefacts match, a planted one-sample change is found and located, different
kinds are refused."""
from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import pytest
from ruamel.yaml import YAML

from tests.helpers import pkmctl as run

ROOT = Path(__file__).resolve().parents[1]
@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("diff")
    shutil.copy(ROOT / "configs/machines/palida.yaml", folder / "palida.yaml")
    circle = {"kind": "circle", "centre": [0.0, 0.0, 0.65], "radius": 0.05, "path_speed": 0.1, "laps": 1,
              "ramp_time": 0.3}
    YAML(typ="safe", pure=True).dump({"machine": "palida.yaml", "trajectory": circle}, folder / "t.yaml")
    YAML(typ="safe", pure=True).dump({"machine": "palida.yaml", "trajectory": "a.h5", "seed": 1}, folder / "s.yaml")
    for name in ("a.h5", "b.h5"):
        assert run(folder, "design-trajectory", "t.yaml", "-o", name).returncode == 0
    assert run(folder, "simulate", "s.yaml", "-o", "m.h5").returncode == 0
    return folder


def test_two_runs_of_the_same_config_match(folder):
    result = run(folder, "diff", "a.h5", "b.h5")
    assert result.returncode == 0 and result.stdout == "", result.stdout + result.stderr


def test_a_planted_one_sample_change_is_found_where_it_is(folder):
    shutil.copy(folder / "b.h5", folder / "planted.h5")
    with h5py.File(folder / "planted.h5", "r+") as f:
        f["lengths"][1234, 3] += 1e-7
    result = run(folder, "diff", "a.h5", "planted.h5")
    assert result.returncode == 1
    assert "/lengths: 1 of" in result.stdout and "first at index (1234, 3)" in result.stdout
    assert run(folder, "diff", "a.h5", "planted.h5", "--atol", "1e-6").returncode == 0


def test_different_kinds_are_refused(folder):
    result = run(folder, "diff", "a.h5", "m.h5")
    assert result.returncode == 1
    assert "different kinds cannot be compared" in result.stderr and "Traceback" not in result.stderr
