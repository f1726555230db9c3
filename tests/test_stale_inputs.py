"""An artefact whose recorded inputs changed since it was made is stale: a warning, or with
--strict an error and nothing written."""
from __future__ import annotations

import shutil
from pathlib import Path

from ruamel.yaml import YAML

from tests.helpers import pkmctl as run

ROOT = Path(__file__).resolve().parents[1]
def test_regenerated_trajectory_makes_the_simulation_stale(tmp_path):
    shutil.copy(ROOT / "configs/machines/palida.yaml", tmp_path / "palida.yaml")
    yaml = YAML(typ="safe", pure=True)
    circle = {"kind": "circle", "centre": [0.0, 0.0, 0.65], "radius": 0.05, "path_speed": 0.1, "laps": 1,
              "ramp_time": 0.3}
    yaml.dump({"machine": "palida.yaml", "trajectory": circle}, tmp_path / "traj.yaml")
    yaml.dump({"machine": "palida.yaml", "trajectory": "traj.h5", "seed": 1}, tmp_path / "sim.yaml")
    assert run(tmp_path, "design-trajectory", "traj.yaml", "-o", "traj.h5").returncode == 0
    assert run(tmp_path, "simulate", "sim.yaml", "-o", "meas.h5").returncode == 0
    # A measurement artefact as the input of another run: fine while its trajectory is unchanged.
    yaml.dump({"machine": "palida.yaml", "measurements": [{"measurement": "meas.h5", "trajectory": "traj.h5"}],
               "derivatives": {"route": "zero_phase"}}, tmp_path / "id.yaml")
    fresh = run(tmp_path, "identify", "id.yaml", "-o", "p.h5", "--strict")
    assert "warning" not in fresh.stderr
    # Regenerate the trajectory with another radius: the measurement was made from the old one.
    circle["radius"] = 0.06
    yaml.dump({"machine": "palida.yaml", "trajectory": circle}, tmp_path / "traj.yaml")
    assert run(tmp_path, "design-trajectory", "traj.yaml", "-o", "traj.h5").returncode == 0
    before = (tmp_path / "p.h5").read_bytes() if (tmp_path / "p.h5").exists() else None
    strict = run(tmp_path, "identify", "id.yaml", "-o", "p.h5", "--strict")
    assert strict.returncode == 1, strict.stderr
    assert "stale input" in strict.stderr and "meas.h5: input traj.h5 changed" in strict.stderr
    assert "Traceback" not in strict.stderr
    after = (tmp_path / "p.h5").read_bytes() if (tmp_path / "p.h5").exists() else None
    assert after == before
    lenient = run(tmp_path, "identify", "id.yaml", "-o", "p2.h5")
    assert "warning: meas.h5: input traj.h5 changed since this artefact was made" in lenient.stderr
