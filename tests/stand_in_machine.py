"""The embedded hexapod standing in for a real machine, in a process of its own: it knows its preset
and its task (a trajectory artefact, as a controller holds its program) and, per request on stdin,
plays a controller CSV pkmctl wrote and logs the run as a measurement CSV, as a logger would.

Usage: python tests/stand_in_machine.py PRESET TRAJECTORY FEEDBACK_LAW; then one line per run,
`CONTROLLER_CSV SEED MEASUREMENT_CSV`, answered by `done` (the file written) or `error: ...`.
"""
from __future__ import annotations

import sys

import numpy as np

import pkmctl
from pkmctl.controller_csv import read_controller_csv


def log_csv(path: str, result) -> None:
    """The measurement CSV of a run (docs/measurement-csv.md), 17 significant digits."""
    names = ["time_s"] + [f"{kind}_{i}_{unit}" for kind, unit in (("length", "m"), ("force", "N"), ("reference", "m"))
                          for i in range(1, 7)]
    values = np.column_stack([1000.0 + result.time, result.measured_lengths, result.measured_forces,
                              result.reference_lengths])
    with open(path, "w", encoding="utf-8") as out:
        out.write("# the embedded hexapod standing in for a real machine\n" + ",".join(names) + "\n")
        np.savetxt(out, values, fmt="%.17g", delimiter=",")


def main(preset: str, trajectory: str, law: str) -> None:
    machine = pkmctl.build_machine(pkmctl.load_preset(preset))
    task = pkmctl.read_trajectory(trajectory, machine)
    for line in sys.stdin:
        played, seed, logged = line.split()
        try:
            time, signals = read_controller_csv(played)
            if len(time) != len(task.time):
                raise ValueError(f"{played}: {len(time)} samples, the task has {len(task.time)}")
            result = pkmctl.simulate(machine, task, pkmctl.RunSettings(pkmctl.FeedbackConfig(law=law), seed=int(seed)),
                                     feedforward=task.nominal_forces, length_correction=signals["correction"])
            log_csv(logged, result)
            print("done", flush=True)
        except Exception as error:  # reported to the test, which fails on it
            print(f"error: {error}", flush=True)


if __name__ == "__main__":
    main(*sys.argv[1:4])
