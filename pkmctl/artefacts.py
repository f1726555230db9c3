"""HDF5 and CSV artefacts: schema, provenance, atomic writes, and readers that check what they open.

Layout of an HDF5 artefact:

- root attrs: `pkmctl_schema` ("pkmctl.<kind>"), `schema_version` ("major.minor"), `pkmctl_version`,
  `command_line`, `created_by`; no timestamps, so the same inputs give the same content;
- `/provenance`: dataset `config_yaml`; attrs `config_sha256`, `seed_entropy`, `package_versions`
  (JSON); `/provenance/inputs/<n>` attrs `path`, `sha256`, `kind`, `schema_version`;
- every dataset has attr `units` (SI: "m", "m/s", "N", "s", "rad", "1" if dimensionless) and maybe
  `long_name`; time is the first axis. Float data never holds NaN or Inf.
"""

import errno
import hashlib
import importlib.metadata
import json
import os
import platform
import secrets
import shlex
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import h5py
import numpy as np
import pydantic
from ruamel.yaml import YAML
from ruamel.yaml.error import YAMLError

from pkmctl import __version__
from pkmctl.configio import config_to_canonical_yaml, sha256_text
from pkmctl.errors import PkmConfigError, PkmUserError
from pkmctl.run_files import check_not_input, note_input
from pkmctl.signals import raise_if_interrupted

if TYPE_CHECKING:
    import pandas as pd

SCHEMA_VERSION = "1.0"
KIND_VERSIONS = {kind: SCHEMA_VERSION for kind in ("trajectory", "measurement", "feedforward", "correction", "parameters",
                                                          "tracking", "ilc", "report", "sweep",
                                                          "response_excitation", "response", "ilc_design",
                                                          "ilc_history")}
ROOT_ATTRS = ("pkmctl_schema", "schema_version", "pkmctl_version", "command_line", "created_by")
PACKAGES = ("numpy", "scipy", "numba", "h5py", "pydantic")
_SHORT = 60


class ArtefactHeader(NamedTuple):
    """The root attributes of an artefact."""

    kind: str
    schema_version: str
    pkmctl_version: str
    command_line: str
    created_by: str


@dataclass(frozen=True)
class InputRecord:
    """One input of an artefact: its path as given, the sha256 of its bytes, its kind and schema."""

    path: str
    sha256: str
    kind: str
    schema_version: str


def package_versions() -> dict[str, str]:
    """Versions of the numerical packages, the HDF5 library and Python (without importing them)."""
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = "not installed"
    versions["hdf5"] = h5py.version.hdf5_version
    versions["python"] = platform.python_version()
    return versions


@dataclass(frozen=True)
class Provenance:
    """What an artefact was made from: the validated config, the seed entropy, the inputs."""

    config_yaml: str
    config_sha256: str
    seed_entropy: str = ""
    package_versions: dict[str, str] = field(default_factory=package_versions)
    inputs: tuple[InputRecord, ...] = ()

    @classmethod
    def from_config(
        cls, config: pydantic.BaseModel, seed_entropy: int | str | None = None, inputs: Sequence[Path] = (),
        digests: Mapping[Path, str] | None = None,
    ) -> "Provenance":
        """Provenance of a command run with `config` on the files `inputs` (paths kept as given).

        A pkmctl artefact input records its kind and schema; any other file (say an imported CSV)
        records kind "file" and an empty schema. `digests` holds the sha256 of inputs the command
        has hashed already, as it read them (by path as given), so that they are not read again.
        """
        text = config_to_canonical_yaml(config)
        records = []
        for path in inputs:
            path = Path(path)
            if not path.is_file():
                raise PkmUserError(f"{path}: no such file")
            kind, version = (read_header(path)[:2]) if _is_hdf5(path) else ("file", "")
            digest = (digests or {}).get(path) or sha256_file(path)
            records.append(InputRecord(str(path), digest, kind, version))
        entropy = "" if seed_entropy is None else str(seed_entropy)
        return cls(text, sha256_text(text), entropy, inputs=tuple(records))


class ArtefactWriter:
    """Write access to an artefact being made; `file` is the raw h5py.File, `target` the final path."""

    def __init__(self, file: h5py.File, target: Path):
        self.file = file
        self.target = target

    def dataset(self, name: str, data: Any, units: str, long_name: str | None = None) -> h5py.Dataset:
        """Store `data` (array-like or text) as dataset `name` ("group/name" makes groups) with its units.

        Numeric data needs non-empty SI `units` ("1" if dimensionless); text takes "".
        Raises PkmUserError if float data holds NaN or Inf.
        """
        if not isinstance(units, str):
            raise TypeError(f"dataset {name!r}: units must be a str, got {units!r}")
        array = np.asarray(data)
        if array.dtype.kind in "UO":
            array = array.astype(h5py.string_dtype())
        elif not units:
            raise ValueError(f"dataset {name!r}: numeric data needs units ('1' if dimensionless)")
        self._refuse_nonfinite(f"dataset {name!r}", array)
        checksum = array.ndim > 0 and array.size > 0 and array.dtype.kind in "biuf"  # Fletcher32: a flipped bit is an error
        dataset = self.file.create_dataset(name, data=array, track_times=False, fletcher32=checksum)
        dataset.attrs["units"] = units
        if long_name:
            dataset.attrs["long_name"] = long_name
        return dataset

    def attrs(self, group: str, **values: Any) -> None:
        """Set attributes on `group` ("/" for the root; made if missing). Float values must be finite."""
        target = self.file.require_group(group)
        for key, value in values.items():
            self._refuse_nonfinite(f"attribute {group}:{key}", np.asarray(value))
            target.attrs[key] = value

    def _refuse_nonfinite(self, what: str, array: np.ndarray) -> None:
        if array.dtype.kind in "fc":
            bad = int(np.count_nonzero(~np.isfinite(array)))
            if bad:
                raise PkmUserError(
                    f"refusing to write {self.target}: {what} has {bad} NaN or Inf values of {array.size}"
                )


@contextmanager
def atomic_h5(
    path: Path,
    kind: str,
    command_line: str | Sequence[str],
    provenance: Provenance,
    created_by: str | None = None,
) -> Iterator[ArtefactWriter]:
    """Write the artefact `path` of `kind` atomically: all of it on success, nothing on any exception.

    `command_line` is the argv (or its shell-quoted string) stored for provenance; `created_by`
    defaults to its first two words ("pkmctl simulate"). The file is written as a temporary
    `.<name>.<random>.tmp` beside `path`, checked, then moved onto `path`.
    """
    if kind not in KIND_VERSIONS:
        raise ValueError(f"unknown artefact kind {kind!r}; known: {sorted(KIND_VERSIONS)}")
    line = command_line if isinstance(command_line, str) else shlex.join(command_line)
    target = Path(path)
    with _atomic_target(target) as temp:
        # Built in memory and written with one plain write: a full disk is then an ordinary OSError
        # of that write, never a failure inside the HDF5 library (which crashed the process).
        with h5py.File(temp.name, "w", driver="core", backing_store=False) as file:
            _write_header(file, kind, line, created_by or " ".join(shlex.split(line)[:2]), provenance)
            yield ArtefactWriter(file, target)
            _check_written(file)
            file.flush()
            image = file.id.get_file_image()
        temp.write_bytes(image)


def atomic_write_csv(path: Path, frame: "pd.DataFrame", index: bool = False) -> None:
    """Write `frame` as CSV atomically; put units in column names (`force_N`, `time_s`).

    Raises PkmUserError if a float column holds NaN or Inf.
    """
    target = Path(path)
    for column in frame.select_dtypes(include=[np.floating, np.complexfloating]).columns:
        if not np.isfinite(frame[column].to_numpy()).all():
            raise PkmUserError(f"refusing to write {target}: column {column!r} has NaN or Inf values")
    with _atomic_target(target) as temp:
        with open(temp, "w", encoding="utf-8", newline="") as stream:
            frame.to_csv(stream, index=index, lineterminator="\n")


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write `data` to `path` atomically (a figure, a page), inside an output group if one is open."""
    with _atomic_target(Path(path)) as temp:
        temp.write_bytes(data)


def write_json_schemas(models: dict[str, type[pydantic.BaseModel]], folder: Path) -> list[Path]:
    """Write `<name>.schema.json` for each model into `folder` (made if its parent exists), all of
    them or none; return the paths."""
    from pkmctl.configio import json_schema_text

    folder = Path(folder)
    if not folder.is_dir():
        if not folder.parent.is_dir():
            raise PkmUserError(f"cannot write into {folder}: folder {folder.parent} does not exist")
        folder.mkdir()
    targets = [folder / f"{name}.schema.json" for name in sorted(models)]
    with output_group():
        for target, name in zip(targets, sorted(models)):
            atomic_write_bytes(target, json_schema_text(models[name]).encode("utf-8"))
    return targets


# Open output groups: the (temporary, target) pairs written inside `output_group`, committed together.
_GROUPS: list[list[tuple[Path, Path]]] = []


@contextmanager
def output_group() -> Iterator[None]:
    """Files written atomically inside the block (artefacts, CSV tables) land together when it
    succeeds, or none of them: each is staged as a temporary file, and the renames at the end are
    undone (the previous files restored from hard links) if one of them fails."""
    staged: list[tuple[Path, Path]] = []
    _GROUPS.append(staged)
    try:
        yield
        raise_if_interrupted()
        try:
            _commit(staged)
        except OSError as err:
            raise _storage_error(err, staged[0][1] if staged else Path()) from None
    finally:
        _GROUPS.pop()
        for temp, _ in staged:
            temp.unlink(missing_ok=True)


# What the storage can answer to a write: the file is then not written, whatever the data.
_STORAGE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO, errno.EROFS, errno.EACCES, errno.EPERM}


def _storage_error(err: OSError, target: Path) -> OSError | PkmUserError:
    """A write that the storage refused, as one line naming the file that was not written."""
    if err.errno not in _STORAGE_ERRNOS:
        return err
    kept = "the previous file is unchanged" if target.exists() else "nothing was written"
    return PkmUserError(f"cannot write {target}: {err.strerror}; {kept}")


def _commit(pairs: list[tuple[Path, Path]]) -> None:
    """Move every temporary file onto its target; on a failure restore the targets as they were."""
    backups: dict[Path, Path] = {}
    done: list[Path] = []
    try:
        for _, target in pairs:
            if target.exists():
                backup = target.parent / f".{target.name}.{secrets.token_hex(6)}.bak"
                os.link(target, backup)
                backups[target] = backup
        for temp, target in pairs:
            os.replace(temp, target)
            done.append(target)
    except BaseException:
        for target in done:
            if target in backups:
                os.replace(backups.pop(target), target)
            else:
                target.unlink(missing_ok=True)
        raise
    finally:
        for backup in backups.values():
            backup.unlink(missing_ok=True)


@contextmanager
def open_artefact(path: Path, expected_kind: str | tuple[str, ...]) -> Iterator[h5py.File]:
    """Open the artefact `path` read-only after checking it is a pkmctl artefact of `expected_kind`
    with a schema major version this pkmctl reads; raise PkmUserError saying what is wrong."""
    path = Path(path)
    kinds = (expected_kind,) if isinstance(expected_kind, str) else tuple(expected_kind)
    with _open_h5(path) as file:
        header = _header(path, file)
        if header.kind not in kinds:
            wanted = " or ".join(kinds)
            raise PkmUserError(
                f"{path} is {article(header.kind)} {header.kind} artefact; "
                f"this command needs {article(wanted)} {wanted} artefact"
            )
        _check_version(path, header)
        yield file


def _raised_by_h5py(err: BaseException) -> bool:
    """True if the innermost frame of the exception's traceback is h5py's (or its C extension's)."""
    tb = err.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    return tb is not None and "h5py" in tb.tb_frame.f_code.co_filename


def read_header(path: Path) -> ArtefactHeader:
    """The root attributes of the artefact `path` (any kind and schema version)."""
    with _open_h5(Path(path)) as file:
        return _header(Path(path), file)


def read_dataset(file: h5py.File, name: str, units: str | None = None) -> np.ndarray | str:
    """Dataset `name` of an open artefact as an array (text as str); checks `units` if given.

    Raises PkmUserError if it is missing, has other units, cannot be read, or holds NaN/Inf.
    """
    where = f"{file.filename}: dataset {name!r}"
    if not isinstance(file.get(name), h5py.Dataset):
        raise PkmUserError(f"{where} is missing")
    dataset = file[name]
    if units is not None and _text(dataset.attrs.get("units", "")) != units:
        raise PkmUserError(f"{where} has units {_text(dataset.attrs.get('units', ''))!r}; expected {units!r}")
    check_plausible_size(file, name, dataset)
    try:
        if h5py.check_string_dtype(dataset.dtype):
            return dataset.asstr()[()]
        data = np.asarray(dataset[()])
    except OSError:
        raise PkmUserError(f"{where} cannot be read (the file is corrupt)") from None
    if data.dtype.kind not in "biufSUO":
        raise PkmUserError(f"{where} holds {data.dtype} values; pkmctl stores real numbers or text")
    if data.dtype.kind in "fc" and not np.isfinite(data).all():
        raise PkmUserError(f"{where} holds NaN or Inf values")
    return data


def check_plausible_size(file: h5py.File, name: str, dataset: h5py.Dataset) -> None:
    """Refuse a dataset that claims more bytes than the file holds (pkmctl never compresses, so a
    larger one is corrupt or crafted, and reading it would ask for its claimed size in memory)."""
    if dataset.shape is None:
        raise PkmUserError(f"{file.filename}: dataset {name!r} is empty (no dataspace)")
    claimed = int(np.prod(dataset.shape, dtype=np.float64)) * dataset.dtype.itemsize
    if claimed > os.path.getsize(file.filename) + (1 << 20):
        raise PkmUserError(f"{file.filename}: dataset {name!r} claims shape {dataset.shape} ({claimed:.3g} bytes), "
                           "more than the file holds: the file is corrupt")


_NO_DEFAULT = object()


def read_attribute(file: h5py.File, name: str, kind: type, group: str = "/", default: Any = _NO_DEFAULT) -> Any:
    """Attribute `name` of `group` in an open artefact as `kind` (float, int, bool or str).

    A number must be a finite real (an int a whole one, a bool 0/1 or a boolean); `default` is
    returned when the attribute is absent (without one, absence is an error). Raises
    PkmUserError naming the file, the attribute and what it holds.
    """
    where = f"{file.filename}: attribute {name!r} of {group}"
    node = file.get(group)
    if node is None or name not in node.attrs:
        if default is not _NO_DEFAULT:
            return default
        raise PkmUserError(f"{where} is missing")
    try:
        raw = node.attrs[name]
    except (OSError, TypeError, ValueError):
        raise PkmUserError(f"{where} cannot be read (the file is corrupt)") from None
    if kind is str:
        if isinstance(raw, (bytes, str)):
            return _text(raw)
        raise PkmUserError(f"{where} should be text; it holds {_short(raw)}")
    value = np.asarray(raw)
    if value.shape != () or value.dtype.kind not in "biuf":
        raise PkmUserError(f"{where} should be a single number; it holds {_short(raw)}")
    number = value.item()
    if not np.isfinite(number):
        raise PkmUserError(f"{where} is {number}; it must be a finite number")
    if kind is float:
        return float(number)
    if kind is bool:
        if number not in (0, 1):
            raise PkmUserError(f"{where} should be true or false (1 or 0); it holds {_short(raw)}")
        return bool(number)
    if float(number) != int(number):
        raise PkmUserError(f"{where} should be a whole number; it holds {_short(raw)}")
    return int(number)


def read_provenance(file: h5py.File) -> Provenance:
    """The provenance stored in an open artefact."""
    try:
        group = file["provenance"]
        inputs = group["inputs"]
        records = tuple(
            InputRecord(**{key: _text(inputs[n].attrs[key]) for key in InputRecord.__dataclass_fields__})
            for n in sorted(inputs, key=int)
        )
        return Provenance(
            config_yaml=group["config_yaml"].asstr()[()],
            config_sha256=_text(group.attrs["config_sha256"]),
            seed_entropy=_text(group.attrs["seed_entropy"]),
            package_versions=_mapping(json.loads(_text(group.attrs["package_versions"]))),
            inputs=records,
        )
    except (KeyError, ValueError, TypeError):
        raise PkmUserError(f"{file.filename}: provenance is missing or incomplete") from None


def read_recorded_config(file: h5py.File, model: type[pydantic.BaseModel]) -> pydantic.BaseModel:
    """The config an open artefact recorded in its provenance, validated again as `model`.

    Raises PkmUserError naming the file when the text is not YAML or not such a config."""
    text = read_provenance(file).config_yaml
    try:
        data = YAML(typ="safe", pure=True).load(text)
        return model.model_validate(data)
    except (YAMLError, pydantic.ValidationError, RecursionError, ValueError, TypeError) as err:
        problem = "is not YAML" if isinstance(err, (YAMLError, RecursionError)) else \
            f"is not {article(model.__name__)} {model.__name__}"
        raise PkmUserError(f"{file.filename}: its recorded config (/provenance/config_yaml) {problem}: "
                           f"{_short(' '.join(str(err).split()))}") from None


def _mapping(value: Any) -> dict[str, str]:
    if not isinstance(value, dict):
        raise ValueError("package_versions is not a mapping")
    return {str(k): str(v) for k, v in value.items()}


def check_inputs_current(file: h5py.File, base_folder: Path | None = None) -> list[str]:
    """Warnings for recorded inputs that are missing or changed; relative paths are taken from
    `base_folder` (default: the current folder, where the command that made the artefact ran)."""
    base = Path(base_folder) if base_folder is not None else Path()
    return [
        f"{file.filename}: input {record.path} {status}"
        for record in read_provenance(file).inputs
        if (status := _input_status(record, base))
    ]


def _input_status(record: InputRecord, base: Path) -> str:
    """"" if the input at `base / record.path` still has the recorded sha256, else what happened."""
    current = base / record.path
    if not current.is_file():
        return "no longer exists"
    if sha256_file(current) != record.sha256:
        return "changed since this artefact was made"
    return ""


def inspect_artefact(path: Path) -> str:
    """A human-readable description: header, datasets (shape, dtype, units, long_name), group
    attributes, provenance, and the chain of inputs (described recursively where they exist)."""
    lines: list[str] = []
    _describe(Path(path), lines, "", set())
    return "\n".join(lines) + "\n"


def sha256_file(path: Path) -> str:
    """Hex sha256 of the bytes of `path`."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


@contextmanager
def _atomic_target(target: Path) -> Iterator[Path]:
    """Yield an empty temporary file beside `target`; move it onto `target` if the block succeeds,
    remove it on any exception (KeyboardInterrupt and PkmInterrupted included)."""
    folder = target.parent
    if target.is_dir():
        raise PkmUserError(f"cannot write {target}: it is a folder")
    if not folder.is_dir():
        raise PkmUserError(f"cannot write {target}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise PkmUserError(f"cannot write {target}: folder {folder} is not writable")
    check_not_input(target)
    if _GROUPS and any(os.path.abspath(target) == os.path.abspath(staged) for _, staged in _GROUPS[-1]):
        raise PkmConfigError(f"output {target} is also the name of another file this command writes (a table "
                             "beside its artefact); choose another output name (nothing was written)")
    temp: Path | None = folder / f".{target.name}.{secrets.token_hex(6)}.tmp"
    try:  # created inside the try, so a signal right after creation still removes it
        try:
            os.close(os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except OSError as err:
            raise PkmUserError(f"cannot write {target}: {err.strerror}") from None
        try:
            yield temp
            raise_if_interrupted()
            descriptor = os.open(temp, os.O_RDONLY)
            try:
                os.fsync(descriptor)
            finally:
                os.close(descriptor)
            if _GROUPS:  # committed with the rest of its group
                _GROUPS[-1].append((temp, target))
                temp = None
            else:
                _commit([(temp, target)])
        except OSError as err:
            raise _storage_error(err, target) from None
    finally:
        if temp is not None:
            temp.unlink(missing_ok=True)


def _write_header(file: h5py.File, kind: str, line: str, created_by: str, provenance: Provenance) -> None:
    file.attrs.update(
        {
            "pkmctl_schema": f"pkmctl.{kind}",
            "schema_version": KIND_VERSIONS[kind],
            "pkmctl_version": __version__,
            "command_line": line,
            "created_by": created_by,
        }
    )
    group = file.create_group("provenance")
    config = group.create_dataset(
        "config_yaml", data=provenance.config_yaml, dtype=h5py.string_dtype(), track_times=False
    )
    config.attrs["units"] = ""
    group.attrs["config_sha256"] = provenance.config_sha256
    group.attrs["seed_entropy"] = provenance.seed_entropy
    group.attrs["package_versions"] = json.dumps(provenance.package_versions, sort_keys=True)
    inputs = group.create_group("inputs")
    for n, record in enumerate(provenance.inputs):
        inputs.create_group(str(n)).attrs.update(asdict(record))


def _check_written(file: h5py.File) -> None:
    """Check a finished artefact before it is written; a missing root attr or units is a bug in the writer."""
    missing = [name for name in ROOT_ATTRS if name not in file.attrs]
    if "provenance/config_yaml" not in file:
        missing.append("provenance/config_yaml")
    file.visititems(
        lambda name, item: missing.append(f"{name} units")
        if isinstance(item, h5py.Dataset) and "units" not in item.attrs
        else None
    )
    if missing:
        raise RuntimeError(f"artefact check failed, missing: {', '.join(missing)}")


def _is_hdf5(path: Path) -> bool:
    try:
        return h5py.is_hdf5(path)
    except OSError:
        return False


@contextmanager
def _open_h5(path: Path) -> Iterator[h5py.File]:
    if path.is_dir():
        raise PkmUserError(f"{path} is a folder, not an artefact")
    note_input(path)
    try:
        with open(path, "rb"):
            pass
    except FileNotFoundError:
        raise PkmUserError(f"{path}: no such file") from None
    except OSError as err:
        raise PkmUserError(f"cannot read {path}: {err.strerror}") from None
    try:
        file = h5py.File(path, "r")
    except OSError:
        raise PkmUserError(f"{path} is not an HDF5 file (or it is truncated or corrupt)") from None
    with file:
        try:
            _refuse_outside_data(path, file)
            yield file
        except (OSError, RuntimeError, KeyError, ValueError) as err:
            if not _raised_by_h5py(err):
                raise
            raise PkmUserError(f"{path}: the file is corrupt ({_short(str(err))})") from None


def _refuse_outside_data(path: Path, file: h5py.File) -> None:
    """An artefact is self-contained: refuse external links, virtual datasets and datasets stored in
    raw external files (their content would come from files the provenance hash does not cover)."""
    # The visitors return what they found, which stops the visit (raising inside h5py's callback
    # would leave its lock in a bad state).
    link = file.visititems_links(lambda name, item: name if isinstance(item, h5py.ExternalLink) else None)
    if link is not None:
        raise PkmUserError(f"{path}: /{_clean(link)} is an external link to another file; an artefact must be "
                           "self-contained (only data inside the file is read)")
    outside = file.visititems(lambda name, item: name if isinstance(item, h5py.Dataset)
                              and (item.is_virtual or item.external) else None)
    if outside is not None:
        raise PkmUserError(f"{path}: dataset /{_clean(outside)} takes its data from other files; an artefact "
                           "must be self-contained (only data inside the file is read)")


def _header(path: Path, file: h5py.File) -> ArtefactHeader:
    attrs = file.attrs
    schema = _text(attrs.get("pkmctl_schema", ""))
    if not schema.startswith("pkmctl.") or "schema_version" not in attrs:
        raise PkmUserError(f"{path} is not a pkmctl artefact (no pkmctl_schema attribute)")
    return ArtefactHeader(schema.removeprefix("pkmctl."), *(_text(attrs.get(name, "")) for name in ROOT_ATTRS[1:]))


def _check_version(path: Path, header: ArtefactHeader) -> None:
    """Refuse a schema major version other than the one this pkmctl writes for the kind."""
    supported = int(KIND_VERSIONS[header.kind].split(".")[0])
    try:
        major = int(header.schema_version.split(".")[0])
    except ValueError:
        raise PkmUserError(f"{path} has an invalid schema version {_short(header.schema_version)}") from None
    if major > supported:
        raise PkmUserError(
            f"{path} was written with schema {header.schema_version}; this pkmctl reads {supported}.x; upgrade pkmctl"
        )
    if major < supported:
        raise PkmUserError(
            f"{path} was written with schema {header.schema_version}; this pkmctl reads {supported}.x; "
            "re-create it with this pkmctl"
        )


def _describe(path: Path, lines: list[str], indent: str, seen: set[Path]) -> None:
    """Append the description of `path` to `lines`; recurse into its inputs (each file once)."""
    seen.add(path.resolve())
    with _open_h5(path) as file:
        header = _header(path, file)
        supported = KIND_VERSIONS.get(header.kind)
        known = f"this pkmctl writes {supported}" if supported else "a kind unknown to this pkmctl"
        lines.append(f"{indent}{_clean(str(path))}: {_clean(header.kind)} artefact, "
                     f"schema {_clean(header.schema_version)} ({known})")
        lines.append(f"{indent}  made by pkmctl {_clean(header.pkmctl_version)}: {_clean(header.command_line)}")
        lines.extend(f"{indent}  {row}" for row in _dataset_rows(file))
        lines.extend(f"{indent}  {row}" for row in _attribute_rows(file))
        provenance = read_provenance(file)
        packages = ", ".join(f"{name} {version}" for name, version in sorted(provenance.package_versions.items()))
        lines.append(f"{indent}  config sha256: {provenance.config_sha256}")
        lines.append(f"{indent}  seed entropy: {_clean(provenance.seed_entropy) or '(none)'}")
        lines.append(f"{indent}  packages: {_clean(packages)}")
    for n, record in enumerate(provenance.inputs):
        status = _input_status(record, Path()) or "unchanged"
        lines.append(
            f"{indent}  input {n}: {_clean(record.path)} ({_clean(record.kind)} {_clean(record.schema_version)},"
            f" sha256 {record.sha256[:16]}...): {status}"
        )
        source = Path(record.path)
        if record.kind != "file" and source.is_file() and source.resolve() not in seen:
            try:
                _describe(source, lines, indent + "    ", seen)
            except PkmUserError as err:
                lines.append(f"{indent}    cannot describe: {err}")


def _dataset_rows(file: h5py.File) -> list[str]:
    """One aligned row per dataset outside /provenance: name, shape, dtype, [units], long_name."""
    rows: list[tuple[str, ...]] = []

    def visit(name: str, item: Any) -> None:
        if isinstance(item, h5py.Dataset) and not name.startswith("provenance/"):
            units = _text(item.attrs.get("units", "(no units)"))
            rows.append((f"/{name}", str(item.shape), str(item.dtype), f"[{units}]",
                         _text(item.attrs.get("long_name", ""))))

    file.visititems(visit)
    if not rows:
        return ["datasets: none"]
    cells = [[_clean(cell) for cell in row] for row in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(4)]
    return ["datasets:"] + [
        "  " + "  ".join([*(cell.ljust(width) for cell, width in zip(row, widths)), row[4]]).rstrip() for row in cells
    ]


def _attribute_rows(file: h5py.File) -> list[str]:
    """Attributes of groups other than the root and /provenance."""
    rows = []

    def visit(name: str, item: Any) -> None:
        if isinstance(item, h5py.Group) and not (name + "/").startswith("provenance/"):
            rows.extend(f"  /{_clean(name)}: {_clean(key)} = {_short(item.attrs[key])}" for key in item.attrs)

    file.visititems(visit)
    return ["attributes:", *rows] if rows else []


def _text(value: Any) -> str:
    return value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)


def _clean(text: str) -> str:
    """`text` with control characters escaped, so a hostile file cannot drive the terminal."""
    return text if text.isprintable() else repr(text)[1:-1]


def _short(value: Any) -> str:
    text = repr(value.tolist() if isinstance(value, (np.ndarray, np.generic)) else value)
    return text if len(text) <= _SHORT else text[: _SHORT - 3] + "..."


def article(word: str) -> str:
    """"a" or "an" before `word`."""
    return "an" if word[:1] in "aeiou" else "a"
