"""Config loading: located errors, all at once; duplicate keys; overrides; canonical YAML; schemas."""

import json
from pathlib import Path

import pydantic
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pkmctl.artefacts import write_json_schemas
from pkmctl.configio import (
    REPR_LIMIT,
    config_to_canonical_yaml,
    json_schema_text,
    load_config,
    resolve_path,
    sha256_text,
)
from pkmctl.cli import exit_code
from pkmctl.errors import PkmConfigError


class Gain(pydantic.BaseModel, extra="forbid"):
    kp: float = pydantic.Field(gt=0)


class Ilc(pydantic.BaseModel, extra="forbid"):
    learning_gain: float = pydantic.Field(gt=0)
    gains: list[Gain] = []


class Campaign(pydantic.BaseModel, extra="forbid"):
    name: str
    ilc: Ilc
    trajectory: str = "traj.h5"
    verbose: bool = False


def write(tmp_path: Path, text: str, name: str = "c.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def errors_of(path: Path, model=Campaign, **kwargs) -> list[str]:
    with pytest.raises(PkmConfigError) as caught:
        load_config(path, model, **kwargs)
    assert exit_code(caught.value) == 2
    return caught.value.messages


def test_valid_config_loads_as_plain_types(tmp_path):
    path = write(tmp_path, "name: demo\nverbose: &v true\nilc:\n  learning_gain: 0.5\n  gains: [{kp: 2}]\n")
    config = load_config(path, Campaign)
    assert config == Campaign(name="demo", verbose=True, ilc=Ilc(learning_gain=0.5, gains=[Gain(kp=2.0)]))
    assert type(config.verbose) is bool  # an anchored YAML bool is an int subclass in ruamel


def test_misspelled_key_is_located_at_its_key(tmp_path):
    path = write(tmp_path, "name: demo\nilc:\n  learning_gain: 0.5\n  lerning_rate: 3\n")
    assert errors_of(path) == [f"{path}:4:3: ilc.lerning_rate: unknown key (got 3)"]


def test_all_errors_are_reported_at_once_in_file_order(tmp_path):
    path = write(tmp_path, "ilc:\n  gains:\n    - kp: 1\n    - kp: -2\n  learning_gain: -0.5\nname: demo\n")
    assert errors_of(path) == [
        f"{path}:4:7: ilc.gains[1].kp: Input should be greater than 0 (got -2)",
        f"{path}:5:3: ilc.learning_gain: Input should be greater than 0 (got -0.5)",
    ]


def test_missing_key_points_at_its_parent_mapping(tmp_path):
    path = write(tmp_path, "name: demo\nilc:\n  gains: []\n")
    assert errors_of(path) == [f"{path}:2:1: ilc.learning_gain: required key is missing"]


def test_duplicate_key_is_refused_with_its_line(tmp_path):
    path = write(tmp_path, "name: a\nilc:\n  learning_gain: 1\n  learning_gain: 2\n")
    assert errors_of(path) == [f"{path}:4:3: duplicate key 'learning_gain'"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name: [1, 2\nilc: {}\n", ":2:4: YAML syntax error: expected ',' or ']'"),
        ("- name\n- ilc\n", ":1:1: the top level must be a mapping of keys to values, got a list"),
        ("# nothing\n", ":1:1: the config is empty"),
        ("name: !secret x\n", ":1:1: name: unsupported YAML tag '!secret'"),
        ('name: "\\ud800"\n', ":1:1: name: text is not valid Unicode"),
    ],
)
def test_unreadable_yaml_is_a_config_error(tmp_path, text, message):
    path = write(tmp_path, text)
    [error] = errors_of(path)
    assert error.startswith(f"{path}{message}")


def test_missing_file_is_a_config_error(tmp_path):
    assert errors_of(tmp_path / "nope.yaml") == [f"{tmp_path / 'nope.yaml'}: config file not found"]


def test_hostile_value_is_echoed_short_and_on_one_line(tmp_path):
    path = write(tmp_path, f'name: demo\nilc:\n  learning_gain: "\\e[31m{"x" * 5000}"\n')
    [error] = errors_of(path)
    assert error.startswith(f"{path}:3:3: ilc.learning_gain: Input should be a valid number")
    got = error.split("(got ", 1)[1]
    assert len(got) <= REPR_LIMIT + 1 and got.endswith("...)") and "\x1b" not in error


@settings(max_examples=40, deadline=None)
@given(key=st.text(st.characters(exclude_categories=["Cs"]), min_size=1, max_size=200))
def test_any_unknown_key_gives_one_bounded_located_line(tmp_path_factory, key):
    if key in Campaign.model_fields:
        return
    quoted = '"' + "".join(f"\\U{ord(char):08x}" for char in key) + '"'  # YAML escapes, any code point
    path = write(tmp_path_factory.mktemp("k"), f"name: demo\nilc: {{learning_gain: 1}}\n{quoted}: 1\n")
    [error] = errors_of(path)
    assert error.startswith(f"{path}:3:1: ") and error.endswith(": unknown key (got 1)")
    assert "\n" not in error and error.isprintable()
    assert len(error) < len(str(path)) + 2 * REPR_LIMIT + 40


def test_section_and_overrides(tmp_path):
    path = write(tmp_path, "other: 1\nrun:\n  name: demo\n  ilc: {learning_gain: -1}\n")
    config = load_config(path, Campaign, section="run", overrides={"ilc.learning_gain": 2.0})
    assert config.ilc.learning_gain == 2.0
    assert errors_of(path, section="run", overrides={"trajectory": 7}) == [
        "command line: trajectory: Input should be a valid string (got 7)",
        f"{path}:4:9: run.ilc.learning_gain: Input should be greater than 0 (got -1)",
    ]
    assert errors_of(path, section="absent") == [f"{path}:1:1: absent: required section is missing"]


def test_resolve_path_is_relative_to_the_config_folder(tmp_path):
    config = tmp_path / "configs" / "c.yaml"
    assert resolve_path(config, "../campaign/traj.h5") == tmp_path / "campaign" / "traj.h5"
    assert resolve_path(Path("configs/c.yaml"), "traj.h5") == Path("configs/traj.h5")
    assert resolve_path(config, tmp_path / "abs.h5") == tmp_path / "abs.h5"


def test_canonical_yaml_is_sorted_and_deterministic():
    config = Campaign(name="demo", ilc=Ilc(learning_gain=0.5, gains=[Gain(kp=1)]))
    text = config_to_canonical_yaml(config)
    assert text.splitlines()[0] == "ilc:"
    assert [line.split(":")[0] for line in text.splitlines() if not line.startswith(" ")] == sorted(
        ["ilc", "name", "trajectory", "verbose"]
    )
    same = Campaign.model_validate(
        {"verbose": False, "ilc": {"gains": [{"kp": 1.0}], "learning_gain": 0.5}, "name": "demo"}
    )
    assert sha256_text(config_to_canonical_yaml(same)) == sha256_text(text)
    assert len(sha256_text(text)) == 64


def test_json_schemas_are_written_deterministically(tmp_path):
    [path] = write_json_schemas({"campaign": Campaign}, tmp_path)
    assert path == tmp_path / "campaign.schema.json"
    assert path.read_text() == json_schema_text(Campaign) == json_schema_text(Campaign)
    assert json.loads(path.read_text())["additionalProperties"] is False
    assert sorted(p.name for p in tmp_path.iterdir()) == ["campaign.schema.json"]
