"""Collisions of bench/bench_adversarial.py, re-run in the real SUMO (issue 9, third session).

Each case is one draw of the benchmark that collided, with what must hold physically now.
"""

from __future__ import annotations

import numpy as np
import pytest

from runner.config import load_scenario
from runner.simulation import run_scenario

pytestmark = pytest.mark.sumo

#: B brakes hard from the ego's first lane change (6.0 and 5.0 m/s^2, to a stop) while the
#: target-lane lag accelerates (2.9 and 5.0 m/s^2): within a_min no option stays out of both
#: their safety-critical areas. The planner used to run on alongside B, alternating aborts
#: between the lanes every step, and passed the stopping B with 1 mm to spare at 22 m/s
#: closing speed (SUMO, which checks along one lane, reported the contact).
B_BRAKES_LAG_CLOSES = {
    "seed 9 draw 182": (
        "scenario.seed=1600443198", "ego.speed=26.1643", "ego.target_speed=39.731",
        "lead.speed=17.2868", "lead.gap=37.9539", "lead.accel=-5.9786",
        "traffic.flow=1154.0749", "traffic.speed_mean=30.3921", "traffic.speed_dev=0.1427",
        "target.lead_accel=0.0", "target.lag_gap=55.869", "target.lag_speed=30.3591",
        "target.lag_accel=2.8675",
    ),
    "seed 9 draw 288": (
        "scenario.seed=1445604133", "ego.speed=29.1288", "ego.target_speed=32.9709",
        "lead.speed=15.9305", "lead.gap=54.3765", "lead.accel=-4.9952",
        "traffic.flow=2260.7003", "traffic.speed_mean=33.6123", "traffic.speed_dev=0.1474",
        "target.lead_gap=57.3842", "target.lead_speed=23.4582", "target.lead_accel=0.0",
        "target.lag_gap=12.5776", "target.lag_speed=19.6055", "target.lag_accel=4.9752",
    ),
}  # fmt: skip


def _lateral_gap_alongside(r, vid: str, length: float = 5.0, width: float = 1.8) -> float:
    """[m] the smallest lateral gap between the ego's and ``vid``'s bodies over the steps where
    their lengths overlap along the road (inf if they never do); straight bodies."""
    x = np.asarray(r.trace["x"], float)
    y = np.asarray(r.trace["y"], float)
    other = r.actor_paths[vid]
    along = np.abs(x - other[:, 0]) < length
    if not along.any():
        return np.inf
    return float((np.abs(y - other[:, 1]) - width)[along].min())


@pytest.mark.parametrize("name", sorted(B_BRAKES_LAG_CLOSES))
def test_b_braking_hard_while_the_lag_closes_leaves_the_ego_clear(name):
    sc = load_scenario(None, list(B_BRAKES_LAG_CLOSES[name]))
    r = run_scenario(sc)
    s = r.summary
    assert s["start_unavoidable"] is False  # braking at once avoids B
    assert s["collisions"] == 0 and s["status"] not in ("collision", "error"), s["message"]
    # no near miss either: at least 1 m bumper to bumper to whatever is in its path, and never
    # alongside B with less than the planner's lateral margin between the bodies
    assert s["min_gap_m"] >= 1.0
    assert _lateral_gap_alongside(r, "lead") >= sc.planner.lateral_margin
    # it braked, within its emergency limit
    lon = np.asarray(r.trace["lon_acc"], float)
    assert lon.min() < sc.planner.a_min + 0.5
    assert lon.min() >= sc.planner.a_emergency - 0.1
