"""Corrupted artefacts through the commands that read them.

One small valid artefact of each kind is made once per module with the real console script: a
trajectory (a 2 cm circle, about 1.7 s), a measurement (a 2-period Fourier excitation simulated
under PD, about 6 s) and parameters (`pkmctl identify` on that measurement). Copies are corrupted:
truncated at 10 lengths, 30 single-bit flips at seeded random offsets (most land in raw data), 20
more in the metadata (the bytes outside every dataset's raw data), zero-filled 4 KiB blocks, and
edits made with h5py (NaN or Inf in a float dataset, a dataset deleted, a dataset's units changed,
the schema attribute removed, and a few more). Each goes to the command that reads it (trajectory:
`simulate -t`; measurement: `identify`; parameters: `feedforward`) and to `pkmctl inspect`.

A refusal must exit 1 or 2 with one stderr line, no traceback, nothing on stdout (for the stage
commands) and no output or temporary file written. A command may succeed only when the corruption
left what it reads intact: for a stage command the datasets and attributes it reads, opened with
h5py, equal the original's; for `inspect` the file opens with h5py and everything inspect shows
reads (a well-formed file with other values is described, not refused). The outcomes are asserted
per corruption below and counted in the summary test.

268 corrupted files, 536 runs: each starting pkmctl afresh would take minutes of imports, so they
go through a small driver that imports pkmctl once and forks one child per run; the child runs the
console script's entry point `pkmctl.cli:main` with the run's argv, cwd and stdout/stderr files,
and an exception escaping it is printed as Python prints it (a traceback, exit 1). A sample of the
runs is repeated through the real console script to check that the driver gives the same exit and
stderr.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import unicodedata
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
import pytest
from tests.helpers import SERVED

REPO = Path(__file__).resolve().parents[1]
PRESET = REPO / "configs" / "machines" / "palida.yaml"
PKMCTL = Path(sys.executable).parent / "pkmctl"
ENV = dict(os.environ, OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", OMP_NUM_THREADS="1")
SEED = 20240611
TRUNCATIONS = 10
RANDOM_FLIPS = 30
METADATA_FLIPS = 20
BLOCK = 4096

CIRCLE = """machine: machines/palida.yaml
trajectory:
  kind: circle
  centre: [0.0, 0.0, 0.65]
  radius: 0.02
  path_speed: 0.1
  laps: 1
  ramp_time: 0.2
  rest_before: 0.05
  rest_after: 0.05
"""
EXCITATION = """machine: machines/palida.yaml
trajectory:
  kind: fourier
  fundamental_hz: 0.4
  periods: 2
  fade_time: 0.5
  offset: [0.0, 0.0, 0.65, 0.0, 0.0, 0.0]
  a:
    - [0.060, 0.015, 0.008]
    - [0.040, -0.020, 0.006]
    - [0.030, 0.010, -0.006]
    - [0.080, 0.020, 0.010]
    - [0.060, -0.030, 0.012]
    - [0.120, 0.030, -0.015]
  b:
    - [0.0, 0.020, -0.006]
    - [0.020, 0.0, 0.008]
    - [0.0, -0.012, 0.004]
    - [0.0, 0.030, 0.010]
    - [0.030, 0.0, -0.010]
    - [0.0, 0.040, 0.012]
"""


def simulate_config(trajectory: str, seed: int, extra: str = "") -> str:
    return f"machine: machines/palida.yaml\ntrajectory: {trajectory}\nseed: {seed}\n{extra}"


def identify_config(measurement: str) -> str:
    return f"machine: machines/palida.yaml\nmeasurements:\n  - measurement: {measurement}\n    trajectory: exc.h5\n"


def feedforward_config(parameters: str) -> str:
    return f"machine: machines/palida.yaml\ntrajectory: circ.h5\nparameters: {parameters}\n"


def pkmctl(cwd: Path, *args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([str(PKMCTL), *args], cwd=cwd, capture_output=True, text=True, env=SERVED, timeout=timeout)


def must(result: subprocess.CompletedProcess) -> None:
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr


# --- what each command reads ---------------------------------------------------------------------------

TRAJECTORY_READ = ["time", "pose", "pose_dot", "pose_ddot", "twist", "twist_dot", "lengths", "length_rates",
                   "length_accelerations", "nominal_forces"]
MEASUREMENT_READ = ["time", "measured/lengths", "measured/forces", "measured/commanded_forces",
                    "measured/reference_lengths", "measured/feedforward"]
PARAMETERS_READ = ["names", "standard/names", "standard/base_columns", "standard/dependent_columns",
                   "standard/grouping", "estimate", "nominal"]
ROOT_READ = ["pkmctl_schema", "schema_version", "machine_name", "machine_sha256"]


@dataclass(frozen=True)
class Kind:
    name: str
    original: str    # file name in the data folder
    command: str     # the stage command that reads it
    reads: list[str]  # datasets it reads
    attrs: list[str]  # root attributes it reads
    float_dataset: str  # a float dataset it reads (for NaN / Inf)
    units_dataset: str  # a dataset it reads, whose units are changed


KINDS = {
    "trajectory": Kind("trajectory", "circ.h5", "simulate", TRAJECTORY_READ, ROOT_READ + ["description"],
                       "lengths", "lengths"),
    "measurement": Kind("measurement", "exc_pd.h5", "identify", MEASUREMENT_READ, ROOT_READ, "measured/forces",
                        "measured/lengths"),
    "parameters": Kind("parameters", "params.h5", "feedforward", PARAMETERS_READ,
                       ROOT_READ + ["per_leg", "cardan_friction", "strut_stiffness"], "estimate", "estimate"),
}


# --- the valid artefacts --------------------------------------------------------------------------------


def stage_folder(folder: Path) -> Path:
    (folder / "machines").mkdir(parents=True, exist_ok=True)
    shutil.copyfile(PRESET, folder / "machines" / "palida.yaml")
    return folder


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    """The folder with circ.h5 (trajectory), exc.h5 and exc_pd.h5 (measurement), params.h5."""
    folder = stage_folder(tmp_path_factory.mktemp("data"))
    (folder / "circ.yaml").write_text(CIRCLE, encoding="utf-8")
    (folder / "exc.yaml").write_text(EXCITATION, encoding="utf-8")
    (folder / "sim_circ.yaml").write_text(simulate_config("circ.h5", 1), encoding="utf-8")
    (folder / "sim_exc.yaml").write_text(simulate_config("exc.h5", 11, "nominal_feedforward: true\n"),
                                         encoding="utf-8")
    (folder / "id.yaml").write_text(identify_config("exc_pd.h5"), encoding="utf-8")
    for runs in ([("design-trajectory", "circ.yaml", "circ.h5"), ("design-trajectory", "exc.yaml", "exc.h5")],
                 [("simulate", "sim_circ.yaml", "circ_pd.h5"), ("simulate", "sim_exc.yaml", "exc_pd.h5")],
                 [("identify", "id.yaml", "params.h5")]):
        with ThreadPoolExecutor(max_workers=2) as pool:
            for result in pool.map(lambda run: pkmctl(folder, run[0], run[1], "-q", "-o", run[2]), runs):
                must(result)
    return folder


# --- the corruptions ------------------------------------------------------------------------------------


@dataclass
class Corrupted:
    kind: str
    label: str
    group: str      # truncated, bit_flip, metadata_flip, zero_block, edit
    path: Path
    detail: str = ""


def raw_ranges(path: Path) -> list[tuple[int, int]]:
    """[start, end) of every dataset's raw data in the file (contiguous layout)."""
    ranges = []

    def visit(_name, item):
        if isinstance(item, h5py.Dataset):
            offset = item.id.get_offset()
            if offset is not None:
                ranges.append((offset, offset + item.id.get_storage_size()))

    with h5py.File(path, "r") as file:
        file.visititems(visit)
    return sorted(ranges)


def metadata_offsets(path: Path) -> np.ndarray:
    """Offsets of the bytes outside every dataset's raw data: superblock, object headers, heaps."""
    inside = np.zeros(path.stat().st_size, dtype=bool)
    for start, end in raw_ranges(path):
        inside[start:end] = True
    return np.flatnonzero(~inside)


def flipped(source: bytes, offset: int, bit: int) -> bytes:
    data = bytearray(source)
    data[offset] ^= 1 << bit
    return bytes(data)


def h5_edit(source: Path, target: Path, edit) -> None:
    shutil.copyfile(source, target)
    with h5py.File(target, "r+") as file:
        edit(file)


def set_value(name: str, value: float):
    def edit(file):
        data = file[name][()]
        data.flat[data.size // 2] = value
        file[name][...] = data
    return edit


def delete(name: str):
    def edit(file):
        del file[name]
    return edit


def set_attr(name: str, key: str, value):
    def edit(file):
        file[name].attrs[key] = value
    return edit


def del_attr(name: str, key: str):
    def edit(file):
        del file[name].attrs[key]
    return edit


def reshaped(name: str):
    def edit(file):
        data = file[name][()]
        attrs = dict(file[name].attrs)
        del file[name]
        file[name] = data[..., :-1] if data.ndim > 1 else data[:-1]
        file[name].attrs.update(attrs)
    return edit


def as_text(name: str):
    def edit(file):
        attrs = dict(file[name].attrs)
        del file[name]
        file.create_dataset(name, data="not numbers", dtype=h5py.string_dtype())
        file[name].attrs.update(attrs)
    return edit


def as_group(name: str):
    def edit(file):
        del file[name]
        file.create_group(name)
    return edit


def linked_out(name: str):
    """`name` replaced by an external link to the same data in another file (the content is equal,
    but it no longer comes from the artefact that the provenance hash covers)."""
    def edit(file):
        outside = Path(file.filename).with_suffix(".outside.h5")
        with h5py.File(outside, "w") as other:
            other.create_dataset("data", data=file[name][()])
            other["data"].attrs.update(dict(file[name].attrs))
        del file[name]
        file[name] = h5py.ExternalLink(outside.name, "/data")
    return edit


def replaced(name: str, make):
    """`name` replaced by the dataset `make(file, name, data)` creates (its attributes kept)."""
    def edit(file):
        data = file[name][()]
        attrs = dict(file[name].attrs)
        del file[name]
        make(file, name, data)
        file[name].attrs.update(attrs)
    return edit


def edits(kind: Kind) -> dict[str, object]:
    """The h5py edits of one kind (each on a fresh copy)."""
    other = {"trajectory": "measurement", "measurement": "parameters", "parameters": "trajectory"}[kind.name]
    found = {
        "nan": set_value(kind.float_dataset, np.nan),
        "inf": set_value(kind.float_dataset, np.inf),
        "minus_inf": set_value(kind.float_dataset, -np.inf),
        "dataset_deleted": delete(kind.reads[1]),
        "units_changed": set_attr(kind.units_dataset, "units", "mm" if kind.units_dataset != "estimate" else "kg"),
        "schema_removed": del_attr("/", "pkmctl_schema"),
        "schema_version_removed": del_attr("/", "schema_version"),
        "schema_version_newer": set_attr("/", "schema_version", "2.0"),
        "schema_version_garbage": set_attr("/", "schema_version", "x\x1b[2J" * 40),
        "kind_changed": set_attr("/", "pkmctl_schema", f"pkmctl.{other}"),
        "machine_sha_removed": del_attr("/", "machine_sha256"),
        "shape_changed": reshaped(kind.float_dataset),
        "dataset_as_text": as_text(kind.float_dataset),
        "dataset_as_group": as_group(kind.float_dataset),
        "provenance_deleted": delete("provenance"),
    }
    found["external_link"] = linked_out(kind.reads[1])
    found["dataset_complex"] = replaced(kind.float_dataset, lambda f, n, d: f.create_dataset(n, data=d + 0j))
    found["dataset_compound"] = replaced(kind.float_dataset, lambda f, n, d: f.create_dataset(
        n, data=np.zeros(d.shape[:1], dtype=[("x", "f8"), ("y", "i4")])))
    found["dataset_empty"] = replaced(kind.float_dataset, lambda f, n, d: f.create_dataset(n, data=h5py.Empty("f8")))
    found["dataset_claims_terabytes"] = replaced(kind.float_dataset, lambda f, n, d: f.create_dataset(
        n, shape=(10**12,), dtype="f8", chunks=(1024,), fillvalue=0.65))
    found["machine_name_number"] = set_attr("/", "machine_name", np.nan)
    if kind.name == "parameters":
        for key in ("per_leg", "cardan_friction", "strut_stiffness"):  # every attribute its reader uses
            found[f"{key}_nan"] = set_attr("/", key, np.nan)
            found[f"{key}_inf"] = set_attr("/", key, np.inf)
            found[f"{key}_two"] = set_attr("/", key, 2)
        found["per_leg_removed"] = del_attr("/", "per_leg")
        found["names_deleted"] = delete("names")
    if kind.name == "trajectory":
        found["time_deleted"] = delete("time")
        found["description_number"] = set_attr("/", "description", 1.5)
    return found


def corrupt(kind: Kind, data: Path, folder: Path) -> list[Corrupted]:
    """The corrupted copies of `kind`'s artefact in `folder` (offsets seeded per kind)."""
    rng = np.random.default_rng([SEED, list(KINDS).index(kind.name)])
    made: list[Corrupted] = []
    if True:
        source = data / kind.original
        content = source.read_bytes()
        size = len(content)
        stem = kind.name

        def add(label: str, group: str, payload: bytes | None = None, detail: str = "", edit=None) -> None:
            path = folder / f"{stem}_{label}.h5"
            if edit is not None:
                h5_edit(source, path, edit)
            else:
                path.write_bytes(payload)
            made.append(Corrupted(kind.name, label, group, path, detail))

        lengths = sorted({0, 1, 7, 512, 2047, size // 10, size // 3, size // 2, size - BLOCK, size - 1})
        assert len(lengths) == TRUNCATIONS
        for length in lengths:
            add(f"truncated_{length}", "truncated", content[:length], f"first {length} of {size} bytes")
        for n, (offset, bit) in enumerate(zip(rng.integers(0, size, RANDOM_FLIPS), rng.integers(0, 8, RANDOM_FLIPS))):
            add(f"flip_{n}", "bit_flip", flipped(content, int(offset), int(bit)), f"bit {bit} of byte {offset}")
        meta = metadata_offsets(source)
        for n, (offset, bit) in enumerate(zip(rng.choice(meta, METADATA_FLIPS, replace=False),
                                              rng.integers(0, 8, METADATA_FLIPS))):
            add(f"metaflip_{n}", "metadata_flip", flipped(content, int(offset), int(bit)),
                f"bit {bit} of metadata byte {offset}")
        for where in (0, int(meta[len(meta) // 2]) // BLOCK * BLOCK, size // 2 // BLOCK * BLOCK, size - BLOCK):
            data_ = bytearray(content)
            data_[where:where + BLOCK] = bytes(min(BLOCK, size - where))
            add(f"zeros_{where}", "zero_block", bytes(data_), f"{BLOCK} zero bytes at {where}")
        for label, edit in edits(kind).items():
            add(label, "edit", edit=edit, detail=label)
    return made


# --- is what a command reads intact? -------------------------------------------------------------------


def _read_all(path: Path, datasets: list[str], attrs: list[str]) -> dict:
    with h5py.File(path, "r") as file:
        values = {name: file[name][()] for name in datasets if name in file}
        values.update({f"@{key}": file.attrs[key] for key in attrs if key in file.attrs})
    return values


def _same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind == "f":
        return bool(np.array_equal(a, b, equal_nan=True))
    return bool(np.array_equal(a, b))


def read_set_intact(kind: Kind, original: Path, corrupted: Path) -> bool:
    """True when the datasets and attributes `kind.command` reads open and equal the original's."""
    try:
        got = _read_all(corrupted, kind.reads, kind.attrs)
    except Exception:  # noqa: BLE001 - any failure to read means "not intact"
        return False
    want = _read_all(original, kind.reads, kind.attrs)
    return got.keys() == want.keys() and all(_same(got[key], want[key]) for key in want)


INSPECT_ROOT = ("pkmctl_schema", "schema_version", "pkmctl_version", "command_line", "created_by")


def describable(path: Path) -> bool:
    """True when h5py opens the file and what `inspect` shows reads: the root attributes it names,
    every dataset's shape, dtype, units and long_name, other groups' attributes, the provenance."""
    try:
        with h5py.File(path, "r") as file:
            for key in INSPECT_ROOT:
                file.attrs.get(key)

            def visit(name, item):
                if isinstance(item, h5py.Dataset):
                    item.shape, item.dtype, item.attrs.get("units"), item.attrs.get("long_name")
                elif not (name + "/").startswith("provenance/"):
                    [item.attrs[key] for key in item.attrs]

            file.visititems(visit)
            provenance = file["provenance"]
            provenance["config_yaml"].asstr()[()]
            [provenance.attrs[key] for key in ("config_sha256", "seed_entropy", "package_versions")]
            for n in provenance["inputs"]:
                [provenance["inputs"][n].attrs[key] for key in ("path", "sha256", "kind", "schema_version")]
        return True
    except Exception:  # noqa: BLE001 - any failure to read means "not describable"
        return False


# --- running pkmctl: a fork driver ----------------------------------------------------------------------

DRIVER = r'''
import json, os, sys, traceback
JOBS, WORKERS, CODES = sys.argv[1], int(sys.argv[2]), sys.argv[3]  # before sys.argv is set for each run
with open(JOBS) as stream:
    jobs = json.load(stream)
from pkmctl.cli import main
import pkmctl.commands.simulate, pkmctl.commands.identify, pkmctl.commands.feedforward  # noqa: E401,F401

def child(job):
    code = 70
    try:
        os.chdir(job["cwd"])
        for fd, name in ((1, job["stdout"]), (2, job["stderr"])):
            target = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            os.dup2(target, fd)
            os.close(target)
        sys.argv = ["pkmctl", *job["argv"]]
        try:
            sys.exit(main())  # what the console script does
        except SystemExit as exit_:
            code = exit_.code if isinstance(exit_.code, int) else (0 if exit_.code is None else 1)
            if not isinstance(exit_.code, (int, type(None))):
                print(exit_.code, file=sys.stderr)
        except BaseException:
            traceback.print_exc()
            code = 1
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)

def warm(job):
    """Run `job` in this process first (numba loads its compiled kernels once, for every child)."""
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1); os.dup2(null, 2)
    cwd = os.getcwd()
    try:
        os.chdir(job["cwd"])
        sys.argv = ["pkmctl", *job["argv"]]
        try:
            main()
        except BaseException:
            pass
    finally:
        sys.stdout.flush(); sys.stderr.flush()
        os.dup2(saved[0], 1); os.dup2(saved[1], 2)
        os.chdir(cwd)

for job in jobs["warm"]:
    warm(job)
sys.stdout.flush(); sys.stderr.flush()
results, running, queue = {}, {}, list(enumerate(jobs["runs"]))
while queue or running:
    while queue and len(running) < WORKERS:
        index, job = queue.pop(0)
        pid = os.fork()
        if pid == 0:
            child(job)
        running[pid] = index
    pid, status = os.wait()
    results[running.pop(pid)] = os.waitstatus_to_exitcode(status)
with open(CODES, "w") as stream:
    json.dump([results[i] for i in range(len(jobs["runs"]))], stream)
'''


@dataclass
class Run:
    corrupted: Corrupted
    command: str
    argv: list[str]
    cwd: Path
    outputs: list[Path]
    returncode: int = -999
    stdout: str = ""
    stderr: str = ""
    verdict: str = ""
    problems: list[str] = field(default_factory=list)


def run_all(runs: list[Run], warm: list[Run], folder: Path) -> None:
    jobs = {"warm": [], "runs": []}
    for i, run in enumerate(runs):
        jobs["runs"].append({"argv": run.argv, "cwd": str(run.cwd), "stdout": str(folder / f"{i}.out"),
                             "stderr": str(folder / f"{i}.err")})
    jobs["warm"] = [{"argv": run.argv, "cwd": str(run.cwd)} for run in warm]
    (folder / "jobs.json").write_text(json.dumps(jobs), encoding="utf-8")
    (folder / "driver.py").write_text(DRIVER, encoding="utf-8")
    workers = max(2, min(4, os.cpu_count() or 2))
    done = subprocess.run([sys.executable, str(folder / "driver.py"), str(folder / "jobs.json"), str(workers),
                           str(folder / "codes.json")], cwd=folder, capture_output=True, text=True, env=ENV,
                          timeout=1800)
    assert done.returncode == 0, done.stderr
    codes = json.loads((folder / "codes.json").read_text(encoding="utf-8"))
    for i, (run, code) in enumerate(zip(runs, codes)):
        run.returncode = code
        run.stdout = (folder / f"{i}.out").read_text(encoding="utf-8", errors="replace")
        run.stderr = (folder / f"{i}.err").read_text(encoding="utf-8", errors="replace")


# --- the runs -------------------------------------------------------------------------------------------


def plan(data: Path, root: Path) -> tuple[list[Run], list[Run]]:
    """Corrupted copies and one run of the stage command and of inspect for each; and warm-up runs."""
    folders = {}
    for kind in KINDS.values():
        folder = stage_folder(root / kind.name)
        for name in ("circ.h5", "exc.h5", "exc_pd.h5", "params.h5"):  # the inputs each artefact records
            shutil.copyfile(data / name, folder / name)
        folders[kind.name] = folder
    (folders["trajectory"] / "sim.yaml").write_text(simulate_config("circ.h5", 1), encoding="utf-8")
    made = [c for kind in KINDS.values() for c in corrupt(kind, data, folders[kind.name])]
    runs = []
    for c in made:
        kind, folder, name = KINDS[c.kind], folders[c.kind], c.path.name
        out = f"out_{c.label}.h5"
        if c.kind == "trajectory":
            argv = ["simulate", "sim.yaml", "-q", "-t", name, "-o", out]
        elif c.kind == "measurement":
            (folder / f"id_{c.label}.yaml").write_text(identify_config(name), encoding="utf-8")
            argv = ["identify", f"id_{c.label}.yaml", "-q", "-o", out]
        else:
            (folder / f"ff_{c.label}.yaml").write_text(feedforward_config(name), encoding="utf-8")
            argv = ["feedforward", f"ff_{c.label}.yaml", "-q", "-o", out]
        outputs = [folder / out, folder / f"out_{c.label}.csv", folder / f"out_{c.label}_validation.csv"]
        runs.append(Run(c, kind.command, argv, folder, outputs))
        runs.append(Run(c, "inspect", ["inspect", name], folder, []))
    warm = []
    for kind in KINDS.values():
        folder = folders[kind.name]
        good = f"good_{kind.name}"
        shutil.copyfile(data / kind.original, folder / f"{kind.name}_{good}.h5")
        config = {"trajectory": "sim.yaml", "measurement": f"id_{good}.yaml",
                  "parameters": f"ff_{good}.yaml"}[kind.name]
        if kind.name == "measurement":
            (folder / config).write_text(identify_config(f"{kind.name}_{good}.h5"), encoding="utf-8")
        if kind.name == "parameters":
            (folder / config).write_text(feedforward_config(f"{kind.name}_{good}.h5"), encoding="utf-8")
        extra = ["-t", f"{kind.name}_{good}.h5"] if kind.name == "trajectory" else []
        warm.append(Run(Corrupted(kind.name, good, "good", folder / f"{kind.name}_{good}.h5"), kind.command,
                        [kind.command, config, "-q", *extra, "-o", f"warm_{kind.name}.h5"], folder, []))
    return runs, warm


def control_characters(text: str) -> list[str]:
    return sorted({c for c in text if c not in "\n\t" and unicodedata.category(c) in ("Cc", "Zl", "Zp")})


def judge(run: Run, data: Path) -> None:
    """verdict: refused (clean), intact_success, or bad; problems say what is wrong."""
    kind = KINDS[run.corrupted.kind]
    err = [line for line in run.stderr.splitlines() if line.strip()]
    temps = sorted(p.name for p in run.cwd.glob(".*.tmp"))
    if run.returncode == 0:
        ok = (read_set_intact(kind, data / kind.original, run.corrupted.path) if run.command != "inspect"
              else describable(run.corrupted.path))
        run.verdict = "intact_success" if ok else "accepted_corrupt"
        if run.command != "inspect" and not run.outputs[0].is_file():
            run.problems.append("exit 0 without the output")
        if run.command == "inspect" and control_characters(run.stdout):
            run.problems.append(f"raw control characters on stdout {control_characters(run.stdout)}")
        return
    run.verdict = "refused"
    if run.returncode not in (1, 2):
        run.problems.append(f"exit {run.returncode}")
    if "Traceback" in run.stderr:
        run.problems.append("traceback")
    if len(err) != 1:
        run.problems.append(f"{len(err)} stderr lines")
    if run.stdout:
        run.problems.append("stdout not empty")
    if control_characters(run.stderr):
        run.problems.append(f"raw control characters on stderr {control_characters(run.stderr)}")
    if any(len(line) > 600 for line in err):
        run.problems.append("stderr line longer than 600 characters")
    written = [p.name for p in run.outputs if p.exists()]
    if written:
        run.problems.append(f"wrote {written}")
    if temps:
        run.problems.append(f"temporary files {temps}")
    if run.problems:
        run.verdict = "bad"


@pytest.fixture(scope="module")
def ran(data, tmp_path_factory) -> list[Run]:
    root = tmp_path_factory.mktemp("corrupt")
    runs, warm = plan(data, root)
    run_all(runs, warm, tmp_path_factory.mktemp("driver"))
    for run in runs:
        judge(run, data)
    return runs


def describe(runs: list[Run]) -> str:
    return "\n".join(f"{r.corrupted.kind} {r.corrupted.label} ({r.corrupted.detail}) -> {r.command}: exit "
                     f"{r.returncode} {r.verdict} {r.problems}\n    stderr: {r.stderr.strip()[-500:]!r}" for r in runs)


def select(runs: list[Run], group: str | None = None, command: str | None = None, label: str | None = None,
           kind: str | None = None) -> list[Run]:
    return [r for r in runs if (group is None or r.corrupted.group == group)
            and (command is None or (r.command == "inspect") == (command == "inspect"))
            and (label is None or r.corrupted.label == label) and (kind is None or r.corrupted.kind == kind)]


# --- the tests ------------------------------------------------------------------------------------------

GROUPS = ("truncated", "bit_flip", "metadata_flip", "zero_block")
COMMANDS = ("stage", "inspect")

# (kind, group, command) whose seeded corruptions fail today
# (kind, group, command) whose seeded corruptions fail today: none (an entry marks it xfail)
XFAIL_GROUPS: dict[tuple[str, str, str], str] = {}
NO_CHECKSUM = (
    "DEFECT (no integrity check): datasets are written without a checksum (no fletcher32 filter, and "
    "no digest of the data in the artefact), so a single flipped bit in the raw data of a dataset a "
    "command reads is taken as good data and the command succeeds on it (the output is computed "
    "from the altered values)")
XFAIL_EDITS: dict[tuple[str, str, str], str] = {}


def xfail_if(reason: str | None):
    return [pytest.mark.xfail(strict=True, reason=reason)] if reason else []


def fails(runs: list[Run]) -> list[Run]:
    """Runs that are not a clean refusal and not a success on intact data."""
    return [r for r in runs if r.problems or r.verdict == "accepted_corrupt"]


@pytest.mark.parametrize("kind,group,command", [
    pytest.param(kind, group, command, marks=xfail_if(XFAIL_GROUPS.get((kind, group, command))))
    for kind in KINDS for group in GROUPS if group != "bit_flip" for command in COMMANDS])
def test_byte_corruptions_are_refused_cleanly(ran, kind, group, command):
    """Truncations, flips in the metadata, zero-filled blocks: a clean refusal (exit 1 or 2, one
    stderr line, no traceback, no output), or a success only where what the command reads is intact."""
    runs = select(ran, group, command, kind=kind)
    assert len(runs) == {"truncated": TRUNCATIONS, "metadata_flip": METADATA_FLIPS, "zero_block": 4}[group]
    bad = fails(runs)
    assert not bad, f"{len(bad)} of {len(runs)} runs:\n{describe(bad)}"


@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("command", COMMANDS)
def test_random_bit_flips_never_crash(ran, kind, command):
    """Random flips (mostly in raw data): never a traceback, another exit code, several lines or a
    written output on refusal; inspect succeeds only on a file it can describe."""
    runs = select(ran, "bit_flip", command, kind=kind)
    assert len(runs) == RANDOM_FLIPS
    bad = [r for r in runs if r.problems or (command == "inspect" and r.verdict == "accepted_corrupt")]
    assert not bad, f"{len(bad)} of {len(runs)} runs:\n{describe(bad)}"


@pytest.mark.parametrize("kind", list(KINDS))
def test_random_bit_flips_in_read_data_are_detected(ran, kind):
    """A stage command succeeds on a flipped copy only when the data it reads are unchanged."""
    runs = select(ran, "bit_flip", "stage", kind=kind)
    accepted = [r for r in runs if r.verdict == "accepted_corrupt"]
    assert not accepted, (f"{len(accepted)} of {len(runs)} flipped copies accepted with changed data:\n"
                          f"{describe(accepted)}")


EDIT_CASES = [(kind, label) for kind in KINDS for label in edits(KINDS[kind])]


@pytest.mark.parametrize("kind,label,command", [
    pytest.param(kind, label, command, marks=xfail_if(XFAIL_EDITS.get((kind, label, command))))
    for kind, label in EDIT_CASES for command in COMMANDS])
def test_h5py_edits_are_refused_cleanly(ran, kind, label, command):
    """Every edit changes something the stage command reads: it must refuse cleanly. inspect may
    describe the edited (well-formed) file, or refuse it cleanly."""
    [run] = select(ran, "edit", command, label=label, kind=kind)
    assert not run.problems, describe([run])
    if command == "stage":
        assert run.verdict == "refused", describe([run])
    else:
        assert run.verdict in ("refused", "intact_success"), describe([run])


@pytest.mark.parametrize("kind", list(KINDS))
def test_refusals_of_targeted_edits_name_the_problem(ran, kind):
    needles = {"nan": "NaN or Inf", "inf": "NaN or Inf", "minus_inf": "NaN or Inf", "dataset_deleted": "missing",
               "schema_removed": "not a pkmctl artefact", "schema_version_newer": "upgrade pkmctl",
               "kind_changed": "artefact; this command needs", "machine_sha_removed": "made for machine"}
    for label, needle in needles.items():
        [run] = select(ran, "edit", "stage", label=label, kind=kind)
        assert run.verdict == "refused" and needle in run.stderr, describe([run])
        assert run.stderr.startswith("pkmctl: error: ") and run.corrupted.path.name in run.stderr, describe([run])


def test_hdf5_read_errors_name_the_corrupted_file(ran):
    runs = [r for r in ran if r.verdict == "refused" and ("synchronously" in r.stderr or "corrupt" in r.stderr)]
    assert runs
    unnamed = [r for r in runs if r.corrupted.path.name not in r.stderr]
    assert not unnamed, f"{len(unnamed)} of {len(runs)} runs:\n{describe(unnamed)}"


EXPECTED_FILES = {kind: TRUNCATIONS + RANDOM_FLIPS + METADATA_FLIPS + 4 + len(edits(KINDS[kind])) for kind in KINDS}


def test_summary_counts_the_corrupted_files(ran):
    per_kind = Counter(run.corrupted.kind for run in ran if run.command == "inspect")
    assert dict(per_kind) == EXPECTED_FILES
    assert sum(per_kind.values()) == sum(EXPECTED_FILES.values()) == 268
    assert len(ran) == 2 * 268
    verdicts = Counter((run.corrupted.kind, run.corrupted.group, "inspect" if run.command == "inspect" else "stage",
                        run.verdict) for run in ran)
    unnamed = sorted({run.stderr.strip() for run in ran if run.verdict == "refused"
                      and run.corrupted.path.name not in run.stderr})
    print(f"\n{sum(per_kind.values())} corrupted files, {len(ran)} runs")
    for key, count in sorted(verdicts.items()):
        print(f"  {' '.join(key)}: {count}")
    print("refusals that do not name the file:", *unnamed, sep="\n  ")
    assert sum(verdicts.values()) == len(ran)


def test_fork_driver_matches_the_console_script(ran):
    """A sample of runs repeated through the real console script: the same exit code, the same
    last stderr line, a traceback in both or in neither."""
    sample = []
    for verdict in ("refused", "intact_success", "bad"):
        for kind in KINDS:
            sample += [r for r in ran if r.verdict == verdict and r.corrupted.kind == kind
                       and r.command != "inspect"][:1]
            sample += [r for r in ran if r.verdict == verdict and r.corrupted.kind == kind
                       and r.command == "inspect"][:1]
    assert len(sample) >= 8

    def again(run: Run) -> subprocess.CompletedProcess:
        argv = [a if a != run.argv[-1] or run.command == "inspect" else f"again_{a}" for a in run.argv]
        return pkmctl(run.cwd, *argv)

    with ThreadPoolExecutor(max_workers=4) as pool:
        repeated = list(pool.map(again, sample))
    for run, result in zip(sample, repeated):
        context = f"{describe([run])}\nconsole script: exit {result.returncode}\n{result.stderr[-1500:]}"
        assert result.returncode == run.returncode, context
        assert ("Traceback" in result.stderr) == ("Traceback" in run.stderr), context
        last = lambda text: (text.strip().splitlines() or [""])[-1]  # noqa: E731
        assert last(result.stderr) == last(run.stderr), context



# --- attributes of the excitation (read by identify's Fourier route) --------------------------------------

EXCITATION_ATTRS = ("fundamental_hz", "harmonics", "window_start", "window_end")
BAD_ATTR_VALUES = {"nan": np.nan, "inf": np.inf, "minus_inf": -np.inf, "text": "0.4"}


@pytest.mark.parametrize("attr", EXCITATION_ATTRS)
def test_bad_excitation_attributes_are_refused_naming_file_and_attribute(data, tmp_path, attr):
    """NaN, Inf or text in each /excitation attribute of the trajectory that identify reads: one
    line naming the file and the attribute, exit 1, no output."""
    folder = stage_folder(tmp_path)
    shutil.copyfile(data / "exc_pd.h5", folder / "exc_pd.h5")
    cases = []
    for label, value in BAD_ATTR_VALUES.items():
        name = f"exc_{label}.h5"
        h5_edit(data / "exc.h5", folder / name, set_attr("excitation", attr, value))
        (folder / f"id_{label}.yaml").write_text(identify_config("exc_pd.h5").replace("exc.h5", name),
                                                 encoding="utf-8")
        cases.append((label, name))
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda case: pkmctl(folder, "identify", f"id_{case[0]}.yaml", "-q", "-o",
                                                      f"out_{case[0]}.h5"), cases))
    for (label, name), result in zip(cases, results):
        err = [line for line in result.stderr.splitlines() if line.strip()]
        context = f"{label}: exit {result.returncode}\n{result.stderr}"
        assert result.returncode == 1 and "Traceback" not in result.stderr and len(err) == 1, context
        assert name in err[0] and attr in err[0], context
        assert not (folder / f"out_{label}.h5").exists() and not list(folder.glob(".*.tmp")), context
