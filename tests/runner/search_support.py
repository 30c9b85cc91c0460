"""Run functions for the search tests, importable by the worker processes (by reference).

``landscape_run`` is a cheap stand-in for a SUMO run with one known critical region: the ego
cutting in close in front of a target-lane lead that brakes hard. ``killing`` wraps a run function
so that the N-th run of a process group kills the whole group with SIGKILL (a crash at a
deterministic point), once.
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
from pathlib import Path

#: Folder of the kill counter (set by the test); no kill where it is unset.
KILL_DIR_ENV = "LCSIM_TEST_KILL_DIR"
#: The run (1-based, counted over all workers in start order) that kills the group.
KILL_AT_ENV = "LCSIM_TEST_KILL_AT"


def landscape_run(scenario):
    """A deterministic summary row: TTC and gap shrink with a closer, harder-braking target lead."""
    gap = scenario.target.lead_gap
    accel = scenario.target.lead_accel
    closing = max(0.1, -accel) * 3.0 + max(0.0, scenario.ego.speed - scenario.target.lead_speed)
    ttc = gap / closing
    collided = ttc < 0.5
    return {
        "status": "collision" if collided else ("changed" if gap > 15 else "no_change"),
        "message": "a collision" if collided else "",
        "lon_order": scenario.planner.lon_order,
        "lat_order": scenario.planner.lat_order,
        "min_lon_acc": round(max(accel, -9.0) * 0.8, 6),
        "min_gap_m": round(max(0.0, gap * 0.4 - 1.0), 6),
        "min_ttc_s": round(ttc, 6),
        "collisions": int(collided),
        "wall_s": None,
    }


def failing_landscape_run(scenario):
    """``landscape_run``, but the runs with target.lead_speed above 31 m/s raise."""
    if scenario.target.lead_speed > 31.0:
        raise RuntimeError("made to fail")
    return landscape_run(scenario)


def killed_search(search_file: Path, out: Path, kill_at: int, run_function: str) -> None:
    """``python -m runner.batch.search SEARCH --out OUT`` on 2 workers, run by ``run_function``
    (a killing one of this module) that kills the search with SIGKILL at its ``kill_at``-th run
    (counted in ``out``'s folder); asserts that it died so."""
    env = {**os.environ, KILL_DIR_ENV: str(out.parent), KILL_AT_ENV: str(kill_at),
           "PYTHONPATH": str(Path(__file__).parent)}  # fmt: skip
    command = [sys.executable, "-m", "runner.batch.search", str(search_file), "--out", str(out),
               "--workers", "2", "--no-progress", "--run-function", run_function]  # fmt: skip
    proc = subprocess.run(command, env=env, start_new_session=True, capture_output=True,
                          timeout=300)  # fmt: skip
    assert proc.returncode == -9, proc.stderr.decode()


def _count() -> int | None:
    folder = os.environ.get(KILL_DIR_ENV)
    if not folder:
        return None
    path = Path(folder) / "count"
    with open(path, "a+") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        f.seek(0)
        n = len(f.read().splitlines()) + 1
        f.write(f"{os.getpid()}\n")
        f.flush()
        return n


def _maybe_kill() -> None:
    n = _count()
    if n is not None and n == int(os.environ[KILL_AT_ENV]):
        os.killpg(os.getpgid(0), signal.SIGKILL)  # the search and all its workers, at once


def killing_landscape_run(scenario):
    _maybe_kill()
    return landscape_run(scenario)


def killing_simulate(scenario):
    from runner.batch.sweep import simulate

    _maybe_kill()
    return simulate(scenario)
