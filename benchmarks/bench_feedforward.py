"""Feedforward speed and tracking figures (issue 5).

Run after `make campaign`: OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_feedforward.py
Prints the median of 5 computations of the feedforward for 60 s at 1 kHz (the learning circle with
enough laps) from the campaign's parameter artefact, and the campaign's tracking table
(campaign/tracking.csv: RMS strut errors on the true lengths in micrometres per variant).
"""
from __future__ import annotations

import statistics
import time
from pathlib import Path

import pandas as pd

from pkmctl.control.feedforward import feedforward
from pkmctl.layouts.parameters import read_identified
from pkmctl.configio import load_config
from pkmctl.trajectory.motion import strut_motion
from pkmctl.trajectory import CircleSpec, generate
from pkmctl.config import MachinePreset
from pkmctl.presets import build_machine

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    machine = build_machine(load_config(ROOT / "configs/machines/palida.yaml", MachinePreset))
    identified = read_identified(ROOT / "campaign/parameters.h5", machine)
    spec = CircleSpec(kind="circle", centre=(0.0, 0.0, 0.65), radius=0.2, path_speed=0.5, laps=24, ramp_time=0.5)
    record = strut_motion(machine, generate(spec))
    feedforward(machine, record, identified, "rigid_body_friction", 0.0)
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        feedforward(machine, record, identified, "rigid_body_friction", 0.0)
        times.append(time.perf_counter() - t0)
    print(f"feedforward for {record.time[-1]:.1f} s at 1 kHz: median {statistics.median(times) * 1e3:.0f} ms "
          f"of {[round(t * 1e3) for t in times]}")
    table = pd.read_csv(ROOT / "campaign/tracking.csv")
    for column in ("rms_true_m", "rms_true_constant_velocity_m", "rms_measured_m"):
        pivot = (table.pivot(index="strut", columns="variant", values=column) * 1e6).round(1)
        print(f"\n{column} in micrometres (path: Cartesian path error):\n{pivot.to_string()}")


if __name__ == "__main__":
    main()
