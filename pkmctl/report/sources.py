"""The artefacts a report reads, checked and loaded into plain records (SI units).

A missing artefact is named with the stage that makes it; every artefact must be of the expected
kind and made for the report's machine preset."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pkmctl.artefacts import open_artefact, read_dataset, read_header, read_provenance, sha256_file
from pkmctl.config import LearningRunRef, MachinePreset, ReportConfig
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
    identification's condition number; validation forces (M, 6) N at times (M,) s, or None."""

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


@dataclass(frozen=True)
class Tracking:
    """Tracking errors (N, 6) m and path errors (N,) m per feedforward variant, masks (N,) bool."""

    time: np.ndarray
    moving: np.ndarray
    constant: np.ndarray
    error_true: dict[str, np.ndarray]
    error_measured: dict[str, np.ndarray]
    path_error: dict[str, np.ndarray]


@dataclass(frozen=True)
class LearningRun:
    """One `ilc-run` artefact (`path` as the report config writes it): e_RMS (J, 6) m per trial and strut, the noise floor (6,) m, the true
    errors (N, 6) m of the first and last trial, the design (gate factor, gains, phase-lead cutoffs
    (6,) Hz or None, Nyquist data (6, F) or None at nyquist_freqs (F,) Hz)."""

    path: Path
    task: str
    loop: str
    law: str
    time: np.ndarray
    e_rms_true: np.ndarray
    e_rms_measured: np.ndarray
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
    nyquist_freqs: np.ndarray | None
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
        if not path.is_file():
            raise PkmUserError(f"{locate(config_path, key)}: {key}: {path} is missing; it is made by the "
                               f"{MADE_BY[kind]} stage (`pkmctl {MADE_BY[kind]}`, or `make campaign`)")
        sources.append(_source(path, kind))
        return path

    excitation_path = take("excitation.trajectory", config.excitation.trajectory, "trajectory")
    excitation = read_trajectory(excitation_path, preset)
    with open_artefact(excitation_path, "trajectory") as f:
        attrs = dict(f["design"].attrs) if "design" in f else {}
    take("excitation.measurement", config.excitation.measurement, "measurement")
    parameters = _read_parameters(take("parameters", config.parameters, "parameters"), preset)
    tracking = _read_tracking(take("tracking", config.tracking, "tracking"), preset)
    learning = [_read_learning(take(f"learning[{k}].artefact", ref.artefact, "ilc"), ref, preset, True)
                for k, ref in enumerate(config.learning)]
    noise = [(run.level, _read_learning(take(f"noise_study[{k}].artefact", run.artefact, "ilc"),
                                        LearningRunRef(artefact=run.artefact, task="noise study"), preset, False))
             for k, run in enumerate(config.noise_study)]
    long_runs = [_read_learning(take(f"long_runs[{k}].artefact", ref.artefact, "ilc"), ref, preset, False)
                 for k, ref in enumerate(config.long_runs)]
    return Campaign(config, excitation, {k: float(v) for k, v in attrs.items()}, parameters, tracking, learning,
                    noise, long_runs, sources)


def _source(path: Path, kind: str) -> Source:
    header = read_header(path)
    if header.kind != kind:
        raise PkmUserError(f"{path} is a {header.kind} artefact; the report needs a {kind} artefact here")
    with open_artefact(path, kind) as f:
        provenance = read_provenance(f)
    return Source(path, kind, sha256_file(path), header.command_line, provenance.config_yaml)


def _text_list(f, path: Path, name: str) -> list[str]:
    value = read_dataset(f, name)
    if isinstance(value, str) or getattr(value, "dtype", None) is None or value.dtype.kind not in "OUS":
        raise PkmUserError(f"{path}: dataset {name!r} should hold text")
    return [v.decode() if isinstance(v, bytes) else str(v) for v in value]


def _attr(f, path: Path, name: str, group: str = "/") -> float:
    try:
        return float(f[group].attrs[name])
    except (KeyError, TypeError, ValueError):
        raise PkmUserError(f"{path}: attribute {name!r} of {group} is missing or not a number") from None


def _read_parameters(path: Path, preset: MachinePreset) -> Parameters:
    with open_artefact(path, "parameters") as f:
        check_machine(path, f.attrs, preset, "parameter artefact")
        names = _text_list(f, path, "names")
        values = {name: read_numbers(f, path, name) for name in ("estimate", "std", "nominal")}
        for name, array in values.items():
            if array.shape != (len(names),):
                raise PkmUserError(f"{path}: dataset {name!r} has shape {array.shape}, expected ({len(names)},)")
        validation = [None] * 5
        if "validation/0" in f:
            validation = [str(f["validation/0"].attrs.get("measurement", "validation"))] + [
                read_numbers(f, path, f"validation/0/{name}", "s" if name == "time" else "N")
                for name in ("time", "measured_forces", "identified_forces", "nominal_forces")]
        return Parameters(names, _text_list(f, path, "units"), _text_list(f, path, "definitions"),
                          values["estimate"], values["std"], values["nominal"],
                          _attr(f, path, "condition_number"), str(f.attrs.get("model_structure", "")), *validation)


def _read_tracking(path: Path, preset: MachinePreset) -> Tracking:
    with open_artefact(path, "tracking") as f:
        check_machine(path, f.attrs, preset, "tracking artefact")
        time = read_numbers(f, path, "time", "s")
        variants = [v for v in ("pd", "rigid_body", "rigid_body_friction", "nominal", "exact") if v in f]
        if "pd" not in variants:
            raise PkmUserError(f"{path}: the tracking artefact has no PD-only run (variant pd); the report compares with it")
        signals = {name: {v: read_numbers(f, path, f"{v}/{name}", "m") for v in variants}
                   for name in ("error_true", "error_measured", "path_error")}
        masks = [read_numbers(f, path, name, "1") > 0.5 for name in ("moving", "constant_velocity")]
    return Tracking(time, *masks, **signals)


def _read_learning(path: Path, ref: LearningRunRef, preset: MachinePreset, with_signals: bool) -> LearningRun:
    with open_artefact(path, "ilc") as f:
        check_machine(path, f.attrs, preset, "learning run")
        time = read_numbers(f, path, "time", "s")
        e_true, e_meas = (read_numbers(f, path, name, "m") for name in ("e_rms_true", "e_rms_measured"))
        errors = f.get("trials/error_true")
        if errors is None or errors.ndim != 3 or errors.shape[1:] != (len(time), 6) or errors.shape[0] != len(e_true):
            raise PkmUserError(f"{path}: dataset 'trials/error_true' is missing or does not match its "
                               f"{len(e_true)} trials of {len(time)} samples")
        first, last = (np.asarray(errors[j], dtype=float) for j in (0, -1)) if with_signals else (None, None)
        phase_lead = "design/nyquist_real" in f
        return LearningRun(
            Path(ref.artefact), ref.task, ref.loop, str(f.attrs.get("law", "")), time, e_true, e_meas,
            read_numbers(f, path, "noise_floor", "m"), first, last,
            _attr(f, path, "coupled_factor"), _attr(f, path, "coupled_factor_freq_hz"),
            _attr(f, path, "per_strut_factor"), _attr(f, path, "band_hz"), read_numbers(f, path, "design/gains"),
            read_numbers(f, path, "design/cutoffs", "Hz") if phase_lead else None,
            (read_numbers(f, path, "design/nyquist_real") + 1j * read_numbers(f, path, "design/nyquist_imag"))
            if phase_lead else None,
            read_numbers(f, path, "design/nyquist_freqs", "Hz") if phase_lead else None,
            bool(f.attrs.get("diverged", False)))

