"""The artefacts a hydraulic machine's report reads (the HSP campaign: `HydraulicReportConfig`),
checked and loaded into plain records (SI units). A missing artefact is named with the stage that
makes it; every artefact must be of the expected kind and made for the report's machine."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pkmctl.artefacts import article, read_header, sha256_file
from pkmctl.config import HydraulicReportConfig
from pkmctl.configio import locate, resolve_path
from pkmctl.errors import PkmUserError
from pkmctl.identification.hydraulic import ActuatorIdentification
from pkmctl.layouts.actuator_table import read_actuator_table
from pkmctl.layouts.tracking import Tracking, read_tracking
from pkmctl.machine.machine import Machine
from pkmctl.report.sources import LearningRun, Source, _read_learning, _source

MADE_BY = {"tracking": "evaluate-actuator-feedforward", "ilc": "ilc-run"}


@dataclass(frozen=True)
class TaskTracking:
    """One task's tracking per controller variant (`path` as the report config writes it)."""

    path: Path
    task: str
    tracking: Tracking


@dataclass(frozen=True)
class HydraulicCampaign:
    """Everything a hydraulic machine's report shows, and the artefacts it came from; `sample_time`
    the controller's (s)."""

    config: HydraulicReportConfig
    actuators: ActuatorIdentification
    tracking: list[TaskTracking]
    learning: list[LearningRun]
    sources: list[Source]
    sample_time: float


def load_hydraulic_campaign(config_path: Path, config: HydraulicReportConfig, machine: Machine) -> HydraulicCampaign:
    """Read every artefact the report config names; the first missing or unfit one is an error."""
    sources: list[Source] = []

    def take(key: str, value: str, kind: str) -> Path:
        path = resolve_path(config_path, value)
        if not path.is_file():
            made_by = "identify-actuators" if kind == "actuator table" else MADE_BY[kind]
            raise PkmUserError(f"{locate(config_path, key)}: {key}: {path} is missing; it is made by the {made_by} "
                               f"stage (`pkmctl {made_by}`, or `make campaign`)")
        if kind == "actuator table":
            sources.append(Source(path, kind, sha256_file(path), "pkmctl identify-actuators", ""))
        else:
            found = read_header(path).kind
            if found != kind:
                raise PkmUserError(f"{locate(config_path, key)}: {key}: {path} is {article(found)} {found} artefact; "
                                   f"expected {article(kind)} {kind} artefact")
            sources.append(_source(path, kind))
        return path

    actuators = read_actuator_table(take("actuators", config.actuators, "actuator table"))
    tracking = [TaskTracking(Path(ref.artefact), ref.task,
                             read_tracking(take(f"tracking[{k}].artefact", ref.artefact, "tracking"), machine,
                                           hydraulic=True))
                for k, ref in enumerate(config.tracking)]
    learning = [_read_learning(take(f"learning[{k}].artefact", ref.artefact, "ilc"), ref, machine, True)
                for k, ref in enumerate(config.learning)]
    return HydraulicCampaign(config, actuators, tracking, learning, sources, float(machine.controller.sample_time))
