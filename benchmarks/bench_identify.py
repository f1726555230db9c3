"""Speed of identification (issue 3 figures).

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_identify.py
Prints the median of 5 runs of the full standard regressor for 100 000 samples (allocating its
output, compile time excluded) and of identification end to end on 60 s of 1 kHz measurements (an
excitation of 24 periods at 0.4 Hz simulated once and written as an artefact, then what
`pkmctl identify` does with the campaign's options: reading the artefacts, forward kinematics,
derivatives, regressor, base parameters, least squares with HAC covariance, writing the parameter
artefact).
"""
from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import pkmctl
from pkmctl.artefacts import Provenance, atomic_h5
from pkmctl.config import DesignTrajectoryConfig, IdentifyConfig
from pkmctl.configio import load_config
from pkmctl.identification.regressor import ModelStructure, regressor
from pkmctl.layouts.parameters import write_parameter_artefact
from pkmctl.layouts.measurement import write_measurement
from pkmctl.layouts.trajectory import write_trajectory

ROOT = Path(__file__).resolve().parents[1]


def median_time(func, runs: int = 5) -> tuple[float, list[float]]:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def main() -> None:
    machine = pkmctl.build_machine(pkmctl.load_preset("palida"))
    model = machine.model
    rng = np.random.default_rng(0)
    n = 100_000
    pose = model.home_pose + rng.uniform(-1, 1, (n, 6)) * [0.05, 0.05, 0.05, 0.1, 0.1, 0.1]
    twist, twist_dot = rng.normal(size=(n, 6)), rng.normal(size=(n, 6)) * 10
    regressor(model, ModelStructure(), pose[:10], twist[:10], twist_dot[:10])
    med, times = median_time(lambda: regressor(model, ModelStructure(), pose, twist, twist_dot))
    print(f"standard regressor (42 columns), {n} samples: median {med * 1e3:.0f} ms of {[round(t * 1e3) for t in times]}")

    spec = load_config(ROOT / "configs/campaign/excitation.yaml", DesignTrajectoryConfig,
                       overrides={"machine": "x", "trajectory.periods": 24}).trajectory  # 60 s at 0.4 Hz
    record = pkmctl.design_trajectory(machine, spec).trajectory
    result = pkmctl.simulate(machine, record, pkmctl.RunSettings(seed=1), feedforward=record.nominal_forces)
    config = load_config(ROOT / "configs/campaign/identify.yaml", IdentifyConfig)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        provenance = Provenance.from_config(config)
        with atomic_h5(folder / "traj.h5", "trajectory", ["bench"], provenance) as out:
            write_trajectory(out, record, machine)
        with atomic_h5(folder / "meas.h5", "measurement", ["bench"], provenance) as out:
            write_measurement(out, result, machine)

        def identify_from_files(route: str) -> None:
            trajectory = pkmctl.read_trajectory(folder / "traj.h5", machine)
            run = pkmctl.LoggedRun("excitation", pkmctl.read_measurement(folder / "meas.h5", machine),
                                   trajectory.excitation)
            identified = pkmctl.identify(machine, [run], model=config.model,
                                         derivatives=config.derivatives.model_copy(update={"route": route}),
                                         estimator=config.estimator, coulomb_exclusion=config.coulomb_exclusion)
            write_parameter_artefact(folder / "params.h5", ["bench"], provenance, machine, identified)

        for route in ("zero_phase", "fourier"):
            identify_from_files(route)  # compile and warm up
            med, times = median_time(lambda: identify_from_files(route))
            print(f"identify on 60 s of 1 kHz measurements, {route} route: median {med:.2f} s of "
                  f"{[round(t, 2) for t in times]}")


if __name__ == "__main__":
    main()
