"""The HSP's decoupled axis controller, linearised (pkmctl.plant.hydraulic_analysis.axis_loop):
its margins for the preset's gains and around them, the tuning table of docs/hsp.md.

Run: .venv/bin/python benchmarks/bench_hsp_axis.py

One cylinder with the smallest diagonal element of the strut-space mass matrix at home (and, for
comparison, the one-axis model's 30 kg), at mid stroke and the mean pressure, valve second order,
one sample of delay and the zero-order hold at 5 kHz, high-passed pressure feedback, position gain.
Prints the sensitivity peak |S|, the closed-loop peak |T|, the gain crossover and phase margin,
and from the closed-loop poles (the delay as a Pade approximant) whether the loop is stable and
the least damping ratio of its oscillatory poles: the peaks alone cannot tell an unstable loop.
"""
from __future__ import annotations

from dataclasses import replace

import pkmctl
from pkmctl.plant.hydraulic_analysis import axis_loop


def with_gains(machine, pressure_gain: float, position_gain: float, sample_time: float | None = None):
    d = replace(machine.controller.decoupled, pressure_gain=pressure_gain, position_gain=position_gain)
    controller = replace(machine.controller, decoupled=d)
    if sample_time is not None:
        controller = replace(controller, sample_time=sample_time)
    return replace(machine, controller=controller)


def main() -> None:
    hsp = pkmctl.build_machine(pkmctl.load_preset("hsp"))
    d = hsp.controller.decoupled
    nominal = axis_loop(hsp)
    print(f"preset: position gain {d.position_gain:g} 1/s, pressure gain {d.pressure_gain * 1e5:g} per bar, "
          f"high-pass {d.pressure_highpass_hz:g} Hz, delay {d.delay_samples} sample(s) at "
          f"{1 / hsp.controller.sample_time:g} Hz; axis hydraulic frequency {nominal.hydraulic_hz:.1f} Hz")
    print(f"{'per bar':>8} {'1/s':>6} {'|S|max':>7} {'|T|max':>7} {'crossover Hz':>13} {'PM deg':>7} "
          f"{'stable':>7} {'least damping':>14}")
    for kp in (0.0, 0.001, 0.002, 0.003, 0.004):
        for kx in (60.0, 115.0, 150.0):
            a = axis_loop(with_gains(hsp, kp / 1e5, kx))
            print(f"{kp:8.3f} {kx:6.0f} {a.sensitivity_peak:7.2f} {a.closed_loop_peak:7.2f} {a.crossover_hz:13.1f} "
                  f"{a.phase_margin_deg:7.1f} {str(a.stable):>7} {a.least_damping:14.3f}")
    one_axis = axis_loop(hsp, axis_mass=30.0)
    print(f"30 kg axis ({one_axis.hydraulic_hz:.1f} Hz): |S|max {one_axis.sensitivity_peak:.2f}, "
          f"|T|max {one_axis.closed_loop_peak:.2f}, phase margin {one_axis.phase_margin_deg:.1f} deg, "
          f"least damping {one_axis.least_damping:.3f}")
    slow = axis_loop(with_gains(hsp, d.pressure_gain, d.position_gain, sample_time=5e-4))
    print(f"at 2 kHz instead: |S|max {slow.sensitivity_peak:.2f}, |T|max {slow.closed_loop_peak:.2f}, "
          f"phase margin {slow.phase_margin_deg:.1f} deg, least damping {slow.least_damping:.3f}")


if __name__ == "__main__":
    main()
