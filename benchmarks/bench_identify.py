"""Speed of identification (issue 3 figures).

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_identify.py
Prints the median of 5 runs of the full standard regressor for 100 000 samples (allocating its
output, compile time excluded) and of `identify` end to end on 60 s of 1 kHz measurements (an
excitation of 24 periods at 0.4 Hz simulated once, then the command's run function: reading,
forward kinematics, derivatives, regressor, base parameters, least squares with HAC covariance,
writing the artefact and tables).
"""
from __future__ import annotations

import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from ruamel.yaml import YAML

from pkmctl.commands import design_trajectory, identify, simulate
from pkmctl.config import MachinePreset
from pkmctl.configio import load_config
from pkmctl.identification.regressor import ModelStructure, regressor
from pkmctl.machine.model import nominal_model

ROOT = Path(__file__).resolve().parents[1]


def median_time(func, runs: int = 5) -> tuple[float, list[float]]:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def main() -> None:
    preset = load_config(ROOT / "configs/machines/palida.yaml", MachinePreset)
    model = nominal_model(preset)
    rng = np.random.default_rng(0)
    n = 100_000
    pose = model.home_pose + rng.uniform(-1, 1, (n, 6)) * [0.05, 0.05, 0.05, 0.1, 0.1, 0.1]
    twist, twist_dot = rng.normal(size=(n, 6)), rng.normal(size=(n, 6)) * 10
    regressor(model, ModelStructure(), pose[:10], twist[:10], twist_dot[:10])
    med, times = median_time(lambda: regressor(model, ModelStructure(), pose, twist, twist_dot))
    print(f"standard regressor (42 columns), {n} samples: median {med * 1e3:.0f} ms of {[round(t * 1e3) for t in times]}")

    yaml = YAML(typ="safe", pure=True)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        shutil.copy(ROOT / "configs/machines/palida.yaml", folder / "palida.yaml")
        spec = yaml.load(ROOT / "configs/campaign/excitation.yaml")["trajectory"]
        spec["periods"] = 24  # 60 s of whole periods at 0.4 Hz
        yaml.dump({"machine": "palida.yaml", "trajectory": spec}, folder / "traj.yaml")
        design_trajectory.run(folder / "traj.yaml", folder / "traj.h5", ["bench"])
        yaml.dump({"machine": "palida.yaml", "trajectory": "traj.h5", "seed": 1, "nominal_feedforward": True},
                  folder / "sim.yaml")
        simulate.run(folder / "sim.yaml", folder / "meas.h5", None, ["bench"], True)
        config = yaml.load(ROOT / "configs/campaign/identify.yaml")
        config.update({"machine": "palida.yaml", "output": "params.h5", "validation": [],
                       "measurements": [{"measurement": "meas.h5", "trajectory": "traj.h5"}]})
        yaml.dump(config, folder / "identify.yaml")
        for route in ("zero_phase", "fourier"):
            config["derivatives"] = {"route": route}
            yaml.dump(config, folder / "identify.yaml")
            identify.run(folder / "identify.yaml", None, ["bench"])  # compile and warm up
            med, times = median_time(lambda: identify.run(folder / "identify.yaml", None, ["bench"]))
            print(f"identify on 60 s of 1 kHz measurements, {route} route: median {med:.2f} s of "
                  f"{[round(t, 2) for t in times]}")


if __name__ == "__main__":
    main()
