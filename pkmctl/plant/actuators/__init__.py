"""The actuator seam: what the compiled closed loop asks of a strut's actuator, whatever its kind.

A kind is one module of this package (or any module outside pkmctl) that gives
- a parameter object for the `Machine` (plain Python: its numbers, `kind`, `EFFECTS`, `with_effects`,
  `hold_size` and `state_size`, and `kernel_params(home_lengths)`, its numbers as a NamedTuple),
- one implementation of each function of `SEAM` below, registered for that NamedTuple class with
  `register_kind`.
Built-in kinds are found by their module's `KIND` (`kind_module`), built from a preset by the
module's `from_preset`.

Per sample the kernel computes the force command f_cmd (6,) N, calls `hold_start` on the first
sample, `sensed_force` for the force sensor, then, per RK4 sub-step of dt s starting t0 s into the
sample, `substep_begin` and, at each of the four stages, `strut_force` and `state_derivative`; after
the sample, `sample_end`. The actuator's state is in two parts: `hold` (hold_size,) is discrete,
changed only by `hold_start` and `sample_end` (the direct drive's force at the sample); `x`
(state_size,) is continuous, integrated by RK4 with the mechanics (a hydraulic cylinder's
pressures). `weights` (4,) is the sub-step's scratch from `substep_begin` to its stages.
"""
from __future__ import annotations

import importlib
import pkgutil
from types import ModuleType

from pkmctl.plant.seam import register


def hold_start(p, hold, x, f_cmd):
    """First sample: set the discrete state hold and the continuous state x from the command f_cmd."""


def substep_begin(p, hold, t0, dt, weights):
    """Fill weights (4,) for the four RK4 stages of the sub-step [t0, t0 + dt] s into the sample."""


def strut_force(p, hold, x, f_cmd, weights, stage, lengths, rates, out):
    """out (6,) N: the force each actuator exerts along its strut at RK4 stage `stage` (0-3), from
    its states, the command, the stage's weight and the strut lengths (m) and rates (m/s)."""


def state_derivative(p, hold, x, f_cmd, lengths, rates, out):
    """out (state_size,): the time derivative of the continuous states x at an RK4 stage."""


def sample_end(p, hold, x, f_cmd, sample_time):
    """After the sample's hold interval of sample_time s: update the discrete state hold."""


def sensed_force(p, hold, x, f_cmd, sample_time, out):
    """out (6,) N: what the force sensor reads for this sample (before its noise)."""


def rate_slopes(p, rates, out):
    """out (6,): sqrt of each strut's force slope -d F / d rate (N s/m) at the rates (m/s), for
    the stiffness bound of the sub-steps; returns False when the actuator adds no stiffness."""


SEAM = (hold_start, substep_begin, strut_force, state_derivative, sample_end, sensed_force, rate_slopes)
# Inlined by numba into the loop: LLVM left the direct drive's strut force a call at every RK4 stage
# (10 % of the loop's time, in the reference counts of the arrays passed).
INLINED = (strut_force,)


def register_kind(params_class: type, implementations: object) -> None:
    """Register `implementations` (a module or namespace with one function per name in `SEAM`) for
    the actuator parameters `params_class` (a NamedTuple class)."""
    register(params_class, implementations, SEAM, INLINED)


def kind_module(kind: str) -> ModuleType:
    """The built-in actuator module whose `KIND` is `kind`."""
    found = {}
    for info in pkgutil.iter_modules(__path__):
        module = importlib.import_module(f"{__name__}.{info.name}")
        found[getattr(module, "KIND", None)] = module
    if kind not in found:
        raise ValueError(f"no actuator kind {kind!r}; built in: {sorted(k for k in found if k)}")
    return found[kind]
