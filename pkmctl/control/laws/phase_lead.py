"""Phase-lead ILC (the paper's eqs. 20-22): per channel u_{j+1} = u_j + Phi shift_{1+l}(F e_j) (form
`error`), or u_{j+1} = F(u_j + Phi shift_{1+l}(e_j)) (form `q_filter`), F a zero-phase Butterworth
low-pass, the lead and cutoff tuned on the diagonal of the measured response (`frequency.phase_lead_design`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pkmctl.config import PhaseLeadLaw
from pkmctl.control import frequency, ilc
from pkmctl.control.laws.base import Dataset, coupled_factors
from pkmctl.control.response import FrequencyResponse

KIND = "phase_lead"
LABEL = "phase lead"
MAX_CUTOFF_STEPS = 60  # the coupled design lowers the common cutoff by 10 % at most this often


@dataclass(frozen=True, eq=False)
class Design:
    """Phase lead on k channels: one `frequency.PhaseLeadDesign` per channel and the form it runs."""

    channels: tuple[frequency.PhaseLeadDesign, ...]
    form: str
    sample_time: float
    kind: str = KIND

    @property
    def gains(self) -> np.ndarray:
        return np.array([d.gain for d in self.channels])

    @property
    def band_hz(self) -> float:
        return max(d.cutoff_hz for d in self.channels)

    def update(self, u: np.ndarray, e: np.ndarray) -> np.ndarray:
        return ilc.phase_lead_update(u, e, list(self.channels), self.sample_time, form=self.form)

    def operators(self, freqs_hz: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        return frequency.phase_lead_learning(freqs_hz, list(self.channels), self.sample_time,
                                             n_channels=len(self.channels), form=self.form)

    def datasets(self, freqs_hz: np.ndarray) -> dict[str, Dataset]:
        nyquist = np.array([d.nyquist for d in self.channels])  # (k, Q) for the report's Nyquist figure
        tuning = "Phi e^{j(1+l)wT} G_ii per channel at the tuning gain"
        return {"leads": (np.array([d.lead for d in self.channels]), "1", "lead in samples"),
                "cutoffs": (np.array([d.cutoff_hz for d in self.channels]), "Hz", "filter cutoff"),
                "nyquist_real": (nyquist.real, "1", f"{tuning}, real part"),
                "nyquist_imag": (nyquist.imag, "1", f"{tuning}, imaginary part"),
                "nyquist_freqs": (self.channels[0].freqs_hz, "Hz", "frequencies of the Nyquist data")}

    def describe(self) -> str:
        cutoffs = [d.cutoff_hz for d in self.channels]
        return (f"phase lead ({self.form} form): cutoff {min(cutoffs):.2f}-{max(cutoffs):.2f} Hz, "
                f"leads {[d.lead for d in self.channels]}")

    def with_channels(self, channels) -> "Design":
        return Design(tuple(channels), self.form, self.sample_time)


def design(config: PhaseLeadLaw, response: FrequencyResponse, n_samples: int) -> Design:
    """Tune each channel on its diagonal response G_ii; `coupled`: lower the common cutoff until the
    coupled factor of the form that runs is below 1 up to it; then the gain fraction."""
    k = response.response.shape[1]
    leads = range(config.leads[0], config.leads[1] + 1)
    tuned = Design(tuple(
        frequency.phase_lead_design(response.freqs, response.response[:, i, i], response.sample_time, leads=leads,
                                    gain=config.gain, order=config.order) for i in range(k)),
        config.form, response.sample_time)
    if config.cutoff_hz is not None:
        tuned = tuned.with_channels(d.with_cutoff(config.cutoff_hz) for d in tuned.channels)
    elif config.design == "coupled":
        cutoff = min(d.cutoff_hz for d in tuned.channels)
        lowest = float(response.freqs[response.freqs > 0].min())  # the first bin above a measured G(0)
        for _ in range(MAX_CUTOFF_STEPS):
            trial = tuned.with_channels(d.with_cutoff(cutoff) for d in tuned.channels)
            if coupled_factors(response, trial, cutoff).factor < 1.0 or cutoff <= lowest:
                break
            cutoff *= 0.9
        tuned = tuned.with_channels(d.with_cutoff(cutoff) for d in tuned.channels)
    if config.gain_fraction != 1.0:  # lead and cutoff as tuned at the full gain; learn with a fraction of it
        tuned = tuned.with_channels(d.with_gain(config.gain_fraction * d.gain) for d in tuned.channels)
    return tuned
