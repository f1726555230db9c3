"""A signal whose exception is swallowed (as ctypes does in numba's compiler callbacks) still
stops the write: nothing is committed."""
import os
import signal

import pytest

from pkmctl.artefacts import Provenance, atomic_h5
from pkmctl.config import SimulateConfig
from pkmctl.cli import exit_code
from pkmctl.errors import PkmInterrupted
from pkmctl.signals import graceful_signals


def test_swallowed_sigterm_still_prevents_the_commit(tmp_path):
    target = tmp_path / "out.h5"
    provenance = Provenance.from_config(SimulateConfig(machine="m.yaml", trajectory="t.h5", seed=0))
    with pytest.raises(PkmInterrupted) as caught:
        with graceful_signals():
            with atomic_h5(target, "measurement", ["pkmctl", "test"], provenance) as out:
                out.dataset("time", [0.0, 1.0], "s")
                try:
                    os.kill(os.getpid(), signal.SIGTERM)
                except PkmInterrupted:
                    pass  # what a C callback does with the handler's exception
    assert exit_code(caught.value) == 143
    assert not target.exists()
    assert not list(tmp_path.glob(".*.tmp"))


class _RaisesSignalWhenCollected:
    """An object whose finaliser receives SIGTERM: the handler's exception is raised inside __del__,
    where Python cannot propagate it (it would print "Exception ignored in ...")."""

    def __del__(self):
        signal.raise_signal(signal.SIGTERM)


def test_a_signal_inside_a_finaliser_prints_nothing_and_still_stops_the_write(tmp_path, capfd):
    target = tmp_path / "out.h5"
    provenance = Provenance.from_config(SimulateConfig(machine="m.yaml", trajectory="t.h5", seed=0))
    with pytest.raises(PkmInterrupted):
        with graceful_signals():
            with atomic_h5(target, "measurement", ["pkmctl", "test"], provenance) as out:
                out.dataset("time", [0.0, 1.0], "s")
                victim = _RaisesSignalWhenCollected()
                del victim  # the finaliser runs here; its exception cannot reach us
    captured = capfd.readouterr()
    assert "Exception ignored" not in captured.err and "Traceback" not in captured.err, captured.err
    assert not target.exists() and not list(tmp_path.glob(".*.tmp"))


def test_other_unraisable_exceptions_are_still_reported(monkeypatch):
    """They go to the hook that was in place before (here a recorder standing in for Python's)."""
    import sys

    seen = []
    monkeypatch.setattr(sys, "unraisablehook", lambda info: seen.append(info.exc_value))

    class Broken:
        def __del__(self):
            raise RuntimeError("a real bug in a finaliser")

    with graceful_signals():
        broken = Broken()
        del broken
    assert [str(e) for e in seen] == ["a real bug in a finaliser"]


def test_a_signal_wrapped_by_a_c_extension_is_still_an_interruption(capsys):
    """h5py raises SystemError ("returned a result with an exception set") when the handler's
    exception arrives inside its link-visiting callback: the command reports the interruption in
    one line with its exit code, no traceback."""
    import typer

    from pkmctl.cli import run_command

    def work():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
        except PkmInterrupted:
            raise SystemError("<cyfunction FastRLock.__exit__> returned a result with an exception set")

    with pytest.raises(typer.Exit) as stopped:
        run_command(work)
    assert stopped.value.exit_code == 143
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["pkmctl: interrupted by SIGTERM; nothing was written"], err


def test_other_exceptions_of_a_command_are_not_taken_for_interruptions():
    from pkmctl.cli import run_command

    def work():
        raise SystemError("a real bug")

    with pytest.raises(SystemError, match="a real bug"):
        run_command(work)
