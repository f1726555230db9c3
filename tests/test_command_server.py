"""The warm command server (pkmctl/command_server.py): a command run through it gives what the
console script gives on its own (exit status, output, files), takes the command's signals, and
falls back to running in its own process whenever the server cannot stand in for it."""
from __future__ import annotations

import re
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers import (ENV, PKMCTL, command_import_cpu_seconds, cpu_seconds, dump_yaml, startup_cpu_seconds,
                           temp_files)

ROOT = Path(__file__).resolve().parents[1]
PRESET = ROOT / "configs" / "machines" / "palida.yaml"


@pytest.fixture(scope="module")
def server(tmp_path_factory) -> Path:
    """A server of this module's own, warm (its socket exists once it accepts)."""
    socket = tmp_path_factory.mktemp("server") / "pkmctl.sock"
    process = subprocess.Popen([sys.executable, "-P", "-m", "pkmctl.command_server", str(socket)], env=ENV,
                               stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300  # a cold numba cache compiles the closed-loop kernel first
    while not socket.exists():
        assert process.poll() is None, process.stderr.read().decode()
        assert time.monotonic() < deadline, "the command server did not start"
        time.sleep(0.05)
    yield socket
    process.terminate()
    process.wait(timeout=30)
    assert not socket.exists()  # it removes its socket when it ends


def run(folder: Path, args: list[str], socket: Path | None, **env: str) -> tuple[subprocess.CompletedProcess, float]:
    """`pkmctl ARGS` in `folder`, through `socket` or not; with the CPU seconds of the process itself."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    environment = {**ENV, **env, **({"PKMCTL_SERVER": str(socket)} if socket else {})}
    result = subprocess.run([str(PKMCTL), *args], cwd=folder, capture_output=True, text=True, env=environment,
                            timeout=300)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return result, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def untimed(text: str) -> str:
    return re.sub(r"in \d+\.\d s", "in ? s", text)


CIRCLE = {"machine": str(PRESET), "trajectory": {"kind": "circle", "centre": [0.0, 0.0, 0.65], "radius": 0.05,
                                                  "path_speed": 0.1, "ramp_time": 0.2, "laps": 1}}
LONG_DESIGN = {"machine": str(PRESET), "trajectory": {"kind": "excitation", "fundamental_hz": 0.4, "harmonics": 5,
                                                       "periods": 2, "starts": 400, "refine": 3, "max_iterations": 400,
                                                       "seed": 3}}


@pytest.mark.parametrize("args, code", [(["design-trajectory", "circle.yaml", "-o", "{out}"], 0),
                                        (["design-trajectory", "missing.yaml", "-o", "{out}"], 2),
                                        (["design-trajectory", "circle.yaml", "--frobnicate"], 2),
                                        (["simulate", "--help"], 0)],
                         ids=["made", "missing-config", "unknown-option", "help"])
def test_a_served_command_gives_what_the_console_script_gives(server, tmp_path, args, code):
    dump_yaml(tmp_path / "circle.yaml", CIRCLE)
    served, served_cpu = run(tmp_path, [a.format(out="served.h5") for a in args], server)
    alone, alone_cpu = run(tmp_path, [a.format(out="alone.h5") for a in args], None)
    assert served.returncode == alone.returncode == code, (served.stderr, alone.stderr)
    assert untimed(served.stdout).replace("served.h5", "X") == untimed(alone.stdout).replace("alone.h5", "X")
    assert untimed(served.stderr).replace("served.h5", "X") == untimed(alone.stderr).replace("alone.h5", "X")
    assert (tmp_path / "served.h5").exists() == (tmp_path / "alone.h5").exists()
    if (tmp_path / "alone.h5").exists():
        diff = subprocess.run([str(PKMCTL), "diff", "served.h5", "alone.h5"], cwd=tmp_path, capture_output=True,
                              text=True, env=ENV, timeout=120)
        assert diff.returncode == 0, diff.stdout + diff.stderr
    # the served command's work and imports were the server's: its own process only forwarded them
    assert served_cpu < 0.5 * startup_cpu_seconds() < alone_cpu, (served_cpu, alone_cpu)


def test_sigterm_to_a_served_command_stops_it_as_it_stops_the_console_script(server, tmp_path):
    dump_yaml(tmp_path / "design.yaml", LONG_DESIGN)
    results = {}
    for name, socket in (("served", server), ("alone", None)):
        environment = {**ENV, **({"PKMCTL_SERVER": str(socket)} if socket else {})}
        process = subprocess.Popen([str(PKMCTL), "design-trajectory", "design.yaml", "-o", f"{name}.h5"],
                                   cwd=tmp_path, env=environment, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                   text=True)
        if socket is None:  # past its imports (by its own CPU time, whatever the load), into the optimisation
            while cpu_seconds(process.pid) < command_import_cpu_seconds("design_trajectory") + 1.0:
                time.sleep(0.05)
        else:  # the server's worker starts with everything imported
            time.sleep(2.0)
        process.send_signal(signal.SIGTERM)
        out, err = process.communicate(timeout=120)
        results[name] = (process.returncode, out, err.replace(f"{name}.h5", "X"))
    assert results["served"] == results["alone"]
    assert results["served"][0] == 143 and "SIGTERM" in results["served"][2], results
    assert not (tmp_path / "served.h5").exists() and temp_files(tmp_path) == []


def test_a_killed_client_stops_its_command_cleanly(server, tmp_path):
    dump_yaml(tmp_path / "design.yaml", LONG_DESIGN)
    process = subprocess.Popen([str(PKMCTL), "design-trajectory", "design.yaml", "-o", "out.h5"], cwd=tmp_path,
                               env={**ENV, "PKMCTL_SERVER": str(server)}, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    time.sleep(2.0)
    process.kill()
    process.wait(timeout=30)
    deadline = time.monotonic() + 30
    while children_of_server(server) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert children_of_server(server) == []  # the command was stopped, not left running
    assert not (tmp_path / "out.h5").exists() and temp_files(tmp_path) == []


def children_of_server(socket: Path) -> list[str]:
    """The pids of the running children of the server listening on `socket` (its handlers)."""
    found = subprocess.run(["pgrep", "-f", f"pkmctl.command_server {socket}"], capture_output=True, text=True)
    servers = found.stdout.split()
    if not servers:
        return []
    children = subprocess.run(["pgrep", "-P", ",".join(servers)], capture_output=True, text=True)
    return children.stdout.split()


@pytest.mark.parametrize("env", [{"OPENBLAS_CORETYPE": "Haswell"}, {"NUMBA_OPT": "1"}, {"NPY_DISABLE_CPU_FEATURES": "AVX512F"}],
                         ids=lambda env: next(iter(env)))
def test_another_import_time_environment_runs_the_command_in_its_own_process(server, tmp_path, env):
    dump_yaml(tmp_path / "circle.yaml", CIRCLE)
    result, cpu = run(tmp_path, ["design-trajectory", "circle.yaml", "-o", "out.h5"], server, **env)
    assert result.returncode == 0, result.stderr
    assert cpu > 0.5 * startup_cpu_seconds(), cpu  # it imported everything itself, under its own settings


def test_no_server_answering_runs_the_command_in_its_own_process(tmp_path):
    dump_yaml(tmp_path / "circle.yaml", CIRCLE)
    result, cpu = run(tmp_path, ["design-trajectory", "circle.yaml", "-o", "out.h5"], tmp_path / "nobody.sock")
    assert result.returncode == 0 and (tmp_path / "out.h5").exists(), result.stderr
    assert "Traceback" not in result.stderr


def test_a_server_that_died_while_warming_up_keeps_no_command_waiting(tmp_path):
    dump_yaml(tmp_path / "circle.yaml", CIRCLE)
    socket = tmp_path / "dead.sock"
    # what a server killed during its warm-up leaves: its marker, no longer locked by any process
    (tmp_path / "dead.sock.starting").write_text("1", encoding="utf-8")
    began = time.monotonic()
    result, _ = run(tmp_path, ["design-trajectory", "circle.yaml", "-o", "out.h5"], socket)
    assert result.returncode == 0 and (tmp_path / "out.h5").exists(), result.stderr
    assert time.monotonic() - began < 60  # it ran on its own, rather than wait for the server
