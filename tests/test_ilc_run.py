"""ilc-run on the simulated hexapod: a design that passes the coupled gate learns; the paper's
per-strut phase lead is refused under decentralised PD; a forced diverging design stops cleanly."""
from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest
from ruamel.yaml import YAML

from tests.helpers import pkmctl

ROOT = Path(__file__).resolve().parents[1]
CIRCLE = {"kind": "circle", "centre": [0.0, 0.0, 0.65], "radius": 0.1, "path_speed": 0.3, "laps": 1, "ramp_time": 0.3}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ilc")
    shutil.copy(ROOT / "configs/machines/palida.yaml", folder / "palida.yaml")
    YAML(typ="safe", pure=True).dump({"machine": "palida.yaml", "trajectory": CIRCLE}, folder / "task.yaml")
    assert pkmctl(folder, "design-trajectory", "task.yaml", "-o", "task.h5").returncode == 0
    return folder


def config(folder: Path, name: str, **changes) -> str:
    data = {"machine": "palida.yaml", "trajectory": "task.h5", "seed": 5, "trials": 6,
            "law": {"kind": "phase_lead"}, "feedback": {"law": "pd"}, "nominal_feedforward": True, **changes}
    YAML(typ="safe", pure=True).dump(data, folder / f"{name}.yaml")
    return f"{name}.yaml"


@pytest.mark.parametrize("law", ["phase_lead", "contraction_mapping"])
def test_a_design_that_passes_the_gate_learns(folder, law):
    result = pkmctl(folder, "ilc-run", config(folder, law, law={"kind": law}), "-o", f"{law}.h5")
    assert result.returncode == 0, result.stderr
    table = pd.read_csv(folder / f"{law}.csv")
    worst = table.groupby("trial").e_rms_true_m.max()
    floor = table.noise_floor_m.max()
    assert worst.iloc[-1] < 0.75 * worst.iloc[0], worst.tolist()
    assert worst.iloc[-1] < 2.0 * floor, (worst.tolist(), floor)
    with h5py.File(folder / f"{law}.h5") as f:
        assert f.attrs["coupled_factor"] < 1.0
        assert f["trials/correction"].shape == (6, len(f["time"]), 6)
        assert f["trials/correction"].attrs["units"] == "m"


def test_the_per_strut_phase_lead_is_refused_by_the_coupled_gate(folder):
    per_strut = config(folder, "per_strut", law={"kind": "phase_lead", "design": "per_strut"})
    result = pkmctl(folder, "ilc-run", per_strut, "-o", "ps.h5")
    assert result.returncode == 1
    assert "does not pass the coupled-convergence gate" in result.stderr and "per channel alone" in result.stderr
    assert "Traceback" not in result.stderr and not (folder / "ps.h5").exists()


def test_a_forced_diverging_design_stops_and_keeps_its_trials_apart(folder):
    (folder / "div.h5").write_bytes(b"OLD")
    name = config(folder, "diverge", trials=40, divergence_factor=1.5,
                  law={"kind": "phase_lead", "design": "per_strut"}, gate={"force": True})
    result = pkmctl(folder, "ilc-run", name, "-o", "div.h5")
    assert result.returncode == 1, result.stderr
    assert "learning diverged" in result.stderr and "div_diverged.h5" in result.stderr
    assert (folder / "div.h5").read_bytes() == b"OLD"
    with h5py.File(folder / "div_diverged.h5") as f:
        rms = f["e_rms_measured"][()]
        assert rms.shape[0] < 40 and rms[-1].max() > 1.5 * rms[0].max()
        assert np.isfinite(rms).all()


@pytest.mark.parametrize(("changes", "message"), [
    ({"law": {"kind": "contraction_mapping", "gain_fraction": 1.5, "design": "per_strut"}}, "bound"),
    ({"law": {"kind": "phase_lead", "cutoff_hz": 800.0}}, "Nyquist"),
    ({"law": {"kind": "contraction_mapping", "weighting": {"corner_hz": 600.0, "high_fraction": 0.2}}},
     "law.weighting.corner_hz"),
    ({"law": {"kind": "contraction_mapping", "gain_fraction": 1.2,
              "weighting": {"corner_hz": 7.0, "high_fraction": 0.2}}},
     "bound 2/||W^{1/2} P||^2"),
])
def test_bad_learning_settings_are_refused(folder, changes, message):
    result = pkmctl(folder, "ilc-run", config(folder, "bad", **changes), "-o", "bad.h5")
    assert result.returncode in (1, 2), result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr
    assert not (folder / "bad.h5").exists()


def test_frozen_learning_reuses_the_last_correction_and_the_armax_fits_are_written(folder):
    # the per-strut ARMAX design sits just outside the gate on this small task (factor ~1.03): forced, 5 trials
    name = config(folder, "frozen", trials=5, freeze_after=2, gate={"force": True},
                  law={"kind": "contraction_mapping", "design": "per_strut", "gain_fraction": 0.5})
    result = pkmctl(folder, "ilc-run", name, "-o", "frozen.h5")
    assert result.returncode == 0, result.stderr
    with h5py.File(folder / "frozen.h5") as f:
        assert f.attrs["freeze_after"] == 2
        u = f["trials/correction"][()]
        assert np.abs(u[1] - u[0]).max() > 0 and np.abs(u[2] - u[1]).max() > 0  # trials 0 and 1 learned
        assert np.array_equal(u[2], u[3]) and np.array_equal(u[2], u[4])  # then frozen
        orders = f["design/armax/orders"][()]
        assert orders.shape == (6, 4) and (orders[:, 3] >= 1).all()
        sim, one_step = f["design/armax/simulation_fit"][()], f["design/armax/one_step_fit"][()]
        assert ((50 <= sim) & (sim <= 100)).all() and ((0 < one_step) & (one_step <= 100)).all()
        assert f["design/armax/simulation_fit"].attrs["units"] == "%"
        unit, scale = f["design/armax/unit_impulse"][()], f["design/armax/impulse_scale"][()]
        np.testing.assert_allclose(np.abs(unit).max(axis=1), 1.0)
        np.testing.assert_allclose(unit * scale[:, None], f["design/impulse"][()], rtol=1e-12, atol=1e-15)
        for i in range(6):  # zero-padded beyond the orders
            assert not f["design/armax/a"][i, orders[i, 0]:].any() and f["design/armax/a"][i, orders[i, 0] - 1] != 0
        # each model's response is B(z) z^-d / A(z) of its stored coefficients, and roughly follows the
        # measured diagonal (this short test task gives a noisy measurement: coherence 0.75-1)
        freqs = f["plant/freqs"][()]
        measured = np.diagonal(f["plant/response_real"][()] + 1j * f["plant/response_imag"][()], axis1=1, axis2=2)
        model = f["design/armax/response_real"][()] + 1j * f["design/armax/response_imag"][()]
        z = np.exp(2j * np.pi * freqs * 1e-3)
        for i, (na, nb, _, delay) in enumerate(orders):
            a = np.concatenate([[1.0], f["design/armax/a"][i, :na]])
            b = f["design/armax/b"][i, :nb]
            direct = (sum(bk * z ** -(delay + k) for k, bk in enumerate(b))
                      / sum(ak * z ** -k for k, ak in enumerate(a)))
            np.testing.assert_allclose(model[:, i], direct, rtol=1e-9)
        low = freqs <= 50.0
        assert np.median(np.abs(model[low] - measured[low]) / np.abs(measured[low])) < 0.5
        floor = f["noise_floor_error"][()]
        np.testing.assert_allclose(np.sqrt(np.mean(floor**2, axis=0)), f["noise_floor"][()], rtol=1e-12)


def test_freeze_after_beyond_the_trials_is_refused(folder):
    result = pkmctl(folder, "ilc-run", config(folder, "badfreeze", trials=4, freeze_after=4), "-o", "bf.h5")
    assert result.returncode == 2, result.stderr
    assert "freeze_after (4) must be below trials (4)" in result.stderr and "Traceback" not in result.stderr
    assert not (folder / "bf.h5").exists()


def test_the_response_can_be_measured_around_another_trajectory(folder):
    shutil.copy(folder / "task.h5", folder / "other.h5")
    for name, changes in (("here", {}), ("there", {"measurement": {"trajectory": "other.h5"}})):
        result = pkmctl(folder, "ilc-run", config(folder, name, trials=1, **changes), "-o", f"{name}.h5")
        assert result.returncode == 0, result.stderr
    with h5py.File(folder / "here.h5") as here, h5py.File(folder / "there.h5") as there:
        np.testing.assert_array_equal(here["plant/response_real"][()], there["plant/response_real"][()])
        inputs = there["provenance/inputs"]
        assert any(str(inputs[k].attrs["path"]).endswith("other.h5") for k in inputs)
    result = pkmctl(folder, "ilc-run", config(folder, "ffthere", trials=1, nominal_feedforward=False,
                                              feedforward="task.h5", measurement={"trajectory": "other.h5"}))
    assert result.returncode == 2 and "measurement.trajectory cannot be combined" in result.stderr


@pytest.mark.parametrize("changes,key,needle", [
    ({"law": {"kind": "phase_lead", "cutoff_hz": 800.0}}, "law.cutoff_hz", "below the Nyquist frequency 500 Hz"),
    ({"measurement": {"top_hz": 600.0}}, "measurement.top_hz", "below the Nyquist frequency 500 Hz"),
    ({"law": {"kind": "contraction_mapping", "band_hz": 501.0}}, "law.band_hz", "Nyquist"),
    ({"law": {"kind": "contraction_mapping", "weighting": {"corner_hz": 700.0, "high_fraction": 0.1}}},
     "law.weighting.corner_hz", "Nyquist"),
    ({"measurement": {"period_s": 0.001}}, "measurement.period_s", "excites no frequency"),
    ({"trials": 10000}, "trials", "trial-samples"),
])
def test_what_config_and_machine_decide_is_a_located_error_before_any_simulation(folder, changes, key, needle):
    """Exit 2 with FILE:LINE:COL and the key, found before the multisine measurement (so in about
    the time of an import, not of a simulation)."""
    import time

    name = config(folder, "bad_" + key.replace(".", "_"), **changes)
    start = time.perf_counter()
    result = pkmctl(folder, "ilc-run", name, "-o", "bad.h5")
    elapsed = time.perf_counter() - start
    err = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2 and len(err) == 1 and "Traceback" not in result.stderr, result.stderr
    assert err[0].startswith(f"{name}:") and f": {key}:" in err[0] and needle in err[0], err[0]
    assert not (folder / "bad.h5").exists() and elapsed < 30, elapsed


def test_a_motion_too_short_for_two_measurement_periods_is_refused_before_simulating(folder):
    result = pkmctl(folder, "ilc-run", config(folder, "short", measurement={"period_s": 5.0}), "-o", "short.h5")
    err = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 1 and len(err) == 1 and "Traceback" not in result.stderr, result.stderr
    assert "task.h5" in err[0] and "two periods" in err[0], err[0]
