"""Run a sweep's points on Dask (`dask.distributed`): a local cluster of single-threaded worker
processes by default, or an existing scheduler. A point whose artefacts exist whole and current,
or whose failure is recorded, is not run again; a point that fails is recorded with its message
and the others go on; a lost
worker's points are rerun elsewhere by the Dask scheduler; SIGINT/SIGTERM (`PkmInterrupted`) stops the
sweep with every finished point kept."""
from __future__ import annotations

import logging
import os
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

from dask import config as dask_config
from distributed import Client, LocalCluster, get_worker, wait
from distributed.diagnostics.plugin import WorkerPlugin

from pkmctl.artefacts import atomic_write_bytes, check_inputs_current, open_artefact
from pkmctl.errors import PkmError, PkmInterrupted, PkmUserError
from pkmctl.sweep.plan import Point, StageRun, SweepPlan
from pkmctl.sweep.stages import STAGES
from pkmctl.sweep_workers import WORKER_CONFIG, WORKER_ENV, start_fork_server

POLL_S = 0.5  # how often the progress line is refreshed while no point finishes


@dataclass(frozen=True)
class Outcome:
    """What became of one point: `status` "done", "failed" or "not run", the failure's message,
    the address of the worker that ran it in this sweep, its wall time and the worker process's
    CPU time over it, s ("" and 0 if none did: done before, or not run). CPU time well below the
    wall time means the worker waited for a core (other processes on the machine)."""

    index: int
    status: str
    message: str = ""
    worker: str = ""
    seconds: float = 0.0
    cpu_seconds: float = 0.0


@dataclass(frozen=True)
class Progress:
    """Points done (resumed ones included), running, failed, of `total`; seconds left (None: unknown)."""

    done: int
    running: int
    failed: int
    total: int
    seconds_left: float | None


def stage_done(run: StageRun) -> bool:
    """True if the stage's artefact exists, opens as its kind, and its recorded inputs are unchanged."""
    if not run.artefact.is_file():
        return False
    try:
        with open_artefact(run.artefact, STAGES[run.command].kind) as artefact:
            return not check_inputs_current(artefact)
    except PkmUserError:
        return False


def failure_record(run: StageRun) -> Path:
    """The file beside a stage's artefact that records why it failed (`<artefact stem>.failed`)."""
    return run.artefact.with_suffix(".failed")


def recorded(point: Point) -> Outcome | None:
    """What the files on disk say of `point`: done if every stage's artefact is, failed if a stage
    failed (its record's message) after the stages before it were done; None if it must run."""
    for run in point.stages:
        if stage_done(run):
            continue
        record = failure_record(run)
        return Outcome(point.index, "failed", record.read_text(encoding="utf-8")) if record.is_file() else None
    return Outcome(point.index, "done")


def run_point(point: Point, cwd: str) -> Outcome:
    """Run the stages of `point` not yet done, in order (in a worker). Paths relative to the
    client's folder `cwd` are taken from there if this process runs elsewhere. A stage refused
    by pkmctl (bad data, a diverging learner, an infeasible trajectory: the same inputs would
    fail again) leaves its failure record, so that a rerun does not repeat it."""
    worker, started, cpu = _worker_address(), time.monotonic(), time.process_time()
    if os.getcwd() != cwd:
        point = replace(point, stages=tuple(_anchored(run, Path(cwd)) for run in point.stages))
    for run in point.stages:
        if stage_done(run):
            continue
        line = ["pkmctl", run.command, str(run.config), "-o", str(run.artefact)]
        try:
            STAGES[run.command].run(run.config, run.artefact, line, run.overrides)
        except PkmInterrupted:
            raise
        except PkmError as error:
            message = f"stage {run.name}: {_one_line(str(error))}"
            atomic_write_bytes(failure_record(run), message.encode("utf-8"))
        except Exception as error:  # a bug in one point must not stop the others; its type is named
            message = f"stage {run.name}: {type(error).__name__}: {_one_line(str(error))}"
        else:
            continue
        return Outcome(point.index, "failed", message, worker, time.monotonic() - started, time.process_time() - cpu)
    return Outcome(point.index, "done", "", worker, time.monotonic() - started, time.process_time() - cpu)


def execute(plan: SweepPlan, client=None, *, scheduler: str | None = None, workers: int | None = None,
            progress: Callable[[Progress], None] | None = None,
            finished: Callable[[Outcome], None] | None = None) -> tuple[list[Outcome], int | None]:
    """Run the points of `plan` not done yet, on `client` (a `distributed.Client`), else on the
    scheduler at `scheduler` (or the config's, or DASK_SCHEDULER_ADDRESS), else on a local cluster
    of `workers` processes (or the config's, or one per core). Returns the outcome of every point
    in point order, and the signal number if SIGINT/SIGTERM stopped the sweep (None otherwise).
    `finished` is called with each outcome of this run as it arrives, while other points run."""
    outcomes = {p.index: o for p in plan.points if (o := recorded(p)) is not None}
    todo = [p for p in plan.points if p.index not in outcomes]
    interrupted = None
    if todo:
        (plan.folder / "points").mkdir(parents=True, exist_ok=True)
        address = scheduler or plan.config.scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
        try:
            with _client(client, address, workers or plan.config.workers) as dask:
                interrupted = _run(dask, plan, todo, outcomes, progress, finished)
        except PkmInterrupted as stop:  # while the cluster started or stopped
            interrupted = stop.signum
    if interrupted is not None:  # a point may have finished between the signal and its worker's end
        outcomes.update({p.index: o for p in todo if p.index not in outcomes and (o := recorded(p)) is not None})
    ordered = [outcomes.get(p.index, Outcome(p.index, "not run")) for p in plan.points]
    return ordered, interrupted


def _run(client, plan: SweepPlan, todo: list[Point], outcomes: dict[int, Outcome],
         progress: Callable[[Progress], None] | None, on_done: Callable[[Outcome], None] | None = None) -> int | None:
    """Submit `todo` and collect each outcome as it finishes; the signal number if interrupted."""
    cwd = os.getcwd()
    # A key of its own per submission: a scheduler that still holds a finished task of the same key
    # (the same point of an earlier run, or of a sweep in another folder) would hand back that
    # task's result instead of running the point again.
    token = uuid.uuid4().hex[:12]
    futures = {client.submit(run_point, p, cwd, key=f"pkmctl-point-{p.index}-{token}", pure=False): p.index
               for p in todo}
    pending, started, resumed = set(futures), time.monotonic(), len(outcomes)
    try:
        while pending:
            try:
                finished, pending = wait(pending, timeout=POLL_S, return_when="FIRST_COMPLETED")
            except TimeoutError:
                finished = set()
            for future in sorted(finished, key=futures.get):
                outcomes[futures[future]] = _outcome(future, futures[future])
                if on_done is not None:
                    on_done(outcomes[futures[future]])
            if progress is not None:
                progress(_progress(client, outcomes, len(plan.points), resumed, len(pending), started))
    except (PkmInterrupted, KeyboardInterrupt) as stop:
        client.cancel(list(pending))
        return stop.signum if isinstance(stop, PkmInterrupted) else 2
    return None


def _outcome(future, index: int) -> Outcome:
    """The outcome a finished future returned, or its error (`KilledWorker`: its workers were lost
    more often than the scheduler allows) as a failure."""
    if future.status == "finished":
        return future.result()
    error = future.exception()
    return Outcome(index, "failed", f"{type(error).__name__}: {_one_line(str(error))}")


def _progress(client, outcomes: dict[int, Outcome], total: int, resumed: int, pending: int,
              started: float) -> Progress:
    failed = sum(o.status == "failed" for o in outcomes.values())
    done = len(outcomes) - failed
    ran = len(outcomes) - resumed
    elapsed = time.monotonic() - started
    left = elapsed / ran * pending if ran else None
    running = min(pending, sum(len(keys) for keys in client.processing().values()))
    return Progress(done, running, failed, total, left)


@contextmanager
def _client(client, address: str | None, workers: int | None) -> Iterator[object]:
    """`client` as it is, or a client of the scheduler at `address`, or of a new local cluster."""
    if client is not None:
        client.register_plugin(WorkerSetup(), name="pkmctl-worker-setup")
        yield client
        return
    if address is not None:
        try:
            dask = Client(address, timeout=30)
        except (OSError, TimeoutError, ValueError) as error:
            raise PkmUserError(f"cannot reach the Dask scheduler at {address}: {_one_line(str(error))}") from None
        with dask:
            dask.register_plugin(WorkerSetup(), name="pkmctl-worker-setup")
            yield dask
        return
    count = workers or len(os.sched_getaffinity(0))
    start_fork_server()  # at once if the command started it already
    # no dashboard; the scheduler's own HTTP routes (health, metrics) on a free port of this host only,
    # not on Dask's default 8787, which another cluster may hold (Dask then warns on stderr)
    with dask_config.set(WORKER_CONFIG), \
            LocalCluster(n_workers=count, threads_per_worker=1, processes=True, dashboard_address=None,
                         scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}, env=WORKER_ENV,
                         silence_logs=logging.CRITICAL) as cluster, Client(cluster) as dask:
        dask.register_plugin(WorkerSetup(), name="pkmctl-worker-setup")
        yield dask


class WorkerSetup(WorkerPlugin):
    """Once per worker: the stage runners imported, numba single-threaded and its machine code
    loaded (from the on-disk cache, or compiled) by a short closed-loop run, so that no point pays
    for it."""

    def setup(self, worker) -> None:
        if not _WARM:  # a worker forked from the local cluster's fork server was warmed up there
            warm_up()


_WARM: list[bool] = []  # [True] once this process (or the one it was forked from) has warmed up


def warm_up() -> None:
    """Run the jitted closed-loop kernel on a 1 s circle of 5 mm radius of the embedded machine."""
    import importlib

    import numba

    import pkmctl

    for module in ("design_trajectory", "simulate", "identify", "feedforward", "evaluate_feedforward", "ilc_run"):
        importlib.import_module(f"pkmctl.commands.{module}")
    numba.set_num_threads(1)
    machine = pkmctl.build_machine(pkmctl.load_preset("palida"))
    small = pkmctl.design_trajectory(machine, pkmctl.CircleSpec(centre=[0, 0, 0.65], radius=0.005, path_speed=0.05,
                                                               ramp_time=0.05)).trajectory
    pkmctl.simulate(machine, small, pkmctl.RunSettings(seed=0))
    _WARM[:] = [True]


def _anchored(run: StageRun, cwd: Path) -> StageRun:
    """`run` with its relative paths taken from `cwd`."""
    def anchor(path: Path) -> Path:
        return path if path.is_absolute() else cwd / path
    return replace(run, config=anchor(run.config), artefact=anchor(run.artefact), machine=anchor(run.machine))


def _worker_address() -> str:
    try:
        return get_worker().address
    except ValueError:  # not inside a worker (a direct call)
        return ""


def _one_line(text: str) -> str:
    return " ".join(text.split())

