"""`pkmctl ilc-step`: one trial of learning control on a machine reached through files
(`pkmctl.ilc_step`): the design, the task, this trial's imported measurement and the correction it
ran with -> the next correction (kind "correction"), its controller CSV `<stem>.csv` and the trial
history `<stem>_history.h5`, written together. Never imports the plant simulator."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pkmctl.artefacts import Provenance, atomic_h5, output_group, sha256_file
from pkmctl.commands.common import input_path, load_stage, output_path
from pkmctl.config import IlcDesignConfig, IlcStepConfig
from pkmctl.configio import locate
from pkmctl.control.learning_step import Schedule, StepResult, TrialHistory, check_trial, ilc_design, ilc_step
from pkmctl.controller_csv import write_controller_csv
from pkmctl.errors import PkmConfigError, PkmUserError
from pkmctl.layouts import learning_files as files
from pkmctl.layouts.measurement import read_measurement
from pkmctl.layouts.trajectory import read_trajectory


def trial_run(path: Path, machine, n_samples: int, design_path: Path):
    """The imported measurement of a trial (`MeasurementRecord`), checked (`check_trial`)."""
    record = read_measurement(path, machine)
    try:
        check_trial(record.time, record.reference_lengths, n_samples, machine, str(design_path))
    except PkmUserError as err:
        raise PkmUserError(f"{path}: {err}") from None
    return record


def run(config_path: Path, output: Path | None, command_line: list[str], *, measurement: Path | None = None,
        correction: Path | None = None, history: Path | None = None) -> tuple[Path, StepResult]:
    config, machine, machine_path = load_stage(config_path, IlcStepConfig)
    target = output_path(config_path, output, config.output)
    stem = target.with_suffix("")
    csv_path, history_out = output_path(config_path, stem.with_suffix(".csv"), None), \
        output_path(config_path, stem.with_name(stem.name + "_history.h5"), None)
    opt = {"correction": correction, "history": history}
    given = {key: input_path(config_path, opt.get(key), getattr(config, key), key)
             for key in ("correction", "history", "parameters", "twin") if opt.get(key) or getattr(config, key)}
    if ("correction" in given) != ("history" in given):
        raise PkmConfigError(f"{config_path}: give both the correction of this trial and the history of the previous "
                             "step, or neither (trial 0)")
    if "twin" in given and ("history" in given or config.floor.value_m is not None):
        raise PkmConfigError(f"{config_path}: twin: a run without learning is given with trial 0 only, and "
                             "not with floor.value_m")
    if measurement is None and config.measurement is None:
        raise PkmConfigError(f"{config_path}: measurement: no trial measurement given (set measurement or pass -m)")
    design_path = input_path(config_path, None, config.design, "design")
    paths = {"design": design_path, "trajectory": input_path(config_path, None, config.trajectory, "trajectory"),
             "measurement": input_path(config_path, measurement, config.measurement, "measurement"), **given}
    response, designed, n, factor, band_hz = files.read_design(design_path, machine, IlcDesignConfig)
    rate = config.csv.sample_time  # a config error, before any other file is read or the design remade
    if rate is not None and not 0.5 / rate > band_hz:
        raise PkmConfigError(f"{locate(config_path, 'csv.sample_time')}: csv.sample_time: {rate:g} s puts the Nyquist "
                             f"frequency at or below the band of {design_path.name} ({band_hz:.1f} Hz)")
    design = ilc_design(response, designed.law, n, force=designed.gate.force)
    if not abs(design.factor - factor) <= 1e-9 * max(abs(factor), 1.0):
        raise PkmUserError(f"{design_path}: the design does not reproduce (gate factor {design.factor:.12g}, "
                           f"recorded {factor:.12g}): remake it with this pkmctl")
    task = read_trajectory(paths["trajectory"], machine)
    if len(task.time) != n:
        raise PkmUserError(f"{paths['trajectory']}: {len(task.time)} samples, but {design_path} was designed for "
                           f"trials of {n}: give the task the design was made for")
    trial = trial_run(paths["measurement"], machine, n, design_path)
    twin = trial_run(paths["twin"], machine, n, design_path) if "twin" in paths else None
    past = (files.read_history(paths["history"], machine, design_path, n) if "history" in paths
            else TrialHistory.empty(n, 6))
    u = (files.read_next_correction(paths["correction"], machine, design_path, len(past.e_rms), n, paths["history"])
         if "correction" in paths else np.zeros((n, 6)))
    forces = task.nominal_forces  # the model's along the task: the identified one's, given its parameters
    if "parameters" in paths:
        from pkmctl.control.feedforward import feedforward
        from pkmctl.layouts.parameters import read_identified

        forces = feedforward(machine, task, read_identified(paths["parameters"], machine))
    result = ilc_step(machine, design, task.lengths, trial.lengths, trial.reference_lengths, u, past,
                      time=task.time, rates=task.length_rates, accelerations=task.length_accelerations,
                      sample_time=config.csv.sample_time, pose=task.pose, twist=task.twist, forces=forces,
                      schedule=Schedule(10**9, config.freeze_after, config.divergence_factor),
                      max_offset=config.max_offset_samples, stroke_margin=config.stroke_margin,
                      twin=None if twin is None else (twin.lengths, twin.reference_lengths),
                      floor_factor=config.floor.factor, growing_trials=config.growing_trials,
                      growth_margin=config.growth_margin,
                      names={key: str(paths[key]) for key in ("measurement", "correction", "twin") if key in paths},
                      floor=None if config.floor.value_m is None else np.full(6, config.floor.value_m))
    sha, j = sha256_file(design_path), len(result.history.e_rms)
    signal = result.correction if config.csv.signal == "correction" else task.lengths + result.correction
    signals = {config.csv.signal: signal, **({"feedforward": forces} if config.csv.feedforward else {})}
    provenance = Provenance.from_config(config, inputs=[machine_path, *paths.values()])
    with output_group():
        with atomic_h5(target, "correction", command_line, provenance) as out:
            files.write_next_correction(out, task.time, result.correction, sha, j, machine)
        with atomic_h5(history_out, "ilc_history", command_line, provenance) as out:
            files.write_history(out, task.time, result.history, sha, result.correction, machine)
        write_controller_csv(csv_path, task.time, signals, [
            f"pkmctl controller CSV: {config.csv.signal} of trial {j} for machine {machine.name}",
            f"learning design {design_path.name} (sha256 {sha})"], config.csv.sample_time)
    return target, result
