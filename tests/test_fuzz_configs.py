"""Property-based and fuzz tests of `load_config` for every config model, driven by the committed
JSON Schemas (configs/schema/*.schema.json).

A small strategy written here turns a schema into VALID documents (objects with properties and
required keys, enums, consts, numeric bounds, arrays with min/max items and prefixItems, anyOf,
oneOf with a discriminator, $ref/$defs), with a few fix-ups for the checks a JSON Schema cannot say
(inertia positive definite with the triangle inequality, the home pose inside the stroke, ordered
intervals, Fourier coefficients of shape (6, n) below Nyquist, one feedforward). Those documents are
mutated into INVALID ones (a required key dropped, an unknown key added, a value of the wrong type,
a number out of range, an array of the wrong length, a string too short or too long) and into
HOSTILE ones whose validity depends on the place (10 000-character strings, control characters,
unicode, YAML special values `.nan`, `.inf`, `~`, tags, anchors and aliases).

Each document is dumped as YAML into a file and loaded with `load_config(path, model)`: a valid one
must load; any other must load or raise PkmConfigError, never another exception, and every message
line must start with `FILE:LINE:COL: ` (or `command line`), be at most MAX_LINE characters long, and
name a line of the file. Raw text is fuzzed too (random bytes, truncated or punctuated YAML, deep
nesting, an alias bomb): PkmConfigError only. Then 20 generated invalid configs go through the real
`pkmctl design-trajectory` and `pkmctl simulate`: exit code 2, located stderr, no traceback, no
output file.

Everything is deterministic (`derandomize=True`); the file runs in well under a minute.
"""
from __future__ import annotations

import copy
import math
import itertools
import json
import re
import unicodedata
import subprocess
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from ruamel.yaml import YAML

from pkmctl.config import STAGE_CONFIGS, GeometryConfig
from pkmctl.configio import load_config
from pkmctl.errors import PkmConfigError
from pkmctl.machine.kinematics import strut_lengths
from pkmctl.machine.model import joint_points
from tests.helpers import PKMCTL, SERVED

REPO = Path(__file__).resolve().parents[1]
SCHEMA_DIR = REPO / "configs" / "schema"
MAX_LINE = 400
NAMES = sorted(STAGE_CONFIGS)


def committed_schema(name: str) -> dict:
    """The committed JSON Schema of `name` (test_schema.py checks it is current); the model's own
    while a new config's schema is not committed yet."""
    path = SCHEMA_DIR / f"{name}.schema.json"
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else STAGE_CONFIGS[name].model_json_schema()


SCHEMAS: dict[str, dict] = {name: committed_schema(name) for name in NAMES}
BIG = 1e6  # magnitude cap of generated numbers (the schema's unbounded sides)
BIG_INT = 10**9
# Examples per model: the machine preset is ten times the size of a stage config.
VALID_EXAMPLES = {"machine": 30}
# examples per mutation category; more where a tagged union (a machine's actuator, an ilc-design's law)
# holds most of the collections, whose mutants are skipped here
INVALID_EXAMPLES = {"machine": 20, "ilc-design": 40}

FUZZ = settings(derandomize=True, database=None, deadline=None, max_examples=60,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])


# --- schema -> strategy of valid documents --------------------------------------------------------------


def deref(node: dict, root: dict) -> tuple[dict, str | None]:
    """`node` with its `$ref` followed (one level of $defs, as pydantic writes them) and the def name;
    `true` (any value) as the empty schema."""
    if node is True:
        return {}, None
    name = None
    while "$ref" in node:
        name = node["$ref"].rsplit("/", 1)[-1]
        extra = {k: v for k, v in node.items() if k != "$ref"}
        node = {**root["$defs"][name], **{k: v for k, v in extra.items() if k not in ("default", "description")}}
    return node, name


def number_strategy(node: dict, integer: bool) -> st.SearchStrategy:
    lo, lo_open = node.get("minimum"), False
    if "exclusiveMinimum" in node:
        lo, lo_open = node["exclusiveMinimum"], True
    hi, hi_open = node.get("maximum"), False
    if "exclusiveMaximum" in node:
        hi, hi_open = node["exclusiveMaximum"], True
    if integer:
        low = -BIG_INT if lo is None else int(lo) + (1 if lo_open else 0)
        high = BIG_INT if hi is None else int(hi) - (1 if hi_open else 0)
        return st.integers(low, high)
    low = -BIG if lo is None else lo
    high = BIG if hi is None else hi
    floats = st.floats(low, high, exclude_min=lo_open, exclude_max=hi_open, allow_nan=False,
                       allow_infinity=False, allow_subnormal=False)
    s_low, s_high = max(low, -1.0), min(high, 1.0)
    small = st.floats(s_low, s_high, exclude_min=lo_open and s_low == low, exclude_max=hi_open and s_high == high,
                      allow_nan=False, allow_subnormal=False) if s_low < s_high else floats
    int_lo = math.floor(low) + 1 if lo_open else math.ceil(low)
    int_hi = math.ceil(high) - 1 if hi_open else math.floor(high)
    options = [floats, small]
    if int_lo <= int_hi:
        options.append(st.integers(int(int_lo), int(int_hi)))  # YAML ints for float fields
    return st.one_of(options)


def string_strategy(node: dict) -> st.SearchStrategy:
    low, high = node.get("minLength", 0), min(node.get("maxLength", 40), 40)
    if "pattern" in node:
        longest = node.get("maxLength", 10**9)
        return st.from_regex(node["pattern"], fullmatch=True).filter(lambda s: low <= len(s) <= longest)
    # printable text from any script (control characters and hostile strings come with the mutations)
    return st.text(st.characters(codec="utf-8", categories=("L", "N", "P", "S", "Zs")), min_size=low, max_size=high)


def from_schema(node: dict, root: dict, name: str | None = None) -> st.SearchStrategy:
    """Valid values of the schema `node` (within `root`'s $defs); `name` is the def it came from."""
    if node is True or not node:  # any value (a sweep's point values): the plain YAML scalars
        return st.one_of(st.booleans(), st.integers(-BIG_INT, BIG_INT), st.floats(-BIG, BIG, allow_subnormal=False),
                         string_strategy({}))
    node, ref = deref(node, root)
    name = ref or name
    if "const" in node:
        return st.just(node["const"])
    if "enum" in node:
        return st.sampled_from(node["enum"])
    for key in ("oneOf", "anyOf"):
        if key in node:
            return st.one_of([from_schema(branch, root) for branch in node[key]])
    kind = node.get("type")
    if kind == "object":
        if "properties" in node:
            return object_strategy(node, root, name)
        names = node.get("propertyNames", {}).get("enum", ["k"])
        values = from_schema(node.get("additionalProperties", {"type": "boolean"}), root)
        return st.dictionaries(st.sampled_from(names), values, max_size=len(names))
    if kind == "array":
        if "prefixItems" in node:
            return st.tuples(*(from_schema(item, root) for item in node["prefixItems"])).map(list)
        low = node.get("minItems", 0)
        high = node.get("maxItems", low + 3)
        return st.lists(from_schema(node.get("items", {"type": "number"}), root), min_size=low, max_size=high)
    if kind in ("number", "integer"):
        return number_strategy(node, kind == "integer")
    if kind == "string":
        return string_strategy(node)
    if kind == "boolean":
        return st.booleans()
    if kind == "null":
        return st.none()
    raise AssertionError(f"schema node not handled by this strategy: {node}")


def object_strategy(node: dict, root: dict, name: str | None) -> st.SearchStrategy:
    properties = node["properties"]
    required = set(node.get("required", []))

    @st.composite
    def build(draw):
        value = {}
        for key, sub in properties.items():
            if key in required or "const" in deref(sub, root)[0] or draw(st.booleans()):
                value[key] = draw(from_schema(sub, root))
        fix = FIXUPS.get(name or node.get("title", ""))
        return fix(draw, value) if fix else value

    return build()


# --- fix-ups for what a JSON Schema cannot say ------------------------------------------------------------


def _inertia(draw, value: dict) -> dict:
    if "inertia" in value:
        moments = draw(st.lists(st.floats(0.5, 1.0), min_size=3, max_size=3))
        scale = draw(st.floats(1e-4, 10.0))
        value["inertia"] = [[scale * moments[i] if i == j else 0.0 for j in range(3)] for i in range(3)]
    return value


def _intervals(draw, value: dict) -> dict:
    for key in ("x", "y", "z"):
        if key in value:
            lo, hi = sorted(value[key])
            value[key] = [lo, hi if hi > lo else lo + 1.0]
    return value


def _sized(draw, value: dict) -> dict:
    """A trajectory that fits in the sample budget: at most 8 laps or periods, each timed part and
    each lap or period at most 1/80 of MAX_SAMPLES samples, a sample time of at least 0.1 ms."""
    from pkmctl.trajectory.spec import MAX_SAMPLES

    if "sample_time" in value:
        value["sample_time"] = max(value["sample_time"], 1e-4)
    part = MAX_SAMPLES * value.get("sample_time", 0.001) / 80
    for key in ("rest_before", "rest_after", "ramp_time", "edge_time", "dwell_time", "fade_time"):
        if key in value:
            value[key] = min(value[key], part)
    for key in ("laps", "periods"):
        if key in value:
            value[key] = min(value[key], 8)
    if "radius" in value:
        value["radius"] = min(value["radius"], 1.0)
        value["path_speed"] = max(value["path_speed"], 2 * math.pi * value["radius"] / part)
    if "fundamental_hz" in value:
        value["fundamental_hz"] = max(value["fundamental_hz"], 1.0 / part)
    return value


def _fourier(draw, value: dict) -> dict:
    value = _sized(draw, value)
    n = draw(st.integers(1, 3))
    coefficient = st.floats(-0.1, 0.1, allow_subnormal=False)
    value["a"], value["b"] = ([draw(st.lists(coefficient, min_size=n, max_size=n)) for _ in range(6)]
                              for _ in range(2))
    sample_time = value.get("sample_time", 0.001)
    if not n * value["fundamental_hz"] < 0.5 / sample_time:
        value["fundamental_hz"] = 0.2 / (sample_time * n)
    return value


def _sine_sweep(draw, value: dict) -> dict:
    """A sweep that fits its fades, stays below the Nyquist frequency and moves some coordinate."""
    value = _sized(draw, value)
    nyquist = 0.5 / value.get("sample_time", 0.001)
    for key in ("start_hz", "stop_hz"):
        value[key] = min(value[key], 0.4 * nyquist)
    value["sweep_time"] = min(max(value["sweep_time"], 2 * value["fade_time"]), 4 * value["fade_time"])
    if not any(value["peak_to_peak"]):
        value["peak_to_peak"][draw(st.integers(0, 5))] = 0.01
    return value


def _road(draw, value: dict) -> dict:
    """A road profile with a line in its band, below the Nyquist frequency, in the sample budget, moving
    some coordinate."""
    from pkmctl.trajectory.spec import MAX_SAMPLES

    value = _sized(draw, value)
    sample_time = value.get("sample_time", 0.001)
    low, high = sorted(value.get("band_hz", [1.0, 50.0]))
    high = min(max(high, 1.0), 0.4 * 0.5 / sample_time)
    value["band_hz"] = [min(low, 0.5 * high), high]
    value["period_s"] = min(max(value.get("period_s", 1.0), 2.0 / high), MAX_SAMPLES * sample_time / 80)
    if not any(value["psd"]):
        value["psd"][draw(st.integers(0, 5))] = 1.0
    return value


def _drive_file(draw, value: dict) -> dict:
    value["gain_after"] = min(value.get("gain_after", 0.3), value.get("gain", 0.8))
    return value


def _hydraulic(draw, value: dict) -> dict:
    """A thinner rod than the bore; vapour < return < supply pressure."""
    value["rod"] = min(value["rod"], 0.5 * value["bore"])
    vapour = value.get("vapour_pressure", 6.3e3)
    value["return_pressure"] = max(value["return_pressure"], 2 * vapour)
    value["supply_pressure"] = max(value["supply_pressure"], 2 * value["return_pressure"])
    return value


def _logged_excitation(draw, value: dict) -> dict:
    lo, hi = sorted(value["window_s"])
    value["window_s"] = [lo, hi if hi > lo else lo + 1.0]
    return value


def _one_description(draw, value: dict) -> dict:
    """A measurement with its trajectory artefact or with a logged excitation, not both."""
    if value.get("trajectory") is not None and value.get("excitation") is not None:
        value[draw(st.sampled_from(["trajectory", "excitation"]))] = None
    return value


def _one_feedforward(draw, value: dict) -> dict:
    """Either a feedforward artefact or the nominal feedforward (whose default may be true)."""
    if value.get("feedforward") is not None:
        value["nominal_feedforward"] = False
    return value


def _ilc(draw, value: dict) -> dict:
    """One feedforward; a measurement around another trajectory only with the nominal one; learning
    frozen before the last trial."""
    value = _one_feedforward(draw, value)
    if (value.get("measurement") or {}).get("trajectory") is not None and value.get("feedforward") is not None:
        value["feedforward"] = None
    if value.get("freeze_after") is not None:
        value["freeze_after"] = min(value["freeze_after"], value.get("trials", 20) - 1)
    return value


def _sweep_points(draw, value: dict) -> dict:
    """At least one of grid, zip, seeds; the zip lists all of one length."""
    if not value.get("grid") and not value.get("zip") and value.get("seeds") is None:
        value["grid"] = {"a.b": [1]}
    if value.get("zip"):
        length = min(len(v) for v in value["zip"].values())
        value["zip"] = {k: v[:length] for k, v in value["zip"].items()}
    return value


def _sweep(draw, value: dict) -> dict:
    """Stages named once each."""
    for k, stage in enumerate(value["stages"]):
        stage["name"] = f"{stage['name'][:30]}{k}"
    return value


def _machine(draw, value: dict) -> dict:
    """The home pose above the base, the stroke around its strut lengths, com_from_tip inside it."""
    geometry = value["geometry"]
    geometry["home_pose"][2] = abs(geometry["home_pose"][2]) + 0.1
    g = GeometryConfig(**geometry)
    base, plat = joint_points(g.base_radius, g.base_pair_centres_deg, g.base_pair_spread_deg, g.platform_radius,
                              g.platform_pair_centres_deg, g.platform_pair_spread_deg)
    lengths = strut_lengths(np.asarray(geometry["home_pose"], dtype=float)[None, :], base, plat)[0]
    low = float(lengths.min()) * draw(st.floats(0.5, 0.99))
    high = float(lengths.max()) * draw(st.floats(1.01, 2.0))
    value["limits"]["stroke"] = [low, high]
    value["slider"]["com_from_tip"] = min(value["slider"]["com_from_tip"], low)
    # the controller of the actuators' kind: PD for direct drives, the decoupled one for cylinders
    hydraulic = (value.get("actuator") or {}).get("kind") == "hydraulic"
    controller = value["controller"]
    keep, drop = ("decoupled", "pd") if hydraulic else ("pd", "decoupled")
    controller.pop(drop, None)
    if controller.get(keep) is None:
        controller[keep] = {} if hydraulic else {"kp": 1.0, "kd": 0.0, "derivative_cutoff_hz": 100.0}
    if hydraulic and value["sensors"].get("pressure_noise_rms") is None:
        value["sensors"]["pressure_noise_rms"] = 1.0e4
    return value


FIXUPS = {
    "PlatformConfig": _inertia, "StatorConfig": _inertia, "SliderConfig": _inertia,
    "WorkspaceBox": _intervals, "FourierSpec": _fourier, "MachinePreset": _machine,
    "CircleSpec": _sized, "SquareSpec": _sized, "ExcitationSpec": _sized,
    "SimulateConfig": _one_feedforward, "IlcConfig": _ilc,
    "LoggedExcitation": _logged_excitation, "MeasurementInput": _one_description,
    "SweepPoints": _sweep_points, "SweepConfig": _sweep,
    "SineSweepSpec": _sine_sweep, "HydraulicConfig": _hydraulic, "SpecimenConfig": _inertia,
    "RoadSpec": _road, "DriveFileLaw": _drive_file,
}


def valid_documents(name: str) -> st.SearchStrategy:
    return from_schema(SCHEMAS[name], SCHEMAS[name], SCHEMAS[name]["title"])


# --- walking a document alongside its schema --------------------------------------------------------------


@dataclass
class Site:
    """A place in a document: its path, value, schema node (refs followed, union branch chosen)."""

    path: tuple
    value: Any
    node: dict
    union: dict | None = None  # the oneOf/anyOf node the value's branch was chosen from


def _matches(value: Any, node: dict, root: dict) -> bool:
    node, _ = deref(node, root)
    kind = node.get("type")
    if "const" in node:
        return value == node["const"]
    if kind == "null":
        return value is None
    if kind == "string":
        return isinstance(value, str)
    if kind == "boolean":
        return isinstance(value, bool)
    if kind == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if kind == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind == "array":
        return isinstance(value, list)
    if kind == "object":
        if not isinstance(value, dict):
            return False
        kinds = node.get("properties", {}).get("kind", {})
        return "const" not in kinds or value.get("kind", kinds["const"]) == kinds["const"]
    return True


def sites(value: Any, node: dict, root: dict, path: tuple = ()) -> list[Site]:
    node, _ = deref(node, root)
    union = None
    for key in ("oneOf", "anyOf"):
        if key in node:
            union = node
            node = deref(next(b for b in node[key] if _matches(value, b, root)), root)[0]
    found = [Site(path, value, node, union)]
    if isinstance(value, dict):
        properties = node.get("properties", {})
        for key, sub in value.items():
            child = properties.get(key) or node.get("additionalProperties") or {}
            found += sites(sub, child, root, (*path, key))
    elif isinstance(value, list):
        prefix = node.get("prefixItems")
        for i, sub in enumerate(value):
            child = prefix[i] if prefix and i < len(prefix) else node.get("items", {})
            found += sites(sub, child, root, (*path, i))
    return found


def get(doc: Any, path: tuple) -> Any:
    for part in path:
        doc = doc[part]
    return doc


def put(doc: Any, path: tuple, value: Any) -> Any:
    """`doc` with the value at `path` replaced (a new top level when path is empty)."""
    if not path:
        return value
    get(doc, path[:-1])[path[-1]] = value
    return doc


# --- mutations --------------------------------------------------------------------------------------------

# Hostile strings: none of them parses as a number, a bool or a null (each holds a letter that cannot).
HOSTILE_STRINGS = [
    "q" * 10_000,                                   # long
    "x" + "\x00\x01\x07\x08\x1b[31m\x7f" + "z",    # control characters and an ANSI escape
    "line one\nline two\rline three",               # newlines
    "tab\there\x0bvt\x0cff",
    "\u202eevil-rtl\u200b\ufeffbom",                # bidi override, zero-width, BOM
    "\U0001F600 emoji \u00e9\u00e8 \u4e2d\u6587 \u0391\u03b2",  # astral and other scripts
    "q" * 5000 + "\n" + "\x00" * 100 + "Z" * 5000,  # long with control characters
    "k\x85next\u2028sep\u2029para",                 # unicode line separators
    "\\u0041 %s {0} ${HOME} `rm` 'quote' \"dq\"",   # escapes and format directives
    "--- !!python/object:os.system ls",             # looks like YAML
]
HOSTILE_KEYS = ["bogus", "k" * 10_000, "ke\x00y", "ke\ny", "\u202ekey", "\U0001F511", "two words",
                "x" * 61, "name\x1b[2J"]
# Raw YAML put in place of a value; the result may be valid or not, depending on the place.
RAW_TOKENS = [".nan", ".NaN", ".inf", "-.inf", "+.inf", ".INF", "~", "null", "Null", "", "0x1F", "0o17",
              "1_000", "1e400", "-0.0", "2001-12-14", "2001-12-14t21:59:43.10-05:00", "!!binary aGVsbG8=",
              "!!str 12", "!!float 1", "!!int '7'", "!unknown tag", "!!python/object:os.system ls",
              "*undefined_alias", "&lonely_anchor 3", "[1, 2", "{a: 1", "'unterminated", "\"bad \\q escape\"",
              "| \n  literal", "? complex\n: key", "@reserved", "`backtick", "%YAML 1.2", "- 1", "a: b: c"]


@dataclass
class Mutant:
    doc: Any
    invalid: bool  # True: load_config must refuse it
    what: str
    raw: dict[str, str] = field(default_factory=dict)  # sentinel -> raw YAML put in its place
    tagged_kind: bool = False  # a hostile string in a discriminator tag


def _types(node: dict, union: dict | None, root: dict) -> set[str]:
    branches = [deref(b, root)[0] for b in union.get("oneOf", union.get("anyOf", []))] if union else [node]
    kinds = set()
    for branch in branches:
        if "const" in branch or "enum" in branch:
            kinds.add("enum")
        kind = branch.get("type")
        if kind == "integer":
            kinds.add("integer")
        elif kind == "number":
            kinds |= {"number", "integer"}
        elif kind:
            kinds.add(kind)
    return kinds


WRONG = {"string": ["x-not-a-number", "yes-no"], "array": [[1, "x"], []], "object": [{"x": 1}],
         "number": [2.5, -7.25], "integer": [7, -3]}


CATEGORIES = ("drop_required", "drop_tag", "unknown_key", "wrong_type", "out_of_range", "hostile_string",
              "raw_token", "alias")
INVALID_CATEGORIES = {"drop_required", "drop_tag", "unknown_key", "wrong_type", "out_of_range"}


def mutations(doc: Any, name: str, category: str) -> st.SearchStrategy:
    """Mutants of the valid `doc` of `category` (None where the document has no place for one)."""
    root = SCHEMAS[name]
    all_sites = sites(doc, root, root)

    def clone() -> Any:
        return copy.deepcopy(doc)

    options: dict[str, st.SearchStrategy] = {}

    # a required key dropped
    dropped = [(s, key) for s in all_sites if isinstance(s.value, dict) for key in s.node.get("required", [])
               if key in s.value]
    if dropped:
        options["drop_required"] = (st.sampled_from(dropped).map(
            lambda item: Mutant(_without(clone(), item[0].path, item[1]), True, f"drop {item[0].path + (item[1],)}")))

    # the discriminator dropped
    tagged = [s for s in all_sites if s.union and "discriminator" in s.union and isinstance(s.value, dict)
              and "kind" in s.value]
    if tagged:
        options["drop_tag"] = (st.sampled_from(tagged).map(
            lambda s: Mutant(_without(clone(), s.path, "kind"), True, f"drop {s.path + ('kind',)}")))

    # an unknown key
    closed = [s for s in all_sites if isinstance(s.value, dict)
              and (s.node.get("additionalProperties") is False or "propertyNames" in s.node)]
    if closed:
        options["unknown_key"] = (st.tuples(st.sampled_from(closed), st.sampled_from(HOSTILE_KEYS),
                                 st.sampled_from([1, "v", None, [1], {"a": 1}])).map(
            lambda item: Mutant(_with_key(clone(), item[0].path, item[1], item[2]), True,
                                f"unknown key {item[1][:20]!r} at {item[0].path}")))

    # a value of the wrong type (never coercible by pydantic's lax mode)
    typed = []
    for s in all_sites:
        kinds = _types(s.node, s.union, root)
        for kind, values in WRONG.items():
            if not kinds or kind in kinds:
                continue
            if "enum" in kinds and kind == "integer":
                continue  # an int is no enum member here, but keep the cases clear of Literal coercions
            typed += [(s, v) for v in values]
    options["wrong_type"] = (st.sampled_from(typed).map(
        lambda item: Mutant(put(clone(), item[0].path, copy.deepcopy(item[1])), True,
                            f"wrong type {item[1]!r} at {item[0].path}")))

    # out of range: numbers, array lengths, string lengths and patterns
    ranged = []
    for s in all_sites:
        node = s.node
        if node.get("type") in ("number", "integer") and isinstance(s.value, (int, float)):
            for key, bad in (("minimum", lambda b: b - 1), ("exclusiveMinimum", lambda b: b),
                             ("maximum", lambda b: b + 1), ("exclusiveMaximum", lambda b: b)):
                if key in node:
                    ranged.append((s, bad(node[key]), f"{key} {node[key]}"))
            if "minimum" in node or "exclusiveMinimum" in node:
                ranged.append((s, -1e300, "far below"))
            if "maximum" in node or "exclusiveMaximum" in node:
                ranged.append((s, 1e300, "far above"))
        if node.get("type") == "array" and isinstance(s.value, list):
            if node.get("minItems", 0) > 0:
                ranged.append((s, s.value[: node["minItems"] - 1], "too few items"))
            if "maxItems" in node and s.value:
                ranged.append((s, s.value + [s.value[0]] * 3, "too many items"))
        if node.get("type") == "string" and isinstance(s.value, str):
            if node.get("minLength", 0) > 0:
                ranged.append((s, "", "empty"))
            if "maxLength" in node:
                ranged.append((s, "w" * (node["maxLength"] + 1), "one too long"))
                ranged.append((s, "w" * 10_000 if node["maxLength"] < 10_000 else "w" * 100_000, "far too long"))
            if "pattern" in node:
                ranged.append((s, "bad name!", "pattern"))
                ranged.append((s, "x\n", "pattern with a newline"))
    if ranged:
        options["out_of_range"] = (st.sampled_from(ranged).map(
            lambda item: Mutant(put(clone(), item[0].path, copy.deepcopy(item[1])), True,
                                f"out of range ({item[2]}) at {item[0].path}")))

    # hostile strings anywhere: valid where a string of that length is (paths), invalid elsewhere
    def hostile(item):
        s, text = item
        kinds = _types(s.node, s.union, root)
        invalid = bool(kinds) and ("string" not in kinds or "enum" in kinds  # no kinds: any value
                                   or len(text) > s.node.get("maxLength", 10**9) or "pattern" in s.node)
        tagged_kind = s.path[-1:] == ("kind",) and isinstance(get(doc, s.path[:-1]), dict) and "enum" in kinds
        return Mutant(put(clone(), s.path, text), invalid, f"hostile string at {s.path}", tagged_kind=tagged_kind)

    options["hostile_string"] = (st.tuples(st.sampled_from(all_sites), st.sampled_from(HOSTILE_STRINGS)).map(hostile))

    # raw YAML special values in place of a leaf (or of a whole collection)
    def raw(item):
        s, token = item
        sentinel = f"RAWSENTINEL{RAW_TOKENS.index(token)}X"
        return Mutant(put(clone(), s.path, sentinel), False, f"raw {token!r} at {s.path}", {sentinel: token})

    inner = [s for s in all_sites if s.path]
    options["raw_token"] = (st.tuples(st.sampled_from(inner), st.sampled_from(RAW_TOKENS)).map(raw))

    # anchors and aliases: one collection shared by two places (ruamel writes &id001 / *id001)
    collections = [s for s in inner if isinstance(s.value, (dict, list))]
    if len(collections) >= 2:
        def alias(pair):
            a, b = pair
            mutant = clone()
            if b.path[: len(a.path)] == a.path or a.path[: len(b.path)] == b.path:
                return Mutant(mutant, False, "alias (nested, skipped)")
            put(mutant, b.path, get(mutant, a.path))
            return Mutant(mutant, False, f"alias {a.path} -> {b.path}")

        options["alias"] = (st.tuples(st.sampled_from(collections), st.sampled_from(collections)).map(alias))

    return options.get(category, st.none())


def _without(doc: Any, path: tuple, key: str) -> Any:
    del get(doc, path)[key]
    return doc


def _with_key(doc: Any, path: tuple, key: str, value: Any) -> Any:
    get(doc, path)[key] = value
    return doc


def invalid_documents(name: str, category: str | None = None) -> st.SearchStrategy:
    """Mutants of valid documents: of one category, or of any (chosen first, uniformly)."""
    if category is None:
        return st.sampled_from(CATEGORIES).flatmap(lambda c: invalid_documents(name, c)).filter(
            lambda m: m is not None)
    return valid_documents(name).flatmap(lambda doc: mutations(doc, name, category))


# --- YAML files and the checks on load_config -------------------------------------------------------------

_counter = itertools.count()


def dump(doc: Any, raw: dict[str, str] | None = None) -> str:
    yaml = YAML(typ="safe", pure=True)
    yaml.default_flow_style = False
    yaml.allow_unicode = True
    from io import StringIO
    buffer = StringIO()
    yaml.dump(doc, buffer)
    text = buffer.getvalue()
    for sentinel, token in (raw or {}).items():
        text = text.replace(sentinel, token)
    return text


def reload_plain(text: str) -> Any:
    return YAML(typ="safe", pure=True).load(text)


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


def write_config(folder: Path, text: str | bytes) -> Path:
    path = folder / f"c{next(_counter)}.yaml"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


LOCATED = re.compile(r"(?P<line>\d+):(?P<col>\d+): ")


def check_messages(error: PkmConfigError, path: Path, n_lines: int, located_only: bool = True) -> list[str]:
    """Every line of every message: `PATH:LINE:COL: ...` (LINE within the file) or `command line`,
    at most MAX_LINE characters. With `located_only` False a file-level `PATH: ...` line is allowed
    (unreadable text, a YAML reader error)."""
    lines = [line for message in error.messages for line in message.split("\n")]
    assert lines, "PkmConfigError without a message"
    for line in lines:
        assert len(line) <= MAX_LINE, f"message line of {len(line)} characters: {line[:300]!r}..."
        controls = sorted({c for c in line if unicodedata.category(c) in ("Cc", "Zl", "Zp")})
        assert not controls, f"message line with raw control characters {controls}: {line[:300]!r}"
        if line.startswith("command line"):
            continue
        assert line.startswith(f"{path}:"), f"message line does not start with the file: {line[:300]!r}"
        rest = line[len(str(path)) + 1:]
        located = LOCATED.match(rest)
        if located:
            assert 1 <= int(located["line"]) <= max(n_lines, 1) + 1, f"line out of the file: {line[:300]!r}"
            assert int(located["col"]) >= 1
        else:
            assert not located_only, f"message line without LINE:COL: {line[:300]!r}"
            assert rest.startswith(" "), f"message line without LINE:COL: {line[:300]!r}"
    return lines


def load_checked(folder: Path, text: str | bytes, model, located_only: bool = True):
    """load_config on `text` in a file: the model instance, or the PkmConfigError (its messages
    checked); any other exception fails the test."""
    path = write_config(folder, text)
    n_lines = (text.count(b"\n") if isinstance(text, bytes) else text.count("\n")) + 1
    try:
        result = load_config(path, model)
    except PkmConfigError as error:
        check_messages(error, path, n_lines, located_only)
        return error
    assert isinstance(result, model)
    return result


# --- the property tests -----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_valid_documents_load(folder, name):
    model = STAGE_CONFIGS[name]

    @settings(FUZZ, max_examples=VALID_EXAMPLES.get(name, 40))
    @given(doc=valid_documents(name))
    def run(doc):
        text = dump(doc)
        assert reload_plain(text) == doc, "the YAML dump does not round-trip (a test-side problem)"
        result = load_checked(folder, text, model)
        assert isinstance(result, model), f"a valid {name} config was refused:\n{result}\n---\n{text[:2000]}"

    run()


def has_tag(name: str) -> bool:
    return "discriminator" in json.dumps(SCHEMAS[name])


def applies(name: str, category: str) -> bool:
    """drop_tag needs a discriminated union; alias two collections, as nested models give."""
    if category == "drop_tag":
        return has_tag(name)
    if category == "alias":
        return "$defs" in SCHEMAS[name]
    return True


MUTATION_CASES = [(name, category) for name in NAMES for category in CATEGORIES if applies(name, category)]


@pytest.mark.parametrize("name,category", MUTATION_CASES)
def test_mutated_documents_are_refused_with_located_messages(folder, name, category):
    """Invalid categories must be refused; hostile ones may load (a control character in a path is
    a valid string); either way only PkmConfigError, with located, short, one-line messages."""
    model = STAGE_CONFIGS[name]
    seen = {"tried": 0, "refused": 0}

    @settings(FUZZ, max_examples=INVALID_EXAMPLES.get(name, 10))
    @given(mutant=invalid_documents(name, category))
    def run(mutant):
        if mutant is None or mutant.tagged_kind:
            return  # no place for this mutation; a hostile tag: test_hostile_discriminator_tag_...
        seen["tried"] += 1
        text = dump(mutant.doc, mutant.raw)
        result = load_checked(folder, text, model)
        if mutant.invalid:
            assert isinstance(result, PkmConfigError), f"{mutant.what}: loaded\n---\n{text[:2000]}"
        seen["refused"] += isinstance(result, PkmConfigError)

    run()
    assert seen["tried"] >= 3, seen
    if category in INVALID_CATEGORIES:
        assert seen["refused"] == seen["tried"], seen
    TRIED[(name, category)] = seen


TRIED: dict[tuple[str, str], dict[str, int]] = {}


HOSTILE_TAGS = ["q" * 10_000, "line one\nline two", "x\x1b[2J\x00z"]


@pytest.mark.parametrize("tag", HOSTILE_TAGS, ids=["long", "newline", "control"])
def test_hostile_discriminator_tag_is_echoed_bounded_on_one_line(folder, tag):
    text = dump({"machine": "m.yaml", "trajectory": {"kind": tag, "radius": 1.0}})
    result = load_checked(folder, text, STAGE_CONFIGS["design-trajectory"])
    assert isinstance(result, PkmConfigError)
    assert len(result.messages) == 1 and "\n" not in result.messages[0] and "\x1b" not in result.messages[0]


# --- raw text ---------------------------------------------------------------------------------------------


@given(data=st.binary(max_size=600))
@settings(FUZZ, max_examples=100)
def test_random_bytes_give_only_config_errors(folder, data):
    load_checked(folder, data, STAGE_CONFIGS["simulate"], located_only=False)


PUNCTUATION = list("[]{}:,-?&*!|>'\"%@`#\t\n \\") + ["\x00", "\x07", "\x85", "\u2028", "\ufeff", "\ud7ff",
                                                   "\U0001F600", ": ", "\n  ", "\n- ", "&a ", "*a ", "<<: "]


@pytest.mark.parametrize("name", ["machine", "design-trajectory", "identify"])
def test_truncated_and_punctuated_yaml_gives_only_config_errors(folder, name):
    model = STAGE_CONFIGS[name]

    @settings(FUZZ, max_examples=15 if name == "machine" else 30)
    @given(doc=valid_documents(name), cut=st.floats(0, 1),
           inserts=st.lists(st.tuples(st.floats(0, 1), st.sampled_from(PUNCTUATION)), max_size=4))
    def run(doc, cut, inserts):
        text = dump(doc)
        truncated = text[: int(cut * len(text))]
        load_checked(folder, truncated, model, located_only=False)
        for where, what in inserts:
            at = int(where * len(text))
            text = text[:at] + what + text[at:]
        load_checked(folder, text, model, located_only=False)

    run()


def nested_flow(depth: int) -> str:
    return "machine: " + "[" * depth + "1" + "]" * depth + "\n"


def nested_block(depth: int) -> str:
    return "".join("  " * i + f"k{i}:\n" for i in range(depth)) + "  " * depth + "v\n"


def nested_sequence(depth: int) -> str:
    return "machine:\n" + "".join("  " * i + "-\n" for i in range(depth)) + "  " * depth + "- 1\n"


def alias_bomb(levels: int = 9, width: int = 9) -> str:
    lines = ["a0: &a0 [" + ", ".join(["lol"] * width) + "]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    lines.append(f"machine: *a{levels - 1}")
    return "\n".join(lines) + "\n"


RAW_CASES = {
    **{f"flow_{d}": nested_flow(d) for d in (10, 63, 64, 65, 100, 400)},
    **{f"block_{d}": nested_block(d) for d in (63, 64, 65, 500, 3000)},
    **{f"sequence_{d}": nested_sequence(d) for d in (64, 65, 400, 2000)},
    "alias_bomb": alias_bomb(),
    "alias_bomb_wide": alias_bomb(5, 100),
    "merge_bomb": "b0: &b0 {x: 1}\n" + "".join(f"b{i}: &b{i} {{<<: *b{i - 1}, y{i}: 1}}\n" for i in range(1, 200))
                  + "machine: *b199\n",
    "recursive_alias": "machine: &r [1, *r]\n",
    "recursive_mapping": "machine: &r {a: *r}\n",
    "undefined_alias": "machine: *nothere\n",
    "empty": "",
    "only_comment": "# nothing\n",
    "document_end": "...\n",
    "two_documents": "machine: a\n---\nmachine: b\n",
    "scalar": "just a string\n",
    "list": "- machine\n- trajectory\n",
    "tab_indent": "machine: a\n\ttrajectory: b\n",
    "duplicate": "machine: a\nmachine: b\ntrajectory: t\nseed: 1\n",
    "duplicate_long": "machine: a\n" + "k" * 10_000 + ": 1\n" + "k" * 10_000 + ": 2\n",
    "tag_on_top": "!!python/object:os.system {machine: a}\n",
    "unknown_tag": "machine: !danger a\ntrajectory: t\nseed: 1\n",
    "binary": "machine: !!binary aGVsbG8=\ntrajectory: t\nseed: 1\n",
    "set": "machine: !!set {a, b}\ntrajectory: t\nseed: 1\n",
    "omap_top": "!!omap [machine: a, trajectory: t, seed: 1]\n",
    "complex_key": "? [machine, x]\n: a\ntrajectory: t\nseed: 1\n",
    "mapping_key": "? {a: 1}\n: a\nmachine: m\ntrajectory: t\nseed: 1\n",
    "null_key": "~: a\nmachine: m\ntrajectory: t\nseed: 1\n",
    "bool_key": "true: a\nmachine: m\ntrajectory: t\nseed: 1\n",
    "int_key": "1: a\nmachine: m\ntrajectory: t\nseed: 1\n",
    "nan_key": ".nan: a\nmachine: m\ntrajectory: t\nseed: 1\n",
    "control_raw": "machine: a\x01b\ntrajectory: t\nseed: 1\n",
    "nul_raw": "machine: a\x00b\ntrajectory: t\nseed: 1\n",
    "bom": "\ufeffmachine: m\ntrajectory: t\nseed: 1\n",
    "lone_surrogate_escape": "machine: \"\\ud800\"\ntrajectory: t\nseed: 1\n",
    "long_line": "machine: " + "m" * 100_000 + "\ntrajectory: t\nseed: 1\n",
    "long_unknown_value": "machine: m\ntrajectory: t\nseed: 1\nbogus: " + "v" * 100_000 + "\n",
    "big_int": "machine: m\ntrajectory: t\nseed: " + "9" * 4000 + "\n",  # below Python's 4300 digits
    "huge_hex": "machine: m\ntrajectory: t\nseed: 0x" + "f" * 5000 + "\n",
    "huge_float": "machine: m\ntrajectory: t\nseed: 1\nnoise_level: 1e99999\n",
    "directive": "%YAML 9.9\n---\nmachine: m\n",
    "not_utf8": b"machine: \xff\xfe\ntrajectory: t\nseed: 1\n",
    "utf16": "machine: m\ntrajectory: t\nseed: 1\n".encode("utf-16"),
}


MAY_LOAD = {"binary", "bom", "omap_top", "huge_float", "huge_hex", "big_int"}  # valid simulate configs, oddly written


@pytest.mark.parametrize("case", sorted(RAW_CASES))
def test_raw_text_gives_only_config_errors(folder, case):
    result = load_checked(folder, RAW_CASES[case], STAGE_CONFIGS["simulate"], located_only=False)
    if case not in MAY_LOAD:
        assert isinstance(result, PkmConfigError), f"{case} loaded"


@pytest.mark.parametrize("where", ["seed", "unknown_key"])
def test_integer_beyond_python_digit_limit_is_a_config_error(folder, where):
    big = "9" * 5000
    text = f"machine: m\ntrajectory: t\nseed: {big}\n" if where == "seed" else \
        f"machine: m\ntrajectory: t\nseed: 1\nbogus: [1, {big}]\n"
    result = load_checked(folder, text, STAGE_CONFIGS["simulate"])
    assert isinstance(result, PkmConfigError)


def test_deep_nesting_of_long_keys_gives_a_short_message(folder):
    text = "".join("  " * i + f"{chr(97 + i % 26) * 60}:\n" for i in range(66)) + "  " * 66 + "v\n"
    result = load_checked(folder, text, STAGE_CONFIGS["simulate"])
    assert isinstance(result, PkmConfigError)


def test_alias_bomb_is_stopped_quickly(folder):
    import time
    start = time.perf_counter()
    result = load_checked(folder, alias_bomb(), STAGE_CONFIGS["simulate"], located_only=False)
    assert isinstance(result, PkmConfigError)
    assert "more than" in str(result) and "values" in str(result)
    assert time.perf_counter() - start < 10


def test_missing_file_and_folder_give_config_errors(folder):
    for path in (folder / "nothere.yaml", folder):
        with pytest.raises(PkmConfigError) as info:
            load_config(path, STAGE_CONFIGS["simulate"])
        assert info.value.messages[0].startswith(f"{path}: ")


# --- the real console script ------------------------------------------------------------------------------


def collect_invalid(name: str, count: int) -> list[str]:
    """`count` YAML texts of generated invalid configs that load_config refuses with located lines."""
    texts: list[str] = []

    @settings(FUZZ, max_examples=count * 4)
    @given(mutant=invalid_documents(name))
    def run(mutant):
        if len(texts) >= count or not mutant.invalid or mutant.tagged_kind:
            return
        text = dump(mutant.doc, mutant.raw)
        if text not in texts:
            texts.append(text)

    run()
    assert len(texts) == count
    return texts


def test_cli_refuses_generated_invalid_configs(tmp_path):
    jobs = []
    for stage in ("design-trajectory", "simulate"):
        for i, text in enumerate(collect_invalid(stage, 10)):
            case = tmp_path / f"{stage}-{i}"
            case.mkdir()
            (case / "config.yaml").write_text(text, encoding="utf-8")
            with pytest.raises(PkmConfigError) as info:
                load_config(case / "config.yaml", STAGE_CONFIGS[stage])
            jobs.append((stage, case, text, info.value.messages))
    assert len(jobs) == 20

    def run(job):
        stage, case, _, _ = job
        return subprocess.run([str(PKMCTL), stage, "config.yaml", "-o", "out.h5"], cwd=case, capture_output=True,
                              text=True, env=SERVED, timeout=120)

    with ThreadPoolExecutor(max_workers=4) as pool:
        results = list(pool.map(run, jobs))
    for (stage, case, text, messages), result in zip(jobs, results):
        context = f"{stage} {case.name}: exit {result.returncode}\nstderr:\n{result.stderr[:3000]}\n---\n{text[:1500]}"
        assert result.returncode == 2, context
        assert "Traceback" not in result.stderr, context
        assert result.stdout == "", context
        err = [line for line in result.stderr.splitlines() if line.strip()]
        expected = [m.replace(f"{case / 'config.yaml'}:", "config.yaml:") for m in messages]
        assert err == [line for m in expected for line in m.splitlines() if line.strip()], context
        for line in err:
            assert line.startswith("config.yaml:") and LOCATED.match(line[len("config.yaml:"):]), context
            assert len(line) <= MAX_LINE, context
        assert not (case / "out.h5").exists(), context
        assert sorted(p.name for p in case.iterdir()) == ["config.yaml"], context


# --- valid but extreme values through the console script ----------------------------------------------

EXTREME = {  # simulate config lines after machine and trajectory -> case name
    "seed_2_64": "seed: 18446744073709551616\n",   # valid (ge=0, no upper bound), beyond uint64
    "noise_inf": "seed: 1\nnoise_level: .inf\n",    # infinite: a config error, or a clean divergence
}


@pytest.fixture(scope="module")
def extreme_runs(tmp_path_factory) -> dict[str, tuple[Path, subprocess.CompletedProcess]]:
    """A short circle designed once, then simulated with each EXTREME config, concurrently."""
    folder = tmp_path_factory.mktemp("extreme")
    (folder / "machines").mkdir()
    (folder / "machines" / "palida.yaml").write_bytes((REPO / "configs" / "machines" / "palida.yaml").read_bytes())
    (folder / "circ.yaml").write_text(
        "machine: machines/palida.yaml\ntrajectory:\n  kind: circle\n  centre: [0.0, 0.0, 0.65]\n  radius: 0.02\n"
        "  path_speed: 0.1\n  ramp_time: 0.2\n  rest_before: 0.05\n  rest_after: 0.05\n", encoding="utf-8")
    made = subprocess.run([str(PKMCTL), "design-trajectory", "circ.yaml", "-q", "-o", "circ.h5"], cwd=folder,
                          capture_output=True, text=True, env=SERVED, timeout=120)
    assert made.returncode == 0, made.stderr
    for name, lines in EXTREME.items():
        (folder / f"{name}.yaml").write_text(f"machine: machines/palida.yaml\ntrajectory: circ.h5\n{lines}",
                                             encoding="utf-8")

    def run(name):
        return subprocess.run([str(PKMCTL), "simulate", f"{name}.yaml", "-q", "-o", f"{name}.h5"], cwd=folder,
                              capture_output=True, text=True, env=SERVED, timeout=120)

    with ThreadPoolExecutor(max_workers=2) as pool:
        return {name: (folder, result) for name, result in zip(EXTREME, pool.map(run, EXTREME))}


def assert_one_line_failure(folder: Path, name: str, result: subprocess.CompletedProcess) -> None:
    context = f"exit {result.returncode}\n{result.stderr[-2000:]}"
    assert result.returncode in (1, 2), context
    assert "Traceback" not in result.stderr, context
    assert len([line for line in result.stderr.splitlines() if line.strip()]) == 1, context
    assert not (folder / f"{name}.h5").exists(), context
    assert not list(folder.glob(".*.tmp")), context


def test_cli_infinite_noise_level_fails_cleanly(extreme_runs):
    folder, result = extreme_runs["noise_inf"]
    assert_one_line_failure(folder, "noise_inf", result)
    assert "diverged" in result.stderr or "noise_level" in result.stderr


def test_cli_seed_beyond_uint64_is_refused_cleanly(extreme_runs):
    folder, result = extreme_runs["seed_2_64"]
    assert_one_line_failure(folder, "seed_2_64", result)


# --- huge but well-typed values: nothing absurd is allocated ----------------------------------------------

HUGE_FLOATS = (1.0e12, 1.0e308, -1.0e308, 5e-324)
HUGE_INTS = (10**12, 2**62)


def numeric_sites(doc: Any, name: str) -> list[Site]:
    schema = SCHEMAS[name]
    return [s for s in sites(doc, schema, schema) if s.path and s.node.get("type") in ("number", "integer")
            and not isinstance(s.value, bool)]


def one_site_per_key(found: list[Site]) -> list[Site]:
    """The first and the last site of each key, the elements of a list counting as one key (a
    Fourier trajectory's dozens of amplitudes go one code path: each example tries two of them)."""
    by_key: dict[tuple, list[Site]] = {}
    for site in found:
        by_key.setdefault(tuple("*" if isinstance(step, int) else step for step in site.path), []).append(site)
    return [site for sites in by_key.values() for site in sites[:1] + sites[1:][-1:]]


def trajectory_samples(config) -> float:
    """Samples the loaded design-trajectory config would make (its duration over its sample time)."""
    from pkmctl.config import ExcitationSpec
    from pkmctl.trajectory.tasks import duration

    spec = config.trajectory
    if isinstance(spec, ExcitationSpec):
        length = spec.rest_before + 2 * spec.fade_time + spec.periods / spec.fundamental_hz + spec.rest_after
    else:
        length = duration(spec)
    return length / spec.sample_time


@pytest.mark.parametrize("kind", ["circle", "square", "fourier", "excitation"])
def test_huge_values_in_every_numeric_key_never_size_an_absurd_trajectory(folder, kind):
    """Every numeric key of a valid design-trajectory config, set in turn to each huge value (and
    the tiniest): the config is refused with a located message, or the trajectory it asks for has
    at most MAX_SAMPLES samples; never another exception (an overflow) on the way."""
    from pkmctl.trajectory.spec import MAX_SAMPLES

    model = STAGE_CONFIGS["design-trajectory"]
    seen = {"tried": 0, "refused": 0}

    @settings(FUZZ, max_examples=8)
    @given(doc=valid_documents("design-trajectory").filter(lambda d: d["trajectory"].get("kind", "circle") == kind))
    def run(doc):
        for site in one_site_per_key(numeric_sites(doc, "design-trajectory")):
            values = HUGE_INTS if site.node.get("type") == "integer" else HUGE_FLOATS
            for value in values:
                mutant = put(copy.deepcopy(doc), site.path, value)
                text = dump(mutant)
                result = load_checked(folder, text, model)
                seen["tried"] += 1
                if isinstance(result, PkmConfigError):
                    seen["refused"] += 1
                    continue
                samples = trajectory_samples(result)
                assert samples <= MAX_SAMPLES, f"{site.path} = {value}: {samples:.3g} samples\n{text[:1500]}"

    run()
    assert seen["tried"] >= 20 and seen["refused"] >= seen["tried"] // 4, seen


def design_circle(folder: Path, trajectory: dict, preset: dict | None = None) -> tuple[Path, subprocess.CompletedProcess,
                                                                                  list[str], str]:
    """`pkmctl design-trajectory` on a small circle with `trajectory`'s keys changed, in `folder`
    with the default preset (or `preset`): the config, the result, its stderr lines and a context."""
    preset = preset or YAML(typ="safe", pure=True).load(REPO / "configs/machines/palida.yaml")
    (folder / "palida.yaml").write_text(dump(preset), encoding="utf-8")
    circle = {"kind": "circle", "centre": [0.0, 0.0, 0.65], "radius": 0.02, "path_speed": 0.1, "laps": 1,
              "ramp_time": 0.2, **trajectory}
    config = folder / "c.yaml"
    config.write_text(dump({"machine": "palida.yaml", "trajectory": circle}), encoding="utf-8")
    result = subprocess.run([str(PKMCTL), "design-trajectory", str(config), "-o", str(folder / "t.h5")],
                            capture_output=True, text=True, env=SERVED, timeout=300)
    err = [line for line in result.stderr.splitlines() if line.strip()]
    return config, result, err, f"exit {result.returncode}\n{result.stderr}"


@pytest.mark.parametrize("key,value,needle", [
    ("radius", 1.0e308, "trajectory.radius"),
    ("laps", 1_000_000_000_000, "at most 1000000 samples"),
    ("rest_after", 1.0e12, "at most 1000000 samples"),
    ("ramp_time", 1.0e12, "at most 1000000 samples"),
])
def test_cli_refuses_huge_trajectory_values_before_allocating(tmp_path, key, value, needle):
    """Through the real command: exit 2, one located line, no output, within seconds."""
    config, result, err, context = design_circle(tmp_path, {key: value})
    assert result.returncode == 2 and len(err) == 1 and "Traceback" not in result.stderr, context
    assert err[0].startswith(f"{config}:") and needle in err[0], context
    assert not (tmp_path / "t.h5").exists()


@pytest.mark.parametrize("trajectory,preset_change", [
    ({"centre": [0.0, 0.0, 0.0]}, None),            # the platform in the base plane: a singular pose
    ({"radius": 1e-320}, None),                     # accelerations that overflow
    ({"ramp_time": 1e-320}, None),
    ({}, ("platform", "mass", 1e308)),              # forces that overflow
], ids=["singular", "tiny-radius", "tiny-ramp", "huge-mass"])
def test_cli_refuses_motions_that_cannot_be_computed_in_one_line(tmp_path, trajectory, preset_change):
    """Values of the right type whose motion or forces cannot be computed: exit 1, one line naming
    the first sample, no warning printed, no output."""
    preset = YAML(typ="safe", pure=True).load(REPO / "configs/machines/palida.yaml")
    if preset_change:
        section, key, value = preset_change
        preset[section][key] = value
    _, result, err, context = design_circle(tmp_path, trajectory, preset)
    assert result.returncode == 1 and len(err) == 1 and "Traceback" not in result.stderr, context
    assert "infeasible" in err[0] and "sample" in err[0] and "Warning" not in result.stderr, context
    assert not (tmp_path / "t.h5").exists()
