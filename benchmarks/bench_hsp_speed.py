"""Speed of the HSP's closed loop: the full hexapod with hydraulics at 5 kHz, every truth effect on,
sensor noise on (issue 21's third judged figure: at least 5x real time).

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_hsp_speed.py [--runs 5]

Prints the first run (compile or cache load), then the median of `runs` runs of 10 s of the
standard regime in heave (10 Hz, 25 mm peak to peak), its real-time factor and sub-steps per sample.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import pkmctl
from pkmctl.plant.simulate import RunSettings, simulate
from pkmctl.trajectory.vibration import vibration_sine


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    hsp = pkmctl.build_machine(pkmctl.load_preset("hsp"))
    spec = vibration_sine(hsp, direction=(0, 0, 1, 0, 0, 0), peak_to_peak=0.025, frequency_hz=10.0, periods=100,
                          fade_time=0.1, rest_before=0.0, rest_after=0.0)
    trajectory = pkmctl.design_trajectory(hsp, spec).trajectory
    duration = trajectory.time[-1]
    t0 = time.perf_counter()
    simulate(hsp, trajectory, RunSettings(seed=0))
    print(f"first run incl. compile or cache load: {time.perf_counter() - t0:.2f} s")
    times = []
    for seed in range(args.runs):
        t0 = time.perf_counter()
        run = simulate(hsp, trajectory, RunSettings(seed=seed))
        times.append(time.perf_counter() - t0)
    median = statistics.median(times)
    print(f"HSP closed loop, {duration:.2f} s at 5 kHz ({len(trajectory.time)} samples), every effect on: "
          f"median {median:.3f} s of {args.runs} -> {duration / median:.1f}x real time "
          f"(runs {', '.join(f'{t:.3f}' for t in times)} s); sub-steps per sample {np.mean(run.substeps):.2f}")


if __name__ == "__main__":
    main()
