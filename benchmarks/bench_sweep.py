"""A 20-point ilc-run sweep on a local Dask cluster of 2 workers against the same 20 runs one after
the other without Dask (issue 19: at least 1.8 times faster on this machine), and the per-point
artefacts against the stage run alone (`pkmctl diff`).

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_sweep.py [REPEATS]
Each repeat times, in a fresh scratch folder, (a) the 20 runs made in this process by the ilc-run
runner one after the other (its machine code loaded before the clock starts: the strictest
baseline), (b) the 20 runs as 20 `pkmctl ilc-run` commands one after the other (what a Makefile
does), and (c) `pkmctl.run_sweep` of the same points with 2 workers, cluster start, worker warm-up
and shutdown included. Prints each repeat, the CPU times, the load average (other processes on the
machine take cores from the workers) and the medians; then `pkmctl diff` of every point's
artefact of the last sweep against the run of (a) with the same config.
"""
from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ruamel.yaml import YAML

from pkmctl.commands import design_trajectory, ilc_run
from pkmctl.sweep import plan_sweep, run_sweep

ROOT = Path(__file__).resolve().parents[1]
POINTS = 20
TASK = {"kind": "circle", "centre": [0.0, 0.0, 0.65], "radius": 0.1, "path_speed": 0.3, "ramp_time": 0.3}
LEARN = {"machine": "palida.yaml", "trajectory": "task.h5", "seed": 0, "trials": 24, "law": {"kind": "contraction_mapping"},
         "feedback": {"law": "pd"}, "nominal_feedforward": True}


def scratch(folder: Path) -> Path:
    """The machine, the task trajectory, the learning config and the sweep of POINTS seeds."""
    yaml = YAML(typ="safe", pure=True)
    shutil.copy(ROOT / "configs/machines/palida.yaml", folder / "palida.yaml")
    yaml.dump({"machine": "palida.yaml", "trajectory": TASK}, folder / "task.yaml")
    design_trajectory.run(folder / "task.yaml", folder / "task.h5", ["pkmctl", "design-trajectory"])
    yaml.dump(LEARN, folder / "learn.yaml")
    yaml.dump({"output": "sweep", "workers": 2,
               "stages": [{"name": "learn", "command": "ilc-run", "config": "learn.yaml"}],
               "points": {"seeds": {"keys": ["learn.seed"], "count": POINTS, "first": 1}},
               "figures": [{"name": "e_last", "stage": "learn", "quantity": "e_rms_last"}]}, folder / "sweep.yaml")
    return folder / "sweep.yaml"


def one_after_the_other(sweep: Path, folder: Path) -> tuple[float, list[Path]]:
    """Wall and CPU seconds for the POINTS runs of the ilc-run runner in this process, and their artefacts."""
    plan = plan_sweep(sweep)
    folder.mkdir()
    outputs = []
    start, cpu = time.perf_counter(), time.process_time()
    for point in plan.points:
        run = point.stages[0]
        outputs.append(folder / run.artefact.name)
        ilc_run.run(run.config, outputs[-1], ["pkmctl", "ilc-run"], overrides=run.overrides)
    return time.perf_counter() - start, time.process_time() - cpu, outputs


def commands_one_after_the_other(sweep: Path, folder: Path) -> float:
    """Seconds for the POINTS runs as `pkmctl ilc-run` commands, each on its point's config file."""
    yaml, pkmctl = YAML(typ="safe", pure=True), Path(sys.executable).parent / "pkmctl"
    folder.mkdir()
    configs = []
    for point in plan_sweep(sweep).points:
        configs.append(sweep.parent / f"point_{point.index}.yaml")
        yaml.dump({**LEARN, "seed": point.values["learn.seed"]}, configs[-1])
    start = time.perf_counter()
    for config in configs:
        subprocess.run([str(pkmctl), "ilc-run", config.name, "-o", str(folder / f"{config.stem}.h5"), "-q"],
                       cwd=sweep.parent, check=True)
    return time.perf_counter() - start


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        sweep = scratch(base)
        warm = plan_sweep(sweep).points[0].stages[0]
        ilc_run.run(warm.config, base / "warm.h5", ["pkmctl", "ilc-run"], overrides=warm.overrides)
        serial, commands, parallel = [], [], []
        for k in range(repeats):
            seconds, cpu, alone = one_after_the_other(sweep, base / f"alone{k}")
            serial.append(seconds)
            commands.append(commands_one_after_the_other(sweep, base / f"commands{k}"))
            shutil.rmtree(base / "sweep", ignore_errors=True)
            start = time.perf_counter()
            result = run_sweep(sweep)
            parallel.append(time.perf_counter() - start)
            assert all(o.status == "done" for o in result.outcomes), result.failed
            worker_cpu = sum(o.cpu_seconds for o in result.outcomes)
            print(f"repeat {k}: in one process {serial[-1]:.1f} s (CPU {cpu:.1f} s), as commands {commands[-1]:.1f} s, "
                  f"sweep on 2 workers {parallel[-1]:.1f} s (CPU of the points in the workers {worker_cpu:.1f} s): "
                  f"speed-up {serial[-1] / parallel[-1]:.2f} and {commands[-1] / parallel[-1]:.2f}; load average "
                  f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores", flush=True)
        s, c, p = (statistics.median(x) for x in (serial, commands, parallel))
        print(f"median of {repeats}: in one process {s:.1f} s, as commands {c:.1f} s, sweep {p:.1f} s: speed-up "
              f"{s / p:.2f} and {c / p:.2f} ({POINTS} ilc-run points of {LEARN['trials']} trials)")
        pkmctl = Path(sys.executable).parent / "pkmctl"
        differing = [point.stages[0].artefact.name for point, mine in zip(result.plan.points, alone)
                     if subprocess.run([str(pkmctl), "diff", str(point.stages[0].artefact), str(mine)],
                                       capture_output=True).returncode != 0]
        print(f"pkmctl diff of the {POINTS} sweep artefacts against the runs alone: "
              + (f"{len(differing)} differ: {differing}" if differing else "all equal"))


if __name__ == "__main__":
    main()
