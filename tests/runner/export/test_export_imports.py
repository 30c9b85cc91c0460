"""runner.export reads run folders and writes files: its modules never bring SUMO in (only
critical.py, which runs a batch's scenarios again, imports the simulation, when called)."""

from __future__ import annotations

import subprocess
import sys

import pytest

MODULES = (
    "runner.export",
    "runner.export.run_folder",
    "runner.export.openscenario",
    "runner.export.commonroad",
    "runner.export.export_command",
    "runner.export.critical",
)
FORBIDDEN = ("libsumo", "traci", "runner.sim.sumo_adapter", "runner.sim.simulation")


@pytest.mark.parametrize("module", MODULES)
def test_an_export_module_imports_no_sumo(module):
    code = (
        f"import sys, importlib; importlib.import_module({module!r}); "
        f"print(','.join(m for m in {FORBIDDEN!r} if m in sys.modules))"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == ""


def test_the_format_libraries_are_imported_only_to_write_their_format():
    code = (
        "import sys; import runner.export.export_command, runner.export.run_folder; "
        "print(','.join(m for m in ('scenariogeneration', 'commonroad', 'xmlschema') "
        "if m in sys.modules))"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == ""
