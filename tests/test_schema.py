"""The committed JSON Schemas of the configs are those the code generates."""
from pathlib import Path

import pytest

from pkmctl.config import STAGE_CONFIGS
from pkmctl.configio import json_schema_text

SCHEMA_DIR = Path(__file__).resolve().parents[1] / "configs" / "schema"


@pytest.mark.parametrize("name", sorted(STAGE_CONFIGS))
def test_committed_schema_is_current(name):
    committed = SCHEMA_DIR / f"{name}.schema.json"
    assert committed.is_file(), f"{committed} is missing: run `pkmctl schema configs/schema`"
    assert committed.read_text(encoding="utf-8") == json_schema_text(STAGE_CONFIGS[name]), (
        f"{committed} is stale: run `pkmctl schema configs/schema` and commit the result")


def test_no_stray_schema_files():
    expected = {f"{name}.schema.json" for name in STAGE_CONFIGS}
    assert {p.name for p in SCHEMA_DIR.glob("*.schema.json")} == expected


def test_schemas_are_written_all_or_none(tmp_path):
    """A folder where one schema cannot be written (a folder in its place): exit 1, one line naming
    it, none of the other schemas written."""
    import subprocess
    import sys

    (tmp_path / "machine.schema.json").mkdir()
    result = subprocess.run([str(Path(sys.executable).parent / "pkmctl"), "schema", str(tmp_path)],
                            capture_output=True, text=True)
    err = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 1 and len(err) == 1 and "machine.schema.json" in err[0], result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["machine.schema.json"]
