"""Feedforward from the identified actuator model on the HSP's standard regime (issue 23, part 5):
10 Hz at 25 mm peak to peak in heave and in surge, every truth effect on, nominal noise; the cylinders
identified from the multisine and the blocked-piston test of the same seed.

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_hsp_actuator_feedforward.py [--seeds 3]

Variants: the decoupled controller's own full feedforward (nominal numbers: no-load flow gain,
compressibility at the mean pressure and mid stroke); `pkmctl.control.hydraulic_feedforward.
actuator_feedforward` (the identified chamber equations and valve inverted) in its place; the same
inversion with the preset's nominal parameters (what the identification adds). Figures as
benchmarks/bench_hsp_regime.py: RMS over the six struts of reference minus true length over the
last 8 periods, the 10 Hz phase and amplitude of the strut of the largest phase among those that
move; median over seeds.
"""
from __future__ import annotations

import argparse
import statistics
from dataclasses import replace
from pathlib import Path

import numpy as np

import pkmctl
from pkmctl.configio import load_config
from pkmctl.config import DesignTrajectoryConfig
from pkmctl.control.hydraulic_feedforward import actuator_feedforward
from pkmctl.layouts.measurement import HydraulicRecord
from pkmctl.plant.simulate import RunSettings, decoupled_axis_law, simulate, simulate_closed_loop, trajectory_reference

from bench_hsp_regime import DIRECTIONS, figures

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "hsp"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    machine = pkmctl.build_machine(pkmctl.load_preset("hsp"))
    act = machine.actuator
    config = load_config(CONFIGS / "identification_multisine.yaml", DesignTrajectoryConfig)
    multisine = pkmctl.design_trajectory(machine, config.trajectory).trajectory
    results: dict[tuple[str, str], list] = {}
    for seed in range(args.seeds):
        run = simulate(machine, multisine, RunSettings(seed=seed))
        blocked = pkmctl.blocked_piston_test(machine, pkmctl.BlockedPistonConfig(seed=seed))
        identified = pkmctl.identify_actuators(machine, [HydraulicRecord.from_simulation(run), blocked])
        nominal = replace(identified, flow_gain=np.full(6, act.flow_gain), bulk_modulus=np.full(6, act.bulk_modulus),
                          valve_frequency_hz=np.full(6, act.valve_frequency_hz),
                          internal_leakage=np.full(6, act.internal_leakage))
        for name, direction in DIRECTIONS.items():
            sine = pkmctl.design_trajectory(machine, pkmctl.vibration_sine(
                machine, direction=direction, peak_to_peak=0.025, frequency_hz=10.0, periods=10)).trajectory
            ref = trajectory_reference(machine, sine)
            own = decoupled_axis_law(machine, ref).command_ff
            for label, excitation in (("controller's full feedforward (nominal)", None),
                                      ("identified actuator model", actuator_feedforward(machine, identified, ref) - own),
                                      ("same inversion, nominal parameters", actuator_feedforward(machine, nominal, ref) - own)):
                out = simulate_closed_loop(machine, ref, RunSettings(seed=100 + seed), command_excitation=excitation)
                results.setdefault((name, label), []).append(figures(out, sine))
        print(f"seed {seed} done", flush=True)
    print(f"\n{'direction':9s} {'feedforward':42s} {'RMS strut error':>16s} {'phase':>9s} {'amplitude':>10s}")
    for (name, label), rows in results.items():
        rms, phase, amplitude = (statistics.median(r[k] for r in rows) for k in range(3))
        print(f"{name:9s} {label:42s} {1e3 * rms:13.3f} mm {phase:+8.2f}  {amplitude:9.3f}")


if __name__ == "__main__":
    main()
