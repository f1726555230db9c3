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
