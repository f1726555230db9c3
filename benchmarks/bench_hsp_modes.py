"""The HSP's six modal frequencies at home: J^T K_h J against M, against the peaks of a simulated
response to small valve multisines (issue 21's first judged figure: within 5 %).

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_hsp_modes.py [--quick]

For each mode k (shape phi_k, twist coordinates, mass normalised), the valve commands get a
multisine r(t) along the strut pattern J phi_k (normalised to 1 on its largest strut) of amplitude
2e-3 per line, lines every 0.5 Hz from 10 to 200 Hz with Schroeder phases, while the controller
holds home. The response is the modal coordinate eta_k = phi_k^T M J^-1 (l - l_home) of the true
strut lengths; the peak of its rate's response |j omega eta_k / r| (the valve's flow integrates to
a position: the rate's response is flat below the resonance, so that its peak is the resonance's;
parabolic interpolation between lines) is the simulated modal frequency. The truth plant has every effect on (leg spread, bulk modulus spread, valve
frequency error, leakage, supply ripple, friction, random force) and its sensor noise; the
controller runs at a low position gain (10 1/s) and without pressure feedback, so that the loop
leaves the resonances where the mechanism and the oil put them (the nominal controller damps
them: its peaks are printed too, for information).
"""
from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

import pkmctl
from pkmctl.plant.hydraulic_analysis import modal_frequencies
from pkmctl.plant.simulate import Reference, RunSettings, simulate_closed_loop

RESOLUTION = 0.5  # Hz
BAND = (10.0, 200.0)  # Hz
AMPLITUDE = 2e-3  # normalised valve command per line


def hold_reference(machine, seconds: float) -> Reference:
    h = machine.controller.sample_time
    n = int(round(seconds / h))
    pose = np.repeat(machine.model.home_pose[None], n, axis=0)
    zero = np.zeros((n, 6))
    lengths = np.repeat(machine.home_lengths[None], n, axis=0)
    return Reference(np.arange(n) * h, pose, zero, zero, lengths, zero, zero)


def multisine(n: int, h: float, periods_settle: int) -> tuple[np.ndarray, np.ndarray]:
    """Schroeder multisine with lines every RESOLUTION Hz in BAND, length n samples; its lines."""
    lines = np.arange(int(BAND[0] / RESOLUTION), int(BAND[1] / RESOLUTION) + 1)
    k = np.arange(len(lines))
    phases = -np.pi * k * (k + 1) / len(lines)
    t = np.arange(n) * h
    r = np.zeros(n)
    for line, phase in zip(lines, phases):
        r += np.cos(2 * np.pi * line * RESOLUTION * t + phase)
    return AMPLITUDE * r, lines


def peak(freq: np.ndarray, mag: np.ndarray) -> float:
    i = int(np.argmax(mag))
    if 0 < i < len(mag) - 1:
        a, b, c = np.log(mag[i - 1:i + 2])
        shift = 0.5 * (a - c) / (a - 2 * b + c)
        return float(freq[i] + shift * (freq[1] - freq[0]))
    return float(freq[i])


def response_peaks(machine, modes, settle: int, average: int, seed: int) -> np.ndarray:
    h = machine.controller.sample_time
    period = int(round(1 / (RESOLUTION * h)))
    n = period * (settle + average)
    ref = hold_reference(machine, n * h)
    r, lines = multisine(n, h, settle)
    jinv = np.linalg.inv(modes.jacobian)
    found = []
    for k in range(6):
        pattern = modes.jacobian @ modes.shapes[:, k]
        pattern /= np.abs(pattern).max()
        run = simulate_closed_loop(machine, ref, RunSettings(seed=seed + k), command_excitation=r[:, None] * pattern)
        eta = (run.true_lengths - machine.home_lengths) @ (modes.shapes[:, k] @ modes.mass @ jinv)
        cut = slice(settle * period, n)
        y = np.fft.rfft(eta[cut].reshape(average, period).mean(axis=0))
        u = np.fft.rfft(r[cut].reshape(average, period).mean(axis=0))
        gain = np.abs(y[lines] / u[lines]) * lines  # the rate's response, up to a constant
        found.append(peak(lines * RESOLUTION, gain))
    return np.array(found)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="fewer periods averaged")
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    hsp = replace(pkmctl.build_machine(pkmctl.load_preset("hsp")), safety=None)  # a low-gain loop's path error would trip
    modes = modal_frequencies(hsp)
    print("modal frequencies J^T K_h J vs M (nominal machine at home), Hz:", np.round(modes.frequencies, 2).tolist())
    low = replace(hsp, controller=replace(hsp.controller, decoupled=replace(
        hsp.controller.decoupled, position_gain=10.0, pressure_gain=0.0, feedforward="none")))
    settle, average = (1, 2) if args.quick else (1, 4)
    runs = np.array([response_peaks(low, modes, settle, average, 100 * s) for s in range(args.seeds)])
    median = np.median(runs, axis=0)
    error = median / modes.frequencies - 1
    print(f"simulated peaks (every effect on, noise on; P 10 1/s, no pressure feedback), median of {args.seeds} "
          "seeds, Hz:", np.round(median, 2).tolist())
    print("per seed:", np.round(runs, 2).tolist())
    print("relative difference, %:", np.round(100 * error, 2).tolist(),
          "-> within 5 %" if np.all(np.abs(error) < 0.05) else "-> NOT within 5 %")
    quiet = hsp.with_effects({name: False for name in hsp.effects}).with_noise_level(0.0)
    low_quiet = replace(quiet, controller=low.controller)
    exact = response_peaks(low_quiet, modes, settle, average, 0)
    print("same, every effect off and no noise, Hz:", np.round(exact, 2).tolist(),
          "difference %:", np.round(100 * (exact / modes.frequencies - 1), 2).tolist())
    nominal = response_peaks(replace(hsp, controller=replace(hsp.controller, decoupled=replace(
        hsp.controller.decoupled, feedforward="none"))), modes, settle, average, 0)
    print("with the nominal controller (P 115 1/s, pressure feedback; damped peaks), Hz:", np.round(nominal, 2).tolist())


if __name__ == "__main__":
    main()
