"""What `pkmctl identify` reads: each run a config names (a measurement artefact, and the trajectory
it ran or the excitation it followed), checked against its trajectory and against the derivative
route, as a `LoggedRun` for the library's `identify`."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from pkmctl.commands.common import check_inputs, input_path
from pkmctl.config import IdentifyConfig, MeasurementInput
from pkmctl.configio import locate
from pkmctl.errors import PkmConfigError, PkmUserError
from pkmctl.identification.alignment import align
from pkmctl.identification.base import BaseParameters
from pkmctl.identification.stage import LoggedRun, require_samples
from pkmctl.layouts.measurement import read_measurement
from pkmctl.layouts.trajectory import FourierExcitation, read_trajectory
from pkmctl.machine.machine import Machine


def read_run(config_path: Path, config: IdentifyConfig, machine: Machine, basis: BaseParameters,
             item: MeasurementInput, key: str, validation: bool, strict: bool,
             warn: Callable[[str], None] | None, inputs: list[Path]) -> LoggedRun:
    """A measurement (and the trajectory it ran, if given: a stale pair is named, then their match
    is checked) as a run with the excitation it followed; its paths appended to `inputs`. The
    Fourier route of a fitted run without an excitation, or with its window outside the
    measurement, is a located config error."""
    meas_path = input_path(config_path, None, item.measurement, f"{key}.measurement")
    meas = read_measurement(meas_path, machine)
    require_samples(str(meas_path), len(meas.time), basis)
    paths = [meas_path]
    if item.trajectory is not None:
        traj_path = input_path(config_path, None, item.trajectory, f"{key}.trajectory")
        traj = read_trajectory(traj_path, machine)
        paths.append(traj_path)
    check_inputs(paths, strict, warn)
    inputs += paths
    excitation = None
    if item.trajectory is not None:
        match = align(meas.time, meas.lengths, traj.time, traj.lengths, float(machine.controller.sample_time))
        if match.problem:
            raise PkmUserError(f"{meas_path} does not match the trajectory {traj_path} it is said to have run: "
                               f"{match.problem}")
        if traj.excitation is not None:
            ex = traj.excitation
            excitation = replace(ex, window=(ex.window[0] + match.offset, ex.window[1] + match.offset))
    elif item.excitation is not None:
        ex = item.excitation
        excitation = FourierExcitation(ex.fundamental_hz, ex.harmonics, (ex.window_s[0], ex.window_s[1]))
    if config.derivatives.route == "fourier":
        if excitation is None and not validation:
            what = (f"{item.trajectory} is not a Fourier excitation" if item.trajectory is not None else
                    "it needs the excitation: give `trajectory` (the artefact that was run) or `excitation` "
                    "(fundamental_hz, harmonics, window_s of a logged run)")
            raise PkmConfigError(f"{locate(config_path, 'derivatives.route')}: derivatives.route: the Fourier route "
                                 f"needs a Fourier excitation, and {key}: {what}; or use derivatives.route: "
                                 "zero_phase")
        if excitation is not None:
            _check_window(config_path, key, meas_path, meas.time, excitation, item.trajectory is not None)
    return LoggedRun(str(meas_path), meas, excitation)


def _check_window(config_path: Path, key: str, meas_path: Path, time: np.ndarray, excitation: FourierExcitation,
                  from_trajectory: bool) -> None:
    """The excitation's window of whole periods must lie inside the measurement's time span."""
    start, end = excitation.window
    if time[0] <= start and end <= time[-1] + 0.5 * (time[1] - time[0]):
        return
    if from_trajectory:
        raise PkmUserError(f"{meas_path}: its time runs from {time[0]:.6g} to {time[-1]:.6g} s, but the trajectory's "
                           f"excitation window, aligned on its first sample, is [{start:.6g}, {end:.6g}) s: the run was "
                           "logged shorter than the trajectory")
    raise PkmConfigError(f"{locate(config_path, key + '.excitation.window_s')}: {key}.excitation.window_s: "
                         f"[{start:g}, {end:g}] s is not inside the measurement's time, {time[0]:.6g} to "
                         f"{time[-1]:.6g} s ({meas_path}); give the window in the log's own time")
