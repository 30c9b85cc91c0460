"""``lcsim sweep`` in real SUMO: columns, engine independence, SIGKILL and resume, failing runs.

Two real run functions: :func:`runner.batch.sweep.simulate` (the ego driven by the planner; skipped
until ``lcplanner.behaviour`` exists) and :func:`sumo_driven` (the same closed-loop run with the ego
driven by SUMO's LC2013 model), so the sweep machinery is checked against SUMO either way.
"""

from __future__ import annotations

import importlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from batch_support import batch_file, kill_when_written, read_rows, without_wall

import runner.sim.setup
import runner.sim.simulation
import runner.sim.start
import runner.sim.sumo_adapter
from runner.batch.sweep import SUMMARY_COLUMNS, WORKER_DIED
from runner.cli import main as lcsim

pytestmark = pytest.mark.sumo

CONTRACT_COLUMNS = [
    "run_id", "seed", "ego.speed", "lead.gap", "status", "message", "lc_start_s",
    "lc_duration_s", "lc_distance_m", "lon_order", "lat_order", "max_lon_acc", "min_lon_acc",
    "max_lat_acc", "max_lon_jerk", "max_lat_jerk", "max_fa", "min_gap_m", "min_ttc_s",
    "collisions", "wall_s",
]  # fmt: skip
STATUSES = {"completed", "changed", "no_change", "aborted", "collision", "infeasible", "error"}
SWEEP = """\
base = "base.toml"
seeds = [1, 2]
[grid]
"ego.speed" = [25.0, 27.778]
"lead.gap" = [30.0, 40.0]
"""
BASE = "[scenario]\nduration = 30.0\n[traffic]\nflow = 600\n"


def sumo_driven(scenario):
    """One closed-loop SUMO run with the ego driven by SUMO's LC2013 model."""
    lc2013 = scenario.with_values({"ego.driver": "lc2013"})
    return runner.sim.simulation.run_scenario(lc2013).summary


def sumo_failing(scenario):
    """Real runs, two of which fail: a SUMO error (no network file) and a killed process."""
    if scenario.lead.gap == 30.0 and scenario.scenario.seed == 2:
        # This worker is replaced after an error row, so the change does not outlive the run.
        runner.sim.setup.NET_FILE = Path("/nonexistent/highway.net.xml")
    if scenario.lead.gap == 40.0 and scenario.scenario.seed == 2 and scenario.ego.speed == 25.0:
        # Killed by the run itself 5 simulated seconds after the actors are placed (of 30 s):
        # mid-run however fast the machine is. The worker dies, so the patch dies with it.
        kill_at = runner.sim.start.settle_time(scenario) + 5.0
        step = runner.sim.sumo_adapter.SumoAdapter.step

        def step_then_die(sim):
            step(sim)
            if sim.time >= kill_at:
                os.kill(os.getpid(), signal.SIGKILL)

        runner.sim.sumo_adapter.SumoAdapter.step = step_then_die
    return sumo_driven(scenario)


def sumo_stalling(scenario):
    """The run function named by $LCSIM_TEST_RUN_FUNCTION for ego.speed 25 (runs 0 to 3); a run
    that never ends for the others, so that a sweep of it stops part-way on any machine."""
    if scenario.ego.speed != 25.0:
        time.sleep(600)
    module, _, name = os.environ["LCSIM_TEST_RUN_FUNCTION"].partition(":")
    return getattr(importlib.import_module(module), name)(scenario)


def _planner_run():
    return "runner.batch.sweep:simulate"


RUN_FUNCTIONS = {
    "planner": _planner_run,
    "lc2013": lambda: f"{__name__}:sumo_driven",
}


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory) -> Path:
    return batch_file(tmp_path_factory.mktemp("sweep"), "sweep.toml", BASE, SWEEP)


@pytest.fixture(scope="module", params=sorted(RUN_FUNCTIONS))
def run_function(request) -> str:
    return RUN_FUNCTIONS[request.param]()


@pytest.fixture(scope="module")
def reference(sweep_file, run_function, tmp_path_factory) -> Path:
    """The sweep run once, uninterrupted, with 2 local workers."""
    out = tmp_path_factory.mktemp("ref") / "two.csv"
    assert sweep(sweep_file, out, run_function, "--workers", "2") == 0
    return out


def sweep(path: Path, out: Path, run_function: str, *options: str) -> int:
    return lcsim(["sweep", str(path), "--out", str(out), "--no-progress",
                  "--run-function", run_function, *options])  # fmt: skip


def test_eight_runs_on_two_workers_have_the_contract_columns(reference):
    rows = read_rows(reference)
    assert len(rows) == 8 and [r["run_id"] for r in rows] == [str(i) for i in range(8)]
    assert list(rows[0])[:4] == CONTRACT_COLUMNS[:4]
    assert set(CONTRACT_COLUMNS) <= set(rows[0])
    assert list(rows[0])[4:] == list(SUMMARY_COLUMNS)
    for row in rows:
        assert row["status"] in STATUSES - {"error"}, row["message"]
        assert float(row["wall_s"]) > 0
        assert row["lon_order"] == "6" and row["lat_order"] == "5"
        assert float(row["min_gap_m"]) > 0
    # the seed reaches SUMO: the two seeds of a point give different traffic
    by_point = {}
    for row in rows:
        by_point.setdefault((row["ego.speed"], row["lead.gap"]), []).append(row)
    assert any(a["mean_speed"] != b["mean_speed"] for a, b in by_point.values())


def test_one_or_two_workers_or_dask_give_the_same_rows(sweep_file, run_function, reference,
                                                       tmp_path):  # fmt: skip
    # dask[distributed] is part of the test extra: this runs in CI
    expected = without_wall(read_rows(reference))
    assert sweep(sweep_file, tmp_path / "one.csv", run_function, "--workers", "1") == 0
    assert without_wall(read_rows(tmp_path / "one.csv")) == expected
    assert sweep(sweep_file, tmp_path / "dask.csv", run_function, "--scheduler", "local",
                 "--workers", "2") == 0  # fmt: skip
    assert without_wall(read_rows(tmp_path / "dask.csv")) == expected


def test_sigkill_part_way_then_resume_equals_the_uninterrupted(sweep_file, run_function,
                                                               reference, tmp_path):  # fmt: skip
    out = tmp_path / "cut.csv"
    here = str(Path(__file__).parent)
    env = {**os.environ, "PYTHONPATH": here,
           "LCSIM_TEST_RUN_FUNCTION": run_function}  # fmt: skip
    command = [sys.executable, "-m", "runner.cli", "sweep", str(sweep_file), "--out", str(out),
               "--workers", "2", "--no-progress",
               "--run-function", f"{__name__}:sumo_stalling"]  # fmt: skip
    kill_when_written(command, env, out, 5, timeout=120)  # header + runs 0-3
    done = read_rows(out)
    assert sorted(r["run_id"] for r in done) == ["0", "1", "2", "3"], "not killed part-way"
    assert sweep(sweep_file, out, run_function, "--workers", "2", "--resume") == 0
    rows = read_rows(out)
    assert [r["run_id"] for r in rows] == [str(i) for i in range(8)]  # none missing, none twice
    assert without_wall(rows) == without_wall(read_rows(reference))


def test_a_run_made_to_fail_is_an_error_row_and_the_others_complete(sweep_file, tmp_path, capsys):
    out = tmp_path / "fail.csv"
    assert sweep(sweep_file, out, f"{__name__}:sumo_failing", "--workers", "2") == 1
    assert "3 runs failed" in capsys.readouterr().err
    rows = read_rows(out)
    errors = {r["run_id"]: r["message"] for r in rows if r["status"] == "error"}
    # runs 1 and 5: lead.gap 30, seed 2 (no network file); run 3: killed mid-run
    assert sorted(errors) == ["1", "3", "5"]
    assert errors["3"] == WORKER_DIED
    assert errors["1"].startswith("TraCIException") and errors["1"] == errors["5"]
    assert all(r["status"] in STATUSES - {"error"} for r in rows if r["run_id"] not in errors)


@pytest.mark.parametrize(
    "text",
    ['[grid]\n"ego.speed" = [-1.0]\n', '[grid]\n"ego.sped" = [1.0]\n', "seeds = [1\n"],
)
def test_bad_sweep_files_exit_2_with_one_line(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    proc = subprocess.run([sys.executable, "-m", "runner.cli", "sweep", str(path), "--out",
                           str(tmp_path / "x.csv")], capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"lcsim: error: {path}: ") and proc.stderr.count("\n") == 1
    assert not (tmp_path / "x.csv").exists()
