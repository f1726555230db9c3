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


def _stop(signum: int, _frame: object) -> None:
    raise _Stopped(signum)


def main() -> None:
    for sig in _SIGNALS:
        if signal.getsignal(sig) is not signal.SIG_IGN:
            signal.signal(sig, _stop)
    phase = "before the command started; nothing was written"
    try:
        from pkmctl.cli import main as cli_main

        phase = "outside the command's work; no file was being written"
        cli_main()
    except _Stopped as stopped:
        name = signal.Signals(stopped.signum).name
        sys.stderr.write(f"pkmctl: interrupted by {name} {phase}\n")
        sys.exit(128 + stopped.signum)
