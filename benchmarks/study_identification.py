"""Honest uncertainty of identification (issue 3, judged figure (c)), and the residuals of the
identified model with every plant effect on.

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/study_identification.py [SEEDS]
Part 1: the plant reduced to the identification model (every unmodelled effect off, the Coulomb
friction on), nominal sensor noise, the campaign's excitation; for each seed a new simulation and
`pkmctl.identify` with its defaults (forward kinematics of the Hall readings, Fourier derivatives,
the Coulomb exclusion, instrumental variables from the logged reference, the HAC covariance): coverage of the true base parameters by the reported 3-sigma intervals, and
the RMS of (estimate - truth) / sigma over all parameter-seed pairs. Also the classical i.i.d.
standard deviations for comparison.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import pkmctl
from pkmctl.config import DesignTrajectoryConfig
from pkmctl.configio import load_config
from pkmctl.identification.regressor import standard_parameters
from pkmctl.identification.stage import identification_basis
from pkmctl.plant.simulate import EFFECTS

ROOT = Path(__file__).resolve().parents[1]
MODEL_ONLY = {name: name == "coulomb" for name in EFFECTS}


def one_seed(machine, record, basis, seed: int, hac_bandwidth=None):
    """The estimate of one run of the plant reduced to the model, nominal noise, noise seed `seed`."""
    result = pkmctl.simulate(machine, record, pkmctl.RunSettings(seed=seed), feedforward=record.nominal_forces,
                             effects=MODEL_ONLY, noise_level=1.0)
    run = pkmctl.LoggedRun(f"seed {seed}", pkmctl.MeasurementRecord.from_simulation(result), record.excitation)
    return pkmctl.identify(machine, [run], estimator=pkmctl.EstimatorConfig(hac_bandwidth=hac_bandwidth),
                           basis=basis).estimate


def main() -> None:
    seeds = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    machine = pkmctl.build_machine(pkmctl.load_preset("palida"))
    basis = identification_basis(machine)
    truth = basis.from_standard(standard_parameters(machine.model, basis.structure))
    spec = load_config(ROOT / "configs/campaign/excitation.yaml", DesignTrajectoryConfig, overrides={"machine": "x"})
    record = pkmctl.design_trajectory(machine, spec.trajectory).trajectory
    z_hac, z_iid, rel_std = [], [], []
    for seed in range(seeds):
        est = one_seed(machine, record, basis, seed)
        iid = one_seed(machine, record, basis, seed, hac_bandwidth=0)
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
