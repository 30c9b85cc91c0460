"""The fail-safe invariant (lcplanner.failsafe; docs/planner.md, "The invariant").

What must hold: the ego, braking at a_emergency from where it is, stops clear of every vehicle
ahead of or alongside it in the lanes its body passes, even if those brake at the bound to a
stop; vehicles behind do not count (their duty of a safe distance). And the planner adopts a
trajectory only if from its next step such a continuation exists (a property test over random
states whose neighbours obey the bounds).
"""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from lcplanner.behaviour import plan
from lcplanner.command import LonCommand, LonMode
from lcplanner.failsafe import EMERGENCY_JERK, check, fail_safe, holds
from lcplanner.kinematics import ramp_hold_at, stop_time
from lcplanner.observation import EgoState, Observation, Phase, PlannerState, Road, VehicleState
from lcplanner.params import PlannerParams

ROAD = Road()
P = PlannerParams()
VT = 36.111


def ego(v, x=0.0, lane=0, acc=0.0, y=None, lat_speed=0.0):
    y = ROAD.center(lane) if y is None else y
    return EgoState(x, y, v, acc, lat_speed, 0.0, 0.0, 5.0, 1.8, ROAD.lane_at(y))


def car(id, front, lane, v, acc=0.0, y=None, lat_speed=0.0):
    y = ROAD.center(lane) if y is None else y
    return VehicleState(id, front, y, v, acc, 5.0, 1.8, ROAD.lane_at(y), lat_speed=lat_speed)


def stopping_distance(v, a0=0.0):
    t = stop_time(v, a0, P.a_emergency, EMERGENCY_JERK)
    return ramp_hold_at(v, a0, P.a_emergency, EMERGENCY_JERK, t)[0]


def test_a_standing_vehicle_counts_exactly_from_the_ego_s_stopping_distance():
    d = stopping_distance(30.0)
    # the rear of a standing vehicle just beyond where the ego stands: clear; just short: not
    beyond = fail_safe(ego(30.0), (car("s", d + 5.0 + 0.3, 0, 0.0),), ROAD, P)
    short = fail_safe(ego(30.0), (car("s", d + 5.0 - 0.3, 0, 0.0),), ROAD, P)
    assert beyond.ok and not short.ok
    assert short.binding == "s"
    assert math.isclose(short.stop_gap, -0.3, abs_tol=1e-6)  # where the ego would stand


def test_a_leader_may_brake_at_the_bound_and_the_ego_still_stops_behind_it():
    # same speed, 1 s behind: the ego loses only what its braking's build-up costs
    assert fail_safe(ego(30.0), (car("b", 30.0 + 5.0, 0, 30.0),), ROAD, P).ok
    # 0.1 m behind at the same speed, the build-up (0.2 s at 40 m/s^3) is too slow
    assert not fail_safe(ego(30.0), (car("b", 0.1 + 5.0, 0, 30.0),), ROAD, P).ok
    # a leader braking harder than the bound is taken at its own deceleration
    hard = fail_safe(ego(30.0), (car("b", 20.0 + 5.0, 0, 30.0, acc=-12.0),), ROAD, P)
    soft = fail_safe(ego(30.0), (car("b", 20.0 + 5.0, 0, 30.0, acc=-1.0),), ROAD, P)
    assert soft.ok and soft.stop_gap > hard.stop_gap


def test_vehicles_behind_and_in_the_other_lane_do_not_count():
    behind = car("lag", -8.0, 0, 40.0)  # closing fast from behind in the ego's lane
    beside = car("side", 3.0, 1, 0.0)  # standing alongside in the other lane, not moving over
    assert fail_safe(ego(30.0), (behind, beside), ROAD, P).ok


def test_a_vehicle_moving_over_counts_from_when_its_body_can_reach_the_ego_s():
    # 30 m ahead in the other lane at 10 m/s, its body's edge 1.8 m from the ego's lane band
    y = ROAD.center(1)
    over = car("cut", 30.0 + 5.0, 1, 10.0, y=y, lat_speed=-1.0)
    still = dataclasses.replace(over, lat_speed=0.0)
    assert not fail_safe(ego(30.0), (over,), ROAD, P).ok
    assert fail_safe(ego(30.0), (still,), ROAD, P).ok
    # moving away from the ego: never reaches it
    assert fail_safe(ego(30.0), (dataclasses.replace(over, lat_speed=1.0),), ROAD, P).ok


def test_passing_a_cut_in_only_if_it_brakes_is_no_continuation():
    # 8 m ahead at 16.7 m/s moving over at 1.5 m/s; the ego at 36.1 m/s braking hard would be
    # past it when it arrives if it braked at the bound too, and alongside it if it does not
    cut = car("cut", 8.0 + 5.0, 1, 16.667, y=1.35, lat_speed=-1.5)
    assert not fail_safe(ego(36.111), (cut,), ROAD, P).ok


def test_the_bound_holds_from_the_instant_the_leader_is_seen():
    # a leader seen at 30 m/s, 4 m ahead of an ego at 30 m/s: checking the ego's next step,
    # the leader may already have braked at the bound during that step
    lead = car("b", 4.0 + 5.0, 0, 30.0)
    obs = Observation(0.0, ego(30.0), (lead,), ROAD, VT, 0)
    cruise = LonCommand(0.0, 0.0, 30.0, 0.0, 0.0, 5.0, LonMode.CRUISE)
    dt, b = P.check_dt, P.failsafe_decel
    braked = dataclasses.replace(
        lead, x=lead.x + 30.0 * dt - 0.5 * b * dt * dt, speed=30.0 - b * dt, acc=-b
    )
    nxt = ego(30.0, x=30.0 * dt)
    assert check(obs, None, cruise, P).ok == fail_safe(nxt, (braked,), ROAD, P).ok
    assert not fail_safe(nxt, (braked,), ROAD, P).ok
    # the same leader taken as seen one step later (at its own acceleration) would pass
    assert fail_safe(nxt, (dataclasses.replace(lead, x=lead.x + 30.0 * dt),), ROAD, P).ok


def test_a_vehicle_leaving_the_ego_s_lane_slowly_is_not_taken_to_leave_fast():
    # 2 m ahead, braking hard, drifting out of the ego's lane at 6 cm/s: still in its way
    drift = car("l", 2.0 + 5.0, 0, 30.0, acc=-8.0, y=ROAD.center(0) + 0.01, lat_speed=0.06)
    assert not fail_safe(ego(30.0), (drift,), ROAD, P).ok


def test_alongside_in_the_ego_s_lane_is_no_continuation():
    assert not fail_safe(ego(20.0), (car("x", 2.0, 0, 20.0),), ROAD, P).ok


def random_state(draw):
    """An ego in the right lane and neighbours obeying the prediction's bounds."""
    v = draw(st.floats(8.0, 38.0))
    acc = draw(st.floats(-2.0, 1.0))
    cars = []
    for i in range(draw(st.integers(0, 4))):
        lane = draw(st.integers(0, 1))
        front = draw(st.floats(-60.0, 150.0))
        speed = draw(st.floats(0.0, 40.0))
        a = draw(st.floats(-P.failsafe_decel, 1.0))
        lat = draw(st.sampled_from((0.0, 0.0, -0.6, -1.2))) if lane == 1 else 0.0
        cars.append(car(f"v{i}", front, lane, speed, acc=a, lat_speed=lat))
    return ego(v, acc=acc), tuple(cars)


@st.composite
def states(draw):
    return random_state(draw)


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(states())
def test_every_adopted_trajectory_keeps_a_fail_safe_continuation(state):
    e, cars = state
    # no body overlaps another's at the start
    assume(all(c.rear > e.x + 0.5 or c.x < e.rear - 0.5 or c.lane != e.lane for c in cars))
    obs = Observation(0.0, e, cars, ROAD, VT, 0)
    assume(holds(obs, None, P).ok)  # the invariant held before this step
    out = plan(obs, PlannerState(), P)
    assert out.fail_safe is not None and out.fail_safe.ok, out.reason


#: a counterexample (issue 26, open): 3.6 s into the change, a car 28 m ahead in the target
#: lane at 5.1 m/s, braking. A continuation exists (braking at once, the quickest way back),
#: but no option of the re-check is that continuation (its emergency slow-downs brake to the
#: end speeds of a grid over the lateral profile's remaining time), and where no option keeps
#: the invariant the choice is by the latest predicted contact, not the least impact speed.
SLOW_CAR_AHEAD = ((ego(27.4), (car("v0", 28.1, 1, 5.1, acc=-1.15),)), 3.6)


@pytest.mark.xfail(
    strict=True,
    reason="issue 26: the re-check's options lack the fail-safe continuation itself "
    "(SLOW_CAR_AHEAD)",
)
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@example(*SLOW_CAR_AHEAD)
@given(states(), st.floats(0.2, 4.0))
def test_while_changing_lane_every_adopted_trajectory_keeps_a_fail_safe_continuation(state, s):
    e, cars = state
    # a change (change mode) begun on a free road, now s seconds into it, among the drawn
    # neighbours
    params = dataclasses.replace(P, behaviour="change")
    start = plan(Observation(0.0, ego(e.speed), (), ROAD, VT, 0), PlannerState(), params)
    assume(start.state.phase is Phase.CHANGE)
    man = start.state.manoeuvre
    assert man is not None
    assume(s < man.trajectory.duration - 0.1)
    sample = man.at(s)
    now = EgoState(
        float(sample.x[0]), float(sample.y[0]), float(sample.vx[0]), float(sample.ax[0]),
        float(sample.vy[0]), float(sample.ay[0]), float(sample.jy[0]), 5.0, 1.8,
        ROAD.lane_at(float(sample.y[0])),
    )  # fmt: skip
    moved = tuple(dataclasses.replace(c, x=c.x + now.x) for c in cars)
    assume(all(c.rear > now.x + 0.5 or c.x < now.rear - 0.5 or c.lane != now.lane for c in moved))
    obs = Observation(s, now, moved, ROAD, VT, 0)
    assume(holds(obs, man, params).ok)  # the invariant held before this step
    out = plan(obs, start.state, params)
    assert out.fail_safe is not None and out.fail_safe.ok, out.reason
