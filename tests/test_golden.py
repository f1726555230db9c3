"""The golden campaign (data/golden): rerun in a scratch copy of the repository's layout under
another numerical path than this machine's own (older BLAS kernel, no SIMD dispatch in numpy, numba
for a generic CPU, glibc's plain libm), its artefacts equal the committed ones by `pkmctl diff`
within the per-quantity tolerances stated beside them (data/golden/tolerances.yaml), so that a
difference of CPU shows here before it shows on a user's CI; a planted one-sample change is found
and located.

The campaign is rerun once, on that other path: the golden files were made on one machine's native
path, so the rerun compares two numerical paths that differ as much as two users' CPUs can,
and a change of results in the code shows there as it would in a native rerun (which would only
repeat the comparison at twice the cost; every other test runs the native path)."""
from __future__ import annotations

import os
import platform
import shutil
import subprocess
import time
from pathlib import Path

import h5py
import pytest

from helpers import ENV, PKMCTL, make_stages, pkmctl

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "data/golden"
TOLERANCES = GOLDEN / "tolerances.yaml"


def golden_artefacts() -> list[Path]:
    return sorted(p.relative_to(GOLDEN / "campaign") for p in (GOLDEN / "campaign").rglob("*.h5"))


def other_numerics(cache: Path) -> tuple[dict[str, str], list[str]]:
    """Environment changes that put the rerun on other numerical kernels, and what was left as the
    machine has it (with the reason)."""
    from numpy._core import _multiarray_umath as umath

    env = {"NUMBA_CPU_NAME": "generic", "NUMBA_CACHE_DIR": str(cache)}
    kept = []
    if "OPENBLAS_CORETYPE" in os.environ:
        kept.append(f"OPENBLAS_CORETYPE is set by the machine ({os.environ['OPENBLAS_CORETYPE']}): kept")
    elif platform.machine() in ("x86_64", "AMD64"):
        env["OPENBLAS_CORETYPE"] = "Prescott"
    dispatched = [name for name in umath.__cpu_dispatch__ if umath.__cpu_features__.get(name)]
    if dispatched:
        env["NPY_DISABLE_CPU_FEATURES"] = " ".join(dispatched)
    if platform.machine() in ("x86_64", "AMD64") and platform.libc_ver()[0] == "glibc":
        env["GLIBC_TUNABLES"] = "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX512F,-AVX"
    return env, kept


def run_golden_campaign(root: Path, extra_env: dict[str, str] | None = None) -> Path:
    """The golden campaign made again from its configs, in a copy of the repository's layout."""
    shutil.copytree(ROOT / "configs/machines", root / "configs/machines")
    shutil.copy(ROOT / "configs/campaign.mk", root / "configs/campaign.mk")
    shutil.copytree(GOLDEN / "configs", root / "data/golden/configs")
    shutil.copy(GOLDEN / "Makefile", root / "data/golden/Makefile")
    # JOBS=1: one core, as every test worker has (the campaign's default is every core). The make runs
    # as a user's does: it starts its own command server (`pkmctl serve`) and runs again inside it.
    result = subprocess.run(["make", "-C", str(root / "data/golden"), "campaign", f"PKMCTL={PKMCTL}", "JOBS=1"],
                            capture_output=True, text=True, env={**ENV, **(extra_env or {})}, timeout=900)
    assert result.returncode == 0, result.stdout + result.stderr
    return root / "data/golden/campaign"


def differing(rerun: Path) -> dict[str, str]:
    found = {}
    for name in golden_artefacts():
        result = pkmctl(ROOT, "diff", str(GOLDEN / "campaign" / name), str(rerun / name),
                        "--tolerances", str(TOLERANCES))
        if result.returncode != 0:
            found[str(name)] = result.stdout + result.stderr
    return found


@pytest.fixture(scope="module")
def rerun(tmp_path_factory) -> tuple[Path, dict[str, str], list[str]]:
    """The rerun's campaign folder, the environment that put it on the other path, what was kept."""
    root = tmp_path_factory.mktemp("golden")
    env, kept = other_numerics(root / "numba-cache")
    return run_golden_campaign(root / "campaign", env), env, kept


def test_golden_set_covers_every_stage():
    names = {str(p) for p in golden_artefacts()}
    assert {"excitation.h5", "excitation_pd.h5", "parameters.h5", "tracking.h5",
            "studies/circle_pl_decentralised.h5", "studies/circle_cm_decentralised.h5",
            "report/figure_data.h5"} <= names


def test_rerun_on_other_numerical_kernels_equals_golden(rerun):
    campaign, env, kept = rerun
    assert env.keys() >= {"NUMBA_CPU_NAME"}, env
    assert not differing(campaign), (env, kept)


def test_tolerances_are_physical_not_round_off():
    """Every rule states why, and none is so loose that a 1 um or 1 mN change would pass."""
    from pkmctl.compare import Tolerances, ToleranceFile
    from pkmctl.configio import load_config

    spec = load_config(TOLERANCES, ToleranceFile)
    assert spec.rules and all(rule.why for rule in spec.rules)
    limits = Tolerances.from_file(TOLERANCES)
    assert limits.for_value("/trials/error_true", "m")[1] < 1e-6
    assert limits.for_value("/measured/forces", "N")[1] < 1e-3
    assert limits.rtol <= 1e-6


def test_make_campaign_twice_does_no_work(rerun):
    result = subprocess.run(["make", "-C", str(rerun[0].parent), "-n", "campaign", f"PKMCTL={PKMCTL}"],
                            capture_output=True, text=True, env=ENV)
    assert result.returncode == 0 and str(PKMCTL) not in result.stdout, result.stdout


def test_touched_config_reruns_only_its_dependents(rerun):
    config = rerun[0].parent / "configs/campaign/evaluate_feedforward.yaml"
    stamp = time.time() + 10
    os.utime(config, (stamp, stamp))
    result = subprocess.run(["make", "-C", str(rerun[0].parent), "-n", "campaign", f"PKMCTL={PKMCTL}"],
                            capture_output=True, text=True, env=ENV)
    assert make_stages(result.stdout, str(PKMCTL)) == ["evaluate-feedforward", "report"], result.stdout


def test_planted_change_is_found_and_located(tmp_path):
    name = "studies/circle_pl_decentralised.h5"
    planted = tmp_path / "planted.h5"
    shutil.copy(GOLDEN / "campaign" / name, planted)
    with h5py.File(planted, "r+") as f:
        f["trials/error_true"][1, 123, 4] += 1e-6  # one sample of one strut, 1 um
    result = pkmctl(ROOT, "diff", str(GOLDEN / "campaign" / name), str(planted), "--tolerances", str(TOLERANCES))
    assert result.returncode == 1, result.stdout + result.stderr
    assert "/trials/error_true: 1 of" in result.stdout
    assert "(1, 123, 4)" in result.stdout, result.stdout
