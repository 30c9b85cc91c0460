"""The code stays lint-clean: ruff over the whole repository, and mypy over lcplanner and runner
(both configured in pyproject.toml)."""

from __future__ import annotations

import ast
import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _ruff() -> list[str]:
    exe = shutil.which("ruff", path=str(Path(sys.executable).parent)) or shutil.which("ruff")
    return [exe] if exe else [sys.executable, "-m", "ruff"]


def test_ruff_check_passes():
    p = subprocess.run([*_ruff(), "check", "."], cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr


def test_ruff_format_is_applied():
    p = subprocess.run([*_ruff(), "format", "--check", "."], cwd=ROOT, capture_output=True,
                       text=True)  # fmt: skip
    assert p.returncode == 0, p.stdout + p.stderr


def _mypy() -> list[str]:
    exe = shutil.which("mypy", path=str(Path(sys.executable).parent)) or shutil.which("mypy")
    return [exe] if exe else [sys.executable, "-m", "mypy"]


def test_mypy_passes():
    # the files and settings are pyproject.toml's [tool.mypy] (its cache: .mypy_cache/)
    cmd = _mypy()
    if cmd[0] == sys.executable and importlib.util.find_spec("mypy") is None:
        pytest.fail("mypy is not installed: pip install -e '.[test]' (the test extra pins it)")
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr


def _unannotated(path: Path) -> list[str]:
    """Public functions and methods of one module whose parameters or return lack a type."""
    tree = ast.parse(path.read_text())
    out = []

    def visit(body: list[ast.stmt], owner: str) -> None:
        for node in body:
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                visit(node.body, f"{owner}{node.name}.")
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            if node.name.startswith("_"):
                continue  # private helpers (and dunders) may stay unannotated
            a = node.args
            params = [*a.posonlyargs, *a.args, *a.kwonlyargs, a.vararg, a.kwarg]
            missing = [
                p.arg
                for p in params
                if p is not None and p.annotation is None and p.arg not in ("self", "cls")
            ]
            if missing or node.returns is None:
                what = ", ".join(missing) + (" and the return" if node.returns is None else "")
                out.append(f"{path.name}:{node.lineno} {owner}{node.name}: {what}")

    visit(tree.body, "")
    return out


def test_lcplanner_public_signatures_are_typed():
    # mypy checks what is annotated; this is that lcplanner's public API is (shared/STYLE.md)
    found = [m for f in sorted((ROOT / "lcplanner").glob("*.py")) for m in _unannotated(f)]
    assert not found, "public functions without types:\n" + "\n".join(found)
