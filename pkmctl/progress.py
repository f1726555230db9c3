"""Progress lines on stderr: shown only on a terminal, unless quiet and unless the environment
says PKMCTL_PROGRESS=0 (parallel stages of a campaign would draw over each other), each
overwriting the last.

A message printed while a progress line is open (a warning, an error, an interruption) first ends
that line with `end_line()`, so it starts on a line of its own instead of being glued to the
percentage.
"""
from __future__ import annotations

import os
import sys
from collections.abc import Callable

_OPEN: list[bool] = [False]  # a progress line is on stderr without its newline (stderr is one per process)


def _show(text: str, final: bool) -> None:
    _OPEN[0] = not final  # first: a signal during the write must still find the line open
    sys.stderr.write(f"\r\033[K{text}" + ("\n" if final else ""))
    sys.stderr.flush()


def end_line() -> None:
    """End an open progress line (a no-op when none is open)."""
    if _OPEN[0]:
        sys.stderr.write("\n")
        sys.stderr.flush()
        _OPEN[0] = False


def _wanted(quiet: bool) -> bool:
    return not quiet and sys.stderr.isatty() and os.environ.get("PKMCTL_PROGRESS", "1") != "0"


def progress_printer(total: int, label: str, quiet: bool) -> Callable[[int], None] | None:
    """A callback `show(samples_done)`: label and percentage of `total`; None when not shown."""
    if not _wanted(quiet):
        return None

    def show(done: int) -> None:
        _show(f"{label}: {100 * done / total:5.1f} % ({done}/{total} samples)", done >= total)

    return show


def status_printer(quiet: bool) -> Callable[[str], None] | None:
    """A callback `show(text)` that overwrites the progress line with `text`; None when not shown."""
    if not _wanted(quiet):
        return None
    return lambda text: _show(text, False)
