"""`pkmctl init`: a new campaign folder that runs the chain, with the default or the user's preset;
refusals leave nothing behind."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import h5py

from helpers import ENV, PKMCTL, check_clean_failure, make_stages, pkmctl

ROOT = Path(__file__).resolve().parents[1]


def make_dry_run(folder: Path) -> list[str]:
    result = subprocess.run(["make", "-C", str(folder), "-n", "campaign", f"PKMCTL={PKMCTL}"], capture_output=True,
                            text=True, env=ENV)
    assert result.returncode == 0, result.stderr
    return make_stages(result.stdout, str(PKMCTL))


def test_init_writes_a_campaign_that_runs_the_whole_chain(tmp_path):
    result = pkmctl(tmp_path, "init", "mine")
    assert result.returncode == 0, result.stderr
    folder = tmp_path / "mine"
    assert (folder / "README.md").is_file() and (folder / "configs/schema/report.schema.json").is_file()
    for name in ("campaign/report.yaml", "campaign/identify.yaml", "studies/circle_pl_decentralised.yaml"):
        assert (folder / "configs" / name).read_bytes() == (ROOT / "configs" / name).read_bytes()
    stages = make_dry_run(folder)
    assert stages[-1] == "report"
    assert {"design-trajectory", "simulate", "identify", "evaluate-feedforward", "ilc-run"} <= set(stages)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging folder left


def test_init_with_own_preset_points_every_config_at_it(tmp_path):
    text = (ROOT / "configs/machines/palida.yaml").read_text(encoding="utf-8")
    own = tmp_path / "my_hexapod.yaml"
    own.write_text(re.sub(r"(?m)^name: .*$", "name: my-hexapod", text, count=1), encoding="utf-8")
    assert pkmctl(tmp_path, "init", "mine", "--machine", str(own)).returncode == 0
    folder = tmp_path / "mine"
    assert not (folder / "configs/machines/palida.yaml").exists()
    configs = sorted((folder / "configs").glob("*/*.yaml"))
    assert all("palida.yaml" not in p.read_text(encoding="utf-8") for p in configs)
    (folder / "campaign").mkdir()
    result = pkmctl(folder, "design-trajectory", "configs/campaign/circle.yaml", "-o", "campaign/circle.h5", "--quiet")
    assert result.returncode == 0, result.stderr
    with h5py.File(folder / "campaign/circle.h5") as f:
        assert f.attrs["machine_name"] == "my-hexapod"


def test_init_refuses_a_folder_in_use(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine/notes.txt").write_text("mine")
    result = pkmctl(tmp_path, "init", "mine")
    check_clean_failure(result, 1, ("mine", "not an empty folder"))
    assert [p.name for p in (tmp_path / "mine").iterdir()] == ["notes.txt"]


def test_init_refuses_a_broken_preset_before_writing(tmp_path):
    (tmp_path / "bad.yaml").write_text("name: x\n")
    result = pkmctl(tmp_path, "init", "mine", "--machine", "bad.yaml")
    assert result.returncode == 2 and "Traceback" not in result.stderr and "geometry" in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]


def test_init_into_the_current_empty_folder(tmp_path):
    (tmp_path / "here").mkdir()
    result = pkmctl(tmp_path / "here", "init", ".")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "here/Makefile").is_file() and (tmp_path / "here/configs/campaign.mk").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["here"]


def test_a_preset_name_with_blanks_becomes_one_make_can_use(tmp_path):
    own = tmp_path / "my hexapod.yaml"
    own.write_bytes((ROOT / "configs/machines/palida.yaml").read_bytes())
    assert pkmctl(tmp_path, "init", "mine", "--machine", str(own)).returncode == 0
    assert (tmp_path / "mine/configs/machines/my_hexapod.yaml").is_file()
    assert make_dry_run(tmp_path / "mine")[-1] == "report"


def test_init_from_an_installed_package_tree(tmp_path):
    """As from a wheel: the package with its defaults/ folder, no checkout beside it."""
    site = tmp_path / "site"
    shutil.copytree(ROOT / "pkmctl", site / "pkmctl", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "configs", site / "pkmctl/defaults")
    env = dict(ENV, PYTHONPATH=str(site))
    where = subprocess.run([sys.executable, "-c", "import pkmctl; print(pkmctl.__file__)"], cwd=tmp_path,
                           capture_output=True, text=True, env=env)
    assert where.stdout.strip() == str(site / "pkmctl/__init__.py")  # the tree, not the checkout
    result = subprocess.run([sys.executable, "-c", "from pkmctl.cli import main; main()", "init", "mine"],
                            cwd=tmp_path, capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "mine/configs/campaign/report.yaml").is_file()


def test_every_subpackage_and_the_defaults_are_packaged():
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "pkmctl").rglob("__init__.py")}
    assert found | {"pkmctl.defaults"} == set(setuptools["packages"])
    assert setuptools["package-dir"]["pkmctl.defaults"] == "configs"
