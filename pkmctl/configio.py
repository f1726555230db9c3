"""YAML configs: load keeping line numbers, validate with pydantic, report every error at once.

Each error reads `FILE:LINE:COL: key.path: message (got VALUE)`, LINE and COL 1-based, pointing at
the key of the offending item (at the enclosing mapping for a missing key).
"""

import hashlib
import io
import json
import os
import re
from pathlib import Path
from typing import Any, TypeVar

import pydantic
from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap, CommentedSeq, TaggedScalar
from ruamel.yaml.constructor import DuplicateKeyError
from ruamel.yaml.error import MarkedYAMLError, YAMLError
from ruamel.yaml.scalarbool import ScalarBoolean

from pkmctl.errors import PkmConfigError
from pkmctl.run_files import note_input

M = TypeVar("M", bound=pydantic.BaseModel)

MAX_NODES = 100_000  # far above any real config; stops alias bombs before pydantic sees them
MAX_DEPTH = 64
MAX_INT_BITS = 1024  # far beyond any real setting; printing such a number is not even possible
REPR_LIMIT = 60
_MESSAGES = {"missing": "required key is missing", "extra_forbidden": "unknown key"}
_Loc = tuple[str | int, ...]


def load_config(
    path: Path,
    model: type[M],
    section: str | None = None,
    overrides: dict[str, Any] | None = None,
    origins: dict[str, str] | None = None,
) -> M:
    """Load the YAML file `path` (or its top-level `section`) and validate it as `model`.

    `overrides` maps dotted keys relative to the validated mapping (`"input.trajectory"`,
    `"measurements[0].measurement"`) to values that replace the file's, applied parents first;
    their errors are located as `origins[key]` (a sweep's `FILE:LINE:COL`), else `command line`.
    Raises PkmConfigError with every problem found.
    """
    path = Path(path)
    tree = _read_yaml(path)
    prefix: _Loc = ()
    if section is not None:
        if section not in tree:
            raise PkmConfigError(f"{path}:{tree.lc.line + 1}:{tree.lc.col + 1}: {section}: required section is missing")
        prefix = (section,)
    data = _plain(tree, str(path))
    for key in prefix:
        data = data[key]
    if not isinstance(data, dict):
        line, col = _position(tree, prefix)
        raise PkmConfigError(f"{path}:{line}:{col}: {section}: must be a mapping of keys to values")
    overridden = _apply_overrides(data, overrides or {}, origins or {})
    try:
        return model.model_validate(data)
    except pydantic.ValidationError as err:
        raise PkmConfigError(_located_errors(err, tree, prefix, str(path), overridden, origins or {})) from None


def dotted_loc(key: str) -> _Loc:
    """`"measurements[0].trajectory"` -> `("measurements", 0, "trajectory")`."""
    return tuple(int(part[1:-1]) if part.startswith("[") else part for part in re.findall(r"[^.\[\]]+|\[\d+\]", key))


def locate(config_path: Path, key: str) -> str:
    """`FILE:LINE:COL` of the dotted `key` (`measurements[0].trajectory`) in a config that loaded
    before, for errors found after validation (a missing input, an input of the wrong form)."""
    return locate_loc(config_path, dotted_loc(key))


def locate_loc(config_path: Path, loc: _Loc) -> str:
    """`FILE:LINE:COL` of the key path `loc` (its parts as written: a sweep's key `learn.seed` is
    one part) in a config that loaded before."""
    try:
        line, col = _position(_read_yaml(Path(config_path)), tuple(loc))
    except PkmConfigError:
        return str(config_path)
    return f"{config_path}:{line}:{col}"


def resolve_path(config_path: Path, value: str | os.PathLike) -> Path:
    """A path written in a config, taken relative to the config file's folder (absolute stays)."""
    candidate = Path(value).expanduser()
    if candidate.is_absolute():
        return candidate
    return Path(os.path.normpath(Path(config_path).parent / candidate))


def config_to_canonical_yaml(instance: pydantic.BaseModel) -> str:
    """The validated config as YAML with sorted keys and defaults filled in (for provenance)."""
    yaml = YAML(typ="safe", pure=True)
    yaml.default_flow_style = False
    yaml.sort_base_mapping_type_on_output = True
    yaml.width = 4096
    buffer = io.StringIO()
    yaml.dump(instance.model_dump(mode="json"), buffer)
    return buffer.getvalue()


def sha256_text(text: str) -> str:
    """Hex sha256 of the UTF-8 bytes of `text`."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def json_schema_text(model: type[pydantic.BaseModel]) -> str:
    """The JSON Schema of `model`, deterministic (sorted keys, indent 2, final newline)."""
    return json.dumps(model.model_json_schema(), sort_keys=True, indent=2) + "\n"


def top_level_value(path: Path, key: str) -> Any:
    """The raw value of the top-level `key` of the YAML config at `path` (None if absent), before any
    validation: e.g. to choose the model that validates it. PkmConfigError for an unreadable file."""
    return _read_yaml(path).get(key)


def _read_yaml(path: Path) -> CommentedMap:
    """Parse `path` with the round-trip loader (line/col kept, duplicate keys refused)."""
    note_input(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PkmConfigError(f"{path}: config file not found") from None
    except IsADirectoryError:
        raise PkmConfigError(f"{path}: is a folder, not a config file") from None
    except UnicodeDecodeError as err:
        raise PkmConfigError(f"{path}: not UTF-8 text (byte {err.start})") from None
    except OSError as err:
        raise PkmConfigError(f"{path}: cannot read config: {err.strerror}") from None
    yaml = YAML(typ="rt")
    yaml.allow_duplicate_keys = False
    try:
        tree = yaml.load(text)
    except DuplicateKeyError as err:
        key = re.match(r'found duplicate key "(.*?)" with value', err.problem or "")
        name = _short(key.group(1)) if key else "?"
        raise PkmConfigError(f"{path}:{_mark(err)}: duplicate key {name}") from None
    except MarkedYAMLError as err:
        raise PkmConfigError(f"{path}:{_mark(err)}: YAML syntax error: {err.problem or err.context}") from None
    except YAMLError as err:
        raise PkmConfigError(f"{path}: YAML error: {_short(str(err))}") from None
    except RecursionError:
        raise PkmConfigError(f"{path}: YAML nested too deeply") from None
    except ValueError as err:  # a scalar the constructor cannot convert (an integer of > 4300 digits)
        raise PkmConfigError(f"{path}:1:1: a value cannot be read: {_short(str(err))}") from None
    if tree is None:
        raise PkmConfigError(f"{path}:1:1: the config is empty")
    if not isinstance(tree, CommentedMap):
        got = "a list" if isinstance(tree, list) else f"the single value {_short(tree)}"
        raise PkmConfigError(f"{path}:1:1: the top level must be a mapping of keys to values, got {got}")
    return tree


def _mark(err: MarkedYAMLError) -> str:
    mark = err.problem_mark or err.context_mark
    return f"{mark.line + 1}:{mark.column + 1}" if mark else "1:1"


def _plain(tree: CommentedMap, where: str) -> dict:
    """Convert ruamel's round-trip nodes to dict/list/str/int/float/bool, refusing tags and alias bombs."""
    count = 0
    ancestors: set[int] = set()

    def fail(loc: _Loc, message: str) -> None:
        line, col = _position(tree, loc)
        raise PkmConfigError(f"{where}:{line}:{col}: {_labelled(loc, message)}")

    def walk(node: Any, loc: _Loc) -> Any:
        nonlocal count
        count += 1
        if count > MAX_NODES:
            fail(loc, f"more than {MAX_NODES} values (aliases expanding without bound?)")
        if len(loc) > MAX_DEPTH:
            fail(loc, f"nested deeper than {MAX_DEPTH} levels")
        if isinstance(node, TaggedScalar):
            fail(loc, f"unsupported YAML tag {_short(str(node.tag))}")
        if isinstance(node, (dict, list)):
            if id(node) in ancestors:
                fail(loc, "recursive alias")
            ancestors.add(id(node))
            if isinstance(node, dict):
                result: Any = {walk(k, (*loc, k)): walk(v, (*loc, k)) for k, v in node.items()}
            else:
                result = [walk(v, (*loc, i)) for i, v in enumerate(node)]
            ancestors.discard(id(node))
            return result
        if isinstance(node, str) and not _is_utf8(node):
            fail(loc, "text is not valid Unicode (a lone surrogate escape)")
        if isinstance(node, ScalarBoolean):  # an anchored bool is an int subclass
            return bool(node)
        if isinstance(node, int) and not isinstance(node, bool) and node.bit_length() > MAX_INT_BITS:
            fail(loc, f"integer too large (more than {MAX_INT_BITS} bits)")
        for kind in (bool, int, float, str):
            if isinstance(node, kind):
                return kind(node)
        return node

    return walk(tree, ())


def _is_utf8(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _apply_overrides(data: dict, overrides: dict[str, Any], origins: dict[str, str]) -> list[tuple[_Loc, str]]:
    """Set each dotted key of `overrides` in `data` (creating mappings; a `[n]` part indexes an
    existing list), shorter keys first so that a whole section is set before keys inside it;
    return (loc, dotted key) of each."""
    locs = []
    for dotted in sorted(overrides, key=lambda k: len(dotted_loc(k))):
        where = origins.get(dotted, "command line")
        *parents, last = dotted_loc(dotted)
        node: Any = data
        for key in parents:
            if isinstance(key, int):
                if not isinstance(node, list) or not 0 <= key < len(node):
                    raise PkmConfigError(f"{where}: {dotted}: [{key}] is not an item of a list in the config")
                node = node[key]
            else:
                if not isinstance(node, dict):
                    raise PkmConfigError(f"{where}: {dotted}: {key} is not a mapping in the config")
                node = node.setdefault(key, {})
        fits = isinstance(node, list) and 0 <= last < len(node) if isinstance(last, int) else isinstance(node, dict)
        if not fits:
            raise PkmConfigError(f"{where}: {dotted}: no such key or list item in the config")
        node[last] = _copy(overrides[dotted])
        locs.append((dotted_loc(dotted), dotted))
    return locs


def _copy(value: Any) -> Any:
    """A copy of a plain YAML value (mappings and lists copied), so overrides never share nodes."""
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    return [_copy(v) for v in value] if isinstance(value, list) else value


def _located_errors(
    err: pydantic.ValidationError, tree: CommentedMap, prefix: _Loc, where: str,
    overridden: list[tuple[_Loc, str]], origins: dict[str, str],
) -> list[str]:
    """One `FILE:LINE:COL: path: message (got VALUE)` line per pydantic error, sorted by position."""
    located = []
    for error in err.errors():
        loc = tuple(error["loc"])
        message = _MESSAGES.get(error["type"], error["msg"].removeprefix("Value error, "))
        if error["type"] != "missing" and not isinstance(error["input"], dict):  # a mapping: too long to echo
            message += f" (got {_short(error['input'])})"
        source = [(rest, dotted) for o, dotted in overridden if (rest := _inside(loc, o)) is not None]
        if source:  # the longest override that holds the error's key
            rest, dotted = min(source, key=lambda item: len(item[0]))
            origin = origins.get(dotted, "command line")
            located.append(((0, 0), f"{origin}: {_labelled((*dotted_loc(dotted), *rest), message)}"))
        else:
            full = (*prefix, *loc)
            position = _position(tree, full)
            located.append((position, f"{where}:{position[0]}:{position[1]}: "
                                      f"{_labelled(_written_loc(tree, full), message)}"))
    return [text for _, text in sorted(located, key=lambda item: item[0])]


def _inside(loc: _Loc, key: _Loc) -> _Loc | None:
    """The rest of the error location `loc` below the key `key`, or None if it is not below it;
    pydantic's union tags (a text part of `loc` not in `key`) may come between key parts."""
    i = 0
    for part in key:
        while i < len(loc) and loc[i] != part and isinstance(loc[i], str) and i > 0:
            i += 1
        if i >= len(loc) or loc[i] != part:
            return None
        i += 1
    return loc[i:]


def _position(tree: CommentedMap, loc: _Loc) -> tuple[int, int]:
    """1-based (line, col) of the deepest key of `loc` present in the YAML tree.

    Loc parts that are not in the tree (a missing key, a pydantic union tag) are skipped.
    """
    node: Any = tree
    line, col = tree.lc.line, tree.lc.col
    for part in loc:
        if isinstance(node, (CommentedMap, CommentedSeq)) and part in (node.lc.data or {}):
            line, col = node.lc.data[part][:2]
            node = node[part]
    return line + 1, col + 1


def _written_loc(tree: CommentedMap, loc: _Loc) -> _Loc:
    """`loc` as the user wrote it: without pydantic's union tags (`circle` in
    `trajectory.circle.radius`) and `[key]` markers; a last part missing from the file is kept."""
    node: Any = tree
    written: list[str | int] = []
    for i, part in enumerate(loc):
        if part == "[key]":
            continue
        present = (isinstance(node, CommentedMap) and part in node) or (
            isinstance(node, CommentedSeq) and isinstance(part, int) and 0 <= part < len(node))
        if present:
            written.append(part)
            node = node[part]
        elif i == len(loc) - 1 or not isinstance(node, (CommentedMap, CommentedSeq)):
            written.append(part)
            node = None
    return tuple(written)


PATH_LIMIT = 200  # characters of a key path shown in a message; a longer one keeps its end
MESSAGE_LIMIT = 260  # characters of a message after the key path (a line stays within 400 with a
# 60-character file path and a hostile 60-character key)


def _labelled(loc: _Loc, message: str) -> str:
    """`key.path: message`, or the bare message for the top level (a whole-model check); both cut
    and cleaned so that hostile input is never echoed unbounded or across lines."""
    message = _printable(message)
    if len(message) > MESSAGE_LIMIT:
        message = message[: MESSAGE_LIMIT - 3] + "..."
    if not loc:
        return message
    path = _dotted(loc)
    if len(path) > PATH_LIMIT:
        path = "..." + path[-(PATH_LIMIT - 3):]
    return f"{path}: {message}"


def _printable(text: str) -> str:
    """`text` on one line: control characters and line breaks shown as escapes."""
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in text)


def _dotted(loc: _Loc) -> str:
    """`('ilc', 'gains', 0, 'kp')` -> `ilc.gains[0].kp`; odd keys are shown as short reprs."""
    text = ""
    for part in loc:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            name = part if isinstance(part, str) and part.isprintable() and len(part) <= REPR_LIMIT else _short(part)
            text += f".{name}" if text else name
    return text


def _short(value: Any) -> str:
    """repr of `value`, cut to REPR_LIMIT characters (hostile strings are not echoed unbounded)."""
    text = repr(value)
    return text if len(text) <= REPR_LIMIT else text[: REPR_LIMIT - 3] + "..."
