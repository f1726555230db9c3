"""Turn SIGTERM (sent by Make) and SIGINT (Ctrl-C) into `PkmInterrupted`, so cleanup code runs."""

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

from pkmctl.errors import PkmInterrupted

_SIGNALS = (signal.SIGTERM, signal.SIGINT)
# Signals received inside `graceful_signals`. The handler's exception can be swallowed when the
# signal lands in a callback from C (numba's compiler calls back into Python through ctypes, and
# ctypes only prints such exceptions), so writers check this before they commit a file.
_PENDING: list[int] = []


def raise_if_interrupted() -> None:
    """Raise `PkmInterrupted` if a signal arrived inside `graceful_signals` (even one whose
    exception was swallowed); call it before an output is committed."""
    if _PENDING:
        raise PkmInterrupted(_PENDING[0])


def clear_interruption() -> None:
    """Forget the signals received so far: for a command that has stopped on one and now writes
    only what it kept (a sweep's finished points); later signals inside the block stay ignored."""
    _PENDING.clear()


@contextmanager
def graceful_signals() -> Iterator[None]:
    """Raise `PkmInterrupted` on the first SIGTERM/SIGINT inside the block; restore old handlers after.

    Signals repeated while the first one unwinds are ignored, so cleanup is not cut short.
    Outside the main thread (where handlers cannot be installed) the block runs unchanged.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    interrupted = False

    def handler(signum: int, _frame: object) -> None:
        nonlocal interrupted
        if not interrupted:
            interrupted = True
            _PENDING.append(signum)
            raise PkmInterrupted(signum)

    previous_hook = sys.unraisablehook

    def unraisable(info: "sys.UnraisableHookArgs") -> None:
        # The handler's exception raised inside a finaliser or a weakref callback cannot propagate;
        # Python would print it as "Exception ignored in ...". It is recorded in _PENDING, and the
        # command stops at its next check (before any output is committed): print nothing.
        if not isinstance(info.exc_value, PkmInterrupted):
            previous_hook(info)

    # A signal ignored by whoever started us (say `nohup`) stays ignored.
    previous = {sig: signal.signal(sig, handler) for sig in _SIGNALS if signal.getsignal(sig) is not signal.SIG_IGN}
    _PENDING.clear()
    sys.unraisablehook = unraisable
    try:
        yield
    finally:
        sys.unraisablehook = previous_hook
        _PENDING.clear()
        for sig, old in previous.items():
            signal.signal(sig, signal.SIG_DFL if old is None else old)  # None: a handler not set from Python
