"""Contraction-mapping ILC (the paper's eqs. 23-28): u_{j+1} = u_j + Phi P^T W e_j, P the plant's
impulse-response operator on a trial (lower-triangular Toeplitz, never formed), Phi a fraction of
the bound 2 / ||W^{1/2} P||^2 under which the error norm decays monotonically, W an optional
frequency weighting (1 without). P per channel from ARMAX models of the multisine data (`per_strut`,
the paper's), or the full channel-to-channel FIR P estimated from the same data (`coupled`).

The impulse responses keep their leading zeros (the delay d: h[0..d-1] = 0), so P^T takes the error
d samples ahead by itself, and the last d samples of a trial never learn.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pkmctl.config import ContractionLaw
from pkmctl.control import armax, frequency, ilc
from pkmctl.control.laws.base import Dataset
from pkmctl.control.response import FrequencyResponse, fir_from_response, require_data
from pkmctl.errors import PkmUserError

KIND = "contraction_mapping"
LABEL = "contraction mapping"
FREQUENCY_GRID = 1 << 16  # points of the FFT on which the FIR operator's norm is taken


def mimo_apply(h: np.ndarray, x: np.ndarray, transpose: bool = False) -> np.ndarray:
    """P x (or P^T x) for the k x k FIR operator h (k, k, M) and x (N, k)."""
    out = np.zeros_like(x)
    k = h.shape[0]
    for j in range(k):
        for i in range(k):
            if transpose:  # (P^T x)_i = sum_j P_ji^T x_j
                out[:, i] += ilc.apply_pt(h[j, i], x[:, j])
            else:
                out[:, j] += ilc.apply_p(h[j, i], x[:, i])
    return out


def mimo_norm(h: np.ndarray, n: int, weighting: ilc.ErrorWeighting | None = None) -> float:
    """A bound on ||P||_2 of the k x k FIR operator on trials of n samples (||W^{1/2} P||_2 with a
    weighting) from above: the largest singular value of P(e^{jw}) over frequency (its H-infinity
    norm, which the lifted norm approaches from below as n grows), sampled on FREQUENCY_GRID points of
    [0, pi], scaled by W(w)^{1/2}. The gain bound 2 / ||P||^2 it gives is therefore never past the
    true one (60 power steps, as before, stopped 1e-3 below the norm: a gain past the bound passed)."""
    taps = h.shape[-1]
    nfft = max(FREQUENCY_GRID, 16 * taps)
    spectrum = np.moveaxis(np.fft.rfft(h[:, :, :n], nfft, axis=-1), -1, 0)  # (F, out, in)
    sigma = np.linalg.svd(spectrum, compute_uv=False)[:, 0]
    if weighting is not None:
        sigma = sigma * np.sqrt(weighting.gain(np.fft.rfftfreq(nfft, weighting.sample_time)))
    return float(sigma.max())


@dataclass(frozen=True, eq=False)
class Design:
    """Contraction mapping on k channels: the impulse responses (k, M) per channel or (k, k, M)
    channel to channel, the gains Phi (k,), the weighting W or None, the ARMAX models per channel
    (per-channel design), the band of the gate (Hz) and the sample time (s)."""

    impulse: np.ndarray
    gains: np.ndarray
    weighting: ilc.ErrorWeighting | None
    models: tuple | None
    band_hz: float
    sample_time: float
    kind: str = KIND

    def update(self, u: np.ndarray, e: np.ndarray) -> np.ndarray:
        weighted = e if self.weighting is None else self.weighting.apply(e)
        if self.impulse.ndim == 3:
            return u + self.gains[0] * mimo_apply(self.impulse, weighted, transpose=True)
        return u + np.stack([g * ilc.apply_pt(h, weighted[:, i]) for i, (h, g) in
                             enumerate(zip(self.impulse, self.gains))], axis=1)

    def response(self, freqs_hz: np.ndarray) -> np.ndarray:
        """P(e^{jwT}) (F, k, k) of the model."""
        f, t = np.asarray(freqs_hz, dtype=float), self.sample_time
        if self.impulse.ndim == 3:
            k = self.impulse.shape[0]
            return np.stack([np.stack([frequency.fir_response(self.impulse[j, i], f, t) for i in range(k)], axis=-1)
                             for j in range(k)], axis=1)
        values = np.stack([frequency.fir_response(h, f, t) for h in self.impulse], axis=-1)
        out = np.zeros(values.shape + values.shape[-1:], dtype=complex)
        idx = np.arange(values.shape[-1])
        out[:, idx, idx] = values
        return out

    def operators(self, freqs_hz: np.ndarray) -> tuple[np.ndarray, None]:
        w = np.ones(len(freqs_hz)) if self.weighting is None else self.weighting.gain(freqs_hz)
        gains = self.gains if self.impulse.ndim == 2 else np.full(self.impulse.shape[0], self.gains[0])
        adjoint = np.conj(np.transpose(self.response(freqs_hz), (0, 2, 1)))
        return gains[None, :, None] * adjoint * w[:, None, None], None

    def datasets(self, freqs_hz: np.ndarray) -> dict[str, Dataset]:
        out: dict[str, Dataset] = {}
        if self.weighting is not None:
            out["weighting"] = (self.weighting.gain(freqs_hz), "1",
                                "W(f) of the contraction update L = Phi P^T W at the measured frequencies")
        out["impulse"] = (self.impulse, "1", "P: ARMAX impulse response per channel (k, M), or channel-to-channel "
                                             "FIR (k, k, M)")
        if self.models is not None:
            out.update(armax_datasets(self.models, self.impulse.shape[-1], freqs_hz, self.sample_time))
        return out

    def describe(self) -> str:
        if self.models is None:
            return f"contraction mapping (coupled FIR, {self.impulse.shape[-1]} taps): gain {self.gains[0]:.4g}"
        return "contraction mapping, ARMAX (na, nb, nc, delay) " + "; ".join(
            f"{m.orders} one-step {m.one_step_fit:.1f} % simulation {m.simulation_fit:.1f} %" for m in self.models)


def armax_datasets(models, taps: int, freqs_hz: np.ndarray, sample_time: float) -> dict[str, Dataset]:
    """The per-channel ARMAX models: orders, fits, zero-padded coefficients, unit-height impulse
    responses, and their frequency responses at the measured frequencies."""
    out: dict[str, Dataset] = {
        "armax/orders": (np.array([m.orders for m in models]), "1",
                         "ARMAX orders per channel: na, nb, nc, delay (samples), chosen by BIC"),
        "armax/one_step_fit": (np.array([m.one_step_fit for m in models]), "%",
                               "one-step-prediction fit 100 (1 - |y - yhat| / |y - mean y|) per channel"),
        "armax/simulation_fit": (np.array([m.simulation_fit for m in models]), "%",
                                 "free-run simulation fit per channel")}
    for name, label in (("a", "A: a1 .. a_na"), ("b", "B: b0 .. b_(nb-1)"), ("c", "C: c1 .. c_nc")):
        coefficients = np.zeros((len(models), max(max(len(getattr(m, name)) for m in models), 1)))
        for i, m in enumerate(models):
            coefficients[i, :len(getattr(m, name))] = getattr(m, name)
        out[f"armax/{name}"] = (coefficients, "1", f"{label} per channel, zero-padded beyond the orders")
    unit = [armax.unit_height_impulse_response(m, taps) for m in models]
    out["armax/unit_impulse"] = (np.array([h for h, _ in unit]), "1",
                                 "impulse response per channel scaled to unit height (h / max |h|)")
    out["armax/impulse_scale"] = (np.array([s for _, s in unit]), "1", "max |h| per channel")
    model = np.array([armax.frequency_response(m, freqs_hz, sample_time) for m in models]).T
    what = "frequency response of each channel's model at plant/freqs (F, channel)"
    out["armax/response_real"] = (model.real, "1", f"{what}, real part")
    out["armax/response_imag"] = (model.imag, "1", f"{what}, imaginary part")
    return out


def error_weighting(config: ContractionLaw, sample_time: float) -> ilc.ErrorWeighting | None:
    """The weighting W of the config (None: the paper's L = Phi P^T)."""
    w = config.weighting
    if w is None:
        return None
    try:
        return ilc.ErrorWeighting(w.corner_hz, w.high_fraction, w.order, sample_time)
    except PkmUserError as exc:
        raise PkmUserError(f"law.weighting.corner_hz: {exc}") from None


def fraction_of_bound(config: ContractionLaw, norm: float, weighting, channel: int | None = None) -> float:
    """Phi = gain_fraction x 2 / norm^2, refused at or beyond the bound unless forced."""
    bound = ilc.gain_bound(norm)
    gain = config.gain_fraction * bound
    if gain >= bound and not config.force:
        which = "||P||" if weighting is None else "||W^{1/2} P||"
        whose = "the gain" if channel is None else f"the gain of channel {channel + 1}"
        raise PkmUserError(f"law.gain_fraction {config.gain_fraction} puts {whose} at or beyond the bound "
                           f"2/{which}^2 = {bound:.4g}; use a fraction below 1 or force: true")
    return gain


def design(config: ContractionLaw, response: FrequencyResponse, n_samples: int) -> Design:
    """P per channel by ARMAX from the multisine data, or coupled as the FIR fitted to the measured response;
    Phi a fraction of its bound."""
    weighting = error_weighting(config, response.sample_time)
    band = min(config.band_hz, float(response.freqs.max()))
    if config.design == "coupled":
        h = fir_from_response(response, config.impulse_length)
        gain = fraction_of_bound(config, mimo_norm(h, n_samples, weighting), weighting)
        return Design(h, np.full(h.shape[0], gain), weighting, None, band, response.sample_time)
    require_data(response, "the per-strut ARMAX design")
    o = config.orders
    taps, gains, models = [], [], []
    for i in range(len(response.inputs)):
        model = armax.select_orders(response.inputs[i], response.outputs[i][:, i], range(o.na[0], o.na[1] + 1),
                                    range(o.nb[0], o.nb[1] + 1), range(o.nc[0], o.nc[1] + 1),
                                    range(o.delay[0], o.delay[1] + 1), min_simulation_fit=config.min_simulation_fit)
        h = armax.impulse_response(model, config.impulse_length)
        gains.append(fraction_of_bound(config, ilc.p_norm(h, n_samples, weighting=weighting), weighting, i))
        taps.append(h)
        models.append(model)
    return Design(np.array(taps), np.array(gains), weighting, tuple(models), band, response.sample_time)
