"""Sweeps: the file, the run list, the engines, the results file, resume and feedback.

The runs here use cheap run functions defined in this module (picklable by reference, so the
worker processes import them); the tests in real SUMO are in ``test_sweep_sumo.py``.
"""

from __future__ import annotations

import argparse
import io
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from batch_support import kill_when_written, read_rows, without_wall
from terminal_support import foreground, sigint_state

from runner.batch.results_file import fingerprint_path
from runner.batch.sweep import (
    STATUSES,
    SUMMARY_COLUMNS,
    WORKER_DIED,
    add_parser,
    execute,
    load_sweep,
    parse_sweep,
    run_sweep,
)
from runner.config import ConfigError, load_scenario

SWEEP = """\
seeds = [1, 2]
[grid]
"ego.speed" = [25.0, 30.0]
"lead.gap" = [20.0, 40.0]
"""


# --- run functions (test doubles of runner.sim.simulation.run_summary) --------------------------


def fake_run(scenario):
    """A deterministic row computed from the scenario."""
    gap = scenario.lead.gap
    return {
        "status": "completed" if gap > 30 else "no_change",
        "message": "",
        "lc_start_s": round(gap / scenario.ego.speed, 6),
        "lc_duration_s": 5.0 + scenario.scenario.seed,
        "lon_order": scenario.planner.lon_order,
        "lat_order": scenario.planner.lat_order,
        "min_gap_m": gap - 3.0,
        "collisions": 0,
        "wall_s": None,
    }


def slow_run(scenario):
    time.sleep(0.25)
    return fake_run(scenario)


def failing_run(scenario):
    if scenario.lead.gap == 20.0 and scenario.scenario.seed == 2:
        raise RuntimeError("no route\nfor the ego")
    return fake_run(scenario)


def killing_run(scenario):
    if scenario.lead.gap == 20.0 and scenario.ego.speed == 30.0:
        os.kill(os.getpid(), signal.SIGKILL)
    return fake_run(scenario)


def hanging_run(scenario):
    if scenario.lead.gap == 20.0 and scenario.scenario.seed == 1 and scenario.ego.speed == 25.0:
        time.sleep(60)
    return fake_run(scenario)


def stalling_run(scenario):
    """Fast rows for lead.gap 20, then a run that never ends: a sweep of it stops part-way."""
    if scenario.lead.gap != 20.0:
        time.sleep(600)
    return fake_run(scenario)


def bad_status_run(scenario):
    return {"status": "finished"}


# --- helpers --------------------------------------------------------------------------------------


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def sweep_error(tmp_path: Path, text: str) -> str:
    path = write(tmp_path / "sweep.toml", text)
    with pytest.raises(ConfigError) as info:
        load_sweep(path)
    message = str(info.value)
    assert "\n" not in message
    return message


def quiet_run(sweep, out, **kwargs):
    return run_sweep(sweep, out, progress=False, stream=io.StringIO(), **kwargs)


# --- the sweep file -------------------------------------------------------------------------------


def test_grid_is_a_cross_product_with_seeds_fastest(tmp_path):
    sweep = load_sweep(write(tmp_path / "sweep.toml", SWEEP))
    assert len(sweep.runs) == 8
    assert sweep.keys == ("ego.speed", "lead.gap")
    got = [(r.run_id, dict(r.values)["ego.speed"], dict(r.values)["lead.gap"], r.seed)
           for r in sweep.runs]  # fmt: skip
    assert got == [
        (0, 25.0, 20.0, 1), (1, 25.0, 20.0, 2), (2, 25.0, 40.0, 1), (3, 25.0, 40.0, 2),
        (4, 30.0, 20.0, 1), (5, 30.0, 20.0, 2), (6, 30.0, 40.0, 1), (7, 30.0, 40.0, 2),
    ]  # fmt: skip
    for run in sweep.runs:
        assert run.scenario.scenario.seed == run.seed
        assert run.scenario.ego.speed == dict(run.values)["ego.speed"]
        assert run.scenario.lead.gap == dict(run.values)["lead.gap"]
    assert sweep.columns == ("run_id", "seed", "ego.speed", "lead.gap", *SUMMARY_COLUMNS)


def test_unquoted_dotted_keys_work_too(tmp_path):
    text = "[grid]\nego.speed = [25.0, 30.0]\n"
    assert load_sweep(write(tmp_path / "s.toml", text)).keys == ("ego.speed",)


def test_without_seeds_each_point_runs_once_with_the_base_seed(tmp_path):
    write(tmp_path / "base.toml", "[scenario]\nseed = 7\n")
    sweep = load_sweep(
        write(tmp_path / "s.toml", 'base = "base.toml"\n[grid]\n"lead.gap" = [20, 30]\n')
    )
    assert [r.seed for r in sweep.runs] == [7, 7]
    assert [dict(r.values)["lead.gap"] for r in sweep.runs] == [20.0, 30.0]


def test_seed_swept_in_the_grid_is_the_seed_column(tmp_path):
    sweep = load_sweep(write(tmp_path / "s.toml", '[grid]\n"scenario.seed" = [3, 4]\n'))
    assert [r.seed for r in sweep.runs] == [3, 4]
    assert sweep.keys == ()


def test_base_is_relative_to_the_sweep_file(tmp_path, monkeypatch):
    write(tmp_path / "cfg" / "base.toml", "[ego]\nspeed = 22.0\n")
    path = write(tmp_path / "cfg" / "sweep.toml", 'base = "base.toml"\nseeds = [1]\n')
    monkeypatch.chdir(tmp_path)
    sweep = load_sweep(Path("cfg/sweep.toml"))
    assert sweep.base.ego.speed == 22.0 and sweep.runs[0].scenario.ego.speed == 22.0
    assert load_sweep(path).runs == sweep.runs


def test_empty_sweep_file_is_one_default_run(tmp_path):
    sweep = load_sweep(write(tmp_path / "s.toml", ""))
    assert len(sweep.runs) == 1 and sweep.runs[0].scenario == load_scenario(None)


def test_random_samples_are_seeded_by_the_file_and_inside_the_ranges(tmp_path):
    text = """\
    seeds = [1]
    [random]
    n = 50
    "target.lag_gap" = [10.0, 60.0]
    "target.lag_speed" = [25, 35]
    "planner.lat_order" = [5, 7]
    "ego.lane" = [0, 1]
    """
    a = load_sweep(write(tmp_path / "a.toml", text))
    b = load_sweep(
        write(tmp_path / "b.toml", "# another file, same content\n" + textwrap.dedent(text))
    )
    assert [r.values for r in a.runs] == [r.values for r in b.runs]
    assert len(a.runs) == 50
    gaps = [r.scenario.target.lag_gap for r in a.runs]
    assert all(10.0 <= g <= 60.0 for g in gaps) and len(set(gaps)) == 50
    assert all(25.0 <= r.scenario.target.lag_speed <= 35.0 for r in a.runs)
    assert {r.scenario.planner.lat_order for r in a.runs} == {5, 7}
    assert {r.scenario.ego.lane for r in a.runs} == {0, 1}
    assert all(type(r.scenario.ego.lane) is int for r in a.runs)
    c = load_sweep(write(tmp_path / "c.toml", textwrap.dedent(text) + "sample_seed = 3\n"))
    assert [r.values for r in c.runs] != [r.values for r in a.runs]


def test_random_samples_do_not_change_when_the_grid_does(tmp_path):
    random = '[random]\nn = 4\n"lead.gap" = [20.0, 60.0]\n'
    a = load_sweep(write(tmp_path / "a.toml", '[grid]\n"ego.speed" = [25.0]\n' + random))
    b = load_sweep(write(tmp_path / "b.toml", '[grid]\n"ego.speed" = [25.0, 26.0]\n' + random))
    gaps = [r.scenario.lead.gap for r in a.runs]
    assert [r.scenario.lead.gap for r in b.runs] == gaps + gaps


def test_grid_times_random_times_seeds(tmp_path):
    text = (
        SWEEP + '[random]\nn = 3\n"target.lag_gap" = [10.0, 60.0]\n"target.lag_speed" = [30, 30]\n'
    )
    sweep = load_sweep(write(tmp_path / "s.toml", text))
    assert len(sweep.runs) == 4 * 3 * 2 and sweep.n_points == 12
    assert sweep.keys == ("ego.speed", "lead.gap", "target.lag_gap", "target.lag_speed")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("sedes = [1]", "sedes: unknown key (did you mean seeds?)"),
        ('"ego.speed" = [1.0]', "ego.speed: a scenario key at the top level; sweep it under"),
        ("seeds = [1, 1]", "seeds = [1, 1]: must be a non-empty list of distinct integers in [0, "),
        ("seeds = [-1]", "seeds: -1: must be a non-empty list of distinct integers"),
        ("seeds = 3", "seeds = 3: must be a non-empty list"),
        ('[grid]\n"ego.sped" = [1.0]', "[grid] ego.sped: unknown key (did you mean ego.speed?)"),
        ('[grid]\n"ego.speed" = [30.0, -3.0]', "ego.speed = -3.0: must be a number in (0, 70]"),
        ('[grid]\n"ego.speed" = []', "[grid] ego.speed = []: must be a non-empty list of values"),
        ('[grid]\n"ego.speed" = 30.0', "[grid] ego.speed = 30.0: must be a non-empty list"),
        ('[grid]\n"ego.speed" = [30, 30.0]', "[grid] ego.speed = [30, 30.0]: lists a value twice"),
        ('[grid]\n"ego.lane" = [0, 2]', "[grid] ego.lane = 2: must be 0 or 1"),
        ('[random]\n"ego.speed" = [1, 2]', "[random] n: missing"),
        ('[random]\nn = 0\n"ego.speed" = [1, 2]', "[random] n = 0: must be an integer in [1, "),
        ("[random]\nn = 5", "[random]: no key to sample"),
        ('[random]\nn = 2\n"ego.speed" = [30, 20]', "ego.speed = [30, 20]: must be [low, high], low <= high"),  # noqa: E501
        ('[random]\nn = 2\n"ego.speed" = [0, 20]', "[random] ego.speed = 0: must be a number"),
        ('[random]\nn = 2\n"ego.speed" = [20]', "[random] ego.speed = [20]: must be [low, high]"),
        ('[random]\nn = 2\n"planner.mode" = [1, 2]', "[random] planner.mode: cannot be sampled"),
        ('[random]\nn = 2\nsample_seed = -1\n"ego.speed" = [1, 2]', "[random] sample_seed = -1"),
        ('[grid]\n"ego.speed" = [2]\n[random]\nn = 2\n"ego.speed" = [1, 2]', "ego.speed: swept both"),  # noqa: E501
        ('seeds = [1]\n[grid]\n"scenario.seed" = [2]', "scenario.seed: set by seeds"),
        ('[grid]\n"target.lag_gap" = [20.0]', "at target.lag_gap=20.0: target.lag_gap is given without"),  # noqa: E501
        ('[grid]\n"planner.t_min" = [3.0, 12.0]', "at planner.t_min=12.0: planner.t_min = 12.0: must be <="),  # noqa: E501
        ('base = "missing.toml"', 'base = "missing.toml": no such file'),
        ("base = 3", "base = 3: must be a scenario file name"),
        ("grid = 3", "grid = 3: must be a table [grid]"),
        ("[grid\n", "invalid TOML at line 1"),
    ],
)  # fmt: skip
def test_bad_sweep_files(tmp_path, text, expected):
    message = sweep_error(tmp_path, text + "\n")
    assert message.startswith(f"{tmp_path / 'sweep.toml'}: ")
    assert expected in message


def test_errors_in_the_base_scenario_name_the_base_file(tmp_path):
    base = write(tmp_path / "base.toml", "[ego]\nspeed = -1.0\n")
    message = sweep_error(tmp_path, 'base = "base.toml"\n')
    assert message == f"{base}: ego.speed = -1.0: must be a number in (0, 70]"


def test_too_many_runs(tmp_path):
    values = ", ".join(str(20.0 + i / 100) for i in range(1001))
    message = sweep_error(tmp_path, f'[grid]\n"ego.speed" = [{values}]\n"lead.gap" = [{values}]\n')
    assert "1002001 runs: more than 1000000" in message


# --- execute: one run in a worker -----------------------------------------------------------------


def test_execute_turns_exceptions_and_bad_rows_into_error_rows():
    scenario = load_scenario(None, ["lead.gap=20", "scenario.seed=2"])
    row = execute(failing_run, scenario)
    assert row["status"] == "error"
    assert row["message"] == "RuntimeError: no route for the ego"
    assert row["wall_s"] >= 0
    row = execute(bad_status_run, scenario)
    assert row["status"] == "error" and "'finished'" in row["message"]
    row = execute(fake_run, scenario)
    assert row["status"] == "no_change" and row["wall_s"] >= 0


# --- running a sweep ------------------------------------------------------------------------------


def test_two_workers_write_every_run_in_order_with_the_contract_columns(tmp_path):
    sweep = load_sweep(write(tmp_path / "s.toml", SWEEP))
    out = tmp_path / "out.csv"
    report = quiet_run(sweep, out, workers=2, run_fn=fake_run)
    rows = read_rows(out)
    assert list(rows[0]) == ["run_id", "seed", "ego.speed", "lead.gap", *SUMMARY_COLUMNS]
    assert [int(r["run_id"]) for r in rows] == list(range(8))
    for row, run in zip(rows, sweep.runs, strict=True):
        expected = fake_run(run.scenario)
        assert row["seed"] == str(run.seed)
        assert float(row["ego.speed"]) == run.scenario.ego.speed
        assert row["status"] == expected["status"]
        assert float(row["lc_start_s"]) == expected["lc_start_s"]
        assert row["lon_order"] == "6" and row["collisions"] == "0"
        assert row["max_fa"] == ""  # not returned by the run function
        assert float(row["wall_s"]) >= 0
    assert report.counts == {"completed": 4, "no_change": 4}
    assert report.ran == 8 and report.done == 8
    assert report.medians["min_gap_m"] == 27.0
    assert not list(tmp_path.glob(".*.tmp"))


def test_same_file_with_one_or_two_workers(tmp_path):
    sweep = load_sweep(write(tmp_path / "s.toml", SWEEP))
    quiet_run(sweep, tmp_path / "one.csv", workers=1, run_fn=fake_run)
    quiet_run(sweep, tmp_path / "two.csv", workers=2, run_fn=slow_run)
    one, two = read_rows(tmp_path / "one.csv"), read_rows(tmp_path / "two.csv")
    assert without_wall(one) == without_wall(two)


def test_a_failing_run_is_an_error_row_and_the_others_complete(tmp_path):
    sweep = load_sweep(write(tmp_path / "s.toml", SWEEP))
    report = quiet_run(sweep, tmp_path / "out.csv", workers=2, run_fn=failing_run)
    rows = read_rows(tmp_path / "out.csv")
    errors = [r for r in rows if r["status"] == "error"]
    assert [r["run_id"] for r in errors] == ["1", "5"]
    assert errors[0]["message"] == "RuntimeError: no route for the ego"
    assert all(r["status"] in STATUSES for r in rows) and len(rows) == 8
    assert report.counts["error"] == 2


def test_a_killed_worker_is_an_error_row_and_the_sweep_goes_on(tmp_path):
    sweep = load_sweep(write(tmp_path / "s.toml", SWEEP))
    stream = io.StringIO()
    run_sweep(sweep, tmp_path / "out.csv", workers=2, run_fn=killing_run, progress=False,
              stream=stream)  # fmt: skip
    rows = read_rows(tmp_path / "out.csv")
    assert [r["run_id"] for r in rows] == [str(i) for i in range(8)]
    died = [r for r in rows if r["status"] == "error"]
    assert [r["run_id"] for r in died] == ["4", "5"]
    assert all(r["message"] == WORKER_DIED for r in died)
    assert "killed by SIGKILL" in stream.getvalue()
    assert {r["status"] for r in rows if r not in died} == {"completed", "no_change"}


def test_a_run_over_the_timeout_is_an_error_row(tmp_path):
    sweep = load_sweep(write(tmp_path / "s.toml", SWEEP))
    t0 = time.monotonic()
    quiet_run(sweep, tmp_path / "out.csv", workers=2, run_fn=hanging_run, timeout=2.0)
    assert time.monotonic() - t0 < 30
    rows = read_rows(tmp_path / "out.csv")
    assert rows[0]["status"] == "error" and rows[0]["message"] == "timed out after 2 s"
    assert all(r["status"] != "error" for r in rows[1:])


def test_an_existing_file_is_kept_unless_resume_or_overwrite(tmp_path):
    sweep = load_sweep(write(tmp_path / "s.toml", SWEEP))
    out = tmp_path / "out.csv"
    quiet_run(sweep, out, workers=2, run_fn=fake_run)
    before = out.read_text()
    with pytest.raises(ConfigError, match="exists; --resume to finish it, or --overwrite"):
        quiet_run(sweep, out, workers=2, run_fn=fake_run)
    assert out.read_text() == before
    assert quiet_run(sweep, out, resume=True, run_fn=fake_run).ran == 0
    assert out.read_text() == before
    assert quiet_run(sweep, out, overwrite=True, workers=1, run_fn=fake_run).ran == 8


def test_resume_finishes_a_cut_file(tmp_path):
    sweep = load_sweep(write(tmp_path / "s.toml", SWEEP))
    full, cut = tmp_path / "full.csv", tmp_path / "cut.csv"
    quiet_run(sweep, full, workers=2, run_fn=fake_run)
    lines = full.read_text().splitlines(keepends=True)
    # rows 5, 2 and 0 finished, in that order, and row 7 was being written at the crash
    cut.write_text(lines[0] + lines[6] + lines[3] + lines[1] + lines[8][:10])
    shutil.copy(fingerprint_path(full), fingerprint_path(cut))  # written when the sweep started
    report = quiet_run(sweep, cut, resume=True, workers=2, run_fn=fake_run)
    assert report.ran == 5 and report.done == 8
    assert without_wall(read_rows(cut)) == without_wall(read_rows(full))


def test_resume_refuses_the_file_of_another_sweep(tmp_path):
    sweep = load_sweep(write(tmp_path / "s.toml", SWEEP))
    out = tmp_path / "out.csv"
    quiet_run(sweep, out, workers=2, run_fn=fake_run)
    other = load_sweep(write(tmp_path / "o.toml", SWEEP.replace("30.0", "31.0")))
    with pytest.raises(ConfigError, match="the file is from another sweep; not resuming"):
        quiet_run(other, out, resume=True, run_fn=fake_run)
    wider = load_sweep(write(tmp_path / "w.toml", SWEEP + '"ego.target_speed" = [36.0]\n'))
    with pytest.raises(ConfigError, match="its columns are not this sweep's"):
        quiet_run(wider, out, resume=True, run_fn=fake_run)


def test_resume_of_a_missing_file_starts_it(tmp_path):
    sweep = load_sweep(write(tmp_path / "s.toml", SWEEP))
    assert quiet_run(sweep, tmp_path / "new.csv", resume=True, run_fn=fake_run).ran == 8


def test_sigkill_part_way_then_resume_equals_the_uninterrupted_sweep(tmp_path):
    path = write(tmp_path / "s.toml", SWEEP.replace("[1, 2]", "[1, 2, 3]"))
    full, cut = tmp_path / "full.csv", tmp_path / "cut.csv"
    sweep = load_sweep(path)
    quiet_run(sweep, full, workers=2, run_fn=fake_run)
    command = foreground(["-m", "runner.batch.sweep", str(path), "--out", str(cut),
                          "--workers", "2",
                          "--run-function", f"{__name__}:stalling_run"])  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parent)}
    # runs 0 to 2 (lead.gap 20, seeds 1 to 3) are written, then both workers stall in run 3
    # and 4: killed part-way however fast or slow the machine is
    kill_when_written(command, env, cut, 4, timeout=60)
    partial = read_rows(cut)
    assert sorted(r["run_id"] for r in partial) == ["0", "1", "2"]  # in the order they finished
    report = quiet_run(sweep, cut, resume=True, workers=2, run_fn=fake_run)
    assert report.ran == 12 - len(partial)
    rows = read_rows(cut)
    assert [r["run_id"] for r in rows] == [str(i) for i in range(12)]
    assert without_wall(rows) == without_wall(read_rows(full))


def test_ctrl_c_part_way_is_exit_130_keeps_the_rows_and_leaves_no_process(tmp_path):
    # the workers are forked from a forkserver: Ctrl-C (the terminal signals the whole job, the
    # server and the workers too) must still reach lcsim only, which stops them all
    psutil = pytest.importorskip("psutil")
    path = write(tmp_path / "s.toml", SWEEP.replace("[1, 2]", "[1, 2, 3]"))
    cut = tmp_path / "cut.csv"
    command = [sys.executable, "-m", "runner.batch.sweep", str(path), "--out", str(cut),
               "--workers", "2", "--run-function", f"{__name__}:stalling_run"]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parent)}
    proc = subprocess.Popen(command, env=env, start_new_session=True, text=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # runs 0 to 2 written, then both workers stall
            if cut.exists() and len(cut.read_text().splitlines()) >= 4:
                break
            time.sleep(0.05)
        kids = psutil.Process(proc.pid).children(recursive=True)
        os.killpg(proc.pid, signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, f"{stderr} ({sigint_state()})"
    assert stderr.strip().splitlines()[-1].startswith("interrupted: 3 of 12 runs")
    assert sorted(r["run_id"] for r in read_rows(cut)) == ["0", "1", "2"]
    assert len(kids) >= 3  # the two workers and the forkserver (and a resource tracker)
    psutil.wait_procs(kids, timeout=10)
    assert [k.pid for k in kids if k.is_running() and k.status() != psutil.STATUS_ZOMBIE] == []


def test_dask_local_cluster_gives_the_same_file(tmp_path):
    import distributed  # noqa: F401  (dask[distributed] is in the test extra)

    sweep = load_sweep(write(tmp_path / "s.toml", SWEEP))
    quiet_run(sweep, tmp_path / "pool.csv", workers=2, run_fn=killing_run)
    quiet_run(sweep, tmp_path / "dask.csv", workers=2, scheduler="local", run_fn=killing_run)
    pool, dask = read_rows(tmp_path / "pool.csv"), read_rows(tmp_path / "dask.csv")
    assert without_wall(pool) == without_wall(dask)
    assert [r["status"] for r in dask].count("error") == 2


def test_missing_dask_is_a_one_line_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    sweep = load_sweep(write(tmp_path / "s.toml", SWEEP))
    with pytest.raises(ConfigError) as info:
        quiet_run(sweep, tmp_path / "out.csv", scheduler="local", run_fn=fake_run)
    assert str(info.value) == "--scheduler needs Dask distributed: pip install 'lcsim[dask]'"


# --- feedback -------------------------------------------------------------------------------------


def test_plain_progress_lines_when_not_a_terminal(tmp_path):
    sweep = load_sweep(write(tmp_path / "s.toml", SWEEP))
    stream = io.StringIO()
    run_sweep(sweep, tmp_path / "out.csv", workers=2, run_fn=failing_run, stream=stream)
    text = stream.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert lines[-1].startswith("8/8 runs, ") and "error=2" in lines[-1]
    assert "run 1: error: RuntimeError: no route for the ego" in lines


def test_report_table_has_counts_and_medians(tmp_path):
    sweep = load_sweep(write(tmp_path / "s.toml", SWEEP))
    table = quiet_run(sweep, tmp_path / "out.csv", workers=2, run_fn=failing_run).table()
    lines = table.splitlines()
    assert lines[0].split() == ["status", "runs"]
    assert ["completed", "4"] in [line.split() for line in lines]
    assert ["no_change", "2"] in [line.split() for line in lines]
    assert ["error", "2"] in [line.split() for line in lines]
    assert ["total", "8"] in [line.split() for line in lines]
    assert ["min_gap_m", "37"] in [line.split() for line in lines]  # errors left out


# --- the command line -----------------------------------------------------------------------------


def cli(*argv: str) -> int:
    """What runner.cli does with the subcommand: parse, call func, ConfigError means exit 2."""
    parser = argparse.ArgumentParser(prog="lcsim")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["sweep", *argv])
    return args.func(args)


def test_cli_runs_and_exit_status(tmp_path, capsys):
    path = write(tmp_path / "s.toml", SWEEP)
    out = tmp_path / "out.csv"
    assert cli(str(path), "--out", str(out), "--workers", "2", "--no-progress",
               "--run-function", f"{__name__}:fake_run") == 0  # fmt: skip
    assert len(read_rows(out)) == 8
    assert "wrote" in capsys.readouterr().out
    assert cli(str(path), "--out", str(out), "--overwrite", "--no-progress",
               "--run-function", f"{__name__}:failing_run") == 1  # fmt: skip
    assert "2 runs failed" in capsys.readouterr().err


def test_cli_dry_run(tmp_path, capsys):
    path = write(tmp_path / "s.toml", SWEEP)
    assert cli(str(path), "--dry-run") == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "8 runs = 4 grid points x 2 seeds"
    assert lines[1] == "swept: ego.speed, lead.gap"
    assert lines[2].split() == ["run_id", "seed", "ego.speed", "lead.gap"]
    assert lines[3].split() == ["0", "1", "25.0", "20.0"]
    assert lines[-1] == "... 3 more"
    assert not (tmp_path / "out.csv").exists()


def test_cli_bad_input_is_a_config_error(tmp_path):
    path = write(tmp_path / "s.toml", SWEEP)
    with pytest.raises(ConfigError, match="--out FILE.csv is required"):
        cli(str(path))
    with pytest.raises(ConfigError, match="unknown key"):
        cli(str(write(tmp_path / "bad.toml", "[grid]\n'ego.sped' = [1.0]\n")), "--out", "x.csv")
    with pytest.raises(SystemExit):
        cli(str(path), "--workers", "0")
    with pytest.raises(SystemExit):
        cli(str(path), "--resume", "--overwrite", "--out", "x.csv")


def test_standalone_entry_exit_2_one_line(tmp_path):
    bad = write(tmp_path / "bad.toml", '[grid]\n"ego.speed" = [-1.0]\n')
    proc = subprocess.run([sys.executable, "-m", "runner.batch.sweep", str(bad), "--dry-run"],
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr == (
        f"lcsim: error: {bad}: [grid] ego.speed = -1.0: must be a number in (0, 70]\n"
    )


def test_parse_sweep_without_a_file():
    sweep = parse_sweep({"seeds": [4], "grid": {"ego.speed": [21]}})
    assert sweep.path is None and sweep.runs[0].scenario.ego.speed == 21.0
    with pytest.raises(ConfigError) as info:
        parse_sweep({"grid": {"ego.speed": [-1]}})
    assert str(info.value) == "[grid] ego.speed = -1: must be a number in (0, 70]"
