"""lcplanner is pure: importing it loads no simulator, no pandas, no matplotlib."""

from __future__ import annotations

import json
import subprocess
import sys

FORBIDDEN = ("libsumo", "traci", "sumo", "sumolib", "pandas", "matplotlib")


def test_importing_lcplanner_loads_no_simulator_and_no_plotting():
    # every submodule, not only what the package's __init__ happens to import
    code = (
        "import importlib, json, pkgutil, sys, lcplanner\n"
        "for m in pkgutil.walk_packages(lcplanner.__path__, 'lcplanner.'):\n"
        "    importlib.import_module(m.name)\n"
        "print(json.dumps(sorted(sys.modules)))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    modules = json.loads(out)
    # the probe did import the library, submodules included
    assert {"lcplanner", "lcplanner.trajectory", "numpy"} <= set(modules)
    loaded = [m for m in modules if m.split(".")[0] in FORBIDDEN]
    assert loaded == []
