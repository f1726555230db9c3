"""`pkmctl response-excitation`: the multisine runs that measure the 6 x 6 response on a real
machine around a trajectory (`control.response.excitation`): the excitation artefact (kind
"response_excitation") and one controller CSV per run, `<stem>_run0.csv` (no excitation) to
`<stem>_run6.csv` (strut i excited in run i: its multisine and offset)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pkmctl.artefacts import Provenance, atomic_h5, output_group
from pkmctl.commands.common import input_path, load_stage, output_path
from pkmctl.config import ResponseExcitationConfig
from pkmctl.control.learning_step import check_limits
from pkmctl.control.response import Excitation, multisine_runs
from pkmctl.controller_csv import write_controller_csv
from pkmctl.configio import locate
from pkmctl.errors import PkmConfigError, PkmUserError
from pkmctl.layouts.learning_files import write_excitation
from pkmctl.layouts.trajectory import read_trajectory


def run(config_path: Path, output: Path | None, command_line: list[str]) -> tuple[Path, Excitation]:
    config, machine, machine_path = load_stage(config_path, ResponseExcitationConfig)
    h = float(machine.controller.sample_time)
    if config.csv.sample_time is not None and abs(config.csv.sample_time - h) > 1e-9 * h:
        raise PkmConfigError(f"{locate(config_path, 'csv.sample_time')}: csv.sample_time: {config.csv.sample_time:g} s; "
                             f"the excitation is played and logged at the machine's sample time {h:g} s (a multisine "
                             "resampled would not be the one response-build divides by): leave csv.sample_time out")
    target = output_path(config_path, output, config.output)
    stem = target.with_suffix("")
    csvs = [output_path(config_path, stem.with_name(f"{stem.name}_run{i}.csv"), None) for i in range(7)]
    inputs = [machine_path, input_path(config_path, None, config.trajectory, "trajectory")]
    task = read_trajectory(inputs[1], machine)
    try:
        runs = multisine_runs(len(task.time), 6, h, config.measurement)
    except ValueError as err:
        raise PkmUserError(f"{inputs[1]}: {err}; shorten measurement.period_s or use a longer trajectory") from None
    for i, signal in enumerate(runs.excitations, start=1):  # not the force: docs/real-machine.md, section 1
        check_limits(machine, task.time, task.lengths, task.length_rates, task.length_accelerations, signal, None, 0.0,
                     what=f"run {i} (the task's reference plus the multisine on strut {i})",
                     advice="lower measurement.rms or measurement.top_hz")
    with output_group():
        with atomic_h5(target, "response_excitation", command_line, Provenance.from_config(config, inputs=inputs)) as out:
            write_excitation(out, task.time, runs, machine)
        for i, path in enumerate(csvs):
            signal = runs.excitations[i - 1] if i else np.zeros_like(task.lengths)
            what = f"multisine on strut {i}" if i else "no excitation (the response is each run minus this one)"
            signals = ({"correction": signal} if config.csv.signal == "correction"
                       else {"reference": task.lengths + signal})
            write_controller_csv(path, task.time, {**signals, **({"feedforward": task.nominal_forces}
                                                               if config.csv.feedforward else {})},
                                 [f"pkmctl controller CSV: response measurement run {i} of 6 for machine {machine.name}: "
                                  f"{what}", f"excitation {target.name}"])
    return target, runs
