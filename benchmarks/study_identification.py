"""Honest uncertainty of identification (issue 3, judged figure (c)), and the residuals of the
identified model with every plant effect on.

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/study_identification.py [SEEDS]
Part 1: the plant reduced to the identification model (every unmodelled effect off, the Coulomb
friction on), nominal sensor noise, the campaign's excitation; for each seed a new simulation and
the whole route (forward kinematics of the Hall readings, Fourier derivatives, least squares with
the HAC covariance): coverage of the true base parameters by the reported 3-sigma intervals, and
the RMS of (estimate - truth) / sigma over all parameter-seed pairs. Also the classical i.i.d.
standard deviations for comparison.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from ruamel.yaml import YAML

from pkmctl.config import MachinePreset
from pkmctl.configio import load_config
from pkmctl.identification.base import base_parameters
from pkmctl.identification.estimation import fit
from pkmctl.identification.motion import estimate_motion
from pkmctl.identification.regressor import ModelStructure, regressor, standard_parameters
from pkmctl.machine.model import nominal_model
from pkmctl.machine.motion import strut_motion
from pkmctl.plant.simulate import EFFECTS, Reference, RunSettings, effective_preset, simulate_closed_loop
from pkmctl.records import FourierExcitation
from pkmctl.trajectory import generate, parse_trajectory_spec, periodic_window

ROOT = Path(__file__).resolve().parents[1]
MODEL_ONLY = {name: name == "coulomb" for name in EFFECTS}
MIN_SPEED = 0.02  # m/s, the identify default


def excitation(preset: MachinePreset):
    spec = parse_trajectory_spec(YAML(typ="safe").load(ROOT / "configs/campaign/excitation.yaml")["trajectory"])
    record = strut_motion(preset, generate(spec))
    ref = Reference(record.time, record.pose, record.twist, record.twist_dot, record.lengths,
                    record.length_rates, record.nominal_forces)
    return ref, FourierExcitation(spec.fundamental_hz, spec.n_harmonics, periodic_window(spec))


def one_seed(preset, plant, ref, ex, base, seed: int, hac_bandwidth=None):
    model = nominal_model(preset)
    res = simulate_closed_loop(plant, ref, RunSettings(seed=seed))
    motion = estimate_motion(model, res.time, res.measured_lengths, res.measured_forces, "fourier", excitation=ex)
    a_base = base.base_regressor(regressor(model, base.structure, motion.pose, motion.twist, motion.twist_dot))
    keep = (np.abs(motion.rates) > MIN_SPEED).all(axis=1)
    return fit(a_base[keep], motion.forces[keep], names=base.names, hac_bandwidth=hac_bandwidth)


def main() -> None:
    seeds = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    preset = load_config(ROOT / "configs/machines/palida.yaml", MachinePreset)
    model = nominal_model(preset)
    base = base_parameters(model, preset.limits, ModelStructure())
    truth = base.from_standard(standard_parameters(model, ModelStructure()))
    ref, ex = excitation(preset)
    plant = effective_preset(preset, MODEL_ONLY, 1.0)
    z_hac, z_iid, rel_std = [], [], []
    for seed in range(seeds):
        est = one_seed(preset, plant, ref, ex, base, seed)
        iid = one_seed(preset, plant, ref, ex, base, seed, hac_bandwidth=0)
        z_hac.append((est.params - truth) / est.std)
        z_iid.append((iid.params - truth) / iid.std)
        rel_std.append(np.median(est.relative_std[np.isfinite(est.relative_std)]))
        print(f"seed {seed}: max |z| {np.abs(z_hac[-1]).max():.2f}, HAC bandwidth {est.hac_bandwidth}, "
              f"condition number {est.condition_number:.1f}", flush=True)
    for label, z in (("HAC (Newey-West) covariance", np.array(z_hac)), ("classical i.i.d. covariance", np.array(z_iid))):
        print(f"{label}: {z.size} parameter-seed pairs, truth inside 3 sigma for {100 * np.mean(np.abs(z) <= 3):.1f} %, "
              f"RMS of (estimate - truth)/sigma {np.sqrt(np.mean(z**2)):.2f}")
    print(f"median relative std of the base parameters: {np.median(rel_std):.3f}")


if __name__ == "__main__":
    main()
