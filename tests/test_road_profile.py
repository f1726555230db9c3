"""The road-like random profile (`kind: road`): its realised PSD is the target's over the band, the
seed fixes the signal, and a profile the machine cannot follow is refused naming the limit."""
from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError
from scipy import signal as sps

import pkmctl
from pkmctl.errors import PkmUserError
from pkmctl.trajectory import RoadSpec, generate
from pkmctl.trajectory.fourier import periodic_window
from pkmctl.trajectory.vibration import road_series

H = 0.0002  # the HSP's 5 kHz


def spec(**options) -> RoadSpec:
    base = dict(offset=(0.0, 0.0, 0.605, 0.0, 0.0, 0.0), psd=(0.0, 0.0, 0.4, 0.0, 2.0, 0.0), slope=-1.0,
                period_s=1.0, periods=4, seed=3, sample_time=H, rest_before=0.05, rest_after=0.05)
    return RoadSpec(**{**base, **options})


def target(road: RoadSpec, freqs: np.ndarray) -> np.ndarray:
    """The target PSD (6, F) at `freqs` Hz."""
    return np.outer(road.psd, (freqs / road.band_hz[0]) ** road.slope)


def periodic_part(road: RoadSpec) -> np.ndarray:
    """The acceleration (M, 6) of the periodic window (whole periods, fades left out)."""
    samples = generate(road)
    start, end = periodic_window(road_series(road))
    inside = (samples.time >= start - 1e-9) & (samples.time < end - 1e-9)
    return samples.pose_ddot[inside]


def test_the_periodogram_of_the_periodic_part_is_the_target_psd_at_every_line():
    """One-sided periodogram of the whole periods: 2 |X_l|^2 / (M^2 df) at each line l / P, the target
    S(f_l) to 1e-6; zero outside the band."""
    road = spec()
    acc = periodic_part(road)
    m, df = len(acc), 1.0 / (road.periods * road.period_s)
    psd = 2 * np.abs(np.fft.rfft(acc, axis=0)) ** 2 / (m**2 * df)  # (bins, 6), bins every df
    freqs = np.fft.rfftfreq(m, H)
    lines = np.rint(np.asarray(road.line_numbers) * road.periods).astype(int)  # lines every 1 / P = 4 df
    # the power of a line lies in one bin of width df; per the line's bin width 1 / P it is the PSD's
    np.testing.assert_allclose(psd[lines].T * df * road.period_s, target(road, freqs[lines]),
                               rtol=1e-6, atol=1e-9 * max(road.psd))
    others = np.setdiff1d(np.arange(1, len(freqs)), lines)
    assert psd[others].max() < 1e-9 * psd[lines].max()


def test_welch_of_the_periodic_part_follows_the_target():
    """Welch over the whole periods with segments of one period and a rectangular window: every line is
    the target to 1e-6 (a segment holds whole periods of every line; a tapered window would spread each
    line over its neighbours, where their random phases interfere), nothing outside the band."""
    road = spec()
    acc = periodic_part(road)
    n = round(road.period_s / H)
    freqs, flat = sps.welch(acc, fs=1 / H, window="boxcar", nperseg=n, noverlap=0, axis=0)
    band = (freqs >= road.band_hz[0]) & (freqs <= road.band_hz[1])
    want = target(road, freqs[band])
    for k in (2, 4):
        np.testing.assert_allclose(flat[band, k], want[k], rtol=1e-6)
    assert flat[~band].max() < 1e-9 * flat[band].max()


def test_a_displacement_psd_is_the_displacements():
    road = spec(quantity="displacement", psd=(0.0, 0.0, 1e-6, 0.0, 0.0, 0.0), slope=-2.0)
    samples = generate(road)
    start, end = periodic_window(road_series(road))
    z = samples.pose[(samples.time >= start - 1e-9) & (samples.time < end - 1e-9), 2] - 0.605
    m, df = len(z), 1.0 / (road.periods * road.period_s)
    psd = 2 * np.abs(np.fft.rfft(z)) ** 2 / (m**2 * df) * df * road.period_s
    lines = np.rint(np.asarray(road.line_numbers) * road.periods).astype(int)
    np.testing.assert_allclose(psd[lines], target(road, lines * df)[2], rtol=1e-6)


def test_the_same_seed_gives_the_same_profile_another_seed_another():
    a, b, c = (generate(spec(seed=s)).pose for s in (3, 3, 4))
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.1 * np.abs(a - a[0]).max()


def test_bad_specs_are_refused_by_name():
    with pytest.raises(ValidationError, match="band_hz"):
        spec(band_hz=(50.0, 1.0))
    with pytest.raises(ValidationError, match="no line of the multisine"):
        spec(band_hz=(1.2, 1.8))
    with pytest.raises(ValidationError, match="psd must not be all 0"):
        spec(psd=(0.0,) * 6)


def test_the_example_is_feasible_and_ten_times_its_heave_is_refused_naming_the_limit(hsp_machine):
    from helpers import hsp_road_spec

    road = hsp_road_spec(seed=0)
    design = pkmctl.design_trajectory(hsp_machine, road)
    assert design.trajectory.excitation is not None and design.trajectory.excitation.fundamental_hz == 1.0
    louder = RoadSpec.model_validate({**road.model_dump(), "psd": (0.0, 0.0, 40.0, 0.0, 0.0, 0.0)})
    with pytest.raises(PkmUserError, match=r"infeasible: .*strut speed: 1\.\d+ m/s \(limit 1 m/s\)"):
        pkmctl.design_trajectory(hsp_machine, louder)


@pytest.fixture(scope="module")
def hsp_machine():
    return pkmctl.build_machine(pkmctl.load_preset("hsp"))
