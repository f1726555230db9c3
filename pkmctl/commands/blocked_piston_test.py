"""`pkmctl blocked-piston-test`: the blocked-piston leakage test on a hydraulic machine's truth plant
(`pkmctl.blocked_piston_test`), written as a measurement artefact (its root attribute
piston_blocked set) for `pkmctl identify-actuators`."""
from __future__ import annotations

from pathlib import Path

from pkmctl.artefacts import Provenance, atomic_h5
from pkmctl.commands.common import load_stage, output_path
from pkmctl.config import BlockedPistonTestConfig
from pkmctl.errors import PkmUserError
from pkmctl.layouts.measurement import HydraulicRecord, write_hydraulic_record
from pkmctl.plant.blocked_piston import blocked_piston_test
from pkmctl.plant.simulate import effective_machine


def run(config_path: Path, output: Path | None, command_line: list[str], *,
        overrides: dict | None = None) -> tuple[Path, HydraulicRecord]:
    """Read the config, run the test, write the measurement artefact; returns its path and the record."""
    config, machine, machine_path = load_stage(config_path, BlockedPistonTestConfig, overrides)
    target = output_path(config_path, output, config.output)
    if getattr(machine.actuator, "kind", None) != "hydraulic":
        raise PkmUserError(f"{config_path}: machine {machine.name!r} has no hydraulic actuators to block")
    machine = effective_machine(machine, config.effects, config.noise_level)
    record = blocked_piston_test(machine, config.test)
    provenance = Provenance.from_config(config, seed_entropy=config.test.seed, inputs=[machine_path])
    with atomic_h5(target, "measurement", command_line, provenance) as out:
        write_hydraulic_record(out, record, machine)
    return target, record
