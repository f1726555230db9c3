"""A sweep config as its points: for each point and stage the overridden config, validated, and
the artefact it writes, named by the hash of that config and its inputs.

Every point is validated before anything runs: a bad key or value in any point is a
`PkmConfigError` located in the sweep config (`FILE:LINE:COL: point K, stage S: key: message`),
a bad base config in its own file.
"""
from __future__ import annotations

import itertools
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pkmctl
from pkmctl.artefacts import sha256_file
from pkmctl.config import MachinePreset, SweepConfig, SweepStage
from pkmctl.machine.machine import Machine
from pkmctl.presets import build_machine
from pkmctl.configio import config_to_canonical_yaml, load_config, locate, locate_loc, resolve_path, sha256_text
from pkmctl.errors import PkmConfigError
from pkmctl.sweep.stages import STAGES

MAX_LISTED = 20  # error lines shown; the rest are counted
KEY_CHARS = 20  # hex characters of the hash in an artefact's name
PARAMETER_QUANTITIES = ("estimate", "std", "normalised_error", "condition_number")


@dataclass(frozen=True)
class StageRun:
    """One stage of one point: the base config, the dotted keys set in it (an earlier stage's
    artefact given as a path relative to the base config), the artefact it writes, and its key
    (sha256 hex of the command, the validated config and the files it names)."""

    name: str
    command: str
    config: Path
    overrides: dict[str, Any]
    artefact: Path
    key: str
    machine: Path


@dataclass(frozen=True)
class Point:
    """Point `index` (0-based, in the sweep's order): its values by sweep key and its stages."""

    index: int
    values: dict[str, Any]
    stages: tuple[StageRun, ...]


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep: its config and file, its output folder, the varied keys, the points,
    and the machines of the presets the stages name, by path (for reading the artefacts back)."""

    config: SweepConfig
    path: Path
    folder: Path
    keys: tuple[str, ...]
    points: tuple[Point, ...]
    machines: dict[Path, Machine]


def plan_sweep(path: Path, output: Path | None = None) -> SweepPlan:
    """Load the sweep config `path`, expand its points and validate every stage of every point;
    the artefacts go to `output` if given, else to the config's `output` folder."""
    path = Path(path)
    config = load_config(path, SweepConfig)
    folder = Path(output) if output is not None else resolve_path(path, config.output)
    problems = _structure_problems(path, config)
    if problems:
        raise PkmConfigError(problems)
    keys, rows = _point_values(config)
    origins = _value_origins(path, config)
    hashes: dict[Path, str] = {}
    problems, points, machines = [], [], {}
    for index, values in enumerate(rows):
        stages = []
        for stage in config.stages:
            base = resolve_path(path, stage.config)
            overrides, where = _stage_overrides(stage, values, index, origins)
            upstream = {s.name: s for s in stages}
            placeholders = {key: f"@{upstream[source].key}" for key, source in stage.inputs.items()}
            try:
                model = load_config(base, STAGES[stage.command].model, overrides={**overrides, **placeholders,
                                                                                   "output": None}, origins=where)
            except PkmConfigError as error:
                problems.extend(error.messages)
                stages.append(StageRun(stage.name, stage.command, base, {}, Path(), "", Path()))
                continue
            machine = resolve_path(base, model.machine)
            if machine not in machines:
                try:
                    machines[machine] = build_machine(load_config(machine, MachinePreset))
                except PkmConfigError as error:
                    problems.extend(error.messages)
            if machine in machines:
                problems.extend(_checked(STAGES[stage.command].check(model, machines[machine]), base, where))
            key = _stage_key(stage.command, model, base, hashes)
            artefact = folder / "points" / f"{stage.name}-{key[:KEY_CHARS]}.h5"
            for dotted, source in stage.inputs.items():
                overrides[dotted] = os.path.relpath(upstream[source].artefact, base.parent)
            stages.append(StageRun(stage.name, stage.command, base, {**overrides, "output": None}, artefact, key,
                                   machine))
        points.append(Point(index, values, tuple(stages)))
    if problems:
        unique = list(dict.fromkeys(problems))
        more = [f"... and {len(unique) - MAX_LISTED} more problems"] if len(unique) > MAX_LISTED else []
        raise PkmConfigError(unique[:MAX_LISTED] + more)
    return SweepPlan(config, path, folder, keys, tuple(points), machines)


def _stage_overrides(stage: SweepStage, values: dict[str, Any], index: int,
                     origins: dict[tuple, str]) -> tuple[dict[str, Any], dict[str, str]]:
    """The dotted keys point `index` sets in the config of `stage` (its `set`, then the point's
    values), and where each was written (`FILE:LINE:COL: point K, stage S`)."""
    overrides = dict(stage.set)
    where = {key: f"{origins[('set', stage.name, key)]}: stage {stage.name}" for key in stage.set}
    for key, value in values.items():
        name, dotted = key.split(".", 1)
        if name == stage.name:
            overrides[dotted] = value
            where[dotted] = f"{origins[('point', key)]}: point {index}, stage {stage.name}"
    return overrides, where


def _checked(found: list[tuple[str, str]], base: Path, where: dict[str, str]) -> list[str]:
    """The command's own checks as located lines: at the sweep key that set the value, else in
    the base config."""
    lines = []
    for key, text in found:
        setting = [dotted for dotted in where if key == dotted or key.startswith(dotted + ".")]
        origin = where[max(setting, key=len)] if setting else locate(base, key)
        lines.append(f"{origin}: {key}: {text}")
    return lines


def _structure_problems(path: Path, config: SweepConfig) -> list[str]:
    """Sweep keys naming no stage, inputs naming no earlier stage, figures of the wrong stage."""
    names = [s.name for s in config.stages]
    problems = []

    def check_key(loc: tuple, key: str) -> None:
        name, _, dotted = key.partition(".")
        if name not in names or not dotted:
            problems.append(f"{locate_loc(path, loc)}: {key}: a sweep key is <stage>.<dotted key> with a stage "
                            f"of this sweep ({', '.join(names)})")

    for part in ("grid", "zip"):
        for key in getattr(config.points, part):
            check_key(("points", part, key), key)
    if config.points.seeds is not None:
        for k, key in enumerate(config.points.seeds.keys):
            check_key(("points", "seeds", "keys", k), key)
    for i, stage in enumerate(config.stages):
        for key, source in stage.inputs.items():
            if source not in names[:i]:
                problems.append(f"{locate_loc(path, ('stages', i, 'inputs', key))}: stages[{i}].inputs.{key}: "
                                f"{source!r} is not an earlier stage (earlier: {', '.join(names[:i]) or 'none'})")
    commands = dict(zip(names, (s.command for s in config.stages)))
    for i, figure in enumerate(config.figures):
        where = locate_loc(path, ("figures", i))
        wanted = "identify" if figure.quantity in PARAMETER_QUANTITIES else "ilc-run"
        if figure.stage not in commands:
            problems.append(f"{where}: figures[{i}].stage: no stage named {figure.stage!r} ({', '.join(names)})")
        elif commands[figure.stage] != wanted:
            problems.append(f"{where}: figures[{i}].quantity: {figure.quantity} is read from an {wanted} stage; "
                            f"{figure.stage} is {commands[figure.stage]}")
    return problems


def _point_values(config: SweepConfig) -> tuple[tuple[str, ...], list[dict[str, Any]]]:
    """The varied keys and each point's values: grid combinations (last key fastest) x zip rows x seeds."""
    points = config.points
    grid = [dict(zip(points.grid, combo)) for combo in itertools.product(*points.grid.values())]
    length = len(next(iter(points.zip.values()))) if points.zip else 1
    zipped = [{key: values[row] for key, values in points.zip.items()} for row in range(length)]
    seeds = [{}] if points.seeds is None else [
        dict.fromkeys(points.seeds.keys, points.seeds.first + n) for n in range(points.seeds.count)]
    rows = [{**g, **z, **s} for g in grid for z in zipped for s in seeds]
    keys = tuple(dict.fromkeys(key for row in rows for key in row))
    return keys, rows


def _value_origins(path: Path, config: SweepConfig) -> dict[tuple, str]:
    """`FILE:LINE:COL` of every key a point or a stage's `set` takes its value from."""
    origins = {("point", key): locate_loc(path, ("points", part, key))
               for part in ("grid", "zip") for key in getattr(config.points, part)}
    if config.points.seeds is not None:
        origins.update({("point", key): locate_loc(path, ("points", "seeds", "keys", k))
                        for k, key in enumerate(config.points.seeds.keys)})
    for i, stage in enumerate(config.stages):
        origins.update({("set", stage.name, key): locate_loc(path, ("stages", i, "set", key)) for key in stage.set})
    return origins


def _stage_key(command: str, model, base: Path, hashes: dict[Path, str]) -> str:
    """sha256 hex of the pkmctl version, the command, the canonical config and the sha256 of every
    file a text value of the config names (relative to the base config)."""
    files = {}
    for text in _texts(model.model_dump(mode="json")):
        candidate = resolve_path(base, text)
        if not text.startswith("@") and candidate.is_file():
            if candidate not in hashes:
                hashes[candidate] = sha256_file(candidate)
            files[text] = hashes[candidate]
    return sha256_text(json.dumps({"pkmctl": pkmctl.__version__, "command": command,
                                   "config": config_to_canonical_yaml(model), "files": files}, sort_keys=True))


def _texts(value: Any) -> list[str]:
    """Every text value inside a plain mapping or list, in order."""
    if isinstance(value, dict):
        return [t for v in value.values() for t in _texts(v)]
    if isinstance(value, list):
        return [t for v in value for t in _texts(v)]
    return [value] if isinstance(value, str) else []
