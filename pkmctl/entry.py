"""The `pkmctl` console script: signals handled from the first instruction, then the CLI.

Importing the CLI (numpy, h5py, numba, pydantic) takes about a second. A SIGINT or SIGTERM in that
time, or after a command has finished while the interpreter shuts down, would otherwise end the
process with a traceback or with no word at all. Here it ends it with one line and 130 / 143;
inside a command, `pkmctl.signals.graceful_signals` takes over (and names what was not written).
"""
import signal
import sys

_SIGNALS = (signal.SIGTERM, signal.SIGINT)


class _Stopped(BaseException):
    """A signal outside any command (before it starts or after it ends)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


_RECEIVED: list[int] = []  # the signals this handler raised on, first first


def _stop(signum: int, _frame: object) -> None:
    _RECEIVED.append(signum)
    raise _Stopped(signum)


def _report(signum: int, phase: str) -> None:
    sys.stderr.write(f"pkmctl: interrupted by {signal.Signals(signum).name} {phase}\n")
    sys.exit(128 + signum)


def _local_sweep(args: list[str]) -> bool:
    """True for `pkmctl sweep ...` that may start a local cluster (no scheduler named on the command
    line or in DASK_SCHEDULER_ADDRESS; no help asked for)."""
    import os

    return (args[:1] == ["sweep"] and not os.environ.get("DASK_SCHEDULER_ADDRESS")
            and not any(a.startswith("--scheduler") or a in ("--help", "-h") for a in args))


def main() -> None:
    """The console script: the command in the warm server named by PKMCTL_SERVER if one answers
    (pkmctl/command_server.py), in this process otherwise."""
    _guarded(serve=True)


def run_here(handlers_installed=None) -> None:
    """The console script's command in this process (a command server's worker calls it, with
    `handlers_installed` called once the signal handlers are in place)."""
    _guarded(serve=False, handlers_installed=handlers_installed)


def _guarded(serve: bool, handlers_installed=None) -> None:
    for sig in _SIGNALS:
        if signal.getsignal(sig) is not signal.SIG_IGN:
            signal.signal(sig, _stop)
    phase = "before the command started; nothing was written"
    try:
        if handlers_installed is not None:
            handlers_installed()
        if serve:
            from pkmctl.command_server import forward

            served = forward(sys.argv[1:])
            if served is not None:
                sys.exit(served)
        if _local_sweep(sys.argv[1:]):  # its workers' imports overlap the CLI's own (pkmctl/sweep_workers.py)
            from pkmctl.sweep_workers import start_fork_server

            start_fork_server()
        from pkmctl.cli import main as cli_main

        phase = "outside the command's work; no file was being written"
        cli_main()
    except _Stopped as stopped:
        _report(stopped.signum, phase)
    except Exception:
        # A C extension that catches the handler's exception during its import re-raises it as
        # something else (pandas: ImportError "could not import module pandas"): still the signal.
        if _RECEIVED:
            _report(_RECEIVED[0], phase)
        raise
