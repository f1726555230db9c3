"""Speed and memory of `ilc-run` (issue 6): a 20-trial run on the learning circle (both laws), with
the plant measurement and design and the trials timed apart (medians of 3 warm runs), the compile
time (a run with an empty numba cache against one with it filled), and the peak memory of runs on
circles of 1, 2 and 4 laps (linear in the trial length if the increments per sample agree).

Run after `make campaign` (needs campaign/circle.h5):
    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_ilc.py
"""
from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
from ruamel.yaml import YAML

import pkmctl
from pkmctl.config import IlcConfig
from pkmctl.configio import load_config, resolve_path

ROOT = Path(__file__).resolve().parents[1]
PKMCTL = Path(sys.executable).parent / "pkmctl"
STUDIES = {"phase lead": "circle_pl_decentralised", "contraction mapping": "circle_cm_decentralised"}


def timed_run(path: Path) -> tuple[float, float]:
    """(seconds until the first trial starts: loading, plant measurement, design, the noise-floor
    twin run; seconds of the trials) of one run of `pkmctl.learn` on the config at `path`."""
    marks: list[tuple[float, str]] = []
    t0 = time.perf_counter()
    config = load_config(path, IlcConfig)
    machine = pkmctl.build_machine(pkmctl.load_preset(resolve_path(path, config.machine)))
    trajectory = pkmctl.read_trajectory(resolve_path(path, config.trajectory), machine)
    pkmctl.learn(machine, trajectory, config, progress=lambda text: marks.append((time.perf_counter(), text)))
    end = time.perf_counter()
    trial_marks = [t for t, text in marks if text.startswith("trial ")]
    first_trial = trial_marks[0] - (trial_marks[1] - trial_marks[0])  # the end of trial 1 minus one trial
    return first_trial - t0, end - first_trial


def speed() -> None:
    for law, study in STUDIES.items():
        config = ROOT / "configs/studies" / f"{study}.yaml"
        runs = [timed_run(config) for _ in range(3)]
        setup, trials = (statistics.median(r[i] for r in runs) for i in (0, 1))
        print(f"{law}: 20 trials on the circle {setup + trials:.1f} s (median of 3): plant measurement, design "
              f"and noise-floor run {setup:.1f} s, trials {trials:.1f} s ({trials / 20:.2f} s per trial)")


def compile_time(folder: Path) -> None:
    config = ROOT / "configs/studies" / f"{STUDIES['phase lead']}.yaml"
    cache = folder / "numba_cache"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), OPENBLAS_NUM_THREADS="1")
    walls = []
    for _ in range(2):  # the first with an empty cache, the second with it filled
        t0 = time.perf_counter()
        subprocess.run([str(PKMCTL), "ilc-run", str(config), "-o", str(folder / "c.h5"), "--quiet"], env=env,
                       check=True)
        walls.append(time.perf_counter() - t0)
    print(f"compile: a phase-lead run with an empty numba cache {walls[0]:.1f} s, with the cache filled "
          f"{walls[1]:.1f} s: {walls[0] - walls[1]:.1f} s of compiling")


def memory(folder: Path) -> None:
    yaml = YAML(typ="safe", pure=True)
    rows = []
    for laps in (1, 2, 4):
        trajectory = folder / f"circle_{laps}.h5"
        design = dict(yaml.load(ROOT / "configs/campaign/circle.yaml"))
        design["machine"] = str(ROOT / "configs/machines/palida.yaml")
        design["trajectory"]["laps"] = laps
        design.pop("output")
        yaml.dump(design, folder / f"circle_{laps}.yaml")
        subprocess.run([str(PKMCTL), "design-trajectory", str(folder / f"circle_{laps}.yaml"), "-o", str(trajectory),
                        "--quiet"], check=True)
        config = dict(yaml.load(ROOT / "configs/studies/circle_pl_decentralised.yaml"))
        config.update(machine=design["machine"], trajectory=str(trajectory), trials=20)
        config.pop("output")
        yaml.dump(config, folder / f"ilc_{laps}.yaml")
        result = subprocess.run(["/usr/bin/time", "-f", "%M", str(PKMCTL), "ilc-run", str(folder / f"ilc_{laps}.yaml"),
                                 "-o", str(folder / f"ilc_{laps}.h5"), "--quiet"], capture_output=True, text=True,
                                check=True)
        with h5py.File(folder / f"ilc_{laps}.h5") as f:
            samples = len(f["time"])
        rows.append((laps, samples, int(result.stderr.strip().splitlines()[-1]) / 1024))
    for laps, samples, mb in rows:
        print(f"memory: {laps} lap(s), {samples} samples per trial, 20 trials: peak {mb:.0f} MB")
    slopes = [(b[2] - a[2]) / (b[1] - a[1]) * 1e3 for a, b in zip(rows, rows[1:])]
    print("memory per 1000 samples of trial length: " + ", ".join(f"{s:.1f} MB" for s in slopes)
          + " (equal slopes: linear)")


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as scratch:
        speed()
        compile_time(Path(scratch))
        memory(Path(scratch))
