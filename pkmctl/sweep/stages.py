"""The stages a sweep can chain: each command's config model, the kind of artefact it writes, the
checks its command makes of the config and the machine before reading any file, and how its
runner (`pkmctl/commands/*.py run`) is called in-process on an overridden config."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pydantic import BaseModel

from pkmctl.machine.machine import Machine
from pkmctl.config import (DesignTrajectoryConfig, EvaluateFeedforwardConfig, FeedforwardConfig, IdentifyConfig,
                           IlcConfig, SimulateConfig)

Problems = list[tuple[str, str]]  # (dotted key, what is wrong)


@dataclass(frozen=True)
class Stage:
    """A command as a sweep stage: `run(config, output, command_line, overrides)` writes `output`;
    `check(config, machine)` the problems its command refuses before it reads an input file."""

    model: type[BaseModel]
    kind: str
    run: Callable[[Path, Path, list[str], dict], object]
    check: Callable[[BaseModel, Machine], Problems] = lambda config, machine: []


def _design_check(config: DesignTrajectoryConfig, machine: Machine) -> Problems:
    step = machine.controller.sample_time
    if abs(config.trajectory.sample_time - step) > 1e-12:
        return [("trajectory.sample_time", f"must equal the machine's controller.sample_time {step} s "
                                           f"(got {config.trajectory.sample_time})")]
    return []


def _learn_check(config: IlcConfig, machine: Machine) -> Problems:
    from pkmctl.control.learning_run import config_problems
    return [(key, text) for key, text in config_problems(config, float(machine.controller.sample_time), 0)
            if key != "trials"]


def _design(config, output, line, overrides):
    from pkmctl.commands import design_trajectory
    return design_trajectory.run(config, output, line, overrides=overrides)


def _simulate(config, output, line, overrides):
    from pkmctl.commands import simulate
    return simulate.run(config, output, None, line, True, overrides=overrides)


def _identify(config, output, line, overrides):
    from pkmctl.commands import identify
    return identify.run(config, output, line, overrides=overrides)


def _feedforward(config, output, line, overrides):
    from pkmctl.commands import feedforward
    return feedforward.run(config, output, line, overrides=overrides)


def _evaluate(config, output, line, overrides):
    from pkmctl.commands import evaluate_feedforward
    return evaluate_feedforward.run(config, output, line, True, overrides=overrides)


def _learn(config, output, line, overrides):
    from pkmctl.commands import ilc_run
    return ilc_run.run(config, output, line, overrides=overrides)


STAGES: dict[str, Stage] = {
    "design-trajectory": Stage(DesignTrajectoryConfig, "trajectory", _design, _design_check),
    "simulate": Stage(SimulateConfig, "measurement", _simulate),
    "identify": Stage(IdentifyConfig, "parameters", _identify),
    "feedforward": Stage(FeedforwardConfig, "feedforward", _feedforward),
    "evaluate-feedforward": Stage(EvaluateFeedforwardConfig, "tracking", _evaluate),
    "ilc-run": Stage(IlcConfig, "ilc", _learn, _learn_check),
}
