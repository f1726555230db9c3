"""The artefacts a report reads, checked and loaded into plain records (SI units).

A missing artefact is named with the stage that makes it; every artefact must be of the expected
kind and made for the report's machine preset."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pkmctl.artefacts import (article, open_artefact, read_attribute, read_dataset, read_header, read_provenance,
                              read_recorded_config, sha256_file)
from pkmctl.config import IlcConfig, LearningRunRef, MachinePreset, ReportConfig
from pkmctl.configio import locate, resolve_path
from pkmctl.errors import PkmUserError
from pkmctl.records import TrajectoryRecord, check_machine, read_numbers, read_trajectory

# the stage that makes each kind of artefact, for the message about a missing one
MADE_BY = {"trajectory": "design-trajectory", "measurement": "simulate", "parameters": "identify",
           "tracking": "evaluate-feedforward", "ilc": "ilc-run"}
LAWS = {"phase_lead": "phase lead", "contraction_mapping": "contraction mapping"}
LOOPS = {"decentralised": "PD", "decentralised_ff": "PD + feedforward", "centralised": "computed force + feedforward"}


@dataclass(frozen=True)
class Source:
    """One input artefact of the report: its path as given, kind, sha256, command and config."""

    path: Path
    kind: str
    sha256: str
    command_line: str
    config_yaml: str


@dataclass(frozen=True)
class Parameters:
    """The identified base parameters (B,) with std, nominal values, names, units, definitions; the
    identification's condition number; validation forces (M, 6) N at times (M,) s, where each strut
    moves faster than validation_moving_speed m/s (validation_moving (M, 6) bool), or None."""

    names: list[str]
    units: list[str]
    definitions: list[str]
    estimate: np.ndarray
    std: np.ndarray
    nominal: np.ndarray
    condition_number: float
    model_structure: str
    validation_label: str | None
    validation_time: np.ndarray | None
    validation_measured: np.ndarray | None
    validation_identified: np.ndarray | None
    validation_nominal: np.ndarray | None
    validation_moving: np.ndarray | None
    validation_moving_speed: float | None


@dataclass(frozen=True)
class Tracking:
    """Tracking errors (N, 6) m and path errors (N,) m per feedforward variant, masks (N,) bool."""

    time: np.ndarray
    moving: np.ndarray
    constant: np.ndarray
    error_true: dict[str, np.ndarray]
    error_measured: dict[str, np.ndarray]
    path_error: dict[str, np.ndarray]


@dataclass(frozen=True, eq=False)
class LearningRun:
    """One `ilc-run` artefact (`path` as the report config writes it): its loop and sensor-noise
    level as the run's own config says, e_RMS (J, 6) m per trial and strut on the true lengths, the
    noise floor (6,) m, the true errors (N, 6) m of the first and last trial (or None), the design
    (gate factor, gains (6,), phase-lead cutoffs (6,) Hz or None, Nyquist data (6, F) or None)."""

    path: Path
    task: str
    loop: str
    law: str
    noise_level: float
    time: np.ndarray
    e_rms_true: np.ndarray
    noise_floor: np.ndarray
    first_error: np.ndarray
    last_error: np.ndarray
    factor: float
    factor_freq_hz: float
    per_strut_factor: float
    band_hz: float
    gains: np.ndarray
    cutoffs: np.ndarray | None
    nyquist: np.ndarray | None
    diverged: bool

    @property
    def label(self) -> str:
        return f"{self.task}, {LAWS.get(self.law, self.law)}, {LOOPS[self.loop]}"


@dataclass(frozen=True)
class Campaign:
    """Everything a report shows, and the artefacts it came from."""

    config: ReportConfig
    excitation: TrajectoryRecord
    excitation_attrs: dict
    parameters: Parameters
    tracking: Tracking
    learning: list[LearningRun]
    noise_study: list[tuple[float, LearningRun]]
    long_runs: list[LearningRun]
    sources: list[Source]


def load_campaign(config_path: Path, config: ReportConfig, preset: MachinePreset) -> Campaign:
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
        run = _read_learning(path, ref, preset, with_signals)
        if ref.loop is not None and ref.loop != run.loop:
            raise PkmUserError(f"{locate(config_path, key + '.loop')}: {key}.loop: {ref.loop}, but {run.path} ran "
                               f"the {run.loop} loop ({LOOPS[run.loop]})")
        if level is not None and not np.isclose(level, run.noise_level):
            raise PkmUserError(f"{locate(config_path, key + '.level')}: {key}.level: {level:g}, but {run.path} ran "
                               f"with sensor-noise level {run.noise_level:g}")
        return run

    excitation_path = take("excitation.trajectory", config.excitation.trajectory, "trajectory")
    excitation = read_trajectory(excitation_path, preset)
    with open_artefact(excitation_path, "trajectory") as f:
        attrs = {k: read_attribute(f, k, float, "/design") for k, v in (f["design"].attrs.items() if "design" in f else ())
                 if isinstance(v, (int, float, np.number)) and not isinstance(v, (bool, np.bool_))}
    measurement_path = take("excitation.measurement", config.excitation.measurement, "measurement")
    with open_artefact(measurement_path, "measurement") as f:
        check_machine(measurement_path, f, preset, "measurement")
    parameters = _read_parameters(take("parameters", config.parameters, "parameters"), preset)
    tracking = _read_tracking(take("tracking", config.tracking, "tracking"), preset)
    learning = [learning_run(f"learning[{k}]", ref, True) for k, ref in enumerate(config.learning)]
    noise = [(run.level, learning_run(f"noise_study[{k}]", LearningRunRef(artefact=run.artefact, task="noise study"),
                                      False, run.level)) for k, run in enumerate(config.noise_study)]
    long_runs = [learning_run(f"long_runs[{k}]", ref, False) for k, ref in enumerate(config.long_runs)]
    return Campaign(config, excitation, attrs, parameters, tracking, learning,
                    noise, long_runs, sources)


def _source(path: Path, kind: str) -> Source:
    header = read_header(path)
    with open_artefact(path, kind) as f:
        provenance = read_provenance(f)
    return Source(path, kind, sha256_file(path), header.command_line, provenance.config_yaml)


def _text_list(f, path: Path, name: str, count: int | None = None) -> list[str]:
    value = read_dataset(f, name)
    if isinstance(value, str) or getattr(value, "dtype", None) is None or value.dtype.kind not in "OUS":
        raise PkmUserError(f"{path}: dataset {name!r} should hold text")
    if count is not None and value.shape != (count,):
        raise PkmUserError(f"{path}: dataset {name!r} has shape {value.shape}, expected ({count},)")
    return [v.decode() if isinstance(v, bytes) else str(v) for v in value]


def _shaped(f, path: Path, name: str, shape: tuple, units: str | None = None) -> np.ndarray:
    """A numeric dataset of the given shape (None in `shape`: any length there)."""
    array = read_numbers(f, path, name, units)
    if array.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, array.shape)):
        wanted = "(" + ", ".join("any" if n is None else str(n) for n in shape) + ")"
        raise PkmUserError(f"{path}: dataset {name!r} has shape {array.shape}, expected {wanted}")
    return array


def _read_parameters(path: Path, preset: MachinePreset) -> Parameters:
    with open_artefact(path, "parameters") as f:
        check_machine(path, f, preset, "parameter artefact")
        names = _text_list(f, path, "names")
        b = len(names)
        values = {name: _shaped(f, path, name, (b,)) for name in ("estimate", "std", "nominal")}
        validation = [None] * 7
        if "validation/0" in f:
            time = _shaped(f, path, "validation/0/time", (None,), "s")
            validation = [read_attribute(f, "measurement", str, "/validation/0", "validation"), time] + [
                _shaped(f, path, f"validation/0/{name}", (len(time), 6), "N")
                for name in ("measured_forces", "identified_forces", "nominal_forces")] + [
                _shaped(f, path, "validation/0/moving", (len(time), 6), "1") > 0,
                read_attribute(f, "moving_speed", float, "/validation/0")]
        return Parameters(names, _text_list(f, path, "units", b), _text_list(f, path, "definitions", b),
                          values["estimate"], values["std"], values["nominal"],
                          read_attribute(f, "condition_number", float), read_attribute(f, "model_structure", str, default=""), *validation)


def _read_tracking(path: Path, preset: MachinePreset) -> Tracking:
    with open_artefact(path, "tracking") as f:
        check_machine(path, f, preset, "tracking artefact")
        time = _shaped(f, path, "time", (None,), "s")
        n = len(time)
        variants = [v for v in ("pd", "rigid_body", "rigid_body_friction", "nominal", "exact") if v in f]
        if "pd" not in variants:
            raise PkmUserError(f"{path}: the tracking artefact has no PD-only run (variant pd); the report compares with it")
        signals = {name: {v: _shaped(f, path, f"{v}/{name}", shape, "m") for v in variants}
                   for name, shape in (("error_true", (n, 6)), ("error_measured", (n, 6)), ("path_error", (n,)))}
        masks = [_shaped(f, path, name, (n,), "1") > 0.5 for name in ("moving", "constant_velocity")]
    if not masks[0].any():
        raise PkmUserError(f"{path}: dataset 'moving' marks no sample: the desired motion never moves")
    return Tracking(time, *masks, **signals)


def _run_settings(file, preset: MachinePreset) -> tuple[str, float]:
    """The loop and the sensor-noise level of an ilc-run (open as `file`), from the config it recorded."""
    config = read_recorded_config(file, IlcConfig)
    feedforward = config.nominal_feedforward or config.feedforward is not None
    law = config.feedback.law
    loop = "centralised" if law == "computed_force" else "decentralised_ff" if feedforward else "decentralised"
    return loop, float(preset.sensors.noise_level if config.noise_level is None else config.noise_level)


def _read_learning(path: Path, ref: LearningRunRef, preset: MachinePreset, with_signals: bool) -> LearningRun:
    """The run at `path`, its loop and noise level from the config it recorded."""
    with open_artefact(path, "ilc") as f:
        check_machine(path, f, preset, "learning run")
        law = read_attribute(f, "law", str, default="")
        if law not in LAWS:
            raise PkmUserError(f"{path}: attribute 'law' is {law!r}; expected one of {', '.join(LAWS)}")
        loop, level = _run_settings(f, preset)
        time = _shaped(f, path, "time", (None,), "s")
        e_true = _shaped(f, path, "e_rms_true", (None, 6), "m")
        if len(e_true) == 0:
            raise PkmUserError(f"{path}: the run holds no trial")
        errors = f.get("trials/error_true")
        if errors is None or errors.ndim != 3 or errors.shape[1:] != (len(time), 6) or errors.shape[0] != len(e_true):
            raise PkmUserError(f"{path}: dataset 'trials/error_true' is missing or does not match its "
                               f"{len(e_true)} trials of {len(time)} samples")
        first, last = (np.asarray(errors[j], dtype=float) for j in (0, -1)) if with_signals else (None, None)
        phase_lead = law == "phase_lead"
        nyquist = None
        if phase_lead:
            freqs = _shaped(f, path, "design/nyquist_freqs", (None,), "Hz")
            nyquist = (_shaped(f, path, "design/nyquist_real", (6, len(freqs)))
                       + 1j * _shaped(f, path, "design/nyquist_imag", (6, len(freqs))))
        return LearningRun(
            Path(ref.artefact), ref.task, loop, law, level, time, e_true, _shaped(f, path, "noise_floor", (6,), "m"),
            first, last, read_attribute(f, "coupled_factor", float), read_attribute(f, "coupled_factor_freq_hz", float),
            read_attribute(f, "per_strut_factor", float), read_attribute(f, "band_hz", float), _shaped(f, path, "design/gains", (6,)),
            _shaped(f, path, "design/cutoffs", (6,), "Hz") if phase_lead else None, nyquist,
            read_attribute(f, "diverged", bool, default=False))
