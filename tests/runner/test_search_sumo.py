"""``lcsim search`` in real SUMO: the CSV and the scenario files, ``lcsim run`` of one of them,
``--resume`` after SIGKILL."""

from __future__ import annotations

from pathlib import Path

import pytest
from batch_support import batch_file, read_rows, without_wall
from search_support import killed_search

from runner.batch.search import Criticality, critical_paths
from runner.cli import main as lcsim
from runner.results import SUMMARY_COLUMNS

pytestmark = pytest.mark.sumo

BASE = "[scenario]\nduration = 15.0\n[traffic]\nflow = 300\n"
SEARCH = """\
base = "base.toml"
seeds = [1]
[random]
"ego.speed" = [25.0, 31.0]
"target.lead_gap" = [8.0, 60.0]
"target.lead_speed" = [24.0, 34.0]
"target.lead_accel" = [-6.0, 0.0]
[search]
budget = 6
batch = 3
startup = 3
top = 2
seed = 11
"""
KEYS = ["ego.speed", "target.lead_gap", "target.lead_speed", "target.lead_accel"]


@pytest.fixture(scope="module")
def search_file(tmp_path_factory) -> Path:
    return batch_file(tmp_path_factory.mktemp("search"), "search.toml", BASE, SEARCH)


@pytest.fixture(scope="module")
def reference(search_file, tmp_path_factory) -> Path:
    """The search run once, uninterrupted, on 2 local workers."""
    out = tmp_path_factory.mktemp("ref") / "search.csv"
    code = lcsim(["search", str(search_file), "--out", str(out), "--workers", "2",
                  "--no-progress"])  # fmt: skip
    assert code == 0
    return out


def test_a_small_search_writes_the_csv_and_the_scenario_files(reference):
    rows = read_rows(reference)
    assert [r["run_id"] for r in rows] == [str(i) for i in range(6)]
    assert list(rows[0]) == ["run_id", "seed", *KEYS, *SUMMARY_COLUMNS, "criticality"]
    for r in rows:
        assert r["status"] not in ("", "error"), r["message"]
        assert float(r["wall_s"]) > 0
        assert float(r["criticality"]) == Criticality().score(r)
        assert 8.0 <= float(r["target.lead_gap"]) <= 60.0
    paths = critical_paths(reference, 2)
    assert all(p.is_file() for p in paths)
    scores = sorted((float(r["criticality"]) for r in rows), reverse=True)
    ranked = [p.read_text().splitlines()[0].rsplit("criticality ", 1)[1] for p in paths]
    assert [float(c) for c in ranked] == scores[:2]


def test_lcsim_run_of_the_most_critical_file_gives_the_same_summary_row(reference, tmp_path):
    path = critical_paths(reference, 1)[0]
    run_id = int(path.read_text().split("run_id ")[1].split(",")[0])
    assert lcsim(["run", str(path), "--out", str(tmp_path), "--quiet"]) == 0
    (again,) = read_rows(tmp_path / "summary.csv")
    row = read_rows(reference)[run_id]
    for column in SUMMARY_COLUMNS:
        if column != "wall_s":
            assert again[column] == row[column], column
    assert again["seed"] == row["seed"]


def test_sigkill_part_way_then_resume_equals_the_uninterrupted_search(
    search_file, reference, tmp_path
):
    cut = tmp_path / "cut.csv"
    # Killed by its own 5th run, in the second batch (runs 3 to 5).
    killed_search(search_file, cut, 5, "search_support:killing_simulate")
    partial = read_rows(cut)
    assert 3 <= len(partial) < 6
    code = lcsim(["search", str(search_file), "--out", str(cut), "--workers", "2",
                  "--no-progress", "--resume"])  # fmt: skip
    assert code == 0
    assert without_wall(read_rows(cut)) == without_wall(read_rows(reference))
