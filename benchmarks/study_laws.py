"""The learning laws side by side (issue 16): for each study artefact named (default: the circle and
the square under PD alone, each law, and norm-optimal at sensor-noise levels 0, 1 and 4), e_RMS of
trial 0 and of the last trial (worst strut, true lengths) against the noise floor, the first trial
within 1.5 x the floor, and the coupled gate factor.

Run after the studies (`pkmctl ilc-run configs/studies/<name>.yaml` for each name below):
    .venv/bin/python benchmarks/study_laws.py [NAME ...]
"""
from __future__ import annotations

import sys
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = [f"{task}_{law}_decentralised" for task in ("circle", "square") for law in ("pl", "cm", "no")] + [
    f"noise_{level}_circle_no_pd" for level in ("0", "1", "4")]
WITHIN = 1.5  # "converged": the worst strut's e_RMS within this factor of the noise floor


def summary(name: str) -> str:
    with h5py.File(ROOT / "campaign/studies" / f"{name}.h5") as f:
        e_rms = f["e_rms_true"][()].max(axis=1)
        floor = float(f["noise_floor"][()].max())
        law, factor = str(f.attrs["law"]), float(f.attrs["coupled_factor"])
    within = np.flatnonzero(e_rms <= WITHIN * floor)
    first = f"trial {within[0]}" if within.size else "never"
    return (f"{name} ({law}): e_RMS trial 0 {1e6 * e_rms[0]:.1f} um, trial {len(e_rms) - 1} {1e6 * e_rms[-1]:.2f} um "
            f"= {e_rms[-1] / floor:.2f} x floor {1e6 * floor:.2f} um; within {WITHIN:g} x floor from {first}; "
            f"gate factor {factor:.3f}")


if __name__ == "__main__":
    for study in sys.argv[1:] or DEFAULT:
        print(summary(study))
