"""The library's examples run as documented: the Python blocks of docs/library.md (excitation design,
simulation, identification, feedforward, learning) and the examples in the exported functions'
docstrings. They use only names that `pkmctl` exports, and open no file but the shipped preset."""
from __future__ import annotations

import ast
import builtins
import doctest
import os
import re
from pathlib import Path

import h5py
import pandas as pd
import pytest

import pkmctl

DOC = Path(__file__).resolve().parents[1] / "docs" / "library.md"
ALLOWED_IMPORTS = {"pkmctl", "numpy"}


def doc_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)


def pkmctl_names(code: str) -> set[str]:
    """Every `pkmctl.<name>` the code uses; fails on an import of anything but pkmctl and numpy."""
    names = set()
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            modules = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module]
            assert set(modules) <= ALLOWED_IMPORTS, f"the example imports {modules}"
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "pkmctl":
            names.add(node.attr)
    return names


def numba_cache(path: Path) -> bool:
    """A file of numba's compiled-function cache (beside the sources, or in NUMBA_CACHE_DIR)."""
    folder = os.environ.get("NUMBA_CACHE_DIR")
    return "__pycache__" in path.parts or (folder is not None and path.is_relative_to(folder))


@pytest.fixture
def no_files(monkeypatch, tmp_path):
    """Refuse every HDF5 file, CSV write and file opened for writing; run in an empty folder."""
    real_open = builtins.open

    def guarded_open(file, mode="r", *args, **kwargs):
        if any(flag in mode for flag in "wax+") and not numba_cache(Path(str(file))):
            raise AssertionError(f"the example opened {file} for writing")
        return real_open(file, mode, *args, **kwargs)

    def refuse(*args, **kwargs):
        raise AssertionError("the example opened an HDF5 file or wrote a CSV")

    monkeypatch.setattr(builtins, "open", guarded_open)
    monkeypatch.setattr(h5py, "File", refuse)
    monkeypatch.setattr(pd.DataFrame, "to_csv", refuse)
    monkeypatch.chdir(tmp_path)
    yield tmp_path
    assert not any(tmp_path.iterdir())


def test_the_documented_examples_use_exported_names_only():
    blocks = doc_blocks()
    assert len(blocks) >= 4
    used = set().union(*(pkmctl_names(b) for b in blocks))
    assert used <= set(pkmctl.__all__), sorted(used - set(pkmctl.__all__))
    for stage in ("design_trajectory", "simulate", "identify", "feedforward", "learn"):
        assert stage in used


def test_the_documented_campaign_runs_in_memory(no_files):
    namespace: dict = {}
    for block in doc_blocks():
        exec(compile(block, str(DOC), "exec"), namespace)  # each block asserts what it shows
    assert namespace["forces"].shape == namespace["circle"].lengths.shape


@pytest.mark.parametrize("name", ["load_preset", "design_trajectory", "simulate", "learn"])
def test_docstring_examples(name, no_files):
    finder, runner = doctest.DocTestFinder(), doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    tests = [t for t in finder.find(getattr(pkmctl, name), name) if t.examples]
    assert tests, f"pkmctl.{name} has no example"
    for test in tests:
        runner.run(test)
    assert runner.summarize(verbose=False).failed == 0


def test_every_export_resolves():
    for name in pkmctl.__all__:
        assert getattr(pkmctl, name) is not None
    with pytest.raises(AttributeError):
        pkmctl.no_such_stage  # noqa: B018
