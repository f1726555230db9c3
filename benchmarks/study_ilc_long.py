"""The long-term study of issue 6: 200 trials of each law on the circle (configs/studies/long_*.yaml).

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/study_ilc_long.py [--reuse] [NAME ...]
(without --reuse every study is run first with `pkmctl ilc-run`; with it, existing artefacts in
campaign/studies/ are read as they are).

Criterion: no block of 5 trials after convergence whose mean e_RMS exceeds the first such block's by
more than 5 %. Definitions:
- e_RMS of a trial: eq. 29 on the true strut lengths, summed over the six struts (the paper's);
- blocks: trials 5k .. 5k + 4, k = 0, 1, ...; B_k their mean e_RMS;
- convergence: the first block k_c whose successor no longer improves on it by more than the same
  5 % (B_{k_c + 1} > 0.95 B_{k_c}): from there on learning has no more than the tolerance to gain
  per block, so a later rise beyond 5 % is drift, not the end of a transient. The first block after
  convergence is k_c itself; every later block must satisfy B_k <= 1.05 B_{k_c}.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np


ROOT = Path(__file__).resolve().parents[1]
PKMCTL = Path(sys.executable).parent / "pkmctl"
BLOCK = 5
TOLERANCE = 0.05
DEFAULT = ["long_circle_pl", "long_circle_pl_qfilter", "long_circle_cm"]


def converged_block(blocks: np.ndarray, tolerance: float = TOLERANCE) -> int | None:
    """The first block whose successor is not below (1 - tolerance) times it (None if learning
    improves by more than the tolerance up to the last block)."""
    for k in range(len(blocks) - 1):
        if blocks[k + 1] > (1 - tolerance) * blocks[k]:
            return k
    return None


def study(name: str, reuse: bool) -> bool:
    target = ROOT / "campaign/studies" / f"{name}.h5"
    if not (reuse and target.exists()):
        subprocess.run([str(PKMCTL), "ilc-run", str(ROOT / "configs/studies" / f"{name}.yaml"), "--quiet"], check=True)
    with h5py.File(target) as f:
        rms = f["e_rms_true"][()].sum(axis=1)
        floor = float(f["noise_floor"][()].sum())
        law = str(f.attrs["law"])
    n_blocks = len(rms) // BLOCK
    blocks = rms[: n_blocks * BLOCK].reshape(n_blocks, BLOCK).mean(axis=1)
    k = converged_block(blocks)
    if k is None:
        print(f"{name} ({law}): {len(rms)} trials, not converged by the definition: FAIL")
        return False
    ratio = blocks[k:] / blocks[k]
    worst = int(np.argmax(ratio))
    ok = bool(ratio.max() <= 1 + TOLERANCE)
    print(f"{name} ({law}): {len(rms)} trials, e_RMS (sum of 6 struts) trial 0 {1e6 * rms[0]:.1f} um, "
          f"floor {1e6 * floor:.1f} um; converged at block {k} (trials {BLOCK * k}-{BLOCK * k + BLOCK - 1}, "
          f"mean {1e6 * blocks[k]:.1f} um = {blocks[k] / floor:.2f} x floor); worst later block {k + worst} "
          f"(trials {BLOCK * (k + worst)}-{BLOCK * (k + worst) + BLOCK - 1}) {1e6 * blocks[k + worst]:.1f} um = "
          f"{100 * (ratio[worst] - 1):+.1f} % (limit +{100 * TOLERANCE:g} %); last block "
          f"{1e6 * blocks[-1]:.1f} um: {'PASS' if ok else 'FAIL'}")
    every = " ".join(f"{1e6 * b:.1f}" for b in blocks)
    print(f"  block means (um): {every}")
    return ok


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--reuse"]
    results = {name: study(name, "--reuse" in sys.argv[1:]) for name in args or DEFAULT}
    print("criteria: " + ", ".join(f"{k} {'PASS' if v else 'FAIL'}" for k, v in results.items()))
