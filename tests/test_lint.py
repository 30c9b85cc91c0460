"""The code stays lint-clean: ruff over the whole repository, and mypy over lcplanner and runner
(both configured in pyproject.toml)."""

from __future__ import annotations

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
