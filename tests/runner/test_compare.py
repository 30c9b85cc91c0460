"""lcsim compare: real SUMO runs, every driver on the same scenario and seeds."""

from __future__ import annotations

import csv

import pytest
from png_support import assert_png

from runner import compare
from runner.cli import main


@pytest.mark.sumo
def test_compare_writes_a_row_per_driver_and_seed(tmp_path):
    rc = main([
        "compare", "--out", str(tmp_path), "--seeds", "1", "2", "--workers", "2", "--quiet",
        "--set", "scenario.duration=8", "--set", "traffic.flow=600",
    ])  # fmt: skip
    assert rc == 0
    with (tmp_path / "compare.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(compare.COLUMNS)
    assert len(rows) == 2 * len(compare.DRIVERS)
    assert {r["kind"] for r in rows} == {"planner", "lc2013", "sl2015"}
    pairs = {(r["driver"], r["seed"]) for r in rows}
    assert pairs == {(d[0], s) for d in compare.DRIVERS for s in ("1", "2")}
    assert all(r["status"] != "error" for r in rows), [r["message"] for r in rows]
    planner = [r for r in rows if r["kind"] == "planner"]
    assert {(r["lon_order"], r["lat_order"]) for r in planner} == {
        (str(lon), str(lat)) for lon, lat in compare.ORDERS
    }
    assert all(r["lon_order"] == "" for r in rows if r["kind"] != "planner")
    for r in rows:
        assert r["scenario"] == "default"
        assert float(r["mean_speed"]) > 0
    assert_png(tmp_path / "compare.png")


def test_missing_scenario_file_is_exit_2(tmp_path, capsys):
    assert main(["compare", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "no such scenario file" in err and err.count("\n") == 1


def test_jobs_share_scenario_and_seed_across_drivers():
    from runner.config import load_scenario

    jobs = compare.jobs([("default", load_scenario(None))], [7])
    assert len(jobs) == 8
    assert {j[3].scenario.seed for j in jobs} == {7}
    assert {j[3].traffic for j in jobs} == {jobs[0][3].traffic}
