"""`pkmctl report` on the golden campaign's artefacts: every figure and table present, the numbers
in the tables and the data behind the figures equal to the artefacts' values, the same artefacts
giving the same files, and clear refusals of a missing or foreign artefact."""
from __future__ import annotations

import base64
import hashlib
import html
import io
import json
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import h5py
import numpy as np
import pytest

from helpers import check_clean_failure, dump_yaml, pkmctl

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "data/golden/campaign"
FIGURES = ["excitation", "validation_forces", "validation_residuals", "tracking_struts", "tracking_path", "nyquist", "learning_curves",
           "periodograms", "actuator_history"]
TABLES = ["claims", "beyond", "summary", "parameters", "conditioning", "validation", "tracking", "designs", "learning_results", "per_trial",
          "provenance"]
SHOWN = dict(rtol=5e-6, atol=0)  # tables show 6 significant digits


def report_config(folder: Path, **changes) -> Path:
    config = {
        "machine": str(ROOT / "configs/machines/palida.yaml"),
        "excitation": {"trajectory": str(GOLDEN / "excitation.h5"), "measurement": str(GOLDEN / "excitation_pd.h5")},
        "parameters": str(GOLDEN / "parameters.h5"), "tracking": str(GOLDEN / "tracking.h5"),
        "learning": [{"artefact": str(GOLDEN / f"studies/circle_{law}_decentralised.h5"), "task": "circle"}
                     for law in ("pl", "cm")],
        "noise_study": [{"artefact": str(GOLDEN / "studies/circle_pl_decentralised.h5"), "level": 1.0}],
        "long_runs": [{"artefact": str(GOLDEN / "studies/circle_cm_decentralised.h5"), "task": "circle"}],
    }
    config.update(changes)
    return dump_yaml(folder / "report.yaml", config)


class Tables(HTMLParser):
    """The tables of a page by their data-table name: header cells and rows of cell texts."""

    def __init__(self):
        super().__init__()
        self.tables, self.current, self.row, self.cell = {}, None, None, None
        self.external = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table":
            self.current = self.tables.setdefault(attrs["data-table"], [])
        elif tag == "tr" and self.current is not None:
            self.row = []
            self.current.append(self.row)
        elif tag in ("td", "th") and self.row is not None:
            self.cell = ""
        for key in ("src", "href"):
            if key in attrs and not attrs[key].startswith(("data:", "#")):
                self.external.append(attrs[key])

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self.cell is not None:
            self.row.append(self.cell)
            self.cell = None
        elif tag == "table":
            self.current = None

    def handle_data(self, data):
        if self.cell is not None:
            self.cell += data


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    folder = tmp_path_factory.mktemp("report")
    result = pkmctl(folder, "report", str(report_config(folder)), "-o", str(folder / "out"))
    assert result.returncode == 0, result.stderr
    page = (folder / "out/report.html").read_text(encoding="utf-8")
    parser = Tables()
    parser.feed(page)
    return folder, page, parser


def with_std(text: str) -> tuple[float, float, float]:
    """'x ± s' or '(x ± s)eN' as (x, s, the place of the last digit shown)."""
    match = re.fullmatch(r"\(?(-?\d+(?:\.(\d+))?) ± (\d+(?:\.\d+)?)\)?(?:e(-?\d+))?", text)
    assert match, text
    scale = 10.0 ** int(match[4] or 0)
    return float(match[1]) * scale, float(match[3]) * scale, 10.0 ** -len(match[2] or "") * scale


def column(table: list[list[str]], name: str) -> np.ndarray:
    return np.array([float(row[table[0].index(name)]) for row in table[1:]])


def test_every_figure_and_table_is_there_and_self_contained(made):
    folder, page, parser = made
    for name in FIGURES + ["noise_study", "long_runs"]:
        assert re.search(rf'<figure id="figure-{name}"><img [^>]*src="data:image/png;base64,', page), name
        for suffix in ("png", "pdf"):
            data = (folder / f"out/figures/{name}.{suffix}").read_bytes()
            assert data.startswith(b"\x89PNG" if suffix == "png" else b"%PDF"), name
    assert set(TABLES) <= set(parser.tables)
    assert parser.external == []
    assert page.index('<h2 id="claims">The paper\'s claims and this campaign</h2>') < page.index('<h2 id="summary">')
    verdicts = [row[t[0].index("verdict")] for name in ("claims", "beyond") for t in [parser.tables[name]] for row in t[1:]]
    assert len(verdicts) >= 10 and all(v.startswith(("holds", "does not hold", "not testable here")) for v in verdicts)


def test_table_numbers_equal_the_artefacts(made):
    _, _, parser = made
    t = parser.tables
    with h5py.File(GOLDEN / "parameters.h5") as f:
        assert [row[0] for row in t["parameters"][1:]] == [n.decode() for n in f["names"][()]]
        shown = [with_std(row[2]) for row in t["parameters"][1:]]
        for (value, std, place), estimate, sd in zip(shown, f["estimate"][()], f["std"][()]):
            # the std to two significant digits, the estimate to the same decimal place
            assert abs(std - sd) <= 0.5 * place * (1 + 1e-9) and 10 * place <= std < 100 * place + place / 2
            assert abs(value - estimate) <= 0.5 * place * (1 + 1e-9)
        nominal, units = f["nominal"][()], [u.decode() for u in f["units"][()]]
        shown_nominal = [row[t["parameters"][0].index("nominal (CAD) [unit]")] for row in t["parameters"][1:]]
        scale = {u: max(abs(n) for n, w in zip(nominal, units) if w == u) for u in units}
        roundoff = [abs(n) < 1e-12 * scale[u] for n, u in zip(nominal, units)]
        assert any(roundoff) and all(shown == "0" for shown, r in zip(shown_nominal, roundoff) if r)
        assert all(float(shown) == pytest.approx(n, rel=5e-6) for shown, n, r in zip(shown_nominal, nominal, roundoff)
                   if not r)
        measured, identified = f["validation/0/measured_forces"][()], f["validation/0/identified_forces"][()]
        np.testing.assert_allclose(column(t["validation"], "RMS residual, identified [N]"),
                                   np.sqrt(np.mean((measured - identified) ** 2, axis=0)), **SHOWN)
        moving = f["validation/0/moving"][()] > 0
        speed = f["validation/0"].attrs["moving_speed"]
        residual = measured - identified
        expected = [np.sqrt(np.mean(residual[moving[:, i], i] ** 2)) for i in range(6)]
        np.testing.assert_allclose(column(t["validation"], "RMS residual while moving, identified [N]"), expected,
                                   **SHOWN)
        assert column(t["validation"], "moving samples [1]").tolist() == moving.sum(axis=0).tolist()
        headline = f"validation: RMS residual of the identified model while moving (> {speed:g} m/s), mean over actuators"
        assert float(next(row[1] for row in t["summary"][1:] if row[0] == headline)) == pytest.approx(
            np.mean(expected), rel=5e-6)
        assert float(t["conditioning"][-1][1]) == pytest.approx(f.attrs["condition_number"], rel=5e-6)
    with h5py.File(GOLDEN / "tracking.h5") as f:
        moving = f["moving"][()] > 0
        rows = [row for row in t["tracking"][1:] if row[0] == "PD only" and row[1] != "path"]
        expected = 1e6 * np.sqrt(np.mean(f["pd/error_true"][()][moving] ** 2, axis=0))
        np.testing.assert_allclose([float(r[2]) for r in rows], expected, **SHOWN)
        path = [row for row in t["tracking"][1:] if row[1] == "path" and row[0].startswith("PD + rigid-body and")]
        assert float(path[0][3]) == pytest.approx(1e6 * np.abs(f["rigid_body_friction/path_error"][()][moving]).max(),
                                                  rel=5e-6)
    with h5py.File(GOLDEN / "studies/circle_cm_decentralised.h5") as f:
        e_rms = f["e_rms_true"][()].sum(axis=1)
        np.testing.assert_allclose(column(t["per_trial"], t["per_trial"][0][2]), 1e6 * e_rms, **SHOWN)
        results = t["learning_results"][2]
        assert float(results[2]) == pytest.approx(1e6 * e_rms[0], rel=5e-6)
        assert float(results[4]) == pytest.approx(1e6 * f["noise_floor"][()].sum(), rel=5e-6)
        assert float(t["designs"][2][1]) == pytest.approx(f.attrs["coupled_factor"], rel=5e-6)
    summary = {row[0]: float(row[1]) for row in t["summary"][1:]}
    with h5py.File(GOLDEN / "tracking.h5") as f:
        moving = f["moving"][()] > 0
        assert summary["tracking: RMS path error while moving, PD only"] == pytest.approx(
            1e6 * np.sqrt(np.mean(f["pd/path_error"][()][moving] ** 2)), rel=5e-6)
    for row in t["provenance"][1:]:
        assert hashlib.sha256(Path(row[0]).read_bytes()).hexdigest() == row[2]


def test_the_figure_data_record_every_input_with_the_digest_of_its_bytes(made):
    """The report's artefact records the machine and every artefact it read, each with the sha256
    of the bytes it has (the report hashes each input once, as it reads it)."""
    from pkmctl.artefacts import read_provenance

    folder, _, _ = made
    with h5py.File(folder / "out/figure_data.h5") as data:
        inputs = read_provenance(data).inputs
    assert len(inputs) >= 9 and {record.kind for record in inputs} >= {"trajectory", "measurement", "ilc"}
    for record in inputs:
        path = Path(record.path) if Path(record.path).is_absolute() else folder / record.path
        assert hashlib.sha256(path.read_bytes()).hexdigest() == record.sha256, record.path


def test_figure_data_are_the_artefacts_values(made):
    folder, _, _ = made
    checked = 0
    with h5py.File(folder / "out/figure_data.h5") as data:
        for figure in FIGURES:
            for name, series in data[figure].items():
                source = series.attrs["long_name"]
                match = re.fullmatch(r"(.+\.h5):([\w/]+)(\[[-\d, :]+\])?", source)
                if not match:  # derived series (periodograms, RMS bars) name what they are made of
                    continue
                path, dataset, selection = match.groups()
                with h5py.File(path) as f:
                    expected = f[dataset][()]
                if selection:
                    expected = eval(f"expected{selection}", {"expected": expected})  # noqa: S307 (our own text)
                np.testing.assert_array_equal(series[()], expected, err_msg=f"{figure}/{name} <- {source}")
                checked += 1
    assert checked >= 25


def test_derived_series_match_their_sources(made):
    folder, _, _ = made
    with h5py.File(folder / "out/figure_data.h5") as data, h5py.File(GOLDEN / "tracking.h5") as tracking:
        g = data["periodograms"]
        runs = sorted({name.split("_")[0] for name in g})
        assert runs == ["run0", "run1"]
        for run in runs:
            for trial, density in (("first_error", "before"), ("last_error", "after")):
                error, freqs = g[f"{run}_{trial}"][()], g[f"{run}_freqs"][()]
                assert len(freqs) == len(error) // 2 + 1 and freqs[1] == pytest.approx(1 / (len(error) * 1e-3))
                # Parseval: the one-sided density integrates to the mean square of the errors
                assert np.sum(g[f"{run}_{density}"][()]) * freqs[1] == pytest.approx(
                    np.mean(error ** 2, axis=0).sum(), rel=1e-9)
        moving = tracking["moving"][()] > 0
        variants = [v for v in ("pd", "rigid_body", "rigid_body_friction", "nominal", "exact") if v in tracking]
        expected = [np.sqrt(np.mean(tracking[f"{v}/error_true"][()][moving] ** 2, axis=0)) for v in variants]
        np.testing.assert_allclose(data["tracking_path/rms_true"][()], expected, rtol=1e-12)


def test_same_artefacts_give_the_same_report(made, tmp_path):
    folder, _, _ = made
    result = pkmctl(folder, "report", str(folder / "report.yaml"), "-o", str(tmp_path / "again"))
    assert result.returncode == 0, result.stderr
    for first in sorted((folder / "out").rglob("*")):
        if first.is_file() and first.suffix != ".h5":
            again = tmp_path / "again" / first.relative_to(folder / "out")
            assert first.read_bytes() == again.read_bytes(), first.name
    diff = pkmctl(folder, "diff", str(folder / "out/figure_data.h5"), str(tmp_path / "again/figure_data.h5"),
                  "--rtol", "0")
    assert diff.returncode == 0, diff.stdout


def test_missing_artefact_names_it_and_its_stage(tmp_path):
    config = report_config(tmp_path, tracking=str(tmp_path / "campaign/tracking.h5"))
    result = pkmctl(tmp_path, "report", str(config), "-o", str(tmp_path / "out"))
    check_clean_failure(result, 1, ("tracking:", "tracking.h5 is missing", "evaluate-feedforward"))
    assert not (tmp_path / "out").exists()


def test_foreign_artefact_is_refused(tmp_path):
    config = report_config(tmp_path, tracking=str(GOLDEN / "parameters.h5"))
    result = pkmctl(tmp_path, "report", str(config), "-o", str(tmp_path / "out"))
    check_clean_failure(result, 1, ("parameters artefact", "tracking artefact"))
    assert not (tmp_path / "out").exists()


def test_existing_report_is_left_whole_when_a_new_one_fails(made, tmp_path):
    folder, _, _ = made
    target = shutil.copytree(folder / "out", tmp_path / "out")  # the report the fixture wrote
    before = {p: p.read_bytes() for p in target.rglob("*") if p.is_file()}
    bad = report_config(tmp_path, learning=[{"artefact": str(GOLDEN / "tracking.h5"), "task": "circle"}])
    result = pkmctl(tmp_path, "report", str(bad), "-o", str(target))
    check_clean_failure(result, 1, ("tracking artefact", "ilc artefact"))
    assert {p: p.read_bytes() for p in target.rglob("*") if p.is_file()} == before


@pytest.mark.parametrize("changes, needles", [
    ({"learning": [{"artefact": str(GOLDEN / "studies/circle_pl_decentralised.h5"), "task": "circle",
                    "loop": "centralised"}]}, ("learning[0].loop: centralised", "decentralised loop")),
    ({"noise_study": [{"artefact": str(GOLDEN / "studies/circle_pl_decentralised.h5"), "level": 2.0}]},
     ("noise_study[0].level: 2", "sensor-noise level 1")),
])
def test_labels_are_checked_against_the_runs(tmp_path, changes, needles):
    result = pkmctl(tmp_path, "report", str(report_config(tmp_path, **changes)), "-o", str(tmp_path / "out"))
    check_clean_failure(result, 1, needles)
    assert not (tmp_path / "out").exists()


def test_malformed_learning_run_is_one_clear_message(tmp_path):
    broken = tmp_path / "broken.h5"
    broken.write_bytes((GOLDEN / "studies/circle_pl_decentralised.h5").read_bytes())
    with h5py.File(broken, "r+") as f:
        floor = f["noise_floor"][()]
        attrs = dict(f["noise_floor"].attrs)
        del f["noise_floor"]
        f["noise_floor"] = floor[:3]
        f["noise_floor"].attrs.update(attrs)
    config = report_config(tmp_path, learning=[{"artefact": str(broken), "task": "circle"}])
    result = pkmctl(tmp_path, "report", str(config), "-o", str(tmp_path / "out"))
    check_clean_failure(result, 1, ("broken.h5", "noise_floor", "(3,)", "expected (6)"))


def test_a_report_folder_reused_keeps_no_stale_figures(made, tmp_path):
    folder, _, _ = made
    target = shutil.copytree(folder / "out", tmp_path / "out")  # the report the fixture wrote
    assert (target / "figures/noise_study.png").is_file()
    smaller = report_config(tmp_path, noise_study=[], long_runs=[])
    assert pkmctl(tmp_path, "report", str(smaller), "-o", str(target)).returncode == 0
    assert not (target / "figures/noise_study.png").exists() and not (target / "figures/long_runs.pdf").exists()
    assert (target / "figures/periodograms.png").is_file()


def test_config_errors_name_the_key(tmp_path):
    config = report_config(tmp_path, actuator=7)
    result = pkmctl(tmp_path, "report", str(config), "-o", str(tmp_path / "out"))
    check_clean_failure(result, 2, ("actuator",))
    config = report_config(tmp_path, learning=[])
    result = pkmctl(tmp_path, "report", str(config), "-o", str(tmp_path / "out"))
    check_clean_failure(result, 2, ("learning",))


@pytest.mark.parametrize("recorded", ["feedback: {law: pd\n", "- just\n- a list\n", "machine: m.yaml\n",
                                      "feedback: &a [*a]\n"], ids=["not-yaml", "a-list", "another-config", "alias"])
def test_a_learning_run_whose_recorded_config_does_not_parse_is_one_clear_message(tmp_path, recorded):
    broken = tmp_path / "recorded.h5"
    broken.write_bytes((GOLDEN / "studies/circle_pl_decentralised.h5").read_bytes())
    with h5py.File(broken, "r+") as f:
        del f["provenance/config_yaml"]
        f.create_dataset("provenance/config_yaml", data=recorded, dtype=h5py.string_dtype())
        f["provenance/config_yaml"].attrs["units"] = ""
    config = report_config(tmp_path, learning=[{"artefact": str(broken), "task": "circle"}])
    result = pkmctl(tmp_path, "report", str(config), "-o", str(tmp_path / "out"))
    check_clean_failure(result, 1, ("recorded.h5", "recorded config"))
    assert not (tmp_path / "out").exists()


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
PDFTOPPM = shutil.which("pdftoppm")


def page_requests(net_log: Path) -> list[str]:
    """The URLs a page asked Chromium's network stack for (the browser's own requests, initiator
    'not an origin', left out)."""
    log = json.loads(net_log.read_text())
    start = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    urls = {e["source"]["id"]: e["params"]["url"] for e in log["events"] if "url" in e.get("params", {})}
    return [urls.get(e["source"]["id"], "?") for e in log["events"] if e["type"] == start
            and e.get("params", {}).get("initiator", "not an origin") != "not an origin"]


def test_the_page_renders_whole_in_chromium_with_no_external_request(made, tmp_path):
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (.ci/run installs Debian's package): the page is not rendered here")
    folder, page, _ = made
    net_log = tmp_path / "net.json"
    result = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", f"--user-data-dir={tmp_path / 'profile'}",
                             "--host-resolver-rules=MAP * ~NOTFOUND", f"--log-net-log={net_log}",
                             "--virtual-time-budget=5000", "--dump-dom", (folder / "out/report.html").as_uri()],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    dom = result.stdout
    assert dom.count("<img ") == page.count("<img ") >= len(FIGURES) and dom.rstrip().endswith("</html>")
    assert 'id="claims"' in dom and 'data-table="provenance"' in dom
    assert page_requests(net_log) == []
    from matplotlib.image import imread  # every embedded image decodes as the PNG it claims to be
    for data in re.findall(r'src="data:image/png;base64,([^"]+)"', page):
        assert imread(io.BytesIO(base64.b64decode(data)), format="png").shape[0] > 100


def test_the_pdf_renders_every_page(made, tmp_path):
    if PDFTOPPM is None:
        pytest.skip("poppler-utils (pdftoppm) is not installed (.ci/run installs Debian's package): the PDF is not "
                    "rendered here")
    folder, page, _ = made
    document = (folder / "out/report.pdf").read_bytes()
    assert b"CreationDate" not in document
    pages = int(re.findall(rb"/Type /Pages[^>]*/Count (\d+)", document)[0])
    result = subprocess.run([PDFTOPPM, "-r", "20", "-png", str(folder / "out/report.pdf"), str(tmp_path / "page")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and result.stderr == "", result.stderr
    from matplotlib.image import imread
    rendered = sorted(tmp_path.glob("page-*.png"))
    assert len(rendered) == pages >= len(FIGURES) + len(TABLES)
    for png in rendered:
        assert (imread(png)[..., :3] < 0.9).any(), png.name  # something is drawn on every page
    pdftotext = shutil.which("pdftotext")
    if pdftotext:  # the same content as the page: every section, table and figure title
        text = " ".join(subprocess.run([pdftotext, "-layout", str(folder / "out/report.pdf"), "-"], capture_output=True,
                                       text=True, timeout=60, check=True).stdout.split())
        titles = re.findall(r'<h[23] id="[^"]*">([^<]+)</h[23]>', page) + re.findall(r"<figcaption><b>([^<]+)\.</b>", page)
        assert len(titles) >= len(FIGURES) + len(TABLES)
        missing = [t for t in titles if " ".join(html.unescape(t).split()) not in text]
        assert missing == [], missing
