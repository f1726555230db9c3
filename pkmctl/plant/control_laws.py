"""The controller seam: the feedback law of the sampled closed loop, per kind.

Sensing (noise, quantisation, the filtered rate) and the force limit are the kernel's; a law turns
the strut errors into the command. A law is a NamedTuple of its numbers and an implementation of
`command`, registered with `register_law` (see pkmctl.plant.seam); decentralised PD and
computed-force feedback are built in.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pkmctl.plant.seam import register


def command(law, n, error, error_rate, feedforward, out):
    """out (6,) N: the force command of sample n before the force limit, from the strut errors
    (6,) m, their rates (6,) m/s and the sample's feedforward (6,) N."""


def register_law(params_class: type, implementations: object) -> None:
    """Register `implementations.command` for the law parameters `params_class` (a NamedTuple class)."""
    register(params_class, implementations, (command,))


class DecentralisedPD(NamedTuple):
    """u_i = ff_i + kp e_i + kd e_dot_i per strut (kp N/m, kd N s/m)."""

    kp: float
    kd: float


class ComputedForce(NamedTuple):
    """u = ff + M_q(n) (kp e + kd e_dot): the PD scaled by the nominal strut-space mass matrix along
    the reference, strut_mass (N, 6, 6) kg."""

    kp: float
    kd: float
    strut_mass: np.ndarray


class _PD:
    @staticmethod
    def command(law, n, error, error_rate, feedforward, out):
        for i in range(6):
            out[i] = feedforward[i] + (law.kp * error[i] + law.kd * error_rate[i])


class _ComputedForce:
    @staticmethod
    def command(law, n, error, error_rate, feedforward, out):
        for i in range(6):
            u = feedforward[i]
            for j in range(6):
                u += law.strut_mass[n, i, j] * (law.kp * error[j] + law.kd * error_rate[j])
            out[i] = u


register_law(DecentralisedPD, _PD)
register_law(ComputedForce, _ComputedForce)
