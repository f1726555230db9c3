"""The noise study of issue 6 (Figure 10) and the error periodograms before and after learning
(Figures 12 and 14), from the `ilc-run` artefacts of configs/studies/noise_*_circle_{pl,cm}*.yaml.

Run: OPENBLAS_NUM_THREADS=1 NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/study_ilc_noise.py [--reuse]
(without --reuse every study is run first with `pkmctl ilc-run`; with it, existing artefacts in
campaign/studies/ are read as they are).

Two loops: decentralised PD with the nominal feedforward (the configs without suffix), where the
first trial is only about twice the noise floor at nominal noise, and PD alone (suffix _pd), where
the task error of the first trial stands far above the floor.

Definitions (all on the true strut lengths, per strut, then the worst strut is reported):
- periodogram: pkmctl.control.spectrum.periodogram over the whole trial (one-sided, no window).
- task harmonics: k f0, k >= 1, f0 = path speed / (2 pi radius) the lap frequency of the circle
  (configs/campaign/circle.yaml: 0.398 Hz); each taken at the bin nearest to k f0.
- the floor of a run: the periodogram of its non-repeating error (e_0 - e_twin) / sqrt(2)
  (artefact dataset noise_floor_error: trial 0 against a run without learning that differs only in
  its noise seed; eq. 29 of it is the run's noise floor), smoothed by a moving average over
  2 x FLOOR_SMOOTH_BINS + 1 bins (the non-repeating error has no lines, so the average only removes
  the scatter of a single periodogram, +-5.6 dB at 90 % for one bin, +-1.5 dB for 21). At sensor
  noise level 0 the run still has a floor: the random disturbance force of the truth plant (0.5 N
  rms up to 20 Hz, another realisation every trial) does not repeat; this floor is what learning
  cannot remove, so "36 dB above the floor" selects the harmonics where learning has at least 36 dB
  of repeating error to remove, and 30 dB of attenuation leaves them at most 6 dB above the floor.
- the band: contraction mapping up to 50 Hz (the design's band_hz); phase lead up to the tuned
  cutoff of each strut (design/cutoffs, printed).
- noise-free criterion: before = trial 0, after = trial 19 (the last of 20 trials); every harmonic
  in the band with before >= floor + 36 dB must be attenuated by >= 30 dB.
- frozen criterion (nominal noise): the mean of the periodograms of the trials run with the frozen
  correction (freeze_after .. trials - 1, 10 trials) within 6 dB of the floor at every harmonic in
  the band. Its floor pools the twin difference with the spread of the frozen trials around their
  mean (they share one correction, so they differ only by the non-repeating error): 1 + 9
  periodograms' worth of the same non-repeating error, smoothed as above (+-0.5 dB instead of
  +-1.5 dB at 90 %; with 160-750 harmonics tested, the single-run floor's scatter alone pushes a
  few of them past 6 dB). The criterion on the twin-only floor is printed as well.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
from ruamel.yaml import YAML

from pkmctl.control import spectrum

ROOT = Path(__file__).resolve().parents[1]
PKMCTL = Path(sys.executable).parent / "pkmctl"
STUDIES = ROOT / "configs/studies"
LEVELS = ("0", "0p5", "1", "2", "4")
FLOOR_SMOOTH_BINS = 10
START_ABOVE_FLOOR_DB = 36.0
REQUIRED_ATTENUATION_DB = 30.0
FROZEN_WITHIN_DB = 6.0
BAND_EDGES_HZ = (0.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 500.0)
LOOPS = {"": "decentralised PD + nominal feedforward (noise_*_circle_{pl,cm}.yaml)",
         "_pd": "decentralised PD alone (noise_*_circle_{pl,cm}_pd.yaml)"}


def lap_frequency() -> float:
    """f0 [Hz] of the learning circle: path speed / circumference."""
    task = YAML(typ="safe", pure=True).load((ROOT / "configs/campaign/circle.yaml").read_text())["trajectory"]
    return float(task["path_speed"]) / (2 * np.pi * float(task["radius"]))


def artefact(name: str, reuse: bool) -> Path:
    config = STUDIES / f"{name}.yaml"
    target = ROOT / "campaign/studies" / f"{name}.h5"
    if not (reuse and target.exists()):
        subprocess.run([str(PKMCTL), "ilc-run", str(config), "--quiet"], check=True)
    return target


def smooth(power: np.ndarray, half_width: int) -> np.ndarray:
    """Moving average over 2 half_width + 1 bins along the frequencies (shorter at the ends)."""
    kernel = np.ones(2 * half_width + 1)
    counts = np.convolve(np.ones(power.shape[0]), kernel, mode="same")
    return np.stack([np.convolve(power[:, i], kernel, mode="same") for i in range(power.shape[1])], axis=1) \
        / counts[:, None]


def load(path: Path) -> dict:
    with h5py.File(path) as f:
        out = {"time": f["time"][()], "errors": f["trials/error_true"][()], "floor_error": f["noise_floor_error"][()],
               "law": str(f.attrs["law"]), "band_hz": float(f.attrs["band_hz"]),
               "freeze_after": int(f.attrs["freeze_after"]), "e_rms": f["e_rms_true"][()],
               "noise_floor": f["noise_floor"][()], "factor": float(f.attrs["coupled_factor"])}
        out["cutoffs"] = f["design/cutoffs"][()] if "design/cutoffs" in f else None
    out["dt"] = float(out["time"][1] - out["time"][0])
    return out


def bands(run: dict) -> list[tuple[float, float]]:
    """The learning band per strut: up to the cutoff (phase lead) or band_hz (contraction mapping)."""
    if run["cutoffs"] is not None:
        return [(0.0, float(c)) for c in run["cutoffs"]]
    return [(0.0, run["band_hz"])] * 6


def floor_psd(run: dict) -> tuple[np.ndarray, np.ndarray]:
    freqs, power = spectrum.periodogram(run["floor_error"], run["dt"])
    return freqs, smooth(power, FLOOR_SMOOTH_BINS)


def noise_free(name: str, reuse: bool, f0: float) -> bool:
    run = load(artefact(name, reuse))
    freqs, floor = floor_psd(run)
    _, before = spectrum.periodogram(run["errors"][0], run["dt"])
    _, after = spectrum.periodogram(run["errors"][-1], run["dt"])
    ok, worst, selected, total = True, np.inf, 0, 0
    for i, band in enumerate(bands(run)):
        att = spectrum.harmonic_attenuation(freqs, before[:, [i]], after[:, [i]], f0, band)
        _, floor_h = spectrum.harmonic_power(freqs, floor[:, [i]], f0, band)
        start = 10 * np.log10(att.before[:, 0] / floor_h[:, 0])
        chosen = start >= START_ABOVE_FLOOR_DB
        total += att.freqs_hz.size
        selected += int(chosen.sum())
        if chosen.any():
            worst = min(worst, float(att.attenuation_db[chosen, 0].min()))
            ok &= bool((att.attenuation_db[chosen, 0] >= REQUIRED_ATTENUATION_DB).all())
    cut = "" if run["cutoffs"] is None else \
        f", tuned cutoff {run['cutoffs'].min():.2f}-{run['cutoffs'].max():.2f} Hz"
    verdict = ("PASS" if ok else "FAIL") if selected else "NOT MET (no harmonic starts that far above the floor)"
    print(f"{name}: band {bands(run)[0][1]:.2f} Hz{cut}; harmonics >= {START_ABOVE_FLOOR_DB:g} dB above the floor: "
          f"{selected} of {total} (6 struts); least attenuation of those after {len(run['errors'])} trials "
          f"{worst:.1f} dB (need >= {REQUIRED_ATTENUATION_DB:g}): {verdict}")
    band_table(name, freqs, before, after)
    return ok and selected > 0


def band_table(name: str, freqs: np.ndarray, before: np.ndarray, after: np.ndarray) -> None:
    att = spectrum.band_attenuation(freqs, before, after, np.array(BAND_EDGES_HZ))
    cells = ", ".join(f"{lo:g}-{hi:g} Hz {a.min():.1f}..{a.max():.1f}"
                      for lo, hi, a in zip(BAND_EDGES_HZ[:-1], BAND_EDGES_HZ[1:], att))
    print(f"  {name}: attenuation per band, trial 0 -> last (dB, struts min..max): {cells}")


def frozen(name: str, reuse: bool, f0: float, pooled: bool = True) -> bool:
    run = load(artefact(name, reuse))
    start = run["freeze_after"]
    errors = run["errors"][start:]
    freqs, floor = floor_psd(run)
    psd = np.array([spectrum.periodogram(e, run["dt"])[1] for e in errors])
    mean = psd.mean(axis=0)
    spread = np.array([spectrum.periodogram(e - errors.mean(axis=0), run["dt"])[1] for e in errors])
    spread_floor = spread.sum(axis=0) / (len(errors) - 1)
    twin_floor = floor
    if pooled:  # the twin difference and the frozen trials' spread: 1 + (n - 1) periodograms, then smoothed
        raw = spectrum.periodogram(run["floor_error"], run["dt"])[1]
        floor = smooth((raw + spread.sum(axis=0)) / len(errors), FLOOR_SMOOTH_BINS)
    ok, hi, lo, hi_spread, total, outside = True, -np.inf, np.inf, -np.inf, 0, []
    for i, band in enumerate(bands(run)):
        h, level = spectrum.harmonic_power(freqs, mean[:, [i]], f0, band)
        _, floor_h = spectrum.harmonic_power(freqs, floor[:, [i]], f0, band)
        _, spread_h = spectrum.harmonic_power(freqs, spread_floor[:, [i]], f0, band)
        db = 10 * np.log10(level[:, 0] / floor_h[:, 0])
        total += h.size
        hi, lo = max(hi, float(db.max())), min(lo, float(db.min()))
        hi_spread = max(hi_spread, float((10 * np.log10(level[:, 0] / spread_h[:, 0])).max()))
        ok &= bool((np.abs(db) <= FROZEN_WITHIN_DB).all())
        outside += h[np.abs(db) > FROZEN_WITHIN_DB].tolist()
    floor_check(name, run, freqs, twin_floor, spread_floor, f0)
    rms = 1e6 * run["e_rms"][start:].max(axis=1)
    print(f"{name} (floor {'pooled' if pooled else 'from the twin run alone'}): {len(errors)} frozen trials (from trial {start}), e_RMS {rms.mean():.2f} um (floor "
          f"{1e6 * run['noise_floor'].max():.2f} um); mean periodogram at the {total} harmonics in the band "
          f"(6 struts): {lo:+.1f} to {hi:+.1f} dB from the floor (need within {FROZEN_WITHIN_DB:g}; {len(outside)} "
          f"outside, at {', '.join(f'{v:.1f}' for v in sorted(set(outside)))} Hz): "
          f"{'PASS' if ok else 'FAIL'}; against the frozen trials' own spread at most {hi_spread:+.1f} dB")
    return ok


def floor_check(name: str, run: dict, freqs: np.ndarray, floor: np.ndarray, spread_floor: np.ndarray,
                f0: float) -> None:
    """Is the smoothed floor biased at the harmonics? Two checks, below 50 Hz, all struts: the raw
    (unsmoothed) floor periodogram at the harmonic bins against the other bins (a line of the task
    in the floor would show here and leak into the 21-bin average), and per band the smoothed floor
    against the frozen trials' own spread at the harmonic bins (the same bins, an independent
    estimate of the same non-repeating error)."""
    raw = spectrum.periodogram(run["floor_error"], run["dt"])[1]
    df = freqs[1] - freqs[0]
    m = np.arange(1, int(50.0 / df))
    at_harmonic = np.abs(freqs[m] / f0 - np.rint(freqs[m] / f0)) * f0 < df / 2
    lines = 10 * np.log10(raw[m][at_harmonic].mean() / raw[m][~at_harmonic].mean())
    cells = []
    for lo, hi in ((0.0, 2.0), (2.0, 10.0), (10.0, 20.0), (20.0, 50.0)):
        b = m[at_harmonic & (freqs[m] > lo) & (freqs[m] <= hi)]
        cells.append(f"{lo:g}-{hi:g} Hz {10 * np.log10(floor[b].mean() / spread_floor[b].mean()):+.1f}")
    print(f"  {name}: floor at the harmonic bins / other bins {lines:+.1f} dB; smoothed floor / frozen spread "
          f"at the harmonic bins (dB): {', '.join(cells)}")


def noise_levels(reuse: bool, loop: str) -> None:
    for law in ("pl", "cm"):
        for level in LEVELS:
            name = f"noise_{level}_circle_{law}{loop}"
            run = load(artefact(name, reuse))
            rms = 1e6 * run["e_rms"].max(axis=1)
            floor = 1e6 * run["noise_floor"].max()
            print(f"{name}: factor {run['factor']:.3f}; e_RMS trial 0 {rms[0]:.1f} um, trial {len(rms) - 1} "
                  f"{rms[-1]:.1f} um, floor {floor:.1f} um: {rms[-1] / floor:.2f} x floor")


if __name__ == "__main__":
    reuse = "--reuse" in sys.argv[1:]
    f0 = lap_frequency()
    print(f"task harmonics: multiples of the lap frequency {f0:.4f} Hz")
    results = {}
    for loop, title in LOOPS.items():
        print(f"--- {title}")
        noise_levels(reuse, loop)
        results |= {name: noise_free(name, reuse, f0) for name in (f"noise_0_circle_pl{loop}", f"noise_0_circle_cm{loop}")}
        results |= {name: frozen(name, reuse, f0)
                    for name in (f"noise_1_circle_pl{loop}_frozen", f"noise_1_circle_cm{loop}_frozen")}
        for name in (f"noise_1_circle_pl{loop}_frozen", f"noise_1_circle_cm{loop}_frozen"):  # for comparison
            frozen(name, True, f0, pooled=False)
        for name in (f"noise_1_circle_pl{loop}", f"noise_1_circle_cm{loop}"):
            run = load(artefact(name, reuse))
            freqs, before = spectrum.periodogram(run["errors"][0], run["dt"])
            band_table(name, freqs, before, spectrum.periodogram(run["errors"][-1], run["dt"])[1])
    print("criteria: " + ", ".join(f"{k} {'PASS' if v else 'FAIL'}" for k, v in results.items()))
