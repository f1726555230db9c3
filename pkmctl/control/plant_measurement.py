"""The closed loop's dynamics from strut reference to measured strut length, measured on the full
simulated plant around a task's motion (SI units: references and lengths in m), by the multisine
runs of `control.response`: one strut at a time, the multisine and its offset added to the reference
of the running task; every run with the same noise seed, so that sensor noise and the task's own error cancel in the
difference to the run without excitation, up to the plant's nonlinearity.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from pkmctl.config import PlantMeasurementConfig
from pkmctl.control.response import FrequencyResponse, multisine_runs, response_from_runs
from pkmctl.machine.machine import Machine
from pkmctl.errors import PkmUserError
from pkmctl.plant.simulate import Reference, RunSettings, simulate_closed_loop


def measure_response(machine: Machine, ref: Reference, settings: RunSettings,
                     measurement: PlantMeasurementConfig = PlantMeasurementConfig(),
                     progress: Callable[[str], None] | None = None) -> FrequencyResponse:
    """Measure the 6 x 6 response around the motion of `ref` (`control.response`) with the
    multisine and offset of `measurement` (period s, top frequency Hz, rms m, dc_fraction, seed), G(0)
    first; the reference must last at least two periods. A run that a safety monitor stopped is refused (PkmUserError)."""
    design = multisine_runs(len(ref.time), 6, machine.controller.sample_time, measurement)
    base = _untripped(simulate_closed_loop(machine, ref, settings)).measured_lengths
    outputs = []
    for strut in range(6):
        if progress:
            progress(f"measuring the response to strut {strut + 1} of 6")
        run = simulate_closed_loop(machine, replace(ref, lengths=ref.lengths + design.excitations[strut]), settings)
        outputs.append(_untripped(run).measured_lengths)
    return response_from_runs(design, base, np.array(outputs))


def _untripped(run):
    """A run of the response measurement, refused when a safety monitor stopped it."""
    if run.trip is not None:
        raise PkmUserError(f"measuring the closed loop's response: {run.trip.describe()}")
    return run
