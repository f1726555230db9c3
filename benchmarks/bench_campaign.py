"""The whole campaign, timed and repeated (issue 7): `pkmctl init` two scratch campaigns, run
`make -j2 campaign` in each from clean (the environment exists already), report the wall time of
the whole and the time of every command grouped by stage, then compare every artefact of the two
runs with `pkmctl diff` (exact: --rtol 0), and check that a second `make` does no work.

Run: .venv/bin/python benchmarks/bench_campaign.py [--jobs 2] [--runs 2]
"""
from __future__ import annotations

import argparse
import collections
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PKMCTL = Path(sys.executable).parent / "pkmctl"
ENV = dict(os.environ, OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")


def campaign(folder: Path, jobs: int) -> tuple[float, dict[str, list[float]]]:
    """Run the campaign in a new folder; the wall time and the seconds of each command by stage."""
    subprocess.run([str(PKMCTL), "init", str(folder), "--quiet"], check=True, env=ENV)
    log = folder / "times.log"
    wrapper = f"/usr/bin/time -a -o {shlex.quote(str(log))} -f '%e %C' {shlex.quote(str(PKMCTL))}"
    t0 = time.perf_counter()
    subprocess.run(["make", "-C", str(folder), f"-j{jobs}", "campaign", f"PKMCTL={wrapper}"], check=True, env=ENV,
                   stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    stages: dict[str, list[float]] = collections.defaultdict(list)
    for line in log.read_text().splitlines():
        seconds, command = line.split(" ", 1)
        stages[command.split()[1]].append(float(seconds))
    again = subprocess.run(["make", "-C", str(folder), "-n", "campaign", f"PKMCTL={PKMCTL}"], capture_output=True,
                           text=True, env=ENV)
    if str(PKMCTL) in again.stdout:
        print(f"{folder}: a second make would run commands again:\n{again.stdout}")
    return wall, stages


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--runs", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        folders = [Path(scratch) / f"run{k}" for k in range(args.runs)]
        for folder in folders:
            wall, stages = campaign(folder, args.jobs)
            print(f"{folder.name}: make -j{args.jobs} campaign from clean: {wall:.0f} s wall")
            for stage, seconds in sorted(stages.items(), key=lambda kv: -sum(kv[1])):
                print(f"  {stage:22s} {len(seconds):3d} commands, {sum(seconds):6.1f} s in all, "
                      f"longest {max(seconds):5.1f} s")
        first = sorted((folders[0] / "campaign").rglob("*.h5"))
        for other in folders[1:]:
            differing = [p.relative_to(folders[0]) for p in first if subprocess.run(
                [str(PKMCTL), "diff", str(p), str(other / p.relative_to(folders[0])), "--rtol", "0"],
                capture_output=True, env=ENV).returncode != 0]
            print(f"{other.name} against {folders[0].name}: {len(first)} artefacts compared exactly, "
                  f"{len(differing)} differ" + (f": {', '.join(map(str, differing))}" if differing else ""))


if __name__ == "__main__":
    main()
