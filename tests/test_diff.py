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


def _edited(folder: Path, name: str, edit) -> str:
    shutil.copy(folder / "b.h5", folder / name)
    with h5py.File(folder / name, "r+") as f:
        edit(f)
    return name


@pytest.mark.parametrize("where", ["dataset", "attribute"])
def test_a_nan_never_matches_not_even_another_nan(folder, where):
    def put_nan(f):
        if where == "dataset":
            f["lengths"][10, 2] = float("nan")
        else:
            f.attrs["sample_time"] = float("nan")
    first, second = _edited(folder, f"nan_{where}_1.h5", put_nan), _edited(folder, f"nan_{where}_2.h5", put_nan)
    result = run(folder, "diff", first, second)
    assert result.returncode == 1 and "NaN or Inf" in result.stdout, result.stdout + result.stderr


def test_group_attributes_are_compared_with_the_tolerances(folder):
    changed = _edited(folder, "attr.h5", lambda f: f.attrs.modify("sample_time", 0.001 * (1 + 1e-7)))
    assert run(folder, "diff", "a.h5", changed, "--rtol", "1e-6").returncode == 0
    result = run(folder, "diff", "a.h5", changed, "--rtol", "1e-9")
    assert result.returncode == 1 and "@sample_time" in result.stdout, result.stdout


@pytest.mark.parametrize("option,value", [("--rtol", "-1"), ("--atol", "nan"), ("--atol", "inf"), ("--rtol", "-0.5")])
def test_bad_tolerances_are_usage_errors(folder, option, value):
    result = run(folder, "diff", "a.h5", "b.h5", option, value)
    err = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2 and len(err) == 1 and "Traceback" not in result.stderr, result.stderr
    assert option in err[0] and "finite number >= 0" in err[0] and "Warning" not in result.stderr, err


def test_a_tolerance_file_gives_tolerances_per_quantity(folder):
    changed = _edited(folder, "lengths.h5", lambda f: f["lengths"].__setitem__((5, 1), f["lengths"][5, 1] + 5e-8))
    rules = {"rtol": 0.0, "atol": 0.0, "rules": [{"units": ["m"], "atol": 1e-7, "why": "0.1 um"}]}
    YAML(typ="safe", pure=True).dump(rules, folder / "tol.yaml")
    assert run(folder, "diff", "a.h5", changed, "--tolerances", "tol.yaml").returncode == 0
    rules["rules"][0]["atol"] = 1e-8
    YAML(typ="safe", pure=True).dump(rules, folder / "tol.yaml")
    result = run(folder, "diff", "a.h5", changed, "--tolerances", "tol.yaml")
    assert result.returncode == 1 and "/lengths: 1 of" in result.stdout and "atol 1e-08" in result.stdout


def test_a_bad_tolerance_file_is_a_located_config_error(folder):
    (folder / "badtol.yaml").write_text("rtol: -1\nrules:\n  - units: [m]\n", encoding="utf-8")
    result = run(folder, "diff", "a.h5", "b.h5", "--tolerances", "badtol.yaml")
    assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr
    assert all(line.startswith("badtol.yaml:") for line in result.stderr.splitlines() if line.strip())
