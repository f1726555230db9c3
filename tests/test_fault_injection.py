"""Faults injected into every stage of writing, for every command that writes: nothing is lost.

Each writing command runs in-process (`pkmctl.cli.app` through typer's CliRunner) with one fault:

- `tmp-create#k`: creating the k-th temporary file (`.<name>.<random>.tmp`) fails with ENOSPC
  (`os.open` as pkmctl.artefacts sees it);
- `dataset@N`: `ArtefactWriter.dataset` raises OSError(ENOSPC) on its call N (N = 0, 1, the middle
  and the last; a point that coincides with an earlier one is skipped);
- `fsync`: flushing the finished temporary file fails with EIO;
- `check`: checking the finished artefact (`_check_written`) fails with EIO;
- `replace#k`: the k-th rename of a temporary file onto its output fails with ENOSPC;
- `to_csv#k`: writing the k-th CSV table (`pandas.DataFrame.to_csv`) fails with ENOSPC.

Before each run every output of the command (the .h5 and any CSV tables beside it) holds OLD bytes;
after the failed run the folder must hold exactly what it held before (every old output byte-identical,
no new output, no `.*.tmp` file), and the command must report an error: exit code 1, either a
PkmError mapped to one `pkmctl: error: ...` line, or the injected OSError itself escaping (which the
console script shows as a traceback). The second half of the file asks for the better outcome, a
disk-full or I/O error reported as one clean line, and marks where it is not met.

Known defects are `xfail(strict=True)` with the reason; see KNOWN_DEFECTS.
"""
from __future__ import annotations

import errno
import os
import re
import shutil
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path
from unittest import mock

import h5py
import numpy as np
import pandas as pd
import pytest
from ruamel.yaml import YAML
from typer.testing import CliRunner

import pkmctl.artefacts as artefacts
from helpers import SERVED
from pkmctl.cli import app

REPO = Path(__file__).resolve().parents[1]
PRESET = REPO / "configs" / "machines" / "palida.yaml"
PKMCTL = Path(sys.executable).parent / "pkmctl"
ENV = dict(os.environ, OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", OMP_NUM_THREADS="1")
YAML_OUT = YAML(typ="safe", pure=True)
TEMP = re.compile(r"^\..+\.[0-9a-f]{12}\.tmp$")  # the temporary files of pkmctl.artefacts._atomic_target

CIRCLE = {"kind": "circle", "centre": [0.0, 0.0, 0.65], "radius": 0.02, "path_speed": 0.1, "laps": 1,
          "ramp_time": 0.2}  # about 2 s
# A tiny optimal-excitation design (like tests/test_excitation.py's SMALL, smaller still): about 0.4 s.
TINY_EXCITATION = {"kind": "excitation", "fundamental_hz": 0.5, "harmonics": 1, "periods": 1, "starts": 2,
                   "refine": 1, "max_iterations": 3, "grid_points": 30, "seed": 1}


def dump(path: Path, data: dict) -> Path:
    YAML_OUT.dump(data, path)
    return path


def invoke(*args: object):
    return CliRunner().invoke(app, [str(a) for a in args])


def must(result) -> None:
    assert result.exit_code == 0, (result.exit_code, result.stderr, result.exception)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    """The inputs of every command, made in-process: a circle, the campaign excitation with 2 periods,
    their measurements, parameters identified from them, and a measurement CSV of the circle run."""
    folder = tmp_path_factory.mktemp("inputs")
    shutil.copyfile(PRESET, folder / "palida.yaml")
    excitation = YAML(typ="safe").load(REPO / "configs/campaign/excitation.yaml")["trajectory"]
    excitation["periods"] = 2
    for name, spec in (("exc", excitation), ("circ", CIRCLE)):
        must(invoke("design-trajectory", dump(folder / f"{name}.yaml", {"machine": "palida.yaml", "trajectory": spec}),
                    "-o", folder / f"{name}.h5", "-q"))
    must(invoke("simulate", dump(folder / "sim_exc.yaml", {"machine": "palida.yaml", "trajectory": "exc.h5", "seed": 11,
                                                          "nominal_feedforward": True}), "-o", folder / "exc_pd.h5", "-q"))
    must(invoke("simulate", dump(folder / "sim_circ.yaml", {"machine": "palida.yaml", "trajectory": "circ.h5", "seed": 1}),
                "-o", folder / "circ_pd.h5", "-q"))
    must(invoke("identify", dump(folder / "id.yaml", {
        "machine": "palida.yaml", "measurements": [{"measurement": "exc_pd.h5", "trajectory": "exc.h5"}]}),
        "-o", folder / "params.h5", "-q"))
    with h5py.File(folder / "circ_pd.h5") as f:
        columns = [f["time"][()][:, None], f["measured/lengths"][()], f["measured/forces"][()]]
    names = ["time_s"] + [f"length_{i}_m" for i in range(1, 7)] + [f"force_{i}_N" for i in range(1, 7)]
    rows = [",".join(repr(float(x)) for x in row) for row in np.hstack(columns)]
    (folder / "run.csv").write_text("\n".join([",".join(names), *rows]) + "\n", encoding="utf-8")
    return folder


# name: (subcommand, config (with {inputs} the absolute input folder), outputs besides out.h5)
COMMANDS: dict[str, tuple[str, Callable[[Path], dict], tuple[str, ...]]] = {
    "design-trajectory": ("design-trajectory", lambda i: {"machine": str(i / "palida.yaml"), "trajectory": CIRCLE},
                          ()),
    "design-excitation": ("design-trajectory",
                          lambda i: {"machine": str(i / "palida.yaml"), "trajectory": TINY_EXCITATION},
                          ("out_design.csv", "out_design_summary.csv")),
    "simulate": ("simulate", lambda i: {"machine": str(i / "palida.yaml"), "trajectory": str(i / "circ.h5"), "seed": 1},
                 ()),
    "identify": ("identify", lambda i: {"machine": str(i / "palida.yaml"),
                                        "measurements": [{"measurement": str(i / "exc_pd.h5"),
                                                          "trajectory": str(i / "exc.h5")}],
                                        "validation": [{"measurement": str(i / "circ_pd.h5"),
                                                        "trajectory": str(i / "circ.h5")}]},
                 ("out.csv", "out_validation.csv")),
    "import-measurements": ("import-measurements", lambda i: {"machine": str(i / "palida.yaml"),
                                                              "csv": str(i / "run.csv")}, ()),
    "feedforward": ("feedforward", lambda i: {"machine": str(i / "palida.yaml"), "trajectory": str(i / "circ.h5"),
                                              "parameters": str(i / "params.h5")}, ()),
    "evaluate-feedforward": ("evaluate-feedforward",
                             lambda i: {"machine": str(i / "palida.yaml"), "trajectory": str(i / "circ.h5"),
                                        "parameters": str(i / "params.h5"), "variants": ["pd", "rigid_body"]},
                             ("out.csv",)),
}


def outputs_of(name: str) -> tuple[str, ...]:
    return ("out.h5", *COMMANDS[name][2])


def csv_count(name: str) -> int:
    return sum(output.endswith(".csv") for output in outputs_of(name))


def fault_points(name: str) -> list[str]:
    n = len(outputs_of(name))
    return ([f"tmp-create#{k}" for k in range(n)] + ["dataset@0", "dataset@1", "dataset@mid", "dataset@last",
                                                     "fsync", "check"]
            + [f"replace#{k}" for k in range(n)] + [f"to_csv#{k}" for k in range(csv_count(name))])


# Fault points that once left a mix of old and new outputs (fixed by artefacts.output_group):
# none are known now; an entry here marks a case xfail(strict=True) with its reason.
KNOWN_DEFECTS: dict[tuple[str, str], str] = {}

CASES = [pytest.param(name, point, id=f"{name}-{point}",
                      marks=[pytest.mark.xfail(strict=True, reason=KNOWN_DEFECTS[name, point])]
                      if (name, point) in KNOWN_DEFECTS else [])
         for name in COMMANDS for point in fault_points(name)]

TRIED: list[tuple[str, str]] = []  # (command, resolved fault point) of every faulty run
OUTCOMES: dict[tuple[str, str], str] = {}  # what the CLI made of the fault


class OsProxy:
    """`os` as pkmctl.artefacts sees it, with some functions replaced."""

    def __init__(self, **overrides: Callable):
        self.__dict__.update(overrides)

    def __getattr__(self, name: str):
        return getattr(os, name)


class Fault:
    """One injected fault: `fired` counts how often it struck; `error` is the exception raised."""

    def __init__(self, kind: str, index: int, code: int = errno.ENOSPC):
        self.kind, self.index, self.fired, self.calls = kind, index, 0, 0
        self.error = OSError(code, os.strerror(code))

    def strike(self) -> bool:
        """Count a call; True on the call that must fail."""
        hit = self.calls == self.index
        self.calls += 1
        if hit:
            self.fired += 1
        return hit

    def install(self, monkeypatch: pytest.MonkeyPatch) -> None:
        kind = self.kind
        if kind in ("tmp-create", "fsync", "replace"):
            real_open, real_fsync, real_replace = os.open, os.fsync, os.replace

            def fake_open(path, flags, *args, **kwargs):
                if flags & os.O_CREAT and TEMP.match(Path(path).name) and self.strike():
                    raise OSError(self.error.errno, self.error.strerror, str(path))
                return real_open(path, flags, *args, **kwargs)

            def fake_fsync(descriptor):
                if self.strike():
                    raise self.error
                return real_fsync(descriptor)

            def fake_replace(source, target, *args, **kwargs):
                if TEMP.match(Path(source).name) and self.strike():
                    raise self.error
                return real_replace(source, target, *args, **kwargs)

            override = {"tmp-create": {"open": fake_open}, "fsync": {"fsync": fake_fsync},
                        "replace": {"replace": fake_replace}}[kind]
            monkeypatch.setattr(artefacts, "os", OsProxy(**override))
        elif kind == "dataset":
            real_dataset = artefacts.ArtefactWriter.dataset

            def fake_dataset(writer, *args, **kwargs):
                if self.strike():
                    raise self.error
                return real_dataset(writer, *args, **kwargs)

            monkeypatch.setattr(artefacts.ArtefactWriter, "dataset", fake_dataset)
        elif kind == "check":
            def fake_check(temp):
                self.strike()
                raise self.error

            monkeypatch.setattr(artefacts, "_check_written", fake_check)
        elif kind == "to_csv":
            real_to_csv = pd.DataFrame.to_csv

            def fake_to_csv(frame, *args, **kwargs):
                if self.strike():
                    raise self.error
                return real_to_csv(frame, *args, **kwargs)

            monkeypatch.setattr(pd.DataFrame, "to_csv", fake_to_csv)
        else:  # pragma: no cover
            raise ValueError(kind)


def stage(folder: Path, inputs: Path, name: str) -> list[str]:
    """The config of command `name` in `folder`; returns the argv."""
    subcommand, config, _ = COMMANDS[name]
    dump(folder / "config.yaml", config(inputs))
    return [subcommand, str(folder / "config.yaml"), "-o", str(folder / "out.h5"), "-q"]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def good(inputs, tmp_path_factory) -> dict[str, int]:
    """A good run of every command: it writes exactly the outputs listed; returns its dataset calls."""
    counts = {}
    real_dataset = artefacts.ArtefactWriter.dataset
    for name in COMMANDS:
        folder = tmp_path_factory.mktemp(name)
        argv = stage(folder, inputs, name)
        calls = []

        def counting(writer, *args, **kwargs):
            calls.append(args[0])
            return real_dataset(writer, *args, **kwargs)

        with mock.patch.object(artefacts.ArtefactWriter, "dataset", counting):
            must(invoke(*argv))
        assert sorted(p.name for p in folder.iterdir()) == sorted(["config.yaml", *outputs_of(name)]), name
        counts[name] = len(calls)
    return counts


def resolve(point: str, datasets: int) -> tuple[str, int]:
    """(kind, index) of a fault point; dataset@mid and @last by the good run's count of datasets."""
    kind, _, where = re.split(r"([#@])", point) if re.search(r"[#@]", point) else (point, "", "0")
    index = {"mid": datasets // 2, "last": datasets - 1}.get(where)
    return kind, int(where) if index is None else index


def run_with_fault(folder: Path, inputs: Path, name: str, kind: str, index: int, code: int = errno.ENOSPC):
    argv = stage(folder, inputs, name)
    for output in outputs_of(name):
        (folder / output).write_bytes(f"OLD {output} of an earlier run\n".encode())
    before = snapshot(folder)
    fault = Fault(kind, index, code)
    with pytest.MonkeyPatch.context() as monkeypatch:
        fault.install(monkeypatch)
        result = invoke(*argv)
    return result, fault, before


def describe(result, fault: Fault) -> str:
    if result.exception is fault.error:
        return f"the injected {type(fault.error).__name__} escapes (exit {result.exit_code}; a traceback in the console script)"
    err = [line for line in result.stderr.splitlines() if line.strip()]
    return f"PkmError -> exit {result.exit_code}, {len(err)} stderr line(s): {' | '.join(err)}"


@pytest.mark.parametrize(("name", "point"), CASES)
def test_a_failed_write_leaves_every_old_output_and_no_temporary_file(inputs, good, tmp_path, name, point):
    kind, index = resolve(point, good[name])
    if kind == "dataset":
        earlier = [p for p in ("dataset@0", "dataset@1", "dataset@mid") if p != point
                   and fault_points(name).index(p) < fault_points(name).index(point)
                   and resolve(p, good[name]) == (kind, index)]
        if earlier:
            pytest.skip(f"{point} is dataset call {index}, the same fault point as {earlier[0]}")
    result, fault, before = run_with_fault(tmp_path, inputs, name, kind, index)
    TRIED.append((name, f"{kind}:{index}"))
    context = f"{name} with {point}: exit {result.exit_code}, exception {result.exception!r}\nstderr: {result.stderr}"
    assert fault.fired == 1, f"the fault did not strike (calls {fault.calls})\n{context}"
    OUTCOMES[name, point] = describe(result, fault)

    after = snapshot(tmp_path)
    temps = [n for n in after if TEMP.match(n)]
    assert temps == [], f"temporary files left: {temps}\n{context}"
    appeared = sorted(set(after) - set(before))
    assert appeared == [], f"new files appeared: {appeared}\n{context}"
    changed = [n for n in before if after.get(n) != before[n]]
    assert changed == [], f"old outputs changed or removed: {changed}\n{context}"

    assert result.exit_code != 0, context
    assert result.stdout == "", context
    if result.exception is not fault.error:  # not the OSError itself: then a PkmError mapped to one line
        assert isinstance(result.exception, SystemExit) and result.exit_code == 1, context
        err = [line for line in result.stderr.splitlines() if line.strip()]
        assert len(err) == 1 and err[0].startswith("pkmctl: error: "), context
        assert fault.error.strerror in err[0], context


# --- a disk-full or I/O error is one clean line --------------------------------------------------------
# `pkmctl.cli.run_command` maps only PkmError; an OSError raised while the artefact is written, checked,
# flushed or renamed (or a CSV table written) escapes as a traceback. One command per writer suffices:
# the mapping is shared by every command.

CLEAN = [("simulate", "tmp-create#0"), ("simulate", "dataset@0"), ("simulate", "fsync"), ("simulate", "check"),
         ("simulate", "replace#0"), ("identify", "to_csv#0")]

@pytest.mark.parametrize(("name", "point"), [pytest.param(name, point, id=f"{name}-{point}") for name, point in CLEAN])
def test_disk_full_is_reported_in_one_line_with_exit_1(inputs, good, tmp_path, name, point):
    kind, index = resolve(point, good[name])
    code = errno.EIO if kind in ("fsync", "check") else errno.ENOSPC
    result, fault, _ = run_with_fault(tmp_path, inputs, name, kind, index, code)
    assert fault.fired == 1
    context = f"exit {result.exit_code}, exception {result.exception!r}\nstderr: {result.stderr}"
    err = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.exception is not fault.error, f"the OSError escaped the command\n{context}"
    assert result.exit_code == 1, context
    assert len(err) == 1 and err[0].startswith("pkmctl: error: "), context
    assert "out." in err[0] and os.strerror(code) in err[0], context


INJECT = textwrap.dedent("""
    import errno, os, sys
    import pkmctl.artefacts as artefacts
    from pkmctl.cli import main

    class Proxy:
        def __getattr__(self, name):
            return getattr(os, name)

        @staticmethod
        def replace(source, target):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    artefacts.os = Proxy()
    sys.argv = ["pkmctl", *sys.argv[1:]]
    main()
""")


def test_console_script_reports_a_full_disk_without_a_traceback(inputs, tmp_path):
    """The same as above through the real entry point (`pkmctl.cli.main`), in a child process."""
    argv = stage(tmp_path, inputs, "simulate")
    (tmp_path / "out.h5").write_bytes(b"OLD out.h5\n")
    result = subprocess.run([sys.executable, "-c", INJECT, *argv], cwd=tmp_path, capture_output=True, text=True,
                            env=ENV, timeout=120)
    assert (tmp_path / "out.h5").read_bytes() == b"OLD out.h5\n"
    assert [p.name for p in tmp_path.iterdir() if TEMP.match(p.name)] == []
    assert result.returncode == 1, result.stderr
    assert "Traceback" not in result.stderr, result.stderr
    err = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(err) == 1 and err[0].startswith("pkmctl: error: ") and "No space left on device" in err[0], err


# --- summary --------------------------------------------------------------------------------------------

PLANNED = 68  # distinct (command, fault point): 8 + 14 + 8 + 14 + 7 + 6 + 11


def test_summary_of_fault_points_tried():
    if not TRIED:
        pytest.skip("no fault-injection case ran")
    distinct = sorted(set(TRIED))
    print(f"\nfault injection: {len(distinct)} distinct fault points over {len(COMMANDS)} writing commands")
    for (name, point), outcome in sorted(OUTCOMES.items()):
        marker = " [known defect]" if (name, point) in KNOWN_DEFECTS else ""
        print(f"  {name:22s} {point:14s} {outcome}{marker}")
    assert len(distinct) >= PLANNED, distinct


# --- an output that is one of the command's own inputs --------------------------------------------------


def input_files(name: str, inputs: Path) -> list[Path]:
    """Every file command `name` reads besides its config: the paths its config names."""
    found = []

    def walk(value) -> None:
        if isinstance(value, dict):
            for item in value.values():
                walk(item)
        elif isinstance(value, list):
            for item in value:
                walk(item)
        elif isinstance(value, str) and Path(value).is_absolute() and Path(value).is_file():
            found.append(Path(value))

    walk(COMMANDS[name][1](inputs))
    return sorted(set(found))


OWN_INPUT_CASES = [pytest.param(name, how, id=f"{name}-{how}") for name in COMMANDS
                   for how in ("same", "symlink", "hardlink", "config-output")]


@pytest.mark.parametrize(("name", "how"), OWN_INPUT_CASES)
def test_an_output_that_is_an_input_is_refused_and_the_input_kept(inputs, tmp_path, name, how):
    """Each input of each writing command (its config, the machine preset, every artefact or CSV it
    reads) given as its output: by the same path with -o, through a symbolic or a hard link, or as
    the config's own `output`. Exit 2, one line naming the output, every input byte-identical, no
    temporary file."""
    subcommand, config, _ = COMMANDS[name]
    local = tmp_path / "in"
    shutil.copytree(inputs, local)
    document = config(local)
    candidates = [tmp_path / "config.yaml", *input_files(name, local)]
    before = {p: p.read_bytes() for p in local.iterdir() if p.is_file()}
    for target in candidates:
        dump(tmp_path / "config.yaml", document)
        before[tmp_path / "config.yaml"] = (tmp_path / "config.yaml").read_bytes()
        argv = [subcommand, str(tmp_path / "config.yaml"), "-q"]
        if how == "config-output":
            dump(tmp_path / "config.yaml", {**document, "output": str(target)})
            before[tmp_path / "config.yaml"] = (tmp_path / "config.yaml").read_bytes()
        elif how == "same":
            argv += ["-o", str(target)]
        else:
            alias = tmp_path / f"alias_{target.name}"
            alias.unlink(missing_ok=True)
            (alias.symlink_to if how == "symlink" else alias.hardlink_to)(target)
            argv += ["-o", str(alias)]
        result = invoke(*argv)
        context = f"{target.name}: exit {result.exit_code}\n{result.stderr}\n{result.exception!r}"
        err = [line for line in result.stderr.splitlines() if line.strip()]
        assert result.exit_code == 2 and len(err) == 1, context
        assert "is also an input of this command" in err[0], context
        for path, content in before.items():
            assert path.read_bytes() == content, f"{path.name} changed; {context}"
        assert not [p for p in (*local.iterdir(), *tmp_path.iterdir()) if TEMP.match(p.name)], context


# --- a real full disk: a small tmpfs, or RLIMIT_FSIZE where no file system can be mounted ----------------


@pytest.fixture(scope="module")
def small_disk(tmp_path_factory):
    """A folder on a 64 KiB tmpfs and None, or a plain folder and the file-size limit (bytes) that
    stands in for a full disk."""
    folder = tmp_path_factory.mktemp("small_disk")
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)],
                             capture_output=True).returncode == 0 if shutil.which("mount") else False
    yield folder, (None if mounted else 64 * 1024)
    if mounted:
        subprocess.run(["umount", str(folder)], capture_output=True)


def _limit_file_size(limit: int | None):
    if limit is None:
        return None
    import resource

    return lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))


@pytest.mark.parametrize("previous", [False, True], ids=["new", "over-old"])
def test_a_full_disk_is_one_clean_line_for_every_writing_command(inputs, small_disk, previous):
    """Every writing command through the real console script, its outputs on a disk too small for
    them (with and without an old output there): exit 1, one line naming the output, no traceback,
    no temporary file, the old output unchanged."""
    folder, limit = small_disk
    runs = []
    for name in COMMANDS:
        work = folder / f"{name}-{int(previous)}"
        work.mkdir()
        config = dump(inputs / f"full_{name}_{int(previous)}.yaml", COMMANDS[name][1](inputs))
        if previous:
            for output in outputs_of(name):
                (work / output).write_bytes(b"OLD\n")
        runs.append((name, work, [str(PKMCTL), COMMANDS[name][0], str(config), "-q", "-o", str(work / "out.h5")]))

    def run(case):
        # on the small tmpfs the console script's command runs in the tests' warm server; a file-size
        # limit is the console script's own (a server keeps its limits): there it runs alone
        return subprocess.run(case[2], cwd=inputs, capture_output=True, text=True, env=ENV if limit else SERVED,
                              timeout=300, preexec_fn=_limit_file_size(limit))

    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(run, runs))
    for (name, work, _), result in zip(runs, results):
        err = [line for line in result.stderr.splitlines() if line.strip()]
        context = f"{name}: exit {result.returncode}\n{result.stderr}"
        assert result.returncode == 1 and len(err) == 1 and "Traceback" not in result.stderr, context
        assert err[0].startswith("pkmctl: error: cannot write ") and str(work) in err[0], context
        assert re.search("No space left on device|File too large", err[0]), context
        assert not [p for p in work.iterdir() if TEMP.match(p.name)], context
        left = sorted(p.name for p in work.iterdir())
        if previous:
            assert left == sorted(outputs_of(name)), context
            assert all((work / output).read_bytes() == b"OLD\n" for output in outputs_of(name)), context
        else:
            assert left == [], context
        shutil.rmtree(work)


@pytest.mark.parametrize("name,suffix", [("identify", ".csv"), ("identify", "_validation.csv"),
                                         ("evaluate-feedforward", ".csv")])
def test_an_output_named_like_its_own_side_table_is_refused(inputs, tmp_path, name, suffix):
    """`identify -o p.csv` would write the artefact and its table p.csv onto one file: refused,
    exit 2, an existing p.csv unchanged."""
    subcommand, config, _ = COMMANDS[name]
    dump(tmp_path / "config.yaml", config(inputs))
    target = tmp_path / f"p{suffix}"
    target.write_bytes(b"OLD\n")
    stem_output = tmp_path / ("p.csv" if suffix == ".csv" else "p_validation.csv")
    result = invoke(subcommand, tmp_path / "config.yaml", "-q", "-o", stem_output)
    err = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.exit_code == 2 and len(err) == 1 and "another file this command writes" in err[0], result.stderr
    assert target.read_bytes() == b"OLD\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["config.yaml", target.name])
