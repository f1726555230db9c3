"""pkmctl: identification and learning control of a hexapod (library and CLI)."""

__version__ = "0.1.0"

# Small-matrix work is single-threaded (docs/conventions.md, numerics): threaded BLAS on these small solves is
# far slower on a shared machine. Set before numpy loads; a user's own setting wins.
import os as _os

for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS", "NUMBA_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")
