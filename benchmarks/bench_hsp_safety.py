"""The HSP's safety functions over seeds (docs/safety.md, figures).

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_hsp_safety.py [--seeds 10]
Prints: for the standard regime (10 Hz, 25 mm peak to peak, 10 periods) in heave and in surge and a
road profile (configs/hsp/road.yaml: a flat acceleration PSD over 1-50 Hz in heave, roll and pitch, 2 periods of 1
s), every effect and the noise on, per seed: whether a monitor tripped and the largest strut path
error against its threshold; then each fault of tests/test_safety.py injected at 0.3 s of the heave
regime: the monitor, the time from the fault to the trip, the stop's duration and whether it
completed, median and range over the seeds.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import pkmctl
from pkmctl.config import FaultsConfig
from pkmctl.plant.simulate import RunSettings, simulate

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from helpers import hsp_road_spec  # noqa: E402

FAULT_TIME = 0.3
FAULTS = {
    "stuck valve (strut 2, half open, 50 ms)": {"stuck_valve": {"strut": 2, "time": FAULT_TIME}},
    "supply drop (to 80 bar in 10 ms)": {"supply_drop": {"time": FAULT_TIME}},
    "sensor dropout (strut 3, 10 ms)": {"sensor": {"strut": 3, "time": FAULT_TIME}},
    "frozen sensor (strut 3, 20 ms)": {"sensor": {"strut": 3, "time": FAULT_TIME, "mode": "frozen", "duration": 0.02}},
    "broken hose (strut 4, chamber B)": {"broken_hose": {"strut": 4, "time": FAULT_TIME, "chamber": "B"}},
    "broken hose (strut 4, chamber A)": {"broken_hose": {"strut": 4, "time": FAULT_TIME, "chamber": "A"}},
}


def regime(hsp, direction):
    spec = pkmctl.vibration_sine(hsp, direction=direction, peak_to_peak=0.025, frequency_hz=10.0, periods=10,
                                 fade_time=0.1, rest_before=0.05, rest_after=0.05)
    return pkmctl.design_trajectory(hsp, spec).trajectory


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=10)
    args = parser.parse_args()
    hsp = pkmctl.build_machine(pkmctl.load_preset("hsp"))
    threshold = hsp.safety.strut_path_error
    heave = regime(hsp, (0, 0, 1, 0, 0, 0))
    motions = {"heave": lambda seed: heave, "surge": lambda seed, t=regime(hsp, (1, 0, 0, 0, 0, 0)): t,
               "road": lambda seed: pkmctl.design_trajectory(hsp, hsp_road_spec(seed, periods=2)).trajectory}
    print(f"no faults, {args.seeds} seeds; strut path error threshold {1e3 * threshold:.1f} mm")
    for name, motion in motions.items():
        trips, worst = 0, []
        for seed in range(args.seeds):
            run = simulate(hsp, motion(seed), RunSettings(seed=seed))
            trips += run.trip is not None
            worst.append(np.abs(run.reference_lengths - run.measured_lengths).max())
        print(f"  {name}: {trips} trips; largest strut path error {1e3 * max(worst):.2f} mm "
              f"(median over seeds {1e3 * np.median(worst):.2f} mm)")
    print(f"faults at {FAULT_TIME} s of the heave regime, {args.seeds} seeds (fault to trip; trip to the stop's end)")
    for name, fault in FAULTS.items():
        monitors, latency, duration, complete = set(), [], [], 0
        for seed in range(args.seeds):
            trip = simulate(hsp, heave, RunSettings(seed=seed, faults=FaultsConfig(**fault))).trip
            monitors.add(trip.monitor)
            latency.append(trip.time - FAULT_TIME)
            duration.append(trip.end_time - trip.time)
            complete += trip.stop_complete
        print(f"  {name}: {'/'.join(sorted(monitors))}; trip after {1e3 * np.median(latency):.1f} ms "
              f"({1e3 * min(latency):.1f}-{1e3 * max(latency):.1f}); stop {np.median(duration):.3f} s "
              f"({min(duration):.3f}-{max(duration):.3f}), complete in {complete}/{args.seeds} "
              f"(limit {hsp.safety.time_limit:g} s)")


if __name__ == "__main__":
    main()
