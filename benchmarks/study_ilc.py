"""Learning-control figures (issue 6): the 20-trial studies of configs/studies/ and the speed of
one learning update.

Run after `make campaign`: OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/study_ilc.py [NAME ...]
For each study: the coupled convergence factor (and where it peaks), e_RMS of trial 0 and of the last
trial on the true lengths (worst strut), the noise floor, and their ratios; the phase-lead cutoff and,
for per-strut contraction mapping, the ARMAX orders and fits; a study refused by the gate says so
(with its factor). The noise study and the long runs: study_ilc_noise.py, study_ilc_long.py.
Then the time of one update for 10 000 samples on 6 actuators for both laws (median of 5).
"""
from __future__ import annotations

import statistics
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PKMCTL = Path(sys.executable).parent / "pkmctl"
DEFAULT = [f"{task}_{law}_{loop}" for task in ("circle", "square") for law in ("pl", "cm")
           for loop in ("decentralised", "decentralised_ff", "centralised")] + [
    f"square_{law}_{loop}_circle_frf" for law in ("pl", "cm") for loop in ("decentralised_ff", "centralised")] + [
    *(f"square_pl_centralised_circle_frf_{v}" for v in ("qfilter", "cut30", "cut15", "gain05", "gain05_cut15"))] + [
    f"{task}_{law}_paper_per_strut{loop}" for task in ("circle", "square") for law in ("pl", "cm") for loop in ("", "_cf")]


def study(name: str) -> None:
    """Run one study with `pkmctl ilc-run` (its artefact in campaign/studies/) and print its figures."""
    path = ROOT / "configs/studies" / f"{name}.yaml"
    t0 = time.perf_counter()
    run = subprocess.run([str(PKMCTL), "ilc-run", str(path), "--quiet"], capture_output=True, text=True)
    if run.returncode != 0:
        print(f"{name}: refused: {run.stderr.strip()}")
        return
    with h5py.File(ROOT / "campaign/studies" / f"{name}.h5") as f:
        attrs, rms, floor = dict(f.attrs), f["e_rms_true"][()], f["noise_floor"][()]
        if "design/cutoffs" in f:
            cutoffs = f["design/cutoffs"][()]
            print(f"{name}: phase-lead cutoff {cutoffs.min():.2f}-{cutoffs.max():.2f} Hz, leads "
                  f"{f['design/leads'][()].astype(int).tolist()}")
        if "design/armax" in f:
            armax = f["design/armax"]
            print(f"{name}: ARMAX (na, nb, nc, delay) " + "; ".join(
                f"{tuple(int(v) for v in orders)} one-step {one:.1f} % simulation {sim:.1f} %" for orders, one, sim in
                zip(armax["orders"][()], armax["one_step_fit"][()], armax["simulation_fit"][()])))
    first, last, floor = 1e6 * rms[0].max(), 1e6 * rms[-1].max(), 1e6 * floor.max()
    print(f"{name}: factor {attrs['coupled_factor']:.3f} at {attrs['coupled_factor_freq_hz']:.1f} Hz (per strut alone "
          f"{attrs['per_strut_factor']:.3f}); e_RMS trial 0 {first:.1f} um, trial {len(rms) - 1} "
          f"{last:.1f} um, floor {floor:.1f} um: {last / floor:.2f} x floor, {last / first:.3f} x trial 0 "
          f"({time.perf_counter() - t0:.1f} s)", flush=True)


def update_speed() -> None:
    from pkmctl.control import frequency, ilc
    from pkmctl.control.laws.contraction_mapping import mimo_apply

    rng = np.random.default_rng(0)
    u, e = rng.standard_normal((10_000, 6)), rng.standard_normal((10_000, 6))
    f = np.linspace(1, 200, 200)
    g = 1 / (1 + 1j * f / 30)
    designs = [frequency.phase_lead_design(f, g, 1e-3)] * 6
    h = rng.standard_normal((6, 6, 300)) * 0.01
    weighting = ilc.ErrorWeighting(corner_hz=7.0, high_fraction=0.2, order=2, sample_time=1e-3)
    for label, step in (("phase lead", lambda: ilc.phase_lead_update(u, e, designs, 1e-3)),
                        ("contraction mapping (6 x 6 FIR, 300 taps)", lambda: u + 0.2 * mimo_apply(h, e, True)),
                        ("weighted contraction mapping (W, then the 6 x 6 FIR)",
                         lambda: u + 0.2 * mimo_apply(h, weighting.apply(e), True))):
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            step()
            times.append(time.perf_counter() - t0)
        print(f"one {label} update, 10 000 samples x 6: median {1e3 * statistics.median(times):.1f} ms")


if __name__ == "__main__":
    for name in sys.argv[1:] or DEFAULT:
        study(name)
    update_speed()
