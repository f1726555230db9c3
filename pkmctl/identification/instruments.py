"""Instruments for the zero-phase route: the base regressor of the controller's reference lengths.

The regressor of the measured lengths is correlated with the equation error twice over: the PD
loop feeds the sensor noise back into the measured forces (in its band the machine follows the
noise), and the closed loop's real vibration near the cutoff is in the smoothed accelerations with
another gain than in the filtered forces. Both biased inertial parameters by about 2 sigma
(mcx_stat, mcx_slid, Izz_plat; benchmarks/study_logged_identification.py). The reference is free
of both and close to the motion: a strong instrument (`fit(..., instruments=)`).
"""
from __future__ import annotations

import numpy as np

from pkmctl.identification.base import BaseParameters
from pkmctl.identification.motion import MotionEstimate, estimate_motion, parallel_filter
from pkmctl.identification.regressor import regressor
from pkmctl.machine.model import MachineModel

__all__ = ["reference_instruments"]


def reference_instruments(model: MachineModel, base: BaseParameters, motion: MotionEstimate, time: np.ndarray,
                          reference_lengths: np.ndarray | None) -> np.ndarray | None:
    """Instruments (M, 6, B) on the rows of `motion`: the base regressor of the reference lengths
    (N, 6) m at the measurement's sample times `time` (N,) s, through the same motion estimate
    (cutoff) and `parallel_filter` as the measured motion's. None on the Fourier route (its series
    already holds little noise) or without reference lengths."""
    if motion.filter_hz is None or reference_lengths is None:
        return None
    ref = estimate_motion(model, time, reference_lengths, np.zeros_like(reference_lengths), "zero_phase",
                          cutoff_hz=motion.filter_hz)
    a_std = regressor(model, base.structure, ref.pose, ref.twist, ref.twist_dot)
    return parallel_filter(base.base_regressor(a_std), motion)
