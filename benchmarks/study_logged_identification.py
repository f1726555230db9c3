"""Honest uncertainty of identification from logged data (issue 17): the zero-phase route, no
trajectory artefact, parallel filtering, the covariance of block-summed scores.

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/study_logged_identification.py [SEEDS] [BLOCK|auto] [NOISE_LEVEL]
For each seed: the campaign's excitation and validation circle simulated with the plant reduced to
the identification model (every unmodelled effect off, the Coulomb friction on; so the true base
parameters are the nominal ones), nominal sensor noise, a new noise seed; then
`pkmctl.identify` of the measurements alone (zero-phase route). Printed: the share of base parameters within 3 and
2 sigma of the truth over all parameter-seed pairs and per seed, the largest |z|, the RMS of z
(1 for honest sigmas), and the largest validation residual while moving (N). BLOCK (optional) forces
the samples per block of summed scores instead of the automatic 1 / (4 fc T), for comparison;
NOISE_LEVEL (default 1) scales the simulated sensor noise (identify still assumes the preset's):
a bias that grows in sigmas as the noise falls is the method's, one that falls is the noise's.
"""
from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from ruamel.yaml import YAML

import pkmctl.identification.stage as stage
from pkmctl.config import DerivativeConfig
from pkmctl.configio import load_config
from pkmctl.identification.regressor import ModelStructure, standard_parameters
from pkmctl.plant.simulate import EFFECTS
from pkmctl.layouts.measurement import read_measurement
from pkmctl.config import MachinePreset
from pkmctl.presets import build_machine

ROOT = Path(__file__).resolve().parents[1]
PKMCTL = Path(sys.executable).with_name("pkmctl")
MODEL_ONLY = {name: name == "coulomb" for name in EFFECTS}
MOTIONS = ("excitation", "validation_circle")


def dump(path: Path, data: dict) -> None:
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    with path.open("w", encoding="utf-8") as stream:
        yaml.dump(data, stream)


def pkmctl(folder: Path, *args: str) -> None:
    subprocess.run([str(PKMCTL), *args, "-q"], cwd=folder, check=True)


def one_seed(folder: Path, seed: int, noise_level: float = 1.0) -> tuple[np.ndarray, float, tuple[str, ...]]:
    """z = (estimate - truth) / std of every base parameter, the largest moving residual (N), the names."""
    for name in MOTIONS:
        dump(folder / f"sim_{name}.yaml", {"machine": "palida.yaml", "trajectory": f"{name}.h5", "seed": seed,
                                           "nominal_feedforward": True, "effects": MODEL_ONLY,
                                           "noise_level": noise_level})
        pkmctl(folder, "simulate", f"sim_{name}.yaml", "-o", f"{name}_run.h5")
    machine = build_machine(load_config(folder / "palida.yaml", MachinePreset))
    fitted, circle = (stage.LoggedRun(name, read_measurement(folder / f"{name}_run.h5", machine)) for name in MOTIONS)
    result = stage.identify(machine, [fitted], [circle], derivatives=DerivativeConfig(route="zero_phase"))
    estimate, base = result.estimate, result.base
    truth = base.from_standard(standard_parameters(machine.model, ModelStructure()))
    residual = max(row["rms_residual_moving_N"] for row in result.validation_table)
    return (estimate.params - truth) / estimate.std, float(residual), base.names


def main(seeds: int, block: int | None, noise_level: float) -> None:
    if block is not None:
        stage.score_block = lambda motions: block
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "palida.yaml").write_text((ROOT / "configs/machines/palida.yaml").read_text())
        for name in MOTIONS:
            spec = YAML(typ="safe").load(ROOT / f"configs/campaign/{name}.yaml")["trajectory"]
            dump(folder / f"{name}.yaml", {"machine": "palida.yaml", "trajectory": spec})
            pkmctl(folder, "design-trajectory", f"{name}.yaml", "-o", f"{name}.h5")
        zs, residuals = [], []
        for seed in range(1, seeds + 1):
            z, residual, names = one_seed(folder, seed, noise_level)
            zs.append(z)
            residuals.append(residual)
            print(f"seed {seed}: within 3 sigma {np.mean(np.abs(z) <= 3):.0%}, max |z| {np.abs(z).max():.2f}, "
                  f"RMS z {np.sqrt(np.mean(z**2)):.2f}, moving residual {residual:.3f} N", flush=True)
    per_seed = np.array(zs)  # (seeds, parameters)
    worst = np.argsort(-np.abs(per_seed.mean(axis=0)))[:5]
    print("largest mean z over the seeds (a bias the covariance cannot hold): "
          + ", ".join(f"{names[j]} {per_seed[:, j].mean():+.2f} (spread {per_seed[:, j].std():.2f})" for j in worst))
    z = per_seed.ravel()
    print(f"all {seeds} seeds, block {block or 'automatic'}: within 3 sigma {np.mean(np.abs(z) <= 3):.1%} "
          f"(2 sigma {np.mean(np.abs(z) <= 2):.1%}), max |z| {np.abs(z).max():.2f}, RMS z {np.sqrt(np.mean(z**2)):.2f}, "
          f"largest moving residual {max(residuals):.3f} N")


if __name__ == "__main__":
    args = sys.argv[1:]
    main(int(args[0]) if args else 8, int(args[1]) if len(args) > 1 and args[1] != "auto" else None,
         float(args[2]) if len(args) > 2 else 1.0)
