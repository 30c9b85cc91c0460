"""The trace's gaps are the planner's: one neighbourhood query (no SUMO needed)."""

from __future__ import annotations

import math

from lcplanner.neighbours import lane_neighbours
from lcplanner.observation import VehicleState
from runner.sim.metrics import trace_gaps as _gaps


def car(vid: str, x: float, lane: int) -> VehicleState:
    return VehicleState(vid, x, -1.8 + 3.6 * lane, 30.0, 0.0, 5.0, 1.8, lane)


def test_recorded_gaps_are_the_planners_lead_and_lag_gaps():
    ego = car("ego", 100.0, 0)
    cars = (car("B", 130.0, 0), car("L", 150.0, 1), car("side", 102.0, 1), car("G", 80.0, 1))
    lead, t_lead, t_lag = _gaps(ego, cars, 0, 150.0)
    own = lane_neighbours(ego, cars, 0, 150.0)
    other = lane_neighbours(ego, cars, 1, 150.0)
    assert (
        (lead, t_lead, t_lag) == (own.lead_gap, other.lead_gap, other.lag_gap) == (25.0, 45.0, 15.0)
    )
    # nobody within range: NaN (an empty CSV cell), as before
    assert all(math.isnan(g) for g in _gaps(ego, (car("far", 400.0, 1),), 0, 150.0))
