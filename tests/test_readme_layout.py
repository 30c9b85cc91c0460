"""README's layout section names every module of both packages (issue 11: the rooms)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_layout_section_names_every_module():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Layout and development", 1)[1].split("\n## ", 1)[0]
    named = set(re.findall(r"\b([a-z_]+\.py)\b", section))
    modules = {
        p.name
        for package in ("lcplanner", "runner")
        for p in (ROOT / package).glob("*.py")
        if p.name != "__init__.py"
    }
    assert len(modules) > 30
    assert sorted(modules - named) == []
