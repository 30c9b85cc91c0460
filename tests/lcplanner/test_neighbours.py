"""The one neighbourhood query: lead, lag and alongside per lane within sensing range."""

from __future__ import annotations

import dataclasses
import math

import pytest

from lcplanner.neighbours import follower, lane_neighbours, leader, neighbourhood
from lcplanner.observation import EgoState, Observation, VehicleState
from lcplanner.params import PlannerParams
from lcplanner.safety import check_lane

P = PlannerParams()  # sensing_range 150 m
EGO = EgoState(x=100.0, y=-1.8, speed=30.0, acc=0.0, lat_speed=0.0, lat_acc=0.0, lat_jerk=0.0,
               length=5.0, width=1.8, lane=0)  # fmt: skip


def car(vid: str, x: float, lane: int, length: float = 5.0) -> VehicleState:
    return VehicleState(vid, x, -1.8 + 3.6 * lane, 30.0, 0.0, length, 1.8, lane)


def test_lead_lag_and_alongside_by_bumpers():
    cars = [
        car("far_lead", 140.0, 1), car("lead", 112.0, 1),  # rear 107 >= ego front 100
        car("side_front", 103.0, 1), car("side_rear", 96.0, 1),  # overlapping the ego
        car("lag", 95.0, 1), car("far_lag", 60.0, 1),  # front 95 <= ego rear 95
        car("own_lead", 130.0, 0),
    ]  # fmt: skip
    n = lane_neighbours(EGO, cars, 1, P.sensing_range)
    assert n.lead.id == "lead" and n.lead_gap == pytest.approx(7.0)
    assert n.lag.id == "lag" and n.lag_gap == pytest.approx(0.0)
    assert [v.id for v in n.alongside] == ["side_front", "side_rear"]
    own = lane_neighbours(EGO, cars, 0, P.sensing_range)
    assert own.lead.id == "own_lead" and own.lag is None and math.isinf(own.lag_gap)


def test_sensing_range_is_measured_front_bumper_to_front_bumper():
    # 150 m: a lead whose front is 150 m ahead is seen, 150.5 m is not, whatever its length
    seen = car("seen", EGO.x + 150.0, 1, length=20.0)
    unseen = car("unseen", EGO.x + 150.5, 1)
    behind = car("behind", EGO.x - 150.0, 1)
    n = lane_neighbours(EGO, [unseen, seen, behind], 1, P.sensing_range)
    assert n.lead is seen and n.lag is behind
    assert lane_neighbours(EGO, [unseen], 1, P.sensing_range).lead is None


def test_planner_and_gap_check_see_the_same_neighbours():
    cars = (car("a", 180.0, 1), car("b", 120.0, 1), car("c", 97.0, 1), car("d", 40.0, 1))
    obs = Observation(0.0, EGO, cars)
    n = neighbourhood(obs, 1, P)
    rep = check_lane(obs, 1, P)
    assert leader(obs, 1, P) is n.lead and follower(obs, 1, P) is n.lag
    assert (rep.lead.vehicle, rep.lag.vehicle) == (n.lead.id, n.lag.id)
    assert rep.lead.gap == n.lead_gap and rep.lag.gap == n.lag_gap
    assert rep.alongside == tuple(v.id for v in n.alongside) == ("c",)


def test_a_snapshot_tuple_gives_what_a_list_of_the_same_vehicles_gives():
    # a tuple is split into all its lanes once and kept; every answer must be the per-lane one
    cars = (
        car("a", 180.0, 1), car("b", 120.0, 1), car("tie1", 130.0, 0), car("tie2", 130.0, 0),
        car("c", 97.0, 1), car("d", 40.0, 1), car("e", 60.0, 0), car("far", 300.0, 0),
        car("nan", math.nan, 1),
    )  # fmt: skip
    egos = [EGO, dataclasses.replace(EGO, x=125.0), dataclasses.replace(EGO, length=12.0)]
    for ego in egos:
        for lane in (0, 1, 2):
            for rng in (150.0, 50.0):
                got = lane_neighbours(ego, cars, lane, rng)
                want = lane_neighbours(ego, list(cars), lane, rng)
                assert got == want
                assert got.lane == lane
                again = lane_neighbours(ego, cars, lane, rng)
                assert again == want
    # the ties keep the first in order, as the per-lane pass does
    assert lane_neighbours(EGO, cars, 0, 150.0).lead.id == "tie1"
    # a new snapshot (equal in value or not) is split afresh
    moved = tuple(dataclasses.replace(v, x=v.x + 20.0) for v in cars)
    assert lane_neighbours(EGO, moved, 1, 150.0).lead.id == "c"
