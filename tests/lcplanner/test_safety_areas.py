"""lcplanner.clearance.safety_areas: the areas the clearance check uses, for drawing them.

They must be the planner's own: the clearance the check computes for an ego at one instant is the
separation of the ego's body from the nearest of these rectangles, and each is grown as rule 5
says (docs/planner.md).
"""

from __future__ import annotations

import numpy as np
import pytest

from lcplanner.clearance import EgoPath, Traffic, min_clearance, safety_areas
from lcplanner.geometry import sat_separation, vehicle_center
from lcplanner.observation import EgoState, Observation, VehicleState
from lcplanner.params import PlannerParams

P = PlannerParams()


def ego_state(x=1000.0, y=-1.8, v=30.0, lane=0):
    return EgoState(
        x=x, y=y, speed=v, acc=0.0, lat_speed=0.0, lat_acc=0.0, lat_jerk=0.0, length=5.0,
        width=1.8, lane=lane,
    )  # fmt: skip


def car(vid, front, y, v, lane):
    return VehicleState(vid, front, y, v, 0.0, 5.0, 1.8, lane, 0.0)


def test_a_slower_vehicle_ahead_grows_by_the_rule():
    ego = ego_state(v=30.0)
    b = car("b", 1030.0, -1.8, 25.0, 0)  # rear at 1025, 5 m/s slower
    a = safety_areas(Observation(0.0, ego, (b,)), 1, P)
    assert a.ids == ("b",)
    rear = P.safety_distance + P.min_time_gap * 5.0  # the ego closes at 5 m/s
    front = P.safety_distance  # it is slower: nothing more ahead of it
    cx = a.center[0, 0]
    assert cx - a.length[0] / 2 == pytest.approx(1025.0 - rear)
    assert cx + a.length[0] / 2 == pytest.approx(1030.0 + front)
    assert a.center[0, 1] == pytest.approx(-1.8)
    assert a.width[0] == pytest.approx(1.8 + 2 * P.lateral_margin)


def test_a_vehicle_behind_in_the_lane_being_left_gets_no_front_growth():
    ego = ego_state(v=30.0)
    f = car("f", 980.0, -1.8, 35.0, 0)  # behind the ego's rear in lane 0
    to_left = safety_areas(Observation(0.0, ego, (f,)), 1, P)  # leaving lane 0
    staying = safety_areas(Observation(0.0, ego, (f,)), 0, P)
    front_left = to_left.center[0, 0] + to_left.length[0] / 2
    front_stay = staying.center[0, 0] + staying.length[0] / 2
    assert front_left == pytest.approx(980.0)
    assert front_stay == pytest.approx(980.0 + P.safety_distance + P.min_time_gap * 5.0)


def test_vehicles_beyond_sensing_range_have_no_area():
    ego = ego_state()
    far = car("far", 1000.0 + P.sensing_range + 10.0, 1.8, 30.0, 1)
    near = car("near", 1050.0, 1.8, 30.0, 1)
    assert safety_areas(Observation(0.0, ego, (far, near)), 1, P).ids == ("near",)


@pytest.mark.parametrize("seed", range(20))
def test_the_clearance_check_measures_the_distance_to_these_areas(seed):
    rng = np.random.default_rng(seed)
    ego = ego_state(y=float(rng.uniform(-1.8, 1.8)), v=float(rng.uniform(20.0, 36.0)))
    cars = tuple(
        car(
            f"c{i}",
            1000.0 + float(rng.uniform(-60.0, 80.0)),
            float(rng.choice([-1.8, 1.8])),
            float(rng.uniform(20.0, 36.0)),
            0,
        )  # fmt: skip
        for i in range(4)
    )
    cars = tuple(
        VehicleState(c.id, c.x, c.y, c.speed, 0.0, 5.0, 1.8, 0 if c.y < 0 else 1, 0.0) for c in cars
    )
    obs = Observation(0.0, ego, cars)
    dest = int(rng.integers(0, 2))
    a = safety_areas(obs, dest, P)
    centre = vehicle_center(ego.x, ego.y, 0.0, ego.length)
    by_areas = min(
        float(sat_separation(centre, 0.0, 5.0, 1.8, a.center[j], a.heading[j], a.length[j],
                             a.width[j]))
        for j in range(len(a.ids))
    )  # fmt: skip
    one = np.ones((1, 1))
    path = EgoPath(np.zeros(1), ego.x * one, ego.y * one, ego.speed * one, 0.0 * one, one > 0)
    sep, _, _ = min_clearance(path, Traffic.of(obs, P), ego, dest, P)
    if np.isinf(sep[0]):  # the check pruned every neighbour as too far to matter
        assert by_areas > 1.0
    else:
        assert sep[0] == pytest.approx(by_areas, abs=1e-9)
