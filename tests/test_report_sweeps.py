"""The report's sweeps (`sweeps:` in the report config): a figure and a short table of each sweep's
table.h5, drawn from the table's own numbers; a missing or foreign table is one located config error
(exit 2); without `sweeps` the report has no sweep section. Small hand-made sweep tables, written
with the sweep command's own layout."""
from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

from helpers import check_clean_failure, dump_yaml, pkmctl
from pkmctl.artefacts import Provenance, atomic_h5
from pkmctl.configio import sha256_text
from pkmctl.errors import PkmConfigError
from pkmctl.layouts.sweep import read_sweep_table, write_sweep_table
from pkmctl.report.sources import _sweep
from pkmctl.report.sweeps import SweepRun, sweep_figure, sweep_summary_table
from pkmctl.sweep.figures import normalised_error_summary
from pkmctl.sweep.table import SweepTable
from test_report import GOLDEN, Tables, report_config

LAWS = [json.dumps({"kind": "phase_lead", "design": "coupled"}, sort_keys=True),
        json.dumps({"kind": "contraction_mapping", "design": "coupled"}, sort_keys=True)]
NOISE = [0.0, 1.0, 2.0]
# e_RMS of the last trial [m] per point (law-major, noise fastest); the last point failed
E_LAST = [3.1e-6, 4.0e-6, 5.2e-6, 2.9e-6, 3.8e-6, None]
RATIO = [1.7, 1.07, 1.02, 1.3, 1.01, None]


def write_table(folder: Path, frame: pd.DataFrame, units: dict, keys: tuple, summaries: dict | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    text = "output: .\n"
    with atomic_h5(folder / "table.h5", "sweep", ["pkmctl", "sweep", "sweep.yaml"],
                   Provenance(text, sha256_text(text))) as out:
        write_sweep_table(out, SweepTable(frame, units, summaries or {}), keys)
    return folder


def grid_table(folder: Path) -> Path:
    rows = []
    for k, (law, noise) in enumerate((law, noise) for law in LAWS for noise in NOISE):
        failed = E_LAST[k] is None
        rows.append([k, law, noise, "failed" if failed else "done", "stage learn: refused by the gate" if failed else "",
                     E_LAST[k], RATIO[k]])
    frame = pd.DataFrame(rows, columns=["point", "learn.law", "learn.noise_level", "status", "message",
                                        "e_last_m", "ratio_1"], dtype=object)
    return write_table(folder, frame, {"e_last_m": "m", "ratio_1": "1"}, ("learn.law", "learn.noise_level"))


def monte_carlo_table(folder: Path) -> Path:
    rng = np.random.default_rng(7)
    z = rng.standard_normal((30, 3)) * [1.0, 1.0, 2.5]  # parameter c's sigma is too small: RMS 2.5
    rows = [[k, 1000 + k, "done", "", *z[k]] for k in range(30)]
    names = ["z_m_plat_1", "z_k_1_1", "z_fv_2_1"]
    frame = pd.DataFrame(rows, columns=["point", "run.seed", "status", "message", *names], dtype=object)
    summary = pd.DataFrame(normalised_error_summary(z, ["m_plat", "k_1", "fv_2"]))
    return write_table(folder, frame, dict.fromkeys(names, "1"), ("run.seed",), {"z": summary})


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory) -> tuple[Path, Path]:
    base = tmp_path_factory.mktemp("sweeps")
    return grid_table(base / "grid"), monte_carlo_table(base / "mc")


def test_the_grid_figure_draws_the_table_s_numbers(sweeps):
    run = SweepRun(sweeps[0], read_sweep_table(sweeps[0] / "table.h5"))
    figure = sweep_figure(run, "sweep_1")
    e_last, ratio = figure.figure.axes[:2]
    assert [line.get_label() for line in e_last.lines] == ["learn.law=phase_lead/coupled",
                                                           "learn.law=contraction_mapping/coupled"]
    pl, cm = e_last.lines
    assert pl.get_xdata().tolist() == NOISE and cm.get_xdata().tolist() == NOISE[:2]  # the failed point is not drawn
    assert np.allclose(pl.get_ydata(), [3.1, 4.0, 5.2]) and np.allclose(cm.get_ydata(), [2.9, 3.8])  # um
    assert e_last.get_ylabel() == "e_last_m [um]" and ratio.get_ylabel() == "ratio_1 [1]"
    assert np.allclose(ratio.lines[0].get_ydata(), RATIO[:3])
    series = figure.data["e_last_m"]
    assert series.units == "m" and np.allclose(series.values, [3.1e-6, 4e-6, 5.2e-6, 2.9e-6, 3.8e-6, 0])
    assert figure.data["done"].values.tolist() == [1, 1, 1, 1, 1, 0]
    assert "5 of 6 points finished, 1 failed" in figure.caption
    table = sweep_summary_table(run, "sweep_1")
    by_figure = {row[0]: row for row in table.rows}
    assert by_figure["e_last_m"][1:5] == ["um", pytest.approx(2.9), pytest.approx(3.8), pytest.approx(5.2)]
    assert by_figure["e_last_m"][5].startswith("3 (learn.law=contraction_mapping/coupled, learn.noise_level=0")
    assert "first failure: point 5: stage learn: refused by the gate" in table.caption


def test_no_axes_draws_more_than_six_lines(tmp_path):
    """Two laws x four gains over five noise levels: eight lines per figure column, split over two
    panels of four."""
    rows = [[k, law, gain, noise, "done", "", 1e-6 * (1 + k)] for k, (law, gain, noise) in enumerate(
        (law, gain, noise) for law in LAWS for gain in (0.25, 0.5, 0.75, 1.0) for noise in (0, 0.5, 1, 2, 4))]
    frame = pd.DataFrame(rows, columns=["point", "learn.law", "learn.law.gain_fraction", "learn.noise_level",
                                        "status", "message", "e_last_m"], dtype=object)
    folder = write_table(tmp_path / "big", frame, {"e_last_m": "m"},
                         ("learn.law", "learn.law.gain_fraction", "learn.noise_level"))
    figure = sweep_figure(SweepRun(folder, read_sweep_table(folder / "table.h5")), "sweep_1")
    assert [len(ax.lines) for ax in figure.figure.axes] == [4, 4]
    assert figure.figure.axes[0].get_xlabel() == "learn.noise_level"  # five values: the most
    assert figure.figure.axes[1].lines[0].get_label() == "learn.law=contraction_mapping/coupled, " \
                                                         "learn.law.gain_fraction=0.25"


def test_the_monte_carlo_figure_shows_the_band_and_names_the_parameter_outside(sweeps):
    run = SweepRun(sweeps[1] / "table.h5", read_sweep_table(sweeps[1] / "table.h5"))
    figure = sweep_figure(run, "sweep_2")
    spread, rms = figure.figure.axes
    assert [t.get_text() for t in spread.get_xticklabels()] == ["m_plat", "k_1", "fv_2"]
    band = spread.patches[0]  # axhspan: from -3 to 3 in data units
    assert (band.get_y(), band.get_y() + band.get_height()) == pytest.approx((-3, 3))
    with h5py.File(sweeps[1] / "table.h5") as f:
        assert np.allclose([bar.get_height() for bar in rms.patches[:3]],  # then the band
                           f["summaries/z/normalised_error_rms"][:3])
        assert np.allclose(figure.data["normalised_error"].values[:, 2], f["figures/z_fv_2_1"][()])
    table = sweep_summary_table(run, "sweep_2")
    assert [row[0] for row in table.rows] == ["overall", "fv_2"]  # only the parameter outside, after overall
    assert table.rows[1][3] == pytest.approx(2.5, rel=0.3) and table.rows[1][4] == "yes"


def test_a_missing_or_foreign_table_is_a_located_config_error(sweeps, tmp_path):
    config = dump_yaml(tmp_path / "r.yaml", {"sweeps": ["gone", str(GOLDEN / "parameters.h5"), str(sweeps[0])]})
    with pytest.raises(PkmConfigError) as raised:
        _sweep(config, "sweeps[0]", "gone", [])
    assert raised.value.messages == [f"{config}:1:10: sweeps[0]: {tmp_path / 'gone/table.h5'} is missing; it is made "
                                     "by `pkmctl sweep` (or `make sweeps`)"]
    with pytest.raises(PkmConfigError, match=r"r.yaml:1:\d+: sweeps\[1\]: .*parameters.h5 is a parameters artefact; "
                                             "expected a sweep table"):
        _sweep(config, "sweeps[1]", str(GOLDEN / "parameters.h5"), [])
    not_hdf5 = tmp_path / "table.h5"
    not_hdf5.write_text("point,status\n")
    with pytest.raises(PkmConfigError, match=r"sweeps\[2\]: .*table.h5 is not an HDF5 file"):
        _sweep(config, "sweeps[2]", str(not_hdf5), [])


def test_the_report_shows_the_sweeps_and_refuses_a_foreign_one(sweeps, tmp_path):
    config = report_config(tmp_path, sweeps=[str(sweeps[0]), str(sweeps[1] / "table.h5")])
    result = pkmctl(tmp_path, "report", str(config), "-o", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    page = (tmp_path / "out/report.html").read_text(encoding="utf-8")
    assert page.index('<h2 id="sweeps">') < page.index('<h2 id="provenance">')
    for name in ("sweep_1", "sweep_2"):
        assert f'<figure id="figure-{name}">' in page and (tmp_path / f"out/figures/{name}.png").is_file()
        assert (tmp_path / f"out/tables/{name}.csv").is_file()
    parser = Tables()
    parser.feed(page)
    assert [row[0] for row in parser.tables["sweep_2"][1:]] == ["overall", "fv_2"]
    assert any(row[0].endswith("table.h5") and row[1] == "sweep" for row in parser.tables["provenance"])
    with h5py.File(tmp_path / "out/figure_data.h5") as data, h5py.File(sweeps[0] / "table.h5") as table:
        assert np.array_equal(data["sweep_1/e_last_m"][()], table["figures/e_last_m"][()])
        assert data["sweep_1/e_last_m"].attrs["units"] == "m"
    foreign = report_config(tmp_path, sweeps=[str(GOLDEN / "tracking.h5")])
    result = pkmctl(tmp_path, "report", str(foreign), "-o", str(tmp_path / "out2"))
    check_clean_failure(result, 2, ("sweeps[0]", "tracking.h5 is a tracking artefact", "expected a sweep table"))
    assert not (tmp_path / "out2").exists()
