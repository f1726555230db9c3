"""What every learning law provides, and the one convergence gate they all pass.

A law's design (`LawDesign`) is what its module's `design(config, response, n_samples)` returns
from a measured closed-loop response: it updates the next trial's reference correction from this
trial's (`update`), and states the operator it actually runs in frequency (`operators`: the learning
operator L and, for a Q-filter form, Q, each (F, k, k)), so that the gate checks the iteration
u_{j+1} = Q (u_j + L e_j) the law runs. Channels: k, the columns of the signals (six struts on the
hexapod); nothing here fixes k.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from pkmctl.control.frequency import coupled_convergence
from pkmctl.control.response import FrequencyResponse
from pkmctl.errors import PkmUserError

Dataset = tuple[np.ndarray, str, str]  # values, units, long name


class LawDesign(Protocol):
    """A tuned learning law on k channels."""

    kind: str  # the law's config `kind`
    gains: np.ndarray  # (k,) the learning gain per channel, 1
    band_hz: float  # top of the band where the gate requires convergence

    def update(self, u: np.ndarray, e: np.ndarray) -> np.ndarray:
        """The next trial's correction (N, k) m from this trial's correction u and error e (N, k) m."""

    def operators(self, freqs_hz: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(L, Q) at the frequencies (F,) Hz: L (F, k, k), Q (F, k, k) or None (no Q filter)."""

    def datasets(self, freqs_hz: np.ndarray) -> dict[str, Dataset]:
        """What the learning-run artefact stores of the design under `design/` (name: values, units,
        long name), frequency responses at the measured frequencies `freqs_hz` (F,) Hz."""

    def describe(self) -> str:
        """One line of its tuning, for a person."""


@dataclass(frozen=True)
class GatedDesign:
    """A law's design with its coupled check: the largest spectral radius `factor` of Q (I - G L)
    over the law's band and where it peaks (Hz), the same with the measured response's off-diagonal
    entries left out (what per-channel checks see), and the spectral radius (F,) at every measured
    frequency."""

    law: LawDesign
    factor: float
    factor_freq_hz: float
    per_channel_factor: float
    rho: np.ndarray

    @property
    def kind(self) -> str:
        return self.law.kind


def coupled_factors(response: FrequencyResponse, law: LawDesign, band_hz: float | None = None) -> GatedDesign:
    """The coupled convergence of `law` on the measured `response` (up to `band_hz`, else the law's band)."""
    band = law.band_hz if band_hz is None else band_hz
    learning, q_filter = law.operators(response.freqs)
    full = coupled_convergence(response.freqs, response.response, learning, q_filter, band_hz=band)
    k = response.response.shape[1]
    diagonal = np.zeros_like(response.response)
    diagonal[:, np.arange(k), np.arange(k)] = response.response[:, np.arange(k), np.arange(k)]
    alone = coupled_convergence(response.freqs, diagonal, learning, q_filter, band_hz=band)
    return GatedDesign(law, full.peak, full.peak_freq_hz, alone.peak, np.asarray(full.rho))


def factor_text(factor: float) -> str:
    """A convergence factor for a person: four decimals, or, where those would print 1.0000, its
    distance from 1 (`1 + 2.9e-08`), so that a factor that trips the gate never reads as 1."""
    text = f"{factor:.4f}"
    if text != "1.0000" or factor == 1.0:
        return text
    return f"1 {'+' if factor > 1 else '-'} {abs(factor - 1):.1e}"


def gate(design: GatedDesign, force: bool) -> None:
    """Refuse a design whose coupled convergence factor reaches 1 in its learning band, unless forced."""
    if design.factor >= 1.0 and not force:
        raise PkmUserError(
            f"the {design.kind} design does not pass the coupled-convergence gate: the largest spectral radius "
            f"of Q (I - G L) is {factor_text(design.factor)} at {design.factor_freq_hz:.1f} Hz inside its learning "
            f"band (up to {design.law.band_hz:.1f} Hz; per channel alone {factor_text(design.per_channel_factor)}); "
            "lower the "
            "gain, choose a coupled design, or set gate: {force: true}")
