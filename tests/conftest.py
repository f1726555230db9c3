"""Shared fixtures of the physics tests: the embedded machine preset and its models, smooth analytic
motions, and the compiled kernels' first calls (numba compiles on first use; cache=True keeps the
machine code on disk, so a session fixture pays the compile once per process).
"""
from __future__ import annotations

import os
import subprocess
import sys

for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):  # docs/conventions.md, numerics
    os.environ.setdefault(_var, "1")

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import pkmctl.config  # noqa: E402
import pkmctl.configio  # noqa: E402
import pkmctl.machine.machine  # noqa: E402
import pkmctl.machine.model  # noqa: E402
import pkmctl.presets  # noqa: E402

PRESET_PATH = Path(__file__).resolve().parents[1] / "configs" / "machines" / "palida.yaml"


@pytest.fixture(scope="session")
def preset() -> pkmctl.config.MachinePreset:
    """The default machine (configs/machines/palida.yaml), validated."""
    return pkmctl.configio.load_config(PRESET_PATH, pkmctl.config.MachinePreset)


@pytest.fixture(scope="session")
def machine(preset) -> pkmctl.machine.machine.Machine:
    """The default machine as the library takes it (`build_machine`)."""
    return pkmctl.presets.build_machine(preset)


@pytest.fixture(scope="session")
def nominal(machine) -> pkmctl.machine.model.MachineModel:
    """The preset's nominal (CAD) model: identical legs."""
    return machine.model


@pytest.fixture(scope="session")
def truth(machine) -> pkmctl.machine.model.MachineModel:
    """The truth plant's bodies (per-leg spread drawn from the preset's truth seed)."""
    return machine.truth_model


class SineMotion:
    """x(t) = centre + sum_k A_k sin(w_k t + phi_k) per pose coordinate: analytic (accepts complex
    t, as the reference's complex steps need) with exact first and second derivatives."""

    def __init__(self, centre, rng: np.random.Generator, n_terms: int = 3, amp_m: float = 0.05,
                 amp_rad: float = 0.1, f_hz: tuple[float, float] = (0.3, 3.0)):
        scale = np.array([amp_m] * 3 + [amp_rad] * 3) / np.sqrt(n_terms)
        self.centre = np.asarray(centre, dtype=float)
        self.amp = rng.uniform(0.3, 1.0, (n_terms, 6)) * scale
        self.omega = 2 * np.pi * rng.uniform(*f_hz, (n_terms, 6))
        self.phase = rng.uniform(0, 2 * np.pi, (n_terms, 6))

    def _arg(self, t):
        return self.omega * np.asarray(t)[..., None, None] + self.phase

    def __call__(self, t):
        """Pose (6,) at scalar t, or (N, 6) at times (N,)."""
        return self.centre + np.sum(self.amp * np.sin(self._arg(t)), axis=-2)

    def dot(self, t):
        return np.sum(self.amp * self.omega * np.cos(self._arg(t)), axis=-2)

    def ddot(self, t):
        return np.sum(-self.amp * self.omega**2 * np.sin(self._arg(t)), axis=-2)


@pytest.fixture(scope="session")
def sine_motion():
    """Factory of smooth 6-DOF motions about a centre pose: sine_motion(centre, seed, **kw)."""
    def make(centre, seed: int, **kwargs) -> SineMotion:
        return SineMotion(centre, np.random.default_rng(seed), **kwargs)

    return make


# The test files that take longest (CPU seconds on a 2-core machine, measured with `--durations`),
# run first: `make test` hands whole files to its two workers in this order
# (`--dist loadfile --no-loadscope-reorder`), so that no long file starts last and runs alone.
SLOWEST_FIRST = ("test_golden.py", "test_corrupt_artefacts.py", "test_report.py", "test_logged_identification.py",
                 "test_signals_all.py", "test_cli_identify.py", "test_fault_injection.py", "test_sweep.py",
                 "test_fuzz_configs.py", "test_report_sweeps.py", "test_ilc_run.py", "test_cli_stages.py",
                 "test_real_machine.py", "test_stale_inputs.py", "test_import_measurements.py", "test_hydraulic.py",
                 "test_hsp_campaign.py")


def pytest_collection_modifyitems(items) -> None:
    rank = {name: i for i, name in enumerate(SLOWEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest keep their order


# Each test process starts a warm command server (pkmctl/command_server.py) for the console-script
# runs of tests/helpers.py (SERVED): about 340 runs of `pkmctl` would otherwise each import the CLI
# and load numba's machine code again (1-2 s of CPU each, half of the suite's time). While it warms
# up they wait for it; without it (PKMCTL_TEST_SERVER=0) they run in their own processes.
_SERVERS: list[subprocess.Popen] = []


def pytest_configure(config) -> None:
    controller = getattr(config.option, "numprocesses", None) and not hasattr(config, "workerinput")
    if controller or os.environ.get("PKMCTL_TEST_SERVER") == "0":  # xdist's controller runs no tests
        return
    from tests.helpers import ENV, SERVER

    SERVER.unlink(missing_ok=True)
    _SERVERS.append(subprocess.Popen([sys.executable, "-P", "-m", "pkmctl.command_server", str(SERVER)], env=ENV,
                                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))


def pytest_unconfigure(config) -> None:
    for server in _SERVERS:
        server.terminate()
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:  # still compiling on a cold cache
            server.kill()
            server.wait()
