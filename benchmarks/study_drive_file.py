"""Drive-file iteration on the HSP (issue 24): the standard regime in heave (configs/hsp/heave_10hz.yaml)
and the road profile (configs/hsp/road.yaml), from a trial 0 with the preset's full feedforward, every
truth effect and the sensor noise on, `--trials` trials of `law: {kind: drive_file}` learnt from the
measured lengths. Prints per trial e_RMS (worst strut, true lengths)
against the noise floor (the learning run's: trial 0 against a twin run without learning of another
noise seed, eq. 29), the ratio of trial 0 to the last trial, and the learning bandwidth
(`control.spectrum.learning_bandwidth`: the highest frequency up to which every 10 Hz band whose
trial-0 error power is at least 4 x the floor's is attenuated by 6 dB after the last trial).

The defaults are the cut-offs that learn best on this machine (docs/hsp.md): 150 Hz on the standard
regime and 110 Hz on the road, with min_gain lowered to 3e-4 (the law's default 0.05 ends the usable
band at 82 Hz); the response measured once, around each task's motion, from a 0.5 s multisine up to
450 Hz of 20 um RMS.

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/study_drive_file.py
         [--tasks heave road] [--cutoff HZ] [--road-cutoff HZ] [--min-gain G] [--period S] [--rms M] [--seed N]
         [--road-config FILE.yaml]   (another road profile's design-trajectory config)
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import pkmctl
from pkmctl.config import (ContractionLaw, DesignTrajectoryConfig, DriveFileLaw, LearningConfig, PhaseLeadLaw,
                           PlantMeasurementConfig)
from pkmctl.configio import load_config
from pkmctl.control.spectrum import learning_bandwidth, periodogram

ROOT = Path(__file__).resolve().parents[1]
TASKS = {"heave": ("standard regime (heave, 10 Hz, 25 mm p-p)", "configs/hsp/heave_10hz.yaml"),
         "road": ("road profile (1-50 Hz, heave, roll, pitch)", "configs/hsp/road.yaml")}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--law", choices=["drive_file", "phase_lead", "contraction_mapping"], default="drive_file",
                        help="the paper's laws with their defaults, for comparison")
    parser.add_argument("--cutoff", type=float, default=150.0, help="law.cutoff_hz (Hz) on the standard regime")
    parser.add_argument("--road-cutoff", type=float, default=110.0, help="law.cutoff_hz (Hz) on the road")
    parser.add_argument("--tasks", nargs="+", choices=list(TASKS), default=list(TASKS))
    parser.add_argument("--gain", type=float, default=0.8)
    parser.add_argument("--gain-after", type=float, default=0.3)
    parser.add_argument("--min-gain", type=float, default=3e-4, help="law.min_gain (m/m)")
    parser.add_argument("--rms", type=float, default=2e-5, help="measurement.rms of the multisine (m)")
    parser.add_argument("--period", type=float, default=0.5, help="measurement.period_s of the multisine (s)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--road-config", type=Path, default=ROOT / TASKS["road"][1],
                        help="the road task's design-trajectory config (default configs/hsp/road.yaml)")
    args = parser.parse_args()
    hsp = pkmctl.build_machine(pkmctl.load_preset("hsp"))
    h = hsp.controller.sample_time
    print(f"HSP, every truth effect on, nominal noise; {args.law} (drive_file: gain {args.gain:g} then "
          f"{args.gain_after:g}, min_gain {args.min_gain:g}); the response from a multisine of {1e6 * args.rms:g} um RMS up to 450 Hz, "
          f"period {args.period:g} s; seed {args.seed}")
    for task in args.tasks:
        name, path = TASKS[task]
        path = args.road_config if task == "road" else ROOT / path
        name = f"road profile ({path.name})" if task == "road" else name
        cutoff = args.road_cutoff if task == "road" else args.cutoff
        law = {"drive_file": lambda: DriveFileLaw(cutoff_hz=cutoff, gain=args.gain, gain_after=args.gain_after,
                                                  min_gain=args.min_gain),
               "phase_lead": PhaseLeadLaw, "contraction_mapping": ContractionLaw}[args.law]()
        config = LearningConfig(trials=args.trials, seed=args.seed, law=law,
                                measurement=PlantMeasurementConfig(period_s=args.period, top_hz=450.0, rms=args.rms))
        start = time.perf_counter()
        spec = load_config(path, DesignTrajectoryConfig).trajectory
        trajectory = pkmctl.design_trajectory(hsp, spec).trajectory
        run = pkmctl.learn(hsp, trajectory, config)
        trials = run.trials
        worst = trials.e_rms_true.max(axis=1)
        floor = float(trials.noise_floor.max())
        print(f"\n{name}: {len(trajectory.time)} samples; gate factor {run.design.factor:.3f} at "
              f"{run.design.factor_freq_hz:.0f} Hz; {run.design.law.describe()}")
        for j, e in enumerate(worst):
            print(f"  trial {j}: e_RMS {1e6 * e:9.2f} um = {e / floor:7.2f} x floor")
        within = np.flatnonzero(worst <= 2.0 * floor)
        freqs, before = periodogram(trials.errors_true[0], h)
        _, after = periodogram(trials.errors_true[-1], h)
        _, noise = periodogram(trials.floor_error, h)
        bw = learning_bandwidth(freqs, before, after, noise, np.arange(0.0, 501.0, 10.0))
        print(f"  floor {1e6 * floor:.2f} um (worst strut); trial 0 / trial {len(worst) - 1} = "
              f"{worst[0] / worst[-1]:.1f}; within 2 x floor from "
              f"{'trial %d' % within[0] if within.size else 'never'}; learning bandwidth (6 dB) "
              f"{bw.bandwidth_hz:.0f} Hz; measurable bands up to {bw.edges_hz[1:][bw.measurable].max(initial=0):.0f} Hz; "
              f"{time.perf_counter() - start:.0f} s")
        print("  attenuation per measurable 10 Hz band (dB): " + ", ".join(
            f"{lo:.0f}-{hi:.0f}: {a:.1f}" for lo, hi, a, m in zip(bw.edges_hz[:-1], bw.edges_hz[1:], bw.attenuation_db,
                                                                   bw.measurable) if m))


if __name__ == "__main__":
    main()
