"""SUMO's own collision check is off by default (``SumoAdapter.start(collision_check=False)``: it
is about half of SUMO's step here). With it on the runs are the same, and every contact of the
ego that SUMO reports, the runner's own overlap check reports too, in the same step."""

from __future__ import annotations

import numpy as np
import pytest

from runner.config import load_scenario
from runner.sim.simulation import Variant, run_scenario, run_variant

CASES = {
    "default": ("planner", []),
    "dense traffic": ("planner", ["traffic.flow=2200", "traffic.speed_dev=0.2", "scenario.seed=3"]),
    # B stands 40 m ahead: the ego cannot stop in time (start_unavoidable) and hits it
    "stopped B": ("planner", ["lead.speed=0"]),
    # the comparison's baselines: the ego driven by SUMO's own lane-change models
    "LC2013, dense": ("lc2013", ["traffic.flow=2200", "scenario.seed=3"]),
    "SL2015, dense": ("sl2015", ["traffic.flow=2200", "scenario.seed=3"]),
}


def _same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind == "f" and b.dtype.kind == "f":
        return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))
    return a.tolist() == b.tolist()


@pytest.mark.parametrize("case", CASES)
def test_sumo_check_changes_no_run_and_finds_no_contact_the_own_check_misses(case):
    driver, overrides = CASES[case]
    sc = load_scenario(None, [*overrides, f"ego.driver={driver}"])
    off = run_scenario(sc)
    on = run_variant(sc, Variant(collision_check=True))
    assert off.trace.keys() == on.trace.keys()
    for col in off.trace:
        assert _same(off.trace[col], on.trace[col]), col
    for key in set(off.summary) - {"wall_s", "message"}:
        assert _same(off.summary[key], on.summary[key]), key
    if case == "stopped B":
        assert on.summary["collisions"] == 1 and on.summary["collision_with"] == "lead"
        # found by both checks at the same step; without SUMO's, by the own check alone
        assert "own overlap check" in on.summary["message"]
        assert "and SUMO" in on.summary["message"]
        assert "SUMO" not in off.summary["message"]
    else:
        assert on.summary["collisions"] == 0
