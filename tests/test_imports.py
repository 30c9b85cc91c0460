"""The shape of the code: no import cycle anywhere in lcplanner or runner, and each part of runner
imports only what its package's docstring allows.

Every import counts: at module level, inside functions (run time) and under ``TYPE_CHECKING``
(types), since each says that one module needs another.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("lcplanner", "runner")

#: What each part of runner may import besides the standard library, numpy and third-party
#: packages (the docstrings of runner/*/__init__.py say the same in words). A module of a part
#: may always import its own part. ``runner.base`` names the shared modules at runner's top.
BASE = ("runner.config", "runner.results", "runner.road", "runner.schema")
ALLOWED = {
    "lcplanner": ("lcplanner",),
    "runner.base": ("lcplanner", "sumo_net", *BASE),
    "runner.sim": ("lcplanner", "sumo_net", *BASE, "runner.sim"),
    "runner.batch": ("lcplanner", "sumo_net", *BASE, "runner.sim", "runner.batch"),
    "runner.views": ("lcplanner", "sumo_net", *BASE, "runner.sim", "runner.batch", "runner.views"),
    "runner.export": (
        "lcplanner",
        "sumo_net",
        *BASE,
        "runner.sim",
        "runner.batch",
        "runner.export",
    ),
    # the command line: runner's other top-level modules, which may use every part
    "runner.cli": ("lcplanner", "sumo_net", "runner"),
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """The project modules that ``name`` imports anywhere in its file."""
    tree = ast.parse(path.read_text(), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{a.name}" for a in node.names] + [base]
        else:
            continue
        for t in targets:
            # the longest known module that is t or contains it (``from pkg import mod`` or
            # ``from mod import name``)
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {name: imports_of(name, path, known) for name, path in mods.items()}


def part_of(name: str) -> str:
    if name.startswith("lcplanner"):
        return "lcplanner"
    pieces = name.split(".")
    if len(pieces) >= 2 and f"runner.{pieces[1]}" in ALLOWED and pieces[1] not in ("cli",):
        return f"runner.{pieces[1]}"
    if name in BASE or name == "runner":
        return "runner.base"
    return "runner.cli"  # cli, run_command, docs: the command line at runner's top


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle_in_lcplanner_or_runner():
    assert cycles(graph()) == []


def test_each_part_imports_only_what_it_may():
    bad = []
    for name, targets in sorted(graph().items()):
        allowed = ALLOWED[part_of(name)]
        for t in sorted(targets):
            if not any(t == a or t.startswith(a + ".") for a in allowed):
                bad.append(f"{name} -> {t}")
    assert bad == []


def test_runner_has_no_loose_modules():
    """runner's top holds the command line and the shared base only; everything else lives in a
    sub-package."""
    top = sorted(p.stem for p in (ROOT / "runner").glob("*.py") if p.stem != "__init__")
    assert top == ["cli", "config", "docs", "results", "road", "run_command", "schema"]


@pytest.mark.parametrize(
    ("g", "expected"),
    [
        ({"a": {"b"}, "b": {"a"}}, [["a", "b"]]),
        ({"a": {"b"}, "b": {"c"}, "c": set()}, []),
        ({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}, [["a", "b", "c"]]),
    ],
)
def test_the_cycle_finder_finds_cycles(g, expected):
    assert cycles(g) == expected


def test_the_import_reader_sees_imports_in_functions_and_for_types(tmp_path):
    f = tmp_path / "m.py"
    f.write_text(
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from runner.sim.start import x\n"
        "def f():\n    from runner.views import gui\n"
    )
    known = {"runner.sim.start", "runner.views.gui", "runner.views", "runner.sim"}
    assert imports_of("runner.batch.m", f, known) == {
        "runner.sim.start",
        "runner.views",
        "runner.views.gui",
    }
