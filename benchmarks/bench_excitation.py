"""Excitation design figures (issue 4).

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_excitation.py
Prints: the time of the default design (configs/campaign/excitation_optimal.yaml) split into the
random starts and the SLSQP refinement; its condition number next to the median of 20 random
feasible designs (coefficients uniform in the start box, same n and fundamental, each scaled up to
the largest feasible amplitude) and to the circle and square task trajectories; the binding
constraint; and, for the optimised and three random designs, the median and largest relative
standard deviation of the identified base parameters (nominal noise, every plant effect on).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import pkmctl
from pkmctl.config import DesignTrajectoryConfig
from pkmctl.configio import load_config
from pkmctl.identification import excitation as ex
from pkmctl.identification.regressor import regressor
from pkmctl.machine.kinematics import pose_rates_to_twist
from pkmctl.trajectory import FourierSpec, generate
from pkmctl.trajectory.design import excitation_problem, feasible_at_sample_rate

ROOT = Path(__file__).resolve().parents[1]


def task_condition(problem, spec) -> tuple[float, int, float]:
    samples = generate(spec)
    twist, twist_dot = pose_rates_to_twist(samples.pose, samples.pose_dot, samples.pose_ddot)
    moving = np.abs(twist).max(axis=1) > 1e-6
    a = problem.base.base_regressor(regressor(problem.model, problem.base.structure, samples.pose[moving],
                                              twist[moving], twist_dot[moving])).reshape(-1, problem.base.count)
    scale = np.sqrt(np.mean(a**2, axis=0))
    excited = scale > 1e-12 * scale.max()
    s = np.linalg.svd(a[:, excited] / scale[excited], compute_uv=False)
    unexcited = int((~excited).sum())
    return (float("inf") if unexcited else float(s[0] / s[-1])), unexcited, float(s[0] / s[-1])


def identified_std(machine, spec: FourierSpec) -> tuple[float, float]:
    """Median and largest relative std of the base parameters identified (the identify defaults:
    Fourier route) from one run on `spec` with the nominal feedforward, seed 1."""
    record = pkmctl.design_trajectory(machine, spec).trajectory
    result = pkmctl.simulate(machine, record, pkmctl.RunSettings(seed=1), feedforward=record.nominal_forces)
    run = pkmctl.LoggedRun(spec.kind, pkmctl.MeasurementRecord.from_simulation(result), record.excitation)
    estimate = pkmctl.identify(machine, [run]).estimate
    rel = estimate.relative_std[np.isfinite(estimate.relative_std)]
    return float(np.median(rel)), float(rel.max())


def main() -> None:
    path = ROOT / "configs/campaign/excitation_optimal.yaml"
    config = load_config(path, DesignTrajectoryConfig)
    machine = pkmctl.build_machine(pkmctl.load_preset("palida"))
    spec = config.trajectory
    t0 = time.perf_counter()
    problem = excitation_problem(machine, spec)
    t1 = time.perf_counter()
    result = ex.optimise(problem)
    t2 = time.perf_counter()
    final, _ = feasible_at_sample_rate(machine, spec, result.spec, config.force_margin)
    t3 = time.perf_counter()
    evaluations = spec.starts * 31
    print(f"design n = {spec.harmonics}: {t3 - t0:.1f} s in all (base parameters {t1 - t0:.1f} s, starts and "
          f"SLSQP {t2 - t1:.1f} s, final check at the sample rate {t3 - t2:.1f} s; about {evaluations} "
          f"evaluations for the {spec.starts} random starts)")
    random = result.random_condition_numbers
    cond = ex.condition_number(problem, final)
    print(f"condition number: optimised {cond:.2f}; random feasible designs median {np.median(random):.2f} "
          f"(of {random.size}; {np.median(random) / cond:.1f} times the optimised)")
    tasks = {name: load_config(ROOT / f"configs/campaign/{name}.yaml", DesignTrajectoryConfig).trajectory
             for name in ("circle", "square")}
    for name, task in tasks.items():
        cond_all, unexcited, cond_rest = task_condition(problem, task)
        print(f"{name} {cond_all:.1f} ({unexcited} base parameters not excited; {cond_rest:.1f} over the rest)",
              end="; ")
    print()
    print(f"binding constraint: {ex.MARGIN_NAMES[int(np.argmin(result.margins))]}")
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed))
    med, top = identified_std(machine, final)
    print(f"identified relative std, optimised design: median {med:.3f}, largest {top:.2f}")
    for k in range(3):
        (theta,), _ = ex.scale_to_feasible(problem, ex.random_design(problem, rng))
        candidate, _ = feasible_at_sample_rate(machine, spec, ex.fourier_spec(problem, theta), config.force_margin)
        med, top = identified_std(machine, candidate)
        print(f"identified relative std, random design {k}: median {med:.3f}, largest {top:.2f} "
              f"(condition number {ex.condition_number(problem, candidate):.1f})")


if __name__ == "__main__":
    main()
