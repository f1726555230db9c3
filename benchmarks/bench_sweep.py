"""A 20-point ilc-run sweep on a local Dask cluster of 2 workers against the same 20 runs one after
the other without Dask (issue 19: at least 1.8 times faster on this machine), and the per-point
artefacts against the stage run alone (`pkmctl diff`).

Run: .venv/bin/python benchmarks/bench_sweep.py [REPEATS] [--commands]

The points are a realistic learning study: the phase-lead half of configs/sweeps/learning_gain_noise.yaml,
i.e. configs/studies/noise_1_circle_pl.yaml (the campaign's circle, radius 0.2 m at 0.5 m/s, two laps,
about 6.4 s; decentralised PD with the nominal feedforward; every truth effect on; 20 trials) at gain
fractions {0.25, 0.5, 0.75, 1.0} x sensor noise levels {0, 0.5, 1, 2, 4}. Each repeat times, in a
scratch folder:

(a) the 20 runs made in this process by the ilc-run runner one after the other, as a user would in a
    loop, warm (one run made before the first repeat, so numba's machine code and every import are
    loaded before the clock starts: the strictest baseline), BLAS and numba single-threaded;
(b) `pkmctl sweep sweep.yaml -q` with `workers: 2`, as a user types it: a new process, from its start
    to its exit (interpreter start, imports, validation, cluster start, points, table, shutdown);
(c) with --commands, the 20 runs as 20 `pkmctl ilc-run` commands one after the other (what a Makefile
    does).

Other processes share the machine's cores, so each measurement also records the CPU time the rest
of the machine used meanwhile (/proc/stat's busy time less this benchmark's and its children's),
in cores, and the load average at its end. Prints every repeat, the medians, the CPU of the points
in the workers against the same points in (a), and then `pkmctl diff` of every point's artefact of
the last sweep against the run of (a) with the same config.
"""
from __future__ import annotations

import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
from ruamel.yaml import YAML

for _key in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_key, "1")  # the baseline single-threaded, as the workers are; before numpy

from pkmctl.sweep import plan_sweep  # noqa: E402
from pkmctl.sweep.stages import STAGES  # noqa: E402

DESIGN, LEARN = STAGES["design-trajectory"].run, STAGES["ilc-run"].run  # what a sweep's point runs

ROOT = Path(__file__).resolve().parents[1]
PKMCTL = Path(sys.executable).parent / "pkmctl"
STUDY = ROOT / "configs/studies/noise_1_circle_pl.yaml"
GAINS = [0.25, 0.5, 0.75, 1.0]
NOISE = [0, 0.5, 1, 2, 4]


def scratch(folder: Path) -> Path:
    """The machine, the campaign's circle, the study's config and the sweep of its 20 points."""
    yaml = YAML(typ="safe", pure=True)
    shutil.copy(ROOT / "configs/machines/palida.yaml", folder / "palida.yaml")
    circle = yaml.load(ROOT / "configs/campaign/circle.yaml")
    yaml.dump({**circle, "machine": "palida.yaml", "output": "circle.h5"}, folder / "circle.yaml")
    DESIGN(folder / "circle.yaml", folder / "circle.h5", ["pkmctl", "design-trajectory"], {})
    study = yaml.load(STUDY)
    yaml.dump({**study, "machine": "palida.yaml", "trajectory": "circle.h5", "output": "learn.h5"},
              folder / "learn.yaml")
    yaml.dump({"output": "sweep", "workers": 2,
               "stages": [{"name": "learn", "command": "ilc-run", "config": "learn.yaml"}],
               "points": {"grid": {"learn.law.gain_fraction": GAINS, "learn.noise_level": NOISE}},
               "figures": [{"name": "e_rms_last", "stage": "learn", "quantity": "e_rms_last"},
                           {"name": "e_rms_last_over_floor", "stage": "learn", "quantity": "e_rms_last_over_floor"}]},
              folder / "sweep.yaml")
    return folder / "sweep.yaml"


class Clock:
    """Wall time, this process's and its children's CPU time, and the CPU the rest of the machine
    used (cores on average) over a `with` block."""

    def __enter__(self) -> Clock:
        self.wall, self.mine, self.busy = time.perf_counter(), _own_cpu(), _machine_busy()
        return self

    def __exit__(self, *exc) -> None:
        self.wall = time.perf_counter() - self.wall
        self.mine = _own_cpu() - self.mine
        self.busy_delta = _machine_busy() - self.busy
        self.others = max(0.0, self.busy_delta - self.mine) / self.wall
        self.load = os.getloadavg()[0]


def _own_cpu() -> float:
    me, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + children.ru_utime + children.ru_stime


def _tree_cpu(root: int) -> dict[int, float]:
    """CPU s (user and system, its own) of `root` and of every living process under it, by pid
    (walked through /proc/<pid>/task/<tid>/children: a few reads, not a scan of every process)."""
    tick, cpu, todo = os.sysconf("SC_CLK_TCK"), {}, [root]
    while todo:
        pid = todo.pop()
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            for task in Path(f"/proc/{pid}/task").iterdir():
                todo += [int(child) for child in (task / "children").read_text().split()]
        except OSError:  # it ended meanwhile
            continue
        cpu[pid] = (int(fields[11]) + int(fields[12])) / tick
    return cpu


def _machine_busy() -> float:
    """CPU seconds all cores spent busy since boot (/proc/stat: user, nice, system, irq, softirq, steal)."""
    fields = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    return (sum(fields[:3]) + sum(fields[5:8])) / os.sysconf("SC_CLK_TCK")


def one_after_the_other(sweep: Path, folder: Path) -> tuple[Clock, list[float], list[Path]]:
    """The 20 runs by the ilc-run runner in this process: the clock, CPU s of each, their artefacts."""
    folder.mkdir()
    runs = [point.stages[0] for point in plan_sweep(sweep).points]
    outputs, cpu = [folder / run.artefact.name for run in runs], []
    with Clock() as clock:
        for run, output in zip(runs, outputs):
            start = time.process_time()
            LEARN(run.config, output, ["pkmctl", "ilc-run"], run.overrides)
            cpu.append(time.process_time() - start)
    return clock, cpu, outputs


def swept(sweep: Path) -> tuple[Clock, pd.DataFrame]:
    """`pkmctl sweep` of the 20 points from scratch, as a new process: the clock (its `mine` the CPU
    of the command and of every process under it: the fork server and the workers, which this
    process does not reap, are sampled in /proc) and its run log."""
    shutil.rmtree(sweep.parent / "sweep", ignore_errors=True)
    with Clock() as clock:
        process = subprocess.Popen([str(PKMCTL), "sweep", sweep.name, "-q"], cwd=sweep.parent)
        seen: dict[int, float] = {}
        while process.poll() is None:
            seen.update(_tree_cpu(process.pid))
            time.sleep(0.2)
        assert process.returncode == 0
    clock.mine = sum(seen.values())
    clock.others = max(0.0, clock.busy_delta - clock.mine) / clock.wall
    table = pd.read_csv(sweep.parent / "sweep/table.csv")
    assert (table.status == "done").all(), table.message.tolist()
    return clock, pd.read_csv(sweep.parent / "sweep/run_log.csv")


def as_commands(sweep: Path, folder: Path) -> Clock:
    """The 20 runs as `pkmctl ilc-run` commands one after the other, each on its point's config file."""
    yaml = YAML(typ="safe", pure=True)
    folder.mkdir()
    configs = []
    for point in plan_sweep(sweep).points:
        configs.append(folder / f"point_{point.index}.yaml")
        learn = yaml.load(sweep.parent / "learn.yaml")
        learn.update(machine="../palida.yaml", trajectory="../circle.h5", noise_level=point.values["learn.noise_level"])
        learn["law"]["gain_fraction"] = point.values["learn.law.gain_fraction"]
        yaml.dump(learn, configs[-1])
    with Clock() as clock:
        for config in configs:
            subprocess.run([str(PKMCTL), "ilc-run", config.name, "-o", f"{config.stem}.h5", "-q"], cwd=folder,
                           check=True)
    return clock


def main() -> None:
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    repeats, commands = int(args[0]) if args else 3, "--commands" in sys.argv
    with tempfile.TemporaryDirectory(dir=ROOT / "campaign" if (ROOT / "campaign").is_dir() else None) as tmp:
        base = Path(tmp)
        sweep = scratch(base)
        first = plan_sweep(sweep).points[0].stages[0]
        LEARN(first.config, base / "warm.h5", ["pkmctl", "ilc-run"], first.overrides)
        serial, parallel, shell = [], [], []
        for k in range(repeats):
            clock, cpu, alone = one_after_the_other(sweep, base / f"alone{k}")
            serial.append(clock)
            sweep_clock, log = swept(sweep)
            parallel.append(sweep_clock)
            line = (f"repeat {k}: in one process {clock.wall:.1f} s (CPU {clock.mine:.1f} s; others used "
                    f"{clock.others:.2f} cores, load {clock.load:.2f}); pkmctl sweep {sweep_clock.wall:.1f} s (CPU of "
                    f"its processes {sweep_clock.mine:.1f} s, of the points in the workers {log.cpu_time_s.sum():.1f} s; "
                    f"others used {sweep_clock.others:.2f} cores, load {sweep_clock.load:.2f}): speed-up "
                    f"{clock.wall / sweep_clock.wall:.2f}")
            if commands:
                shell.append(as_commands(sweep, base / f"commands{k}"))
                line += f"; as commands {shell[-1].wall:.1f} s ({shell[-1].wall / sweep_clock.wall:.2f})"
            print(line, flush=True)
            per_point = log.sort_values("point")
            overhead = per_point.cpu_time_s.to_numpy() / [cpu[i] for i in per_point.point]
            print(f"  per point: CPU in one process median {statistics.median(cpu):.2f} s, in the workers "
                  f"{per_point.cpu_time_s.median():.2f} s (ratio median {statistics.median(overhead):.3f}); "
                  f"sweep CPU outside the points {sweep_clock.mine - per_point.cpu_time_s.sum():.1f} s", flush=True)
        s = statistics.median(c.wall for c in serial)
        p = statistics.median(c.wall for c in parallel)
        others = statistics.median(c.others for c in serial + parallel)
        text = (f"median of {repeats}: in one process {s:.1f} s, pkmctl sweep {p:.1f} s: speed-up {s / p:.2f} "
                f"(20 ilc-run points of 20 trials; other processes used a median {others:.2f} cores meanwhile)")
        if commands:
            c = statistics.median(x.wall for x in shell)
            text += f"; as commands {c:.1f} s: speed-up {c / p:.2f}"
        print(text)
        differing = [point.stages[0].artefact.name for point, mine in zip(plan_sweep(sweep).points, alone)
                     if subprocess.run([str(PKMCTL), "diff", str(point.stages[0].artefact), str(mine)],
                                       capture_output=True).returncode != 0]
        print("pkmctl diff of the 20 sweep artefacts against the runs alone: "
              + (f"{len(differing)} differ: {differing}" if differing else "all equal"))


if __name__ == "__main__":
    main()
