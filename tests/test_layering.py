"""The layering rules: library code never imports the CLI; a plugin imports only the core and
its own modules."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PLUGIN_DIRS = (ROOT / "plugins", ROOT / "drivers")
PLUGINS = sorted(p.name for d in PLUGIN_DIRS for p in d.iterdir() if (p / "__init__.py").is_file())


def _imports(path: Path) -> Iterator[str]:
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            yield node.module


def _is_cli(path: Path) -> bool:
    return "cli" in path.parts or path.name in ("cli.py", "__main__.py")


def _sources(*roots: Path) -> list[Path]:
    return sorted(p for r in roots for p in r.rglob("*.py"))


def test_there_are_plugins() -> None:
    assert {"vpec_sim", "vpec_vpecnet"} <= set(PLUGINS)


@pytest.mark.parametrize(
    "path", [p for p in _sources(ROOT / "vpec_skills", *PLUGIN_DIRS) if not _is_cli(p)],
    ids=lambda p: str(p.relative_to(ROOT)),
)
def test_library_code_never_imports_the_cli(path: Path) -> None:
    bad = [m for m in _imports(path) if m == "vpec_skills.cli" or m.startswith("vpec_skills.cli.")]
    assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


@pytest.mark.parametrize("path", _sources(*PLUGIN_DIRS), ids=lambda p: str(p.relative_to(ROOT)))
def test_a_plugin_imports_no_other_plugin(path: Path) -> None:
    own = path.relative_to(ROOT).parts[1]
    bad = [m for m in _imports(path) if m.split(".")[0] in PLUGINS and m.split(".")[0] != own]
    assert not bad, f"{path.relative_to(ROOT)} ({own}) imports {bad}"


def test_the_core_imports_no_plugin() -> None:
    bad = {
        str(p.relative_to(ROOT)): m
        for p in _sources(ROOT / "vpec_skills")
        for m in _imports(p)
        if m.split(".")[0] in PLUGINS
    }
    assert not bad
