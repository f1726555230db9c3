"""HDF5/CSV artefacts: atomic writes, refused NaN, provenance, and readers that refuse bad files."""

import json
import os
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pydantic
import pytest

from pkmctl.artefacts import (
    KIND_VERSIONS,
    Provenance,
    atomic_h5,
    atomic_write_csv,
    check_inputs_current,
    open_artefact,
    read_dataset,
    read_header,
    read_provenance,
    sha256_file,
)
from pkmctl.configio import config_to_canonical_yaml
from pkmctl.errors import PkmInterrupted, PkmUserError


class Settings(pydantic.BaseModel, extra="forbid"):
    duration_s: float = 2.0
    seed: int = 7


ARGV = ["pkmctl", "design-trajectory", "configs/traj.yaml", "-o", "traj.h5"]


def make(path: Path, kind: str = "trajectory", inputs=(), scale: float = 1.0) -> Path:
    provenance = Provenance.from_config(Settings(), seed_entropy=12345, inputs=list(inputs))
    with atomic_h5(path, kind, ARGV, provenance) as out:
        out.dataset("t", np.linspace(0.0, 1.0, 11), "s", long_name="time")
        out.dataset("signals/q", scale * np.ones((11, 6)), "m", long_name="strut positions")
        out.attrs("signals", rate_Hz=10.0)
    return path


def folder_names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_written_artefact_has_header_provenance_and_units(tmp_path):
    path = make(tmp_path / "traj.h5")
    header = read_header(path)
    assert header.kind == "trajectory" and header.schema_version == KIND_VERSIONS["trajectory"]
    assert header.command_line == "pkmctl design-trajectory configs/traj.yaml -o traj.h5"
    assert header.created_by == "pkmctl design-trajectory"
    with open_artefact(path, "trajectory") as f:
        assert f["signals/q"].attrs["units"] == "m" and f["t"].attrs["long_name"] == "time"
        np.testing.assert_array_equal(read_dataset(f, "signals/q", units="m"), np.ones((11, 6)))
        provenance = read_provenance(f)
        assert not any("time" in key or "date" in key for key in f.attrs)
    assert provenance.config_yaml == config_to_canonical_yaml(Settings())
    assert provenance.seed_entropy == "12345" and provenance.inputs == ()
    assert set(provenance.package_versions) >= {"numpy", "scipy", "numba", "h5py", "pydantic"}
    assert folder_names(tmp_path) == ["traj.h5"]


def test_read_dataset_checks_units_and_presence(tmp_path):
    with open_artefact(make(tmp_path / "traj.h5"), "trajectory") as f:
        with pytest.raises(PkmUserError, match=r"dataset 't' has units 's'; expected 'm'"):
            read_dataset(f, "t", units="m")
        with pytest.raises(PkmUserError, match=r"dataset 'nope' is missing"):
            read_dataset(f, "nope")


@pytest.mark.parametrize("error", [RuntimeError("boom"), KeyboardInterrupt(), PkmInterrupted(15)])
def test_failed_write_leaves_the_old_file_and_no_temp_file(tmp_path, error):
    path = make(tmp_path / "traj.h5")
    before = path.read_bytes()
    with pytest.raises(type(error)):
        with atomic_h5(path, "trajectory", ARGV, Provenance.from_config(Settings())) as out:
            out.dataset("t", np.zeros(3), "s")
            raise error
    assert path.read_bytes() == before
    assert folder_names(tmp_path) == ["traj.h5"]


def test_nan_is_refused_and_nothing_is_written(tmp_path):
    data = np.ones(5)
    data[3] = np.nan
    with pytest.raises(PkmUserError, match=r"refusing to write .*out.h5: dataset 'signals/f' has 1 NaN or Inf"):
        with atomic_h5(tmp_path / "out.h5", "measurement", ARGV, Provenance.from_config(Settings())) as out:
            out.dataset("signals/f", data, "N")
    assert folder_names(tmp_path) == []


def test_numeric_dataset_needs_units(tmp_path):
    with pytest.raises(ValueError, match="needs units"):
        with atomic_h5(tmp_path / "out.h5", "measurement", ARGV, Provenance.from_config(Settings())) as out:
            out.dataset("f", np.ones(3), "")
    assert folder_names(tmp_path) == []


def test_unwritable_or_missing_folder_is_a_user_error(tmp_path):
    with pytest.raises(PkmUserError, match=r"cannot write .*out.h5: folder .*absent does not exist"):
        with atomic_h5(tmp_path / "absent" / "out.h5", "measurement", ARGV, Provenance.from_config(Settings())):
            pass
    if os.geteuid() != 0:  # root may write anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        with pytest.raises(PkmUserError, match=r"cannot write .*out.h5: folder .*locked is not writable"):
            make(locked / "out.h5")


def test_not_hdf5_and_truncated_files_are_refused(tmp_path):
    text = tmp_path / "notes.h5"
    text.write_text("not hdf5\n")
    truncated = make(tmp_path / "traj.h5")
    truncated.write_bytes(truncated.read_bytes()[:3000])
    for path in (text, truncated):
        with pytest.raises(PkmUserError, match=r"is not an HDF5 file"):
            with open_artefact(path, "trajectory"):
                pass
    with pytest.raises(PkmUserError, match=r"gone.h5: no such file"):
        with open_artefact(tmp_path / "gone.h5", "trajectory"):
            pass


def test_plain_hdf5_file_is_not_an_artefact(tmp_path):
    path = tmp_path / "plain.h5"
    with h5py.File(path, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(PkmUserError, match=r"plain.h5 is not a pkmctl artefact"):
        with open_artefact(path, "trajectory"):
            pass


def test_wrong_kind_is_refused(tmp_path):
    path = make(tmp_path / "meas.h5", kind="measurement")
    with pytest.raises(PkmUserError) as caught:
        with open_artefact(path, "trajectory"):
            pass
    assert str(caught.value) == f"{path} is a measurement artefact; this command needs a trajectory artefact"
    with open_artefact(path, ("trajectory", "measurement")):
        pass


@pytest.mark.parametrize(
    ("version", "message"),
    [("2.0", "was written with schema 2.0; this pkmctl reads 1.x; upgrade pkmctl"), ("x", "invalid schema version")],
)
def test_unknown_major_version_is_refused_newer_minor_is_read(tmp_path, version, message):
    path = make(tmp_path / "traj.h5")
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = "1.7"
    with open_artefact(path, "trajectory"):
        pass
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = version
    with pytest.raises(PkmUserError, match=message):
        with open_artefact(path, "trajectory"):
            pass


def test_nan_in_a_stored_dataset_is_refused_on_read(tmp_path):
    path = make(tmp_path / "traj.h5")
    with h5py.File(path, "a") as f:
        f["t"][4] = np.inf
    with open_artefact(path, "trajectory") as f:
        with pytest.raises(PkmUserError, match=r"traj.h5: dataset 't' holds NaN or Inf"):
            read_dataset(f, "t")


def test_inputs_are_recorded_and_changes_reported(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    make(Path("traj.h5"))
    make(Path("meas.h5"), kind="measurement", inputs=[Path("traj.h5")])
    with open_artefact(Path("meas.h5"), "measurement") as f:
        [record] = read_provenance(f).inputs
        assert (record.path, record.kind, record.schema_version) == ("traj.h5", "trajectory", "1.0")
        assert record.sha256 == sha256_file(Path("traj.h5"))
        assert check_inputs_current(f) == []
    make(Path("traj.h5"), scale=2.0)
    with open_artefact(Path("meas.h5"), "measurement") as f:
        assert check_inputs_current(f) == ["meas.h5: input traj.h5 changed since this artefact was made"]
    Path("traj.h5").unlink()
    with open_artefact(Path("meas.h5"), "measurement") as f:
        assert check_inputs_current(f) == ["meas.h5: input traj.h5 no longer exists"]


def test_csv_is_atomic_readable_and_refuses_nan(tmp_path):
    path = tmp_path / "params.csv"
    frame = pd.DataFrame({"name": ["m", "c"], "value_SI": [1.25, 1e-17], "trial": [1, 2]})
    atomic_write_csv(path, frame)
    pd.testing.assert_frame_equal(pd.read_csv(path), frame)
    before = path.read_bytes()
    with pytest.raises(PkmUserError, match=r"column 'value_SI' has NaN"):
        atomic_write_csv(path, frame.assign(value_SI=[np.nan, 1.0]))
    assert path.read_bytes() == before and folder_names(tmp_path) == ["params.csv"]


def test_package_versions_are_json_in_the_file(tmp_path):
    with h5py.File(make(tmp_path / "traj.h5"), "r") as f:
        versions = json.loads(f["provenance"].attrs["package_versions"])
    assert versions["numpy"] == np.__version__
