"""Speed of the closed-loop simulation and of the inverse dynamics (issue 2 and issue 25 figures).

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_simulate.py
Prints: import + compile time (cold or warm cache, whichever this run found), the median of 5 runs
of 10 s of the learning circle at 1 kHz with every truth effect on (real-time factor, sub-steps per
sample); the issue-25 benchmark: 10 s of a circle of radius 0.2 m at z 0.65 m, period 2 s, under
the machine's PD, the whole `simulate_closed_loop` call (every check of the motion kept) timed with
every effect off but Coulomb and no noise, and with every effect on, each beside the bare loop of
benchmarks/reference_loop.py in the same run (median of 5 after a warm-up, interleaved, so that a
loaded machine slows both alike); inverse dynamics of 100 000 samples; the peak memory of a 60 s
simulation.
"""
from __future__ import annotations

import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

T_IMPORT = time.perf_counter()
import numpy as np  # noqa: E402

from pkmctl.config import MachinePreset  # noqa: E402
from pkmctl.configio import load_config  # noqa: E402
from pkmctl.machine.dynamics import inverse_dynamics  # noqa: E402
from pkmctl.machine.kinematics import pose_rates_to_twist  # noqa: E402
from pkmctl.machine.machine import Machine  # noqa: E402
from pkmctl.plant.simulate import RunSettings, reference_from_motion, simulate_closed_loop  # noqa: E402
from pkmctl.presets import build_machine  # noqa: E402
from pkmctl.trajectory import CircleSpec, generate  # noqa: E402
from pkmctl.machine.dynamics import pack  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference_loop  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def circle_reference(machine: Machine, seconds: float):
    """The first `seconds` of the learning circle (r 0.2 m at z 0.65 m, 0.5 m/s, smooth ramps),
    with as many laps as it takes to last that long."""
    lap = 2 * np.pi * 0.2 / 0.5
    spec = CircleSpec(kind="circle", centre=(0.0, 0.0, 0.65), radius=0.2, path_speed=0.5,
                      laps=int(np.ceil(seconds / lap)), ramp_time=0.5)
    samples = generate(spec)
    keep = samples.time <= seconds + 1e-9
    twist, twist_dot = pose_rates_to_twist(samples.pose[keep], samples.pose_dot[keep], samples.pose_ddot[keep])
    return reference_from_motion(machine.truth_model, samples.time[keep], samples.pose[keep], twist, twist_dot)


def issue_circle(machine: Machine, seconds: float = 10.0):
    """The issue-25 circle: radius 0.2 m about (0, 0, 0.65) m, one lap in 2 s, 0.5 s ramps."""
    period = 2.0
    spec = CircleSpec(kind="circle", centre=(0.0, 0.0, 0.65), radius=0.2, path_speed=2 * np.pi * 0.2 / period,
                      laps=int(np.ceil(seconds / period)), ramp_time=0.5)
    samples = generate(spec)
    keep = samples.time <= seconds + 1e-9
    twist, twist_dot = pose_rates_to_twist(samples.pose[keep], samples.pose_dot[keep], samples.pose_ddot[keep])
    return reference_from_motion(machine.truth_model, samples.time[keep], samples.pose[keep], twist, twist_dot)


def real_time_against_bare_loop(machine: Machine, runs: int = 5) -> None:
    """The issue-25 figures: pkmctl's whole call against the bare loop, interleaved, medians."""
    coulomb_only = machine.with_effects({e: e == "coulomb" for e in machine.effects}).with_noise_level(0.0)
    for label, plant in (("every effect off but Coulomb, no noise", coulomb_only), ("every effect on", machine)):
        ref = issue_circle(plant)
        act = plant.actuator
        gains = (float(plant.controller.kp), float(plant.controller.kd), np.asarray(act.viscous, dtype=float),
                 np.asarray(act.coulomb, dtype=float), float(act.sign_smoothing_velocity))
        bare_args = (pack(plant.truth_model), np.ascontiguousarray(ref.lengths), np.ascontiguousarray(ref.rates),
                     ref.pose[0].copy(), gains, float(plant.controller.sample_time), np.empty((len(ref.time), 6)))
        result = simulate_closed_loop(plant, ref, RunSettings(seed=0))  # warm-up (and compile)
        reference_loop.run(*bare_args)
        ours, bare = [], []
        for seed in range(runs):
            t0 = time.perf_counter()
            result = simulate_closed_loop(plant, ref, RunSettings(seed=seed))
            ours.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            poses = reference_loop.run(*bare_args)
            bare.append(time.perf_counter() - t0)
        duration = ref.time[-1] - ref.time[0] + plant.controller.sample_time
        mine, limit = statistics.median(ours), statistics.median(bare)
        gap = np.abs(poses[:, :3] - result.true_pose[:, :3]).max()
        print(f"issue-25 circle, {label}: pkmctl {mine * 1e3:.1f} ms -> {duration / mine:.0f}x real time "
              f"(sub-steps per sample {result.substeps.mean():.3f}); bare loop {limit * 1e3:.1f} ms -> "
              f"{duration / limit:.0f}x; ratio {limit / mine:.2f}; largest position gap between the two "
              f"{gap * 1e3:.2f} mm")


def main() -> None:
    machine = build_machine(load_config(ROOT / "configs/machines/palida.yaml", MachinePreset))
    ref = circle_reference(machine, 10.0)
    t0 = time.perf_counter()
    simulate_closed_loop(machine, ref, RunSettings(seed=0))
    inverse_dynamics(machine.truth_model, ref.pose[:10], ref.twist[:10], ref.twist_dot[:10])
    first = time.perf_counter() - t0
    print(f"imports {t0 - T_IMPORT:.2f} s; first run incl. compile or cache load {first:.2f} s "
          f"(delete pkmctl/**/__pycache__ for a cold compile)")
    times, result = [], None
    for seed in range(5):
        t0 = time.perf_counter()
        result = simulate_closed_loop(machine, ref, RunSettings(seed=seed))
        times.append(time.perf_counter() - t0)
    duration = ref.time[-1] - ref.time[0]
    median = statistics.median(times)
    print(f"closed loop, {duration:.2f} s of the learning circle, every effect on: median {median * 1e3:.1f} ms "
          f"of {[round(t * 1e3, 1) for t in times]} -> {duration / median:.1f}x real time; sub-steps per sample "
          f"mean {result.substeps.mean():.2f}, max {result.substeps.max()}")
    real_time_against_bare_loop(machine)
    n = 100_000
    rng = np.random.default_rng(0)
    pose = machine.truth_model.home_pose + rng.uniform(-1, 1, (n, 6)) * [0.05, 0.05, 0.05, 0.1, 0.1, 0.1]
    twist, twist_dot = rng.normal(size=(n, 6)), rng.normal(size=(n, 6)) * 10
    id_times = []
    for _ in range(5):
        t0 = time.perf_counter()
        inverse_dynamics(machine.truth_model, pose, twist, twist_dot, 0.05)
        id_times.append(time.perf_counter() - t0)
    print(f"inverse dynamics of {n} samples: median {statistics.median(id_times) * 1e3:.1f} ms")
    memory = subprocess.run([sys.executable, __file__, "--memory"], capture_output=True, text=True, check=True)
    print(memory.stdout.strip())


def peak_memory() -> None:
    """In a fresh process: peak resident memory of one 60 s simulation (imports and compile included)."""
    machine = build_machine(load_config(ROOT / "configs/machines/palida.yaml", MachinePreset))
    ref = circle_reference(machine, 60.0)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    simulate_closed_loop(machine, ref, RunSettings(seed=0))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory of a {ref.time[-1]:.0f} s simulation: {peak:.0f} MB "
          f"({before:.0f} MB before it: interpreter, numpy, numba, the 60 s reference)")


if __name__ == "__main__":
    peak_memory() if "--memory" in sys.argv else main()
