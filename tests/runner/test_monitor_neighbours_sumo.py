"""The safety monitor's lead and lag are the planner's (lcplanner.neighbours), on real SUMO states.

The monitor asks about the ego's path (every vehicle whose lateral extent overlaps the ego's
footprint) where the planner asks about a lane; wherever the two are the same set of vehicles
(the ego and everyone around it inside their lanes' bands) they must name the same lead and lag
with the same gaps, and the trace's recorded lead gap is that gap.
"""

from __future__ import annotations

import math

import pytest

from lcplanner.neighbours import lane_neighbours
from runner.config import load_scenario
from runner.road import LANE_WIDTH
from runner.sim.actors import EGO_ID
from runner.sim.network import lane_center_y
from runner.sim.safety_monitor import SafetyMonitor
from runner.sim.simulation import run_scenario

pytestmark = pytest.mark.sumo


def in_own_band(v) -> bool:
    """The vehicle's lateral extent lies inside its own lane (it straddles no line)."""
    centre = lane_center_y(v.lane)
    return abs(v.y - centre) + 0.5 * v.width < 0.5 * LANE_WIDTH


def test_monitor_lead_and_lag_are_lane_neighbours_on_sumo_observations():
    sc = load_scenario(None, ["scenario.duration=30", "traffic.flow=1500", "scenario.seed=3"])
    result = run_scenario(sc, keep_seen=True)
    assert result.seen, "the run kept its observations"
    gap_lead = result.trace["gap_lead"]
    checked = leads = lags = 0
    for row, (t, ego, neighbours) in enumerate(result.seen):
        if not (ego.heading == 0.0 and in_own_band(ego)):
            continue
        if not all(in_own_band(v) for v in neighbours):
            continue
        monitor = SafetyMonitor(EGO_ID)
        monitor.update(t, ego, neighbours)
        path = monitor.path
        lane = lane_neighbours(ego, neighbours, ego.lane, sc.planner.sensing_range)
        assert path is not None
        assert (path.lead and path.lead.id, path.lag and path.lag.id) == (
            lane.lead and lane.lead.id,
            lane.lag and lane.lag.id,
        ), f"t = {t} s"
        assert path.lead_gap == pytest.approx(lane.lead_gap, abs=1e-9)
        assert path.lag_gap == pytest.approx(lane.lag_gap, abs=1e-9)
        recorded = gap_lead[row]
        if lane.lead is None:
            assert math.isnan(recorded)
        else:
            assert recorded == pytest.approx(path.lead_gap, abs=1e-9)
        checked += 1
        leads += lane.lead is not None
        lags += lane.lag is not None
    # the comparison covered most of the run, with leads and lags present in many steps
    assert checked > 0.5 * len(result.seen)
    assert leads > 100 and lags > 100
