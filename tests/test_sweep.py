"""`pkmctl sweep` on Dask: points validated before anything runs, per-point artefacts equal to the
stage run alone, failed points recorded, resume without work, a lost worker's points rerun, a
separate scheduler and worker, SIGTERM keeping the finished points. Tiny points (a 2 cm circle,
two trials); one local cluster of two single-threaded worker processes for the module."""
from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from distributed import Client, LocalCluster

from helpers import ENV, PKMCTL, check_clean_failure, dump_yaml, pkmctl
from pkmctl.artefacts import open_artefact, read_provenance, sha256_file
from pkmctl.commands import design_trajectory, ilc_run
from pkmctl.compare import diff_artefacts
from pkmctl.errors import PkmConfigError
from pkmctl.sweep import plan_sweep, run_sweep
from pkmctl.sweep.execute import WORKER_ENV
from pkmctl.sweep.figures import normalised_error_summary

ROOT = Path(__file__).resolve().parents[1]
TASK = {"kind": "circle", "centre": [0.0, 0.0, 0.65], "radius": 0.02, "path_speed": 0.1, "ramp_time": 0.1,
        "rest_before": 0.05, "rest_after": 0.05}
LEARN = {"machine": "palida.yaml", "trajectory": "task.h5", "seed": 5, "trials": 2, "law": {"kind": "phase_lead"},
         "feedback": {"law": "pd"}, "nominal_feedforward": True, "measurement": {"period_s": 0.5}}
# the per-strut phase lead is refused by the coupled gate under PD: a point that fails
LAWS = [{"kind": "phase_lead"}, {"kind": "phase_lead", "design": "per_strut"}]
FIGURES = [{"name": "e_last", "stage": "learn", "quantity": "e_rms_last"},
           {"name": "floor", "stage": "learn", "quantity": "noise_floor"},
           {"name": "gate", "stage": "learn", "quantity": "gate_factor"}]


def learning_sweep(folder: Path, output: str, laws: list[dict] = LAWS) -> Path:
    return dump_yaml(folder / f"{output}.yaml", {
        "output": output, "stages": [{"name": "learn", "command": "ilc-run", "config": "learn.yaml"}],
        "points": {"grid": {"learn.law": laws, "learn.noise_level": [0.0, 1.0]}}, "figures": FIGURES})


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("sweep")
    shutil.copy(ROOT / "configs/machines/palida.yaml", folder / "palida.yaml")
    dump_yaml(folder / "task.yaml", {"machine": "palida.yaml", "trajectory": TASK})
    design_trajectory.run(folder / "task.yaml", folder / "task.h5", ["pkmctl", "design-trajectory"])
    dump_yaml(folder / "learn.yaml", LEARN)
    return folder


@pytest.fixture(scope="module")
def client():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}, env=WORKER_ENV) as cluster, \
            Client(cluster) as client:
        yield client


@pytest.fixture(scope="module")
def undisturbed(folder, client):
    return run_sweep(learning_sweep(folder, "plain"), client)


def test_points_run_their_stage_and_failures_are_recorded(folder, undisturbed):
    frame = undisturbed.table.frame
    assert frame.point.tolist() == [0, 1, 2, 3]
    assert frame["learn.noise_level"].tolist() == [0.0, 1.0, 0.0, 1.0]
    assert frame.status.tolist() == ["done", "done", "failed", "failed"]
    assert all("coupled-convergence gate" in m for m in frame.message[2:]), frame.message.tolist()
    assert frame.e_last_m[:2].notna().all() and frame.e_last_m[2:].isna().all()
    assert all(0 < g < 1 for g in frame.gate_1[:2])  # the designs that ran passed the gate
    assert frame.floor_m[1] > frame.floor_m[0] > 0  # sensor noise raises the noise floor
    assert all(o.worker.startswith("tcp://") for o in undisturbed.outcomes)  # each ran in a worker


def test_a_point_artefact_equals_the_stage_run_alone(folder, undisturbed):
    point = undisturbed.plan.points[1]
    alone = folder / "alone.h5"
    ilc_run.run(folder / "learn.yaml", alone, ["pkmctl", "ilc-run"], overrides=point.stages[0].overrides)
    assert diff_artefacts(point.stages[0].artefact, alone) == []


def test_a_rerun_does_no_work_and_gives_the_same_table(folder, client, undisturbed):
    again = run_sweep(folder / "plain.yaml", client)
    assert [o.worker for o in again.outcomes] == [""] * 4  # done or failed before: not run again
    pd.testing.assert_frame_equal(again.table.frame, undisturbed.table.frame)
    undisturbed.plan.points[0].stages[0].artefact.unlink()
    resumed = run_sweep(folder / "plain.yaml", client)
    assert resumed.outcomes[0].worker and not resumed.outcomes[1].worker
    pd.testing.assert_frame_equal(resumed.table.frame, undisturbed.table.frame)


def test_a_killed_worker_s_points_are_rerun(folder, client, undisturbed):
    """One of the two workers is killed while it runs a point; both points still end as in the
    undisturbed sweep, with the same artefacts."""
    pids = client.run(os.getpid)
    victim = sorted(pids)[0]
    killed = []

    def kill_when_busy() -> None:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if client.processing().get(victim):
                time.sleep(0.5)
                os.kill(pids[victim], signal.SIGKILL)
                killed.append(victim)
                return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_when_busy)
    killer.start()
    result = run_sweep(learning_sweep(folder, "killed", LAWS[:1]), client)
    killer.join()
    deadline = time.monotonic() + 30  # the scheduler lets the dead worker go (a broadcast to it would fail)
    while victim in client.scheduler_info()["workers"] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert killed and victim not in client.scheduler_info()["workers"]
    assert pids[victim] not in client.run(os.getpid).values()
    pd.testing.assert_frame_equal(result.table.frame, undisturbed.table.frame[:2])
    for mine, theirs in zip(result.plan.points, undisturbed.plan.points[:2]):
        assert diff_artefacts(mine.stages[0].artefact, theirs.stages[0].artefact) == []


def test_a_bad_value_in_any_point_is_a_located_error_and_nothing_starts(folder):
    sweep = dump_yaml(folder / "bad.yaml", {
        "output": "bad_out", "stages": [{"name": "learn", "command": "ilc-run", "config": "learn.yaml",
                                         "set": {"trails": 3}}],
        "points": {"grid": {"learn.law.gain_fraction": [0.5, 2.0], "lern.seed": [1]}}})
    with pytest.raises(PkmConfigError) as raised:
        plan_sweep(sweep)
    assert raised.value.messages == [f"{sweep}:5:5: lern.seed: a sweep key is <stage>.<dotted key> with a stage "
                                     "of this sweep (learn)"]
    nyquist = dump_yaml(folder / "nyquist.yaml", {  # what ilc-run refuses before it reads a file
        "output": "bad_out", "stages": [{"name": "learn", "command": "ilc-run", "config": "learn.yaml"}],
        "points": {"grid": {"learn.law": [{"kind": "phase_lead"}, {"kind": "phase_lead", "cutoff_hz": 800.0}]}}})
    with pytest.raises(PkmConfigError) as raised:
        plan_sweep(nyquist)
    assert raised.value.messages == [f"{nyquist}:4:5: point 1, stage learn: law.cutoff_hz: 800 Hz must be below the "
                                     "Nyquist frequency 500 Hz of the machine's controller (sample time 0.001 s)"]
    sweep.write_text(sweep.read_text().replace("lern.seed", "learn.seed"))
    result = pkmctl(folder, "sweep", "bad.yaml")
    lines, context = check_clean_failure(result, 2, ("bad.yaml:", "trails: unknown key",
                                                     "point 1, stage learn: law.gain_fraction"), lines=2)
    assert "point 0" not in result.stderr, context  # 0.5 is a good value
    assert not (folder / "bad_out").exists()


def test_a_sweep_runs_on_a_separate_scheduler_and_worker(folder, tmp_path):
    """`dask scheduler` and `dask worker` as processes of their own: the points run in that worker."""
    dump_yaml(folder / "design.yaml", {"machine": "palida.yaml", "trajectory": TASK})
    dump_yaml(folder / "fly.yaml", {"machine": "palida.yaml", "trajectory": "task.h5", "seed": 1})
    sweep = dump_yaml(folder / "remote.yaml", {
        "output": "remote", "stages": [
            {"name": "design", "command": "design-trajectory", "config": "design.yaml"},
            {"name": "fly", "command": "simulate", "config": "fly.yaml", "inputs": {"trajectory": "design"}}],
        "points": {"zip": {"design.trajectory.radius": [0.01, 0.012]}}})
    dask = PKMCTL.parent / "dask"
    with socket.socket() as probe:  # a free port, so that scheduler, worker and sweep start at once
        probe.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{probe.getsockname()[1]}"
    scheduler = subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1],
                                  "--no-dashboard"], env=ENV, stderr=subprocess.DEVNULL)
    worker = subprocess.Popen([str(dask), "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard"],
                              cwd=tmp_path, env=ENV, stderr=subprocess.DEVNULL)
    try:
        result = pkmctl(folder, "sweep", str(sweep.name), "--scheduler", address, "-q")
        assert result.returncode == 0 and result.stderr == "", result.stderr  # quiet: not a word
        with Client(address, timeout=60) as probe:
            (worker_address,) = probe.scheduler_info()["workers"]
        log = pd.read_csv(folder / "remote/run_log.csv")
        assert log.worker.tolist() == [worker_address, worker_address]
        table = pd.read_csv(folder / "remote/table.csv")
        assert table.status.tolist() == ["done", "done"], table.message.tolist()
        for point in plan_sweep(sweep).points:  # each simulation flew its own point's trajectory
            design, fly = (run.artefact for run in point.stages)
            with open_artefact(fly, "measurement") as artefact:
                recorded = {Path(i.path).name: i.sha256 for i in read_provenance(artefact).inputs}
            assert recorded[design.name] == sha256_file(design)
    finally:
        for process in (worker, scheduler):
            process.terminate()
            process.wait(timeout=30)


def test_sigterm_keeps_the_finished_points_and_writes_their_table(folder):
    dump_yaml(folder / "fly.yaml", {"machine": "palida.yaml", "trajectory": "task.h5", "seed": 1})
    sweep = dump_yaml(folder / "stopped.yaml", {
        "output": "stopped", "workers": 1, "stages": [{"name": "fly", "command": "simulate", "config": "fly.yaml"}],
        "points": {"seeds": {"keys": ["fly.seed"], "count": 20, "first": 20}}})
    process = subprocess.Popen([str(PKMCTL), "sweep", sweep.name], cwd=folder, env=ENV, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    points = folder / "stopped/points"
    deadline = time.monotonic() + 120
    while not list(points.glob("fly-*.h5")) and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.1)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 143, err
    table = pd.read_csv(folder / "stopped/table.csv")
    done = table[table.status == "done"]
    assert [line for line in err.splitlines() if line.strip()] == [  # one line, no word from Dask
        f"pkmctl: interrupted by SIGTERM; {len(done)} of 20 points finished and kept; wrote stopped/table.csv "
        "for them"], err
    assert 1 <= len(done) < 20 and set(table.status) <= {"done", "not run"}
    assert len(list(points.glob("fly-*.h5"))) == len(done)  # every artefact on disk is a finished point


def test_normalised_error_summary_counts_coverage_and_rms():
    z = np.array([[0.5, 4.0], [-1.0, -2.0], [2.0, 0.0], [-0.5, -3.5]])
    a, b, overall = normalised_error_summary(z, ["a", "b"])
    assert (a["parameter"], a["points"], a["within_3_sigma_fraction_1"]) == ("a", 4, 1.0)
    assert a["normalised_error_rms_1"] == pytest.approx(np.sqrt(5.5 / 4))
    assert b["within_3_sigma_fraction_1"] == 0.5 and b["normalised_error_rms_1"] == pytest.approx(np.sqrt(32.25 / 4))
    assert (overall["parameter"], overall["points"], overall["within_3_sigma_fraction_1"]) == ("overall", 4, 0.75)
