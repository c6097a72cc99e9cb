"""No import cycle between the modules of one configurator subpackage, lazy imports included:
a cycle makes the import order matter and hides which module depends on which."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = sorted(p.parent for p in (ROOT / "configurator").glob("*/__init__.py"))
# "from ._x import ...", "from . import _x, _y": sibling modules, at any indentation (lazy ones too).
SIBLING = re.compile(r"^\s*from \.(_\w+) import|^\s*from \. import ([\w ,]+)", re.M)


def _siblings(module: Path) -> set[str]:
    found = set()
    for direct, listed in SIBLING.findall(module.read_text()):
        found |= {direct} if direct else {n.strip().split(" as ")[0] for n in listed.split(",")}
    return found


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}

    def visit(node: str, path: list[str]) -> list[str] | None:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt] if nxt in path else [node, nxt]
            if nxt not in state:
                found = visit(nxt, path + [nxt])
                if found:
                    return found
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node, [node])
            if found:
                return found
    return None


def test_the_cycle_finder_finds_one() -> None:
    assert _cycle({"_a": {"_b"}, "_b": {"_c"}, "_c": {"_a"}}) == ["_a", "_b", "_c", "_a"]
    assert _cycle({"_a": {"_b"}, "_b": set()}) is None


@pytest.mark.parametrize("package", PACKAGES, ids=lambda p: p.name)
def test_no_import_cycle_inside_a_subpackage(package: Path) -> None:
    graph = {m.stem: _siblings(m) for m in package.glob("*.py")}
    assert _cycle(graph) is None, f"configurator/{package.name}: {' -> '.join(_cycle(graph) or [])}"
