"""The HSP campaign (docs/hsp.md, The HSP campaign): `pkmctl init --machine hsp` gives a folder whose
make rules run every stage on configs that validate; unknown machine names are refused; PaLiDA's init
is unchanged; the HSP claims' judges hold where they must and fail where they must (synthetic
artefacts); the actuator table and the report's inputs are refused with clear messages."""
from __future__ import annotations

import subprocess
import tomllib
from fnmatch import fnmatch
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from helpers import ENV, PKMCTL, check_clean_failure, pkmctl
from pkmctl.config import STAGE_CONFIGS, HydraulicReportConfig
from pkmctl.configio import load_config
from pkmctl.errors import PkmUserError
from pkmctl.identification.hydraulic import ActuatorIdentification
from pkmctl.layouts.actuator_table import read_actuator_table
from pkmctl.layouts.tracking import Tracking
from pkmctl.report import hydraulic_claims as hc
from pkmctl.report.claims import FAILS, HOLDS, UNTESTABLE
from pkmctl.report.hydraulic_sources import HydraulicCampaign, TaskTracking
from pkmctl.report.sources import LearningRun

ROOT = Path(__file__).resolve().parents[1]
H = 2e-4  # the HSP's controller sample time (s)
STAGES = ["design-trajectory"] * 4 + ["simulate"] * 2 + ["blocked-piston-test", "identify-actuators", "identify"] \
    + ["evaluate-actuator-feedforward"] * 2 + ["ilc-run"] * 6 + ["report"]


def _dry_run(folder: Path) -> list[list[str]]:
    """The pkmctl command lines (split) that `make -n campaign` would run in `folder`."""
    result = subprocess.run(["make", "-C", str(folder), "-n", "campaign", f"PKMCTL={PKMCTL}"], capture_output=True,
                            text=True, env=ENV)
    assert result.returncode == 0, result.stderr
    return [line.split(str(PKMCTL), 1)[1].split() for line in result.stdout.splitlines() if str(PKMCTL) in line]


def test_init_hsp_makes_a_campaign_whose_rules_run_every_stage_on_valid_configs(tmp_path):
    result = pkmctl(tmp_path, "init", "hsp_campaign", "--machine", "hsp")
    assert result.returncode == 0, result.stderr
    folder = tmp_path / "hsp_campaign"
    assert sorted(p.name for p in (folder / "configs/machines").iterdir()) == ["hsp.yaml"]
    commands = _dry_run(folder)
    assert sorted(c[0] for c in commands) == sorted(STAGES) and commands[-1][0] == "report"
    for command in commands:
        model = HydraulicReportConfig if command[0] == "report" else STAGE_CONFIGS[command[0]]
        config = load_config(folder / command[1], model)  # each config make names validates
        assert config.machine == "../machines/hsp.yaml"
    outputs = {c[c.index("-o") + 1] for c in commands}
    assert {"campaign/actuators.csv", "campaign/mechanism.h5", "campaign/tracking_road.h5",
            "campaign/studies/road_drive_file.h5", "campaign/report"} <= outputs
    report = load_config(folder / "configs/campaign/report.yaml", HydraulicReportConfig)
    assert {r.artefact.removeprefix("../../") for r in report.learning + report.tracking} <= outputs


def test_init_refuses_an_unknown_machine_name_listing_the_bundled_ones(tmp_path):
    result = pkmctl(tmp_path, "init", "mine", "--machine", "hsp2")
    check_clean_failure(result, 2, ("--machine", "'hsp2'", "hsp, palida", "YAML file"))
    assert not any(tmp_path.iterdir())


def test_palida_init_is_unchanged_by_name_or_default(tmp_path):
    for name, extra in (("default", ()), ("named", ("--machine", "palida"))):
        assert pkmctl(tmp_path, "init", name, *extra).returncode == 0
    default, named = tmp_path / "default", tmp_path / "named"
    files = sorted(p.relative_to(default) for p in default.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(named) for p in named.rglob("*") if p.is_file())
    assert all((default / f).read_bytes() == (named / f).read_bytes() for f in files)
    assert (default / "configs/campaign.mk").read_bytes() == (ROOT / "configs/campaign.mk").read_bytes()
    assert not (default / "configs/hsp").exists() and "palida.yaml" in (default / "Makefile").read_text()


def test_the_hsp_campaign_is_packaged():
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["pkmctl.defaults"]
    for path in [ROOT / "configs/hsp_campaign.mk", *(ROOT / "configs/hsp").glob("*.yaml"),
                 *(ROOT / "configs/hsp_campaign").glob("*.yaml")]:
        assert any(fnmatch(str(path.relative_to(ROOT / "configs")), pattern) for pattern in data), path


# --- the claims' judges on synthetic artefacts

def _task(errors: dict[str, np.ndarray], name: str = "task") -> TaskTracking:
    n = len(next(iter(errors.values())))
    moving = np.ones(n, dtype=bool)
    return TaskTracking(Path(f"{name}.h5"), name, Tracking(np.arange(n) * H, moving, moving, errors, errors,
                                                           {v: np.zeros(n) for v in errors}))


def _run(law: str, worst: np.ndarray, floor: float, signals: tuple = (None, None, None)) -> LearningRun:
    e = np.repeat(np.asarray(worst, dtype=float)[:, None], 6, axis=1)
    summary = SimpleNamespace(law=law, e_rms_true=e, noise_floor=np.full(6, floor), first_error=signals[0],
                              last_error=signals[1], floor_error=signals[2])
    return LearningRun(Path(f"{law}.h5"), "task", "decentralised_ff", 1.0, summary)


def _campaign(tracking=(), learning=()) -> HydraulicCampaign:
    return HydraulicCampaign(None, None, list(tracking), list(learning), [], H)


def _noise(rms: np.ndarray, rng) -> np.ndarray:
    """(2000, 6) m of Gaussian noise with the RMS (6,) m per strut."""
    return rng.standard_normal((2000, 6)) * rms


def test_single_actuator_holds_when_one_strut_dominates_and_fails_when_they_share(rng=np.random.default_rng(1)):
    one = _noise(np.array([3e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5]), rng)
    even = _noise(np.full(6, 1e-5), rng)
    assert hc.single_actuator(_campaign([_task({"full": one})])).verdict == HOLDS
    assert hc.single_actuator(_campaign([_task({"full": even})])).verdict == FAILS
    assert hc.single_actuator(_campaign()).verdict == UNTESTABLE


def test_actuator_model_over_mechanism_measures_the_rigid_bodies_share(rng=np.random.default_rng(2)):
    def errors(none, actuator, full):
        return {v: _noise(np.full(6, e), rng) for v, e in (("none", none), ("actuator", actuator), ("full", full))}

    holds = _task(errors(1e-3, 1e-4, 5e-5))
    assert hc.mechanism_share(holds) == pytest.approx(5e-5 / 9.5e-4, rel=0.1)
    assert hc.actuator_over_mechanism(_campaign([holds])).verdict == HOLDS
    assert hc.actuator_over_mechanism(_campaign([holds, _task(errors(1e-3, 9e-4, 1e-4))])).verdict == FAILS


def test_drive_file_targets_hold_and_fail_as_measured(rng=np.random.default_rng(3)):
    floor = 1e-5
    fast = _run("drive_file", floor * np.array([60, 20, 5, 1.5, 1.3, 1.2, 1.2, 1.2, 1.2, 1.2]), floor)
    slow = _run("drive_file", floor * np.array([15, 10, 6, 4, 3, 2.5, 2.4, 2.3, 2.2, 2.1]), floor)
    assert hc.drive_file_floor(_campaign(learning=[fast])).verdict == HOLDS
    assert hc.drive_file_floor(_campaign(learning=[fast, slow])).verdict == FAILS
    assert hc.drive_file_reduction(_campaign(learning=[fast])).verdict == HOLDS
    assert hc.drive_file_reduction(_campaign(learning=[slow])).verdict == FAILS
    paper = _run("phase_lead", floor * np.array([60, 40, 30, 20, 10, 8, 6, 5, 4, 3]), floor)
    assert hc.drive_file_vs_paper(_campaign(learning=[fast, paper])).verdict == HOLDS
    assert hc.drive_file_vs_paper(_campaign(learning=[slow, _run("phase_lead", fast.e_rms_true[:, 0], floor)])
                                  ).verdict == FAILS


def test_drive_file_bandwidth_holds_for_broadband_attenuation_and_fails_without(rng=np.random.default_rng(4)):
    noise = rng.standard_normal((5000, 6)) * 1e-6
    before = rng.standard_normal((5000, 6)) * 1e-4
    learnt = _run("drive_file", np.array([1e-4, 1e-6]), 1e-6, (before, 0.01 * before + noise, noise))
    unlearnt = _run("drive_file", np.array([1e-4, 1e-4]), 1e-6, (before, before, noise))
    assert hc.bandwidth_hz(learnt, H) >= hc.BANDWIDTH_HZ
    assert hc.drive_file_bandwidth(_campaign(learning=[learnt])).verdict == HOLDS
    assert hc.drive_file_bandwidth(_campaign(learning=[unlearnt])).verdict == FAILS


# --- bad input

def test_a_bad_actuator_table_is_refused_naming_file_and_column(tmp_path):
    path = tmp_path / "actuators.csv"
    path.write_text("cylinder,flow_gain_m3_per_s_sqrtPa\n1,2e-7\n", encoding="utf-8")
    with pytest.raises(PkmUserError, match=r"actuators.csv: the actuator table lacks column flow_gain_m3_per_s_sqrtPa_std"):
        read_actuator_table(path)
    six = np.linspace(1.0, 1.05, 6)
    written = ActuatorIdentification(2.8e-7 * six, 1e-12 * six, 1e9 * six, 1e5 * six, 126.0 * six, 0.01 * six,
                                     np.full(6, np.nan), 1e-4 * six, 2e-13 * six, 1e-15 * six, (), ())
    good = tmp_path / "good.csv"
    pd.DataFrame(written.table()).to_csv(good, index=False)  # as identify-actuators writes it
    table = read_actuator_table(good)
    for field in ("flow_gain", "bulk_modulus_std", "valve_frequency_hz", "valve_frequency_std", "internal_leakage"):
        np.testing.assert_allclose(getattr(table, field), getattr(written, field), rtol=1e-15)
    assert np.isnan(table.null_leakage).all()  # an empty cell: not identifiable
    rows = good.read_text(encoding="utf-8").splitlines()
    rows[2] = ",".join("-1" if k == 2 else cell for k, cell in enumerate(rows[2].split(",")))
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    with pytest.raises(PkmUserError, match=r"column bulk_modulus_Pa, cylinder 2: .* is not a positive number"):
        read_actuator_table(path)


def test_the_hsp_report_names_a_missing_input_and_the_stage_that_makes_it(tmp_path):
    assert pkmctl(tmp_path, "init", "c", "--machine", "hsp").returncode == 0
    (tmp_path / "c/campaign").mkdir()
    result = pkmctl(tmp_path / "c", "report", "configs/campaign/report.yaml")
    check_clean_failure(result, 1, ("actuators:", "actuators.csv is missing", "identify-actuators"))
    assert not any((tmp_path / "c/campaign").iterdir())  # no half-written report


# --- the tracking stage against the plain simulation

def test_tracking_variants_are_the_closed_loop_with_the_controllers_own_feedforward():
    """`none`, `velocity` and `controller` are `simulate` of the preset with its controller's
    feedforward set so (the monitors off), the same seed: the same errors to the bit."""
    from dataclasses import replace

    import pkmctl
    from pkmctl.control.hydraulic_evaluation import evaluate_hydraulic_feedforward
    from pkmctl.plant.simulate import RunSettings, simulate

    machine = pkmctl.build_machine(pkmctl.load_preset("hsp"))
    sine = pkmctl.design_trajectory(machine, pkmctl.vibration_sine(machine, direction=[0, 0, 1, 0, 0, 0],
                                                                   peak_to_peak=0.025, frequency_hz=10.0,
                                                                   periods=2)).trajectory
    evaluation = evaluate_hydraulic_feedforward(machine, sine, None, None, variants=["none", "velocity", "controller"],
                                                seed=5)
    rms = {}
    for variant, mode in (("none", "none"), ("velocity", "velocity"), ("controller", "full")):
        plain = replace(machine, safety=None, controller=replace(
            machine.controller, decoupled=replace(machine.controller.decoupled, feedforward=mode)))
        run = simulate(plain, sine, RunSettings(seed=5))
        np.testing.assert_array_equal(evaluation.runs[variant].error_true, sine.lengths - run.true_lengths)
        rms[variant] = float(np.sqrt(np.mean(evaluation.runs[variant].error_true ** 2)))
    assert rms["none"] > rms["velocity"] > rms["controller"]  # docs/hsp.md, The standard regime
    with pytest.raises(ValueError, match="allowed: none, velocity, controller, actuator, full"):
        evaluate_hydraulic_feedforward(machine, sine, None, None, variants=["pd"])


def test_tracking_per_controller_variant_refuses_a_machine_without_the_decoupled_controller(tmp_path):
    config = tmp_path / "tracking.yaml"
    config.write_text(f"machine: {ROOT / 'configs/machines/palida.yaml'}\ntrajectory: x.h5\nactuators: a.csv\n"
                      "parameters: p.h5\noutput: out.h5\n", encoding="utf-8")
    result = pkmctl(tmp_path, "evaluate-actuator-feedforward", str(config))
    check_clean_failure(result, 2, ("tracking.yaml:1:1: machine:", "no decoupled axis controller",
                                    "evaluate-feedforward"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tracking.yaml"]
