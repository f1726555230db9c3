"""Issue 5, criterion 2: feedforward from identified parameters against the exact parameters of
the identification model, on the 0.3 m circle at 1 m/s with every truth effect on.

For each parameter artefact given: the RMS true strut tracking error (m) while the circle moves,
under PD only, PD + exact feedforward (the plant's mean leg, nominal friction, no stiffness) and
PD + identified rigid-body-and-friction feedforward, for several seeds of the sensor noise and
random force; per strut the median over seeds, the ratio identified / exact (median over seeds,
and its spread) and PD / identified. Also the RMS force difference identified - exact along the
circle (N), whose mean shows a gravity bias. Numbers in docs/feedforward.md.

    OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/study_feedforward.py \
        scratch/parameters.h5 [more.h5 ...] [--seeds 21,1,2,3,4]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import pkmctl
from pkmctl.control.feedforward import feedforward
from pkmctl.layouts.parameters import read_identified
from pkmctl.configio import load_config
from pkmctl.control.feedforward import feedforward_forces, mean_leg_base_parameters
from pkmctl.control.tracking import motion_phases
from pkmctl.layouts.trajectory import read_trajectory
from pkmctl.config import MachinePreset
from pkmctl.presets import build_machine

ROOT = Path(__file__).resolve().parents[1]


def rms_errors(machine, record, forces: np.ndarray, seed: int, moving: np.ndarray) -> np.ndarray:
    """RMS true strut tracking error (6,) m while the desired motion moves."""
    result = pkmctl.simulate(machine, record, pkmctl.RunSettings(seed=seed), feedforward=forces)
    err = (record.lengths - result.true_lengths)[moving]
    return np.sqrt(np.mean(err**2, axis=0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("parameters", nargs="+", type=Path, help="parameter artefacts")
    parser.add_argument("--seeds", default="21,1,2,3,4", help="comma-separated seeds of the runs")
    parser.add_argument("--machine", type=Path, default=ROOT / "configs/machines/palida.yaml")
    parser.add_argument("--trajectory", type=Path, default=ROOT / "campaign/validation_circle.h5")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    machine = build_machine(load_config(args.machine, MachinePreset))
    record = read_trajectory(args.trajectory, machine)
    plant = machine  # every truth effect as the preset says
    model = machine.model
    moving, _ = motion_phases(record.twist, record.length_rates)
    fmt = lambda a, scale=1e6, d=1: " ".join(f"{v:7.{d}f}" for v in np.asarray(a) * scale)  # noqa: E731
    reference = read_identified(args.parameters[0], machine)
    exact = feedforward_forces(model, reference, mean_leg_base_parameters(plant.truth_model, reference, plant),
                               record.pose, record.twist, record.twist_dot)
    pd_rms = np.array([rms_errors(plant, record, np.zeros_like(exact), s, moving) for s in seeds])
    exact_rms = np.array([rms_errors(plant, record, exact, s, moving) for s in seeds])
    print(f"seeds {seeds}; RMS true strut error (um), median over seeds, struts 1-6")
    print(f"  pd     {fmt(np.median(pd_rms, 0))}")
    print(f"  exact  {fmt(np.median(exact_rms, 0), d=2)}")
    for path in args.parameters:
        identified = read_identified(path, machine)
        forces = feedforward(machine, record, identified, "rigid_body_friction", 0.0)
        diff = (forces - exact)[moving]
        ident_rms = np.array([rms_errors(plant, record, forces, s, moving) for s in seeds])
        ratio = ident_rms / exact_rms
        median_ratio = np.median(ratio, 0)
        gain = np.median(pd_rms, 0) / np.median(ident_rms, 0)
        print(f"{path} ({identified.structure.describe()})")
        print(f"  force identified - exact: RMS {fmt(np.sqrt(np.mean(diff**2, 0)), 1, 2)} N, "
              f"mean {fmt(diff.mean(0), 1, 2)} N")
        print(f"  identified RB+F       {fmt(np.median(ident_rms, 0), d=2)}")
        print(f"  ratio / exact median  {fmt(median_ratio, 1, 3)}  (spread over seeds "
              f"{fmt(ratio.max(0) - ratio.min(0), 1, 3)}); criterion <= 1.2: "
              f"{'pass' if median_ratio.max() <= 1.2 else 'FAIL'} (worst {median_ratio.max():.3f})")
        print(f"  PD / RB+F             {fmt(gain, 1, 2)}; criterion >= 3: "
              f"{'pass' if gain.min() >= 3 else 'FAIL'} (worst {gain.min():.2f})")


if __name__ == "__main__":
    main()
