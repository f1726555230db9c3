"""What the safe write and read paths of artefacts cost.

- write: `atomic_h5` (built in memory, one plain write, fsync, rename) against a plain h5py write of
  the same datasets to a file, for an ilc-sized artefact (three (trials, N, 6) float arrays);
- open: `open_artefact` (header, schema, the self-containment check over every link and dataset)
  against a bare `h5py.File` open, on the golden report's figure_data.h5 (the artefact with the most
  datasets), reading every dataset.

Median of 7 runs each. Run: .venv/bin/python benchmarks/bench_artefact_io.py [--trials 40 --samples 6800]
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from pkmctl.artefacts import Provenance, atomic_h5, open_artefact
from pkmctl.config import SimulateConfig

ROOT = Path(__file__).resolve().parents[1]
FIGURE_DATA = ROOT / "data/golden/campaign/report/figure_data.h5"
RUNS = 7


def median_time(action) -> float:
    times = []
    for _ in range(RUNS):
        start = time.perf_counter()
        action()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=40)
    parser.add_argument("--samples", type=int, default=6800)
    args = parser.parse_args()
    rng = np.random.default_rng(1)
    arrays = {name: rng.normal(size=(args.trials, args.samples, 6)) for name in ("a", "b", "c")}
    size_mb = sum(a.nbytes for a in arrays.values()) / 1e6
    provenance = Provenance.from_config(SimulateConfig(machine="m.yaml", trajectory="t.h5", seed=0))
    with tempfile.TemporaryDirectory() as folder:
        target = Path(folder) / "out.h5"

        def safe() -> None:
            with atomic_h5(target, "ilc", ["pkmctl", "bench"], provenance) as out:
                for name, array in arrays.items():
                    out.dataset(f"trials/{name}", array, "m")

        def plain() -> None:
            with h5py.File(Path(folder) / "plain.h5", "w") as f:
                for name, array in arrays.items():
                    f.create_dataset(f"trials/{name}", data=array, fletcher32=True, track_times=False)

        write_safe, write_plain = median_time(safe), median_time(plain)

    def read_safe() -> None:
        with open_artefact(FIGURE_DATA, "report") as f:
            f.visititems(lambda _n, item: item[()] if isinstance(item, h5py.Dataset) else None)

    def read_plain() -> None:
        with h5py.File(FIGURE_DATA, "r") as f:
            f.visititems(lambda _n, item: item[()] if isinstance(item, h5py.Dataset) else None)

    open_safe, open_plain = median_time(read_safe), median_time(read_plain)
    print(f"write {size_mb:.0f} MB: atomic_h5 {1e3 * write_safe:.0f} ms, plain h5py {1e3 * write_plain:.0f} ms "
          f"(ratio {write_safe / write_plain:.2f})")
    print(f"open and read figure_data.h5: open_artefact {1e3 * open_safe:.1f} ms, plain h5py "
          f"{1e3 * open_plain:.1f} ms (ratio {open_safe / open_plain:.2f})")


if __name__ == "__main__":
    main()
