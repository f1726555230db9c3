"""Seams of the compiled plant: generic functions the kernel calls, implemented per kind.

A seam function is a plain Python function whose body is never run (its signature and docstring
are the contract). A kind (an actuator, a control law) is a `typing.NamedTuple` class of parameters
(numba reads its fields by name) and one plain Python function per seam function. `register` makes numba choose the
kind's implementations wherever the kernel calls a seam function with parameters of that class, at
compile time, so the loop stays one compiled call with no dispatch at run time. pkmctl's own kinds
are compiled once into numba's disk cache (keyed on the parameter type); kinds defined elsewhere are
compiled in each process (`pkmctl.plant.kernel.kernels_for` says why).

A kind defined outside pkmctl (in a test, in a user's package) registers the same way; nothing in
pkmctl is edited.
"""
from __future__ import annotations

import inspect
from collections.abc import Callable

from numba import types
from numba.extending import overload



def register(params_class: type, implementations: object, seam_functions: tuple[Callable, ...],
             inlined: tuple[Callable, ...] = ()) -> None:
    """Make `implementations.<name>` the implementation of each of `seam_functions` for parameters of
    `params_class` (a NamedTuple class, the first argument of every seam function); those of
    `inlined` numba inlines where the kernel calls them (LLVM inlines the others, or calls them)."""
    missing = [f.__name__ for f in seam_functions if not callable(getattr(implementations, f.__name__, None))]
    if missing:
        raise TypeError(f"{params_class.__name__}: no implementation of {missing}")
    for function in seam_functions:
        _overload(function, params_class, getattr(implementations, function.__name__), function in inlined)


def _overload(function: Callable, params_class: type, implementation: Callable, inline: bool) -> None:
    def select(params, *args):
        if isinstance(params, (types.NamedTuple, types.NamedUniTuple)) and params.instance_class is params_class:
            return implementation
        return None

    select.__signature__ = inspect.signature(implementation)  # numba checks it against the implementation's
    own = params_class.__module__.startswith("pkmctl.")  # cached on disk: see kernel.kernels_for
    overload(function, jit_options={"cache": own, "nogil": True, "error_model": "numpy"},
             inline="always" if inline else "never")(select)
