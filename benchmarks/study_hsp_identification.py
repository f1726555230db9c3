"""The HSP's actuator identification over noise seeds (issue 23's judged figures): every truth effect
on, nominal sensor noise, the nominal specimen.

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/study_hsp_identification.py [--seeds 20] [--cutoff HZ] [--substeps N]

Per seed: the multisine (configs/hsp/identification_multisine.yaml, 3 s), the friction
excitation (configs/hsp/identification_friction.yaml, 4 s) and the mechanism's
(configs/hsp/identification_mechanism.yaml, 4 s) in the closed loop, and the
blocked-piston test (configs/hsp/blocked_piston.yaml, its seed the run's); `identify_actuators` on
the multisine alone (leakage: reported unidentifiable?) and with the blocked test (leakage
identified); the force equation, A (p_A - p_B) = mechanism + seal friction, by
`identify_force_equation` on the three motions (zero-phase route, the legs' bodies nominal, cardan
friction); the chamber equations validated on the standard regime (configs/hsp/heave_10hz.yaml,
its own seed), identified against nominal parameters (`validate_actuators`). Printed: the worst relative error of each
parameter kind on the first seed, the coverage within 3 sigma and the RMS of the normalised errors
(estimate - truth) / sigma over all seeds.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import pkmctl
from pkmctl.configio import load_config
from pkmctl.config import BlockedPistonTestConfig, DesignTrajectoryConfig
from pkmctl.identification.hydraulic import identify_force_equation, validate_actuators
from pkmctl.layouts.measurement import HydraulicRecord, MeasurementRecord
from pkmctl.plant.simulate import RunSettings, simulate

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "hsp"


def trajectory(machine, name: str):
    config = load_config(CONFIGS / f"identification_{name}.yaml", DesignTrajectoryConfig)
    return pkmctl.design_trajectory(machine, config.trajectory).trajectory


def one_seed(machine, trajectories, blocked_test, seed: int, options: pkmctl.ChamberFitConfig,
             substeps: int) -> tuple[dict[str, tuple], list[dict]]:
    """(estimate, std, truth) per parameter kind, each (6,) (the moving mass (1,)); the chamber
    equations' validation rows on the standard regime (the last trajectory)."""
    runs = [simulate(machine, t, RunSettings(integrator=pkmctl.IntegratorConfig(substeps=substeps), seed=seed))
            for t in trajectories]
    blocked = pkmctl.blocked_piston_test(machine, blocked_test.model_copy(update={"seed": seed}))
    motion = pkmctl.identify_actuators(machine, [HydraulicRecord.from_simulation(runs[0])], options=options)
    both = pkmctl.identify_actuators(machine, [HydraulicRecord.from_simulation(runs[0]), blocked], options=options)
    act = machine.actuator
    out = {
        "flow gain": (both.flow_gain, both.flow_gain_std, np.full(6, act.flow_gain)),
        "bulk modulus": (both.bulk_modulus, both.bulk_modulus_std, act.bulk_modulus * (1 + act.bulk_spread)),
        "valve frequency": (both.valve_frequency_hz, both.valve_frequency_std,
                            np.full(6, act.valve_frequency_hz * (1 + act.valve_frequency_error))),
        "null leakage (blocked)": (both.null_leakage, both.null_leakage_std, np.full(6, act.null_leakage)),
        "internal leakage (blocked)": (both.internal_leakage, both.internal_leakage_std, np.full(6, act.internal_leakage)),
        "leakage reported unidentifiable from motion": (
            np.isnan(np.r_[motion.null_leakage, motion.internal_leakage]).astype(float), None, None),
    }
    records = [pkmctl.LoggedRun(name, MeasurementRecord(r.time, r.measured_lengths, r.measured_forces, None,
                                                        r.reference_lengths))
               for name, r in zip(("multisine", "friction", "mechanism"), runs)]
    force = identify_force_equation(machine, records)
    for label, prefix in (("seal viscous friction", "fv_"), ("seal Coulomb friction", "fc_")):
        value = np.array([force.value(f"{prefix}{i}") for i in range(1, 7)])
        out[label] = (value[:, 0], value[:, 1], np.r_[act.viscous if prefix == "fv_" else act.coulomb])
    mass, mass_std = force.value("m_plat")
    out["moving mass m_plat (platform and specimen)"] = (np.r_[mass], np.r_[mass_std],
                                                         np.r_[machine.truth_model.platform_mass])
    return out, validate_actuators(machine, both, [HydraulicRecord.from_simulation(runs[3])], options=options)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--substeps", type=int, default=1, help="RK4 steps per sample of the simulated plant")
    parser.add_argument("--cutoff", type=float, default=None, help="Hz, the chamber fit's low-pass (default: the config's)")
    args = parser.parse_args()
    machine = pkmctl.build_machine(pkmctl.load_preset("hsp"))
    config = load_config(CONFIGS / "heave_10hz.yaml", DesignTrajectoryConfig)
    trajectories = [trajectory(machine, name) for name in ("multisine", "friction", "mechanism")]
    trajectories.append(pkmctl.design_trajectory(machine, config.trajectory).trajectory)
    blocked_test = load_config(CONFIGS / "blocked_piston.yaml", BlockedPistonTestConfig).test
    options = pkmctl.ChamberFitConfig(**({} if args.cutoff is None else {"cutoff_hz": args.cutoff}))
    results, validation = [], []
    start = time.time()
    for seed in range(args.seeds):
        out, rows = one_seed(machine, trajectories, blocked_test, seed, options, args.substeps)
        results.append(out)
        validation += rows
        print(f"seed {seed} done ({time.time() - start:.0f} s)", flush=True)
    print(f"\n{'parameter':52s} {'worst |error| seed 0':>22s} {'median |error|':>15s} {'within 3 sigma':>15s} "
          f"{'RMS z':>7s} {'median sigma':>13s}")
    z_all, z_leak = [], []
    for key in results[0]:
        est = np.array([r[key][0] for r in results])
        if results[0][key][1] is None:
            print(f"{key:52s} {'':>22s} {'':>15s} {100 * est.mean():14.1f}%")
            continue
        std = np.array([r[key][1] for r in results])
        truth = np.array([r[key][2] for r in results])
        rel = np.abs(est / truth - 1)
        z = (est - truth) / std
        (z_leak if "leakage" in key else z_all).append(z.ravel())
        print(f"{key:52s} {100 * rel[0].max():21.3f}% {100 * np.median(rel):14.3f}% "
              f"{100 * np.mean(np.abs(z) <= 3):14.1f}% {np.sqrt(np.mean(z**2)):7.2f} {100 * np.median(std / np.abs(truth)):12.3f}%")
    print_validation(validation)
    for label, zs in (("all but leakage", z_all), ("all, blocked-piston leakage included", z_all + z_leak)):
        z = np.concatenate(zs)
        print(f"{label:52s} {'':>22s} {'':>15s} {100 * np.mean(np.abs(z) <= 3):14.1f}% "
              f"{np.sqrt(np.mean(z**2)):7.2f}   ({z.size} values)")


def print_validation(rows: list[dict]) -> None:
    """The chamber equations' residual on the standard regime relative to the displaced flow (RMS)."""
    for label in ("identified", "nominal"):
        ratio = np.array([r[f"rms_residual_{label}_m3_s"] / r["rms_flow_m3_s"] for r in rows])
        print(f"validation on the standard regime (10 Hz, 25 mm p-p heave), {label} parameters: residual / flow "
              f"RMS median {100 * np.median(ratio):.3f} %, largest {100 * ratio.max():.3f} % ({len(rows)} cylinder-runs)")


if __name__ == "__main__":
    main()
