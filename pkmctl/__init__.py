"""pkmctl: identification and learning control of a hexapod (library and CLI)."""

__version__ = "0.1.0"

# Small-matrix work is single-threaded (docs/conventions.md, numerics): threaded BLAS on these small solves is
# far slower on a shared machine. Set before numpy loads; a user's own setting wins.
import os as _os

for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS", "NUMBA_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

# The library's stages, loaded on first use (the CLI's start-up does not pay for them).
_EXPORTS = {
    "identify": "pkmctl.identification.stage",
    "LoggedRun": "pkmctl.identification.stage",
    "Identification": "pkmctl.identification.stage",
    "feedforward": "pkmctl.control.feedforward",
    "read_identified": "pkmctl.parameter_artefact",
}
__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'pkmctl' has no attribute {name!r}")
