"""Layouts of learning control through files (docs/real-machine.md):

- kind "response_excitation" (`pkmctl response-excitation`): time (N,) s, excitation (k, N, k) m (run
  i + 1 excites channel i with its multisine and offset; run 0 has none), bins (F,) 1 (0 first when
  there is an offset); attrs n_period, periods, sample_time.
- kind "response" (`response-build`, `response-import`): plant/freqs (F,) Hz (from 0 Hz with a
  measured G(0)), plant/response_real,
  _imag, plant/coherence (F, k, k) 1 (output, input); plant/inputs (k, M) m and plant/outputs
  (k, M, k) m, the multisine data, when measured here; attrs sample_time, source.
- kind "ilc_design" (`ilc-design`): the response's datasets, design/gains (k,) 1, design/rho (F,) 1
  and what the law stores of its tuning; attrs law, coupled_factor, coupled_factor_freq_hz,
  per_strut_factor, band_hz, n_samples; the law's config in the provenance.
- kind "ilc_history" (`ilc-step`): time (N,) s, trials/correction and trials/error_measured
  (J, N, 6) m, e_rms_measured (J, 6) m, trigger_offset (J,) samples, noise_floor (6,) m when known;
  attrs design_sha256, next_correction_sha256 (`correction_sha256` of the correction this step wrote
  with it).
- the next correction is kind "correction" (`layouts.strut_signal`) with attrs design_sha256 and
  trial (the trial it is for).
Every one carries the machine's identity.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from pkmctl.artefacts import ArtefactWriter, open_artefact, read_attribute, read_recorded_config, sha256_file
from pkmctl.control.laws.base import GatedDesign
from pkmctl.control.learning_step import TrialHistory
from pkmctl.control.response import Excitation, FrequencyResponse
from pkmctl.errors import PkmUserError
from pkmctl.layouts.fields import Field, check_machine, read_field, read_fields, write_fields, write_machine_identity
from pkmctl.layouts.strut_signal import SIGNALS, TIME
from pkmctl.machine.machine import Machine

EXCITATION = {
    "time": Field("time", "s", "sample times of each run", ("N",)),
    "excitation": Field("excitation", "m", "multisine and offset added to the strut reference, run i + 1 "
                        "exciting strut i", ("k", "N", "k")),
    "bins": Field("bins", "1", "excited DFT bins of one period (0: the offset, G(0))", ("F",)),
}
RESPONSE = {
    "freqs": Field("plant/freqs", "Hz", "frequencies of the measured response", ("F",)),
    "response_real": Field("plant/response_real", "1", "G (F, output, input), real part", ("F", "k", "k")),
    "response_imag": Field("plant/response_imag", "1", "G (F, output, input), imaginary part", ("F", "k", "k")),
    "coherence": Field("plant/coherence", "1", "quality of each response entry", ("F", "k", "k")),
}
DATA = {
    "inputs": Field("plant/inputs", "m", "multisine of each excited strut over the whole periods after the first",
                    ("k", "M")),
    "outputs": Field("plant/outputs", "m", "measured response of every strut to it (excited run minus run 0)",
                     ("k", "M", "k")),
}
DESIGN = {
    "gains": Field("design/gains", "1", "learning gain per strut", ("k",)),
    "rho": Field("design/rho", "1", "spectral radius of Q (I - G L) per frequency", ("F",)),
}
HISTORY = {
    "time": Field("time", "s", "sample times of a trial", ("N",)),
    "corrections": Field("trials/correction", "m", "strut reference correction each trial ran with", ("J", "N", 6)),
    "errors": Field("trials/error_measured", "m", "desired minus measured strut length, aligned", ("J", "N", 6)),
    "e_rms": Field("e_rms_measured", "m", "eq. 29 per trial and strut, measured", ("J", 6)),
    "offsets": Field("trigger_offset", "1", "samples the log started after the played file (negative: before), aligned", ("J",)),
    "floor": Field("noise_floor", "m", "eq. 29 of two trials without learning, per strut", (6,)),
}


def write_excitation(out: ArtefactWriter, time: np.ndarray, design: Excitation, machine: Machine) -> None:
    write_fields(out, EXCITATION, {"time": time, "excitation": design.excitations, "bins": design.bins})
    out.attrs("/", n_period=design.n_period, periods=design.periods, sample_time=design.sample_time)
    write_machine_identity(out, machine)


def read_excitation(path: Path, machine: Machine) -> tuple[np.ndarray, Excitation]:
    with open_artefact(path, "response_excitation") as f:
        check_machine(path, f, machine, "response excitation")
        values = read_fields(f, path, EXCITATION)
        attrs = {key: read_attribute(f, key, int) for key in ("n_period", "periods")}
        h = read_attribute(f, "sample_time", float)
    return values["time"], Excitation(values["excitation"], values["bins"].astype(int), attrs["n_period"],
                                      attrs["periods"], h)


def write_response(out: ArtefactWriter, response: FrequencyResponse, machine: Machine, source: str) -> None:
    write_fields(out, RESPONSE, {"freqs": response.freqs, "response_real": response.response.real,
                                 "response_imag": response.response.imag, "coherence": response.coherence})
    if response.has_data:
        write_fields(out, DATA, {"inputs": response.inputs, "outputs": response.outputs})
    out.attrs("/", sample_time=float(response.sample_time), source=source)
    write_machine_identity(out, machine)


def _response(f, path: Path) -> FrequencyResponse:
    dims: dict[str, int] = {}
    values = read_fields(f, path, RESPONSE, dims)
    data = read_fields(f, path, DATA, dims) if DATA["inputs"].path in f else {"inputs": np.zeros(0),
                                                                              "outputs": np.zeros(0)}
    return FrequencyResponse(values["freqs"], values["response_real"] + 1j * values["response_imag"],
                             values["coherence"], data["inputs"], data["outputs"], read_attribute(f, "sample_time", float))


def read_response(path: Path, machine: Machine) -> FrequencyResponse:
    """The response of a response artefact made for `machine`, at its sample time."""
    with open_artefact(path, "response") as f:
        check_machine(path, f, machine, "response")
        response = _response(f, path)
    if abs(response.sample_time - machine.controller.sample_time) > 1e-12:
        raise PkmUserError(f"{path}: the response was measured at a sample time of {response.sample_time:g} s, "
                           f"but machine {machine.name!r} samples at {machine.controller.sample_time:g} s")
    return response


def write_design(out: ArtefactWriter, response: FrequencyResponse, design: GatedDesign, n_samples: int,
                 machine: Machine) -> None:
    write_response(out, response, machine, "ilc-design")
    write_fields(out, DESIGN, {"gains": design.law.gains, "rho": design.rho})
    for name, (values, units, long_name) in design.law.datasets(response.freqs).items():
        out.dataset(f"design/{name}", values, units, long_name)
    out.attrs("/", law=design.kind, coupled_factor=design.factor, coupled_factor_freq_hz=design.factor_freq_hz,
              per_strut_factor=design.per_channel_factor, band_hz=design.law.band_hz, n_samples=n_samples)


def read_design(path: Path, machine: Machine, model) -> tuple[FrequencyResponse, object, int, float, float]:
    """The response, the recorded config (as `model`), the trial length, the gate factor and the
    law's band (Hz) of a design artefact made for `machine`."""
    with open_artefact(path, "ilc_design") as f:
        check_machine(path, f, machine, "learning design")
        return (_response(f, path), read_recorded_config(f, model), read_attribute(f, "n_samples", int),
                read_attribute(f, "coupled_factor", float), read_attribute(f, "band_hz", float))


def correction_sha256(correction: np.ndarray) -> str:
    """Hex sha256 of a correction's doubles (little-endian, time first): what a history records of the
    correction written with it, so that one from another run of that step is refused."""
    return hashlib.sha256(np.ascontiguousarray(correction, dtype="<f8").tobytes()).hexdigest()


def write_history(out: ArtefactWriter, time: np.ndarray, history: TrialHistory, design_sha256: str,
                  next_correction: np.ndarray, machine: Machine) -> None:
    write_fields(out, HISTORY, {"time": time, "corrections": history.corrections, "errors": history.errors,
                                "e_rms": history.e_rms, "offsets": history.offsets})
    if history.floor is not None:
        write_fields(out, HISTORY, {"floor": history.floor})
    out.attrs("/", design_sha256=design_sha256, next_correction_sha256=correction_sha256(next_correction))
    write_machine_identity(out, machine)


def read_history(path: Path, machine: Machine, design_path: Path, n_samples: int) -> TrialHistory:
    """The trial history of an earlier step with the design of `design_path`, trials of `n_samples`."""
    with open_artefact(path, "ilc_history") as f:
        check_machine(path, f, machine, "trial history")
        _same_design(path, f, design_path, "trial history")
        dims: dict[str, int] = {}
        values = read_fields(f, path, HISTORY, dims, keys=("time", "corrections", "errors", "e_rms", "offsets"))
        floor = read_field(f, path, HISTORY["floor"], dims) if HISTORY["floor"].path in f else None
    if dims["N"] != n_samples:
        raise PkmUserError(f"{path}: the history's trials have {dims['N']} samples, the design's {n_samples}")
    return TrialHistory(values["corrections"], values["errors"], values["e_rms"], values["offsets"].astype(int), floor)


def read_next_correction(path: Path, machine: Machine, design_path: Path, trial: int, n_samples: int,
                         history_path: Path) -> np.ndarray:
    """The correction (N, 6) m an earlier step wrote for trial `trial` with the design of `design_path`,
    the one it wrote with the history of `history_path`."""
    with open_artefact(path, "correction") as f:
        check_machine(path, f, machine, "correction")
        _same_design(path, f, design_path, "correction")
        made_for = read_attribute(f, "trial", int, default=-1)
        if made_for != trial:
            raise PkmUserError(f"{path}: this correction was made for trial {made_for}, but the history holds "
                               f"{trial} trials (it is the correction of trial {trial} that the history expects)")
        array = read_field(f, path, SIGNALS["correction"], {})
    if array.shape != (n_samples, 6):
        raise PkmUserError(f"{path}: the correction has {array.shape[0]} samples, the design's trials {n_samples}")
    with open_artefact(history_path, "ilc_history") as f:
        recorded = read_attribute(f, "next_correction_sha256", str, default="")
    if recorded != correction_sha256(array):
        raise PkmUserError(f"{path}: not the correction this history's last step wrote ({history_path} records one of "
                           f"sha256 {recorded[:12] or 'none'}, this one is {correction_sha256(array)[:12]}): give the "
                           "correction and the history one step wrote together")
    return array


def write_next_correction(out: ArtefactWriter, time: np.ndarray, correction: np.ndarray, design_sha256: str,
                          trial: int, machine: Machine) -> None:
    write_fields(out, {"time": TIME, "signal": SIGNALS["correction"]}, {"time": time, "signal": correction})
    out.attrs("/", design_sha256=design_sha256, trial=trial)
    write_machine_identity(out, machine)


def _same_design(path: Path, f, design_path: Path, what: str) -> None:
    recorded = read_attribute(f, "design_sha256", str, default="")
    if recorded != sha256_file(design_path):
        raise PkmUserError(f"{path}: this {what} was made with another learning design (sha256 {recorded[:12] or 'none'}) "
                           f"than {design_path} (sha256 {sha256_file(design_path)[:12]}); use the files of one design")
