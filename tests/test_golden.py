"""The golden campaign (data/golden): rerun in a scratch copy of the repository's layout, its
artefacts equal the committed ones by `pkmctl diff`; a planted one-sample change is found and
located."""
from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import h5py
import pytest

from helpers import ENV, PKMCTL, pkmctl

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "data/golden"
# Tolerances for a rerun on another machine of the same kind: bit-identical here; the closed loop
# may amplify last-bit differences of the compiled kernels elsewhere.
RTOL, ATOL = "1e-6", "1e-8"


def golden_artefacts() -> list[Path]:
    return sorted(p.relative_to(GOLDEN / "campaign") for p in (GOLDEN / "campaign").rglob("*.h5"))


@pytest.fixture(scope="module")
def rerun(tmp_path_factory) -> Path:
    """The golden campaign made again from its configs, in a copy of the repository's layout."""
    root = tmp_path_factory.mktemp("golden")
    shutil.copytree(ROOT / "configs/machines", root / "configs/machines")
    shutil.copy(ROOT / "configs/campaign.mk", root / "configs/campaign.mk")
    shutil.copytree(GOLDEN / "configs", root / "data/golden/configs")
    shutil.copy(GOLDEN / "Makefile", root / "data/golden/Makefile")
    result = subprocess.run(["make", "-C", str(root / "data/golden"), "campaign", f"PKMCTL={PKMCTL}"],
                            capture_output=True, text=True, env=ENV, timeout=900)
    assert result.returncode == 0, result.stdout + result.stderr
    return root / "data/golden/campaign"


def test_golden_set_covers_every_stage():
    names = {str(p) for p in golden_artefacts()}
    assert {"excitation.h5", "excitation_pd.h5", "parameters.h5", "tracking.h5",
            "studies/circle_pl_decentralised.h5", "studies/circle_cm_decentralised.h5",
            "report/figure_data.h5"} <= names


def test_rerun_equals_golden(rerun):
    differing = {}
    for name in golden_artefacts():
        result = pkmctl(ROOT, "diff", str(GOLDEN / "campaign" / name), str(rerun / name), "--rtol", RTOL,
                        "--atol", ATOL)
        if result.returncode != 0:
            differing[str(name)] = result.stdout + result.stderr
    assert not differing, differing


def test_make_campaign_twice_does_no_work(rerun):
    result = subprocess.run(["make", "-C", str(rerun.parent), "-n", "campaign", f"PKMCTL={PKMCTL}"],
                            capture_output=True, text=True, env=ENV)
    assert result.returncode == 0 and str(PKMCTL) not in result.stdout, result.stdout


def test_touched_config_reruns_only_its_dependents(rerun):
    config = rerun.parent / "configs/campaign/evaluate_feedforward.yaml"
    stamp = time.time() + 10
    os.utime(config, (stamp, stamp))
    result = subprocess.run(["make", "-C", str(rerun.parent), "-n", "campaign", f"PKMCTL={PKMCTL}"],
                            capture_output=True, text=True, env=ENV)
    commands = [line for line in result.stdout.splitlines() if str(PKMCTL) in line]
    assert [c.split()[1] for c in commands] == ["evaluate-feedforward", "report"], result.stdout


def test_planted_change_is_found_and_located(tmp_path):
    name = "studies/circle_pl_decentralised.h5"
    planted = tmp_path / "planted.h5"
    shutil.copy(GOLDEN / "campaign" / name, planted)
    with h5py.File(planted, "r+") as f:
        f["trials/error_true"][1, 123, 4] += 1e-6  # one sample of one strut, 1 um
    result = pkmctl(ROOT, "diff", str(GOLDEN / "campaign" / name), str(planted), "--rtol", RTOL, "--atol", ATOL)
    assert result.returncode == 1, result.stdout + result.stderr
    assert "/trials/error_true: 1 of" in result.stdout
    assert "(1, 123, 4)" in result.stdout, result.stdout
