"""Integration accuracy of the closed loop (issue 2): step halving on the learning circle.

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_accuracy.py
The discontinuous and stiff effects are switched off (dry friction and its Stribeck part, Hall
quantisation); everything else stays on, sensor noise included (the same draw in every run). The
first 10 s of the learning circle are simulated with 1, 2, 4, ... RK4 steps per 1 ms sample; the
table gives the largest change of the true strut lengths when the step is halved, and the observed
order log2(change(h) / change(h/2)).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from dataclasses import replace

from pkmctl.config import IntegratorConfig, MachinePreset
from pkmctl.configio import load_config
from pkmctl.machine.machine import Machine
from pkmctl.plant.simulate import RunSettings, effective_machine, simulate_closed_loop
from pkmctl.presets import build_machine

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_simulate import circle_reference  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SMOOTH = {"coulomb": False, "stribeck": False}


def smooth_machine(machine: Machine) -> Machine:
    switched = effective_machine(machine, SMOOTH, None)
    return replace(switched, sensors=replace(switched.sensors, length_quantisation=0.0))


def step_halving(machine: Machine, seconds: float, substeps: list[int]) -> list[tuple[int, float, float]]:
    """Rows (substeps, largest length change against twice the substeps, observed order)."""
    ref = circle_reference(machine, seconds)
    lengths = [simulate_closed_loop(machine, ref, RunSettings(integrator=IntegratorConfig(substeps=s, adaptive=False), seed=3)).true_lengths
               for s in substeps]
    changes = [float(np.abs(a - b).max()) for a, b in zip(lengths, lengths[1:])]
    orders = [float(np.log2(a / b)) for a, b in zip(changes, changes[1:])] + [float("nan")]
    return list(zip(substeps, changes, orders))


def main() -> None:
    machine = smooth_machine(build_machine(load_config(ROOT / "configs/machines/palida.yaml", MachinePreset)))
    print("substeps  step (ms)  max |l(h) - l(h/2)| (m)  observed order")
    for substeps, change, order in step_halving(machine, 10.0, [1, 2, 4, 8, 16, 32, 64]):
        print(f"{substeps:8d}  {1.0 / substeps:9.4f}  {change:23.3e}  {order:14.2f}")


if __name__ == "__main__":
    main()
