"""The repository's own rules, checked on its files: benchmarks call the library (never the command
modules), and nothing cites a design note that a clone of the repository does not hold."""
from __future__ import annotations

import ast
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TEXT_SUFFIXES = {".py", ".md", ".yaml", ".yml", ".toml", ".mk", ".txt", ".cfg", ".json"}
SKIPPED = {".venv", ".git", "__pycache__", ".pytest_cache"}  # and the top-level campaign/, an output


def _imported_modules(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def _repository_text_files():
    for folder, subfolders, files in os.walk(ROOT):
        subfolders[:] = [name for name in subfolders if name not in SKIPPED and not name.endswith(".egg-info")
                         and not (folder == str(ROOT) and name == "campaign")]
        yield from (Path(folder, name) for name in files if Path(name).suffix in TEXT_SUFFIXES)


def test_no_benchmark_imports_a_command_module():
    offenders = {path.name: sorted(m for m in _imported_modules(path)
                                   if m == "pkmctl.commands" or m.startswith("pkmctl.commands."))
                 for path in sorted((ROOT / "benchmarks").glob("*.py"))}
    assert {name: found for name, found in offenders.items() if found} == {}


def test_no_file_cites_the_outside_design_notes():
    notes = "DESIGN" + ".md"  # built here, so that this file does not name it either
    citing = [str(p.relative_to(ROOT)) for p in _repository_text_files() if notes in p.read_text(errors="replace")]
    assert citing == []
