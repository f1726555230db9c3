"""A signal whose exception is swallowed (as ctypes does in numba's compiler callbacks) still
stops the write: nothing is committed."""
import os
import signal

import pytest

from pkmctl.artefacts import Provenance, atomic_h5
from pkmctl.config import SimulateConfig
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
    assert caught.value.exit_code == 143
    assert not target.exists()
    assert not list(tmp_path.glob(".*.tmp"))
