"""Issue 26 in the real SUMO: the planner's absurd choices are gone (what must hold physically).

Free road (``traffic.flow=0``), 60 s; each run starts and closes its own simulation.
"""

from __future__ import annotations

import numpy as np
import pytest

from runner.config import load_scenario
from runner.sim.simulation import run_scenario

pytestmark = pytest.mark.sumo

HOME = 0


def run(*overrides: str):
    sc = load_scenario(None, ["traffic.flow=0", "scenario.duration=60", *overrides])
    return sc, run_scenario(sc)


def assert_not_stuck(r) -> None:
    """The ego does not stand in the passing lane with the home lane free: it ends in the home
    lane, or it is moving (at least half of B's speed over the last 10 s)."""
    t = np.asarray(r.trace["time"], float)
    lane = np.asarray(r.trace["lane"], int)
    speed = np.asarray(r.trace["speed"], float)
    last = t >= t[-1] - 10.0
    assert lane[-1] == HOME or speed[last].min() > 5.0, (
        f"ends in lane {lane[-1]} at {speed[-1]:.1f} m/s; {r.summary['message']}"
    )


def test_a_b_faster_than_the_passing_lane_is_not_overtaken_into_it():
    # the case: B faster than the ego (29 against 27 m/s, 25 m ahead), the passing
    # lane's lead 67 m ahead at 24.3 m/s braking (1.5 m/s^2) to a stop from the ego's first
    # change. Before: the ego changed out at t = 0 and stood behind the lead from t = 18 s
    sc, r = run(
        "ego.speed=27", "lead.speed=29", "lead.gap=25", "target.lead_gap=67",
        "target.lead_speed=24.3", "target.lead_accel=-1.5",
    )  # fmt: skip
    assert r.summary["collisions"] == 0
    assert_not_stuck(r)
    # no change out while the passing lane's lead, slower than B, is ahead of the ego
    t = np.asarray(r.trace["time"], float)
    start = r.summary["planned_lc_start_s"]
    gaps = np.asarray(r.trace["gap_target_lead"], float)
    if start is not None and not np.isnan(start):
        at = int(np.searchsorted(t, start))
        assert not gaps[at] < 100.0, f"changed out at {start:.2f} s behind a slower lead"


def test_the_pass_is_given_up_when_the_passing_lane_brakes_to_a_stand():
    # B slower (22 m/s, 30 m ahead): the overtake is worth starting; the passing lane's lead
    # (60 m ahead at 30 m/s) brakes at 2 m/s^2 to a stand from the ego's first change. The ego
    # returns to the home lane behind B instead of standing behind the lead
    sc, r = run(
        "ego.speed=27", "lead.speed=22", "lead.gap=30", "target.lead_gap=60",
        "target.lead_speed=30", "target.lead_accel=-2.0",
    )  # fmt: skip
    assert r.summary["collisions"] == 0
    assert r.summary["planned_lc_start_s"] == pytest.approx(0.0, abs=0.1)  # overtake started
    phases = [p for i, p in enumerate(r.trace["phase"]) if i == 0 or p != r.trace["phase"][i - 1]]
    # the change back ended behind B (KEEP_LANE, not DONE): the pass was given up
    assert ["change", "pass", "change_back", "keep_lane"] == phases[:4], phases
    assert np.asarray(r.trace["lane"], int)[-1] == HOME
    assert_not_stuck(r)


def test_the_default_run_does_not_abort_once_the_lane_is_reached():
    # the default run's change back ended 8 cm past the home lane's centre; an abort then drove
    # a full change back into the passing lane
    sc = load_scenario(None, [])
    r = run_scenario(sc)
    assert r.summary["collisions"] == 0
    phases = r.trace["phase"]
    assert "abort" not in phases
    assert r.summary["reversals"] == 0
