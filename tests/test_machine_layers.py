"""The layers: `pkmctl.machine` (geometry, bodies, the Machine) is usable without the config models,
and the config validates a preset through machine/ without a cycle."""
from __future__ import annotations

import subprocess
import sys


def test_the_machine_package_imports_nothing_from_the_config():
    script = ("import sys, pkgutil, importlib, pkmctl.machine\n"
              "for info in pkgutil.iter_modules(pkmctl.machine.__path__):\n"
              "    importlib.import_module('pkmctl.machine.' + info.name)\n"
              "print(sorted(m for m in sys.modules if m.startswith('pkmctl.') and not m.startswith('pkmctl.machine')))\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "['pkmctl.errors']", done.stdout
