"""runner.pool.run_all: the one API that sweep, compare and search run their tasks on.

Cheap task functions (picklable by reference); the pool in real SUMO is exercised by the sweep
and compare tests.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import time
from typing import Any

import pytest

from runner.config import ConfigError
from runner.pool import WORKER_DIED, run_all


@dataclasses.dataclass(frozen=True)
class Job:
    run_id: int
    payload: Any


def square(x):
    if x == 3:
        raise ValueError("three\nis bad")
    if x == 5:
        os.kill(os.getpid(), signal.SIGKILL)
    if x == 7:
        time.sleep(600)
    return {"status": "completed", "message": "", "value": x * x, "pid": os.getpid()}


def environment(name):
    return {"status": "completed", "message": "", "value": os.environ.get(name)}


def collect(jobs, **kwargs):
    got = {}

    def on_result(job, row):
        assert job.run_id not in got  # once per task
        got[job.run_id] = dict(row)

    run_all(jobs, square, on_result=on_result, **kwargs)
    return got


def test_every_task_once_with_its_row_errors_as_rows():
    jobs = [Job(i, i) for i in range(9)]
    got = collect(jobs, workers=2, timeout=20.0)
    assert sorted(got) == list(range(9))
    for i in (0, 1, 2, 4, 6, 8):
        assert got[i]["status"] == "completed" and got[i]["value"] == i * i
        assert got[i]["wall_s"] >= 0
    assert (got[3]["status"], got[3]["message"]) == ("error", "ValueError: three is bad")
    assert (got[5]["status"], got[5]["message"]) == ("error", WORKER_DIED)
    assert "SIGKILL" in got[5]["detail"]
    assert (got[7]["status"], got[7]["message"]) == ("error", "timed out after 20 s")
    # a worker is reused for the next task (no process per task): 6 good tasks, 2 workers, and
    # only the failures (3, 5, 7) cost a fresh process
    assert len({got[i]["pid"] for i in (0, 1, 2, 4, 6, 8)}) <= 2 + 3


def test_options_it_cannot_honour_are_refused_before_anything_runs():
    ran = []
    with pytest.raises(ConfigError, match="--workers 0: must be an integer >= 1"):
        run_all([Job(0, 0)], square, workers=0, on_result=lambda j, r: ran.append(j))
    with pytest.raises(ConfigError, match="--timeout works with local workers only"):
        run_all([Job(0, 0)], square, workers=1, scheduler="local", timeout=1.0,
                on_result=lambda j, r: ran.append(j))  # fmt: skip
    assert ran == []
    run_all([], square, workers=1, on_result=lambda j, r: ran.append(j))
    assert ran == []


def test_a_worker_has_the_environment_of_the_call_not_of_the_first_call(monkeypatch):
    # workers are forked from a server started by the first call: what was set since must
    # still reach them, as it reached a spawned worker (bench_sweep.py sets a variable late)
    name = "LCSIM_TEST_POOL_VARIABLE"
    monkeypatch.delenv(name, raising=False)
    got = []
    run_all([Job(0, name)], environment, workers=1, on_result=lambda j, r: got.append(r["value"]))
    monkeypatch.setenv(name, "set later")
    run_all([Job(1, name)], environment, workers=1, on_result=lambda j, r: got.append(r["value"]))
    assert got == [None, "set later"]
