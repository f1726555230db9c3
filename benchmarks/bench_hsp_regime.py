"""The HSP's standard regime: 10 Hz at 25 mm peak to peak in heave and in surge, nominal specimen
(25 kg), every truth effect on, sensor noise on (issue 21's second judged figure: <= 1.5 mm RMS strut
error and phase <= 5 deg at 10 Hz with the velocity feedforward, <= 1.0 mm with the full one).

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_hsp_regime.py [--seeds 5]
     [--specimen KG]   (another specimen mass than the preset's 25 kg, 0 to 100)

The sine is faded in over 0.1 s and held for 10 periods; the figures are over the last 8 whole
periods of the hold: the RMS over all six struts of reference - true strut length, and the phase
(deg) and amplitude ratio of the true strut motion's 10 Hz component against the reference's
(the strut of the largest |phase|). Median over seeds (noise, random force). Controller variants:
P only, + pressure feedback, + velocity feedforward (the paper's), full (+ force and
compressibility), full + flow linearisation.
"""
from __future__ import annotations

import argparse
import statistics
from dataclasses import replace

import numpy as np

import pkmctl
from pkmctl.plant.simulate import RunSettings, simulate
from pkmctl.trajectory.vibration import vibration_sine

DIRECTIONS = {"heave": (0, 0, 1, 0, 0, 0), "surge": (1, 0, 0, 0, 0, 0)}
VARIANTS = {  # (pressure feedback, feedforward, flow linearisation)
    "P only": (False, "none", False),
    "P + pressure feedback": (True, "none", False),
    "+ velocity feedforward": (True, "velocity", False),
    "+ force and compressibility (full)": (True, "full", False),
    "full + flow linearisation": (True, "full", True),
}


def variant(machine, pressure: bool, feedforward: str, flow: bool):
    d = machine.controller.decoupled
    d = replace(d, pressure_gain=d.pressure_gain if pressure else 0.0, feedforward=feedforward, flow_linearisation=flow)
    return replace(machine, safety=None, controller=replace(machine.controller, decoupled=d))  # P alone would trip


def figures(run, trajectory, frequency: float = 10.0, skip_periods: int = 2):
    start, end = trajectory.excitation.window
    t = run.time
    window = (t >= start + skip_periods / frequency - 1e-9) & (t < end - 1e-9)
    e = run.reference_lengths[window] - run.true_lengths[window]
    rms = float(np.sqrt(np.mean(e**2)))
    basis = np.exp(-2j * np.pi * frequency * t[window])
    ref = basis @ (run.reference_lengths[window] - run.reference_lengths[window].mean(axis=0))
    true = basis @ (run.true_lengths[window] - run.true_lengths[window].mean(axis=0))
    ratio = true / ref
    phase = np.degrees(np.angle(ratio))
    moving = np.abs(ref) > 0.2 * np.abs(ref).max()  # struts that move (all in heave and surge)
    worst = int(np.argmax(np.where(moving, np.abs(phase), -1)))
    return rms, float(phase[worst]), float(np.abs(ratio[worst]))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--specimen", type=float, default=None, help="specimen mass kg (default: the preset's)")
    args = parser.parse_args()
    preset = pkmctl.load_preset("hsp")
    if args.specimen is not None:
        preset = preset.model_validate({**preset.model_dump(), "specimen": {**preset.specimen.model_dump(),
                                                                            "mass": args.specimen}})
    hsp = pkmctl.build_machine(preset)
    print(f"HSP, specimen {preset.specimen.mass:g} kg, every effect on, noise on; "
          f"median of {args.seeds} seeds")
    for name, direction in DIRECTIONS.items():
        spec = vibration_sine(hsp, direction=direction, peak_to_peak=0.025, frequency_hz=10.0, periods=10,
                              fade_time=0.1, rest_before=0.05, rest_after=0.05)
        trajectory = pkmctl.design_trajectory(hsp, spec).trajectory  # checked against every limit
        peak_rate = np.abs(trajectory.length_rates).max()
        print(f"\n{name}: 10 Hz, 25 mm peak to peak; strut rate up to {peak_rate:.3f} m/s")
        for label, settings in VARIANTS.items():
            machine = variant(hsp, *settings)
            rows = [figures(simulate(machine, trajectory, RunSettings(seed=s)), trajectory) for s in range(args.seeds)]
            rms, phase, ratio = (statistics.median(r[i] for r in rows) for i in range(3))
            print(f"  {label:38s} RMS strut error {rms * 1e3:6.3f} mm   phase {phase:+6.2f} deg   "
                  f"amplitude {ratio:6.4f}   (RMS per seed {', '.join(f'{r[0] * 1e3:.3f}' for r in rows)})")


if __name__ == "__main__":
    main()
