"""The artefacts a report reads, checked and loaded into plain records (SI units).

A missing artefact is named with the stage that makes it; every artefact must be of the expected
kind and made for the report's machine preset."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pkmctl.artefacts import article, open_artefact, read_header, read_provenance, sha256_file
from pkmctl.config import LearningRunRef, ReportConfig
from pkmctl.configio import locate, resolve_path
from pkmctl.control.laws import label as law_label
from pkmctl.errors import PkmConfigError, PkmUserError
from pkmctl.layouts.fields import check_machine
from pkmctl.layouts.learning import LearningSummary, read_learning_summary
from pkmctl.layouts.parameters import ParameterTable, read_parameter_table
from pkmctl.layouts.sweep import read_sweep_table
from pkmctl.layouts.tracking import Tracking, read_tracking
from pkmctl.layouts.trajectory import TrajectoryRecord, read_design_figures, read_trajectory
from pkmctl.machine.machine import Machine

# the stage that makes each kind of artefact, for the message about a missing one
MADE_BY = {"trajectory": "design-trajectory", "measurement": "simulate", "parameters": "identify",
           "tracking": "evaluate-feedforward", "ilc": "ilc-run"}
LOOPS = {"decentralised": "PD", "decentralised_ff": "PD + feedforward", "centralised": "computed force + feedforward"}


@dataclass(frozen=True)
class Source:
    """One input artefact of the report: its path as given, kind, sha256, command and config."""

    path: Path
    kind: str
    sha256: str
    command_line: str
    config_yaml: str


@dataclass(frozen=True, eq=False)
class LearningRun:
    """One `ilc-run` artefact (`path` as the report config writes it): its task (the report
    config's label), its loop and sensor-noise level as the run's own config says, and what the
    report reads of it (`summary`)."""

    path: Path
    task: str
    loop: str
    noise_level: float
    summary: LearningSummary

    def __getattr__(self, name: str):  # the summary's fields (law, e_rms_true, ...) read through
        return getattr(self.summary, name)

    @property
    def label(self) -> str:
        return f"{self.task}, {law_label(self.law)}, {LOOPS[self.loop]}"


@dataclass(frozen=True)
class Campaign:
    """Everything a report shows, and the artefacts it came from."""

    config: ReportConfig
    excitation: TrajectoryRecord
    excitation_attrs: dict
    parameters: ParameterTable
    tracking: Tracking
    learning: list[LearningRun]
    noise_study: list[tuple[float, LearningRun]]
    long_runs: list[LearningRun]
    sources: list[Source]
    sweeps: list = field(default_factory=list)  # pkmctl.report.sweeps.SweepRun, one per `sweeps` entry


def load_campaign(config_path: Path, config: ReportConfig, machine: Machine) -> Campaign:
    """Read every artefact the report config names; the first missing or unfit one is an error."""
    sources: list[Source] = []

    def take(key: str, value: str, kind: str) -> Path:
        path = resolve_path(config_path, value)
        where = f"{locate(config_path, key)}: {key}: {path}"
        if not path.is_file():
            raise PkmUserError(f"{where} is missing; it is made by the {MADE_BY[kind]} stage "
                               f"(`pkmctl {MADE_BY[kind]}`, or `make campaign`)")
        found = read_header(path).kind
        if found != kind:
            raise PkmUserError(f"{where} is {article(found)} {found} artefact; expected {article(kind)} {kind} artefact")
        sources.append(_source(path, kind))
        return path

    def learning_run(key: str, ref: LearningRunRef, with_signals: bool, level: float | None = None) -> LearningRun:
        path = take(f"{key}.artefact", ref.artefact, "ilc")
        run = _read_learning(path, ref, machine, with_signals)
        if ref.loop is not None and ref.loop != run.loop:
            raise PkmUserError(f"{locate(config_path, key + '.loop')}: {key}.loop: {ref.loop}, but {run.path} ran "
                               f"the {run.loop} loop ({LOOPS[run.loop]})")
        if level is not None and not np.isclose(level, run.noise_level):
            raise PkmUserError(f"{locate(config_path, key + '.level')}: {key}.level: {level:g}, but {run.path} ran "
                               f"with sensor-noise level {run.noise_level:g}")
        return run

    excitation_path = take("excitation.trajectory", config.excitation.trajectory, "trajectory")
    excitation = read_trajectory(excitation_path, machine)
    attrs = read_design_figures(excitation_path)
    measurement_path = take("excitation.measurement", config.excitation.measurement, "measurement")
    with open_artefact(measurement_path, "measurement") as f:
        check_machine(measurement_path, f, machine, "measurement")
    parameters = read_parameter_table(take("parameters", config.parameters, "parameters"), machine)
    tracking = read_tracking(take("tracking", config.tracking, "tracking"), machine)
    learning = [learning_run(f"learning[{k}]", ref, True) for k, ref in enumerate(config.learning)]
    noise = [(run.level, learning_run(f"noise_study[{k}]", LearningRunRef(artefact=run.artefact, task="noise study"),
                                      False, run.level)) for k, run in enumerate(config.noise_study)]
    long_runs = [learning_run(f"long_runs[{k}]", ref, False) for k, ref in enumerate(config.long_runs)]
    sweeps = [_sweep(config_path, f"sweeps[{k}]", value, sources) for k, value in enumerate(config.sweeps)]
    return Campaign(config, excitation, attrs, parameters, tracking, learning,
                    noise, long_runs, sources, sweeps)


def _sweep(config_path: Path, key: str, value: str, sources: list[Source]):
    """The sweep table at `value` (a sweep's output folder, or its table.h5); a missing, foreign or
    malformed one is a config error located at `key`, naming the file."""
    from pkmctl.report.sweeps import SweepRun

    path = resolve_path(config_path, value)
    table = path / "table.h5" if path.is_dir() or path.suffix != ".h5" else path
    location = f"{locate(config_path, key)}: {key}"
    if not table.is_file():
        raise PkmConfigError(f"{location}: {table} is missing; it is made by `pkmctl sweep` (or `make sweeps`)")
    try:
        found = read_header(table).kind
        if found != "sweep":
            raise PkmUserError(f"{table} is {article(found)} {found} artefact; expected a sweep table (kind sweep: "
                               "the table.h5 that `pkmctl sweep` writes)")
        data = read_sweep_table(table)
        sources.append(_source(table, "sweep"))
    except PkmUserError as error:
        raise PkmConfigError(f"{location}: {error}") from None
    return SweepRun(Path(value), data)


def _source(path: Path, kind: str) -> Source:
    header = read_header(path)
    with open_artefact(path, kind) as f:
        provenance = read_provenance(f)
    return Source(path, kind, sha256_file(path), header.command_line, provenance.config_yaml)


def _run_settings(config, machine: Machine) -> tuple[str, float]:
    """The loop and the sensor-noise level of an ilc-run, from the config it recorded."""
    feedforward = config.nominal_feedforward or config.feedforward is not None
    law = config.feedback.law
    loop = "centralised" if law == "computed_force" else "decentralised_ff" if feedforward else "decentralised"
    return loop, float(machine.sensors.noise_level if config.noise_level is None else config.noise_level)


def _read_learning(path: Path, ref: LearningRunRef, machine: Machine, with_signals: bool) -> LearningRun:
    """The run at `path`, its loop and noise level from the config it recorded."""
    summary = read_learning_summary(path, machine, with_signals)
    loop, level = _run_settings(summary.config, machine)
    return LearningRun(Path(ref.artefact), ref.task, loop, level, summary)
