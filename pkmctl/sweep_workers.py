"""The local cluster's worker processes (`pkmctl sweep` without a scheduler): their environment,
Dask's settings for them, and the fork server they are forked from.

This module imports nothing but the standard library, so that the command can start the fork
server before it imports pkmctl's own modules: the server's imports (pkmctl, numpy, scipy, numba,
Dask) and numba's machine code loaded from its on-disk cache (`pkmctl.sweep.preload`) then take
the second core while the command imports the same modules and validates the sweep on the first,
and every worker is a fork of the server, started with them in a few milliseconds instead of
importing and loading them itself (Dask's default `spawn` starts each worker as a new interpreter).
"""
from __future__ import annotations

import multiprocessing
import multiprocessing.forkserver
import os

# A worker runs one point at a time on one core: BLAS, OpenMP and numba single-threaded. Set in the
# fork server's environment when it starts, before it imports numpy and numba (which read them
# once), and so in every worker forked from it.
WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
PRELOAD = ["pkmctl.sweep.preload"]

# Dask's settings for the local cluster (a Nanny hands the client's settings to its worker, over the
# worker's own environment). Measured in a worker on 5-trial points of
# configs/studies/noise_1_circle_pl.yaml (2.6 s of CPU each) against the same points in one process:
# - Dask's default MALLOC_TRIM_THRESHOLD_=65536 (in `pre-spawn-environ`) makes glibc give freed memory
#   back at once and fixes its mmap threshold at 128 KiB, so every larger numpy temporary is mapped
#   and faulted in again: 97 000 page faults and 0.30 s of system time per point, against 3 700 and
#   0.03 s without it;
# - the sampling profiler (a callback walking the point's stack every 10 ms in the worker's event
#   loop, for a dashboard the local cluster does not start) took 0.07 s of CPU per point;
# - the event loop's 20 ms health tick and 0.5 s system monitor another 0.04 s.
WORKER_CONFIG = {
    "distributed.worker.multiprocessing-method": "forkserver",
    "distributed.nanny.pre-spawn-environ": {**WORKER_ENV, "MALLOC_TRIM_THRESHOLD_": None},
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
}


def start_fork_server() -> None:
    """Start the fork server the local workers are forked from (once per process; it ends with this
    process), with `WORKER_ENV` in its environment and `PRELOAD` imported in it. Returns at once:
    the server imports while this process goes on."""
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(PRELOAD)
    saved = {key: os.environ.get(key) for key in WORKER_ENV}
    os.environ.update(WORKER_ENV)
    try:
        multiprocessing.forkserver.ensure_running()
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key)
            else:
                os.environ[key] = value
