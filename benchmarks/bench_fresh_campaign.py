"""`make campaign` as the README's quick start has a user type it, on a fresh clone (issue 25): the
environment is made first and timed apart; then, per run, the campaign folder and numba's on-disk
cache are removed (its cold compile included, nothing precomputed) and `make campaign` is timed;
the median of the runs is printed with each stage's own times from the last run.

Run: .venv/bin/python benchmarks/bench_fresh_campaign.py [--runs 3] [--commit HEAD]
"""
from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def clear_numba_cache(repo: Path) -> None:
    for pattern in ("*.nbi", "*.nbc"):
        for path in (repo / "pkmctl").rglob(pattern):
            path.unlink()


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--commit", default="HEAD")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        repo = Path(scratch) / "pkmctl"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(repo)], check=True)
        subprocess.run(["git", "-C", str(repo), "checkout", "-q", args.commit], check=True)
        t0 = time.perf_counter()
        subprocess.run(["make", "-C", str(repo), ".venv/.installed"], check=True, capture_output=True)
        print(f"environment made in {time.perf_counter() - t0:.0f} s (not counted below)")
        walls, log = [], ""
        for run in range(args.runs):
            subprocess.run(["rm", "-rf", str(repo / "campaign")], check=True)
            clear_numba_cache(repo)
            t0 = time.perf_counter()
            done = subprocess.run(["make", "-C", str(repo), "campaign"], capture_output=True, text=True)
            walls.append(time.perf_counter() - t0)
            if done.returncode != 0:
                raise SystemExit(f"make campaign failed:\n{done.stdout}\n{done.stderr}")
            log = done.stderr
            print(f"run {run + 1}: make campaign from clean, numba's cache cold: {walls[-1]:.1f} s")
        print(f"median of {args.runs}: {statistics.median(walls):.1f} s")
        print("the last run's stages (each command's own time, from its last line):")
        for line in log.splitlines():
            made = re.search(r"wrote (\S+) in ([\d.]+) s", line)
            if made:
                print(f"  {made.group(2):>6s} s  {made.group(1)}")


if __name__ == "__main__":
    main()
