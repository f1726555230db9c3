"""Imported once by the local cluster's fork server (`pkmctl.sweep_workers.start_fork_server`)
before it forks any worker: pkmctl's stage runners and numba's machine code of the closed loop
loaded there (`warm_up`), so that every worker forked from it starts with them. A failure here is
left to show in the workers, which warm up again (`WorkerSetup`) and report it there."""
try:
    from pkmctl.sweep.execute import warm_up

    warm_up()
except Exception:  # noqa: BLE001 - the fork server must start; the workers' own warm-up reports it
    pass
