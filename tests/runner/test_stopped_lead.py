"""A stopped B (``lead.speed = 0``, allowed by the scenario keys) runs to a clean end in real SUMO
(issue 12 item 2): no crash in ``lcsim run`` nor in ``lcsim figures``."""

from __future__ import annotations

import csv

import pytest
from png_support import assert_png

from runner import figures
from runner.cli import main

pytestmark = pytest.mark.sumo


def test_run_with_a_stopped_lead_is_not_an_error(tmp_path, capsys):
    rc = main(["run", "--out", str(tmp_path), "--set", "lead.speed=0"])
    assert rc == 0
    assert "Traceback" not in capsys.readouterr().err
    with open(tmp_path / "summary.csv", newline="") as f:
        (row,) = list(csv.DictReader(f))
    assert row["status"] != "error", row["message"]
    # B stands 40 m ahead of an ego at 27.8 m/s: even at a_emergency the ego needs about 48 m,
    # so the collision that follows is the start's, said so, after the named emergency brake
    assert row["status"] == "collision"
    assert row["start_unavoidable"] == "True"
    assert int(row["emergency_brakes"]) >= 1


def test_figures_with_a_stopped_lead(tmp_path):
    rc = main(["figures", "--out", str(tmp_path), "--set", "lead.speed=0"])
    assert rc == 0
    assert_png(tmp_path / figures.SUMO_FILE)
