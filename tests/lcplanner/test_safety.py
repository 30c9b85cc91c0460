"""Gap acceptance: required gaps grow with speed and closing speed; the binding rule is named."""

from __future__ import annotations

import dataclasses

import pytest

from lcplanner.observation import EgoState, Observation, Road, VehicleState
from lcplanner.params import PlannerParams
from lcplanner.safety import check_lane, lag_check, lead_check, required_gap, rss_distance

ROAD = Road()
P = PlannerParams()


def ego(x=0.0, v=27.778, lane=0):
    return EgoState(x, ROAD.center(lane), v, 0.0, 0.0, 0.0, 0.0, 5.0, 1.8, lane)


def car(id, front, lane, v):
    return VehicleState(id, front, ROAD.center(lane), v, 0.0, 5.0, 1.8, lane)


def test_time_gap_binds_between_equal_speeds():
    # equal speeds: no closing, so D_s plus one second of the rear vehicle's travel
    req, rule = required_gap(30.0, 30.0, P, lag=False)
    assert (req, rule) == (pytest.approx(3.0 + 30.0), "time gap")


def test_ttc_binds_when_closing_fast():
    # rear 15 m/s faster: 3 s to collision needs 45 m (+ D_s) > 3 + 1 s * 20 m/s
    req, rule = required_gap(20.0, 5.0, P, lag=False)
    assert rule == "ttc"
    assert req == pytest.approx(3.0 + 3.0 * 15.0)


def test_un_r79_lag_rule_by_hand():
    # lag at 40 m/s, ego at 27: dv = 13; 13 * 0.4 + 13^2 / 6 + 27 * 1 = 60.37 m: larger than the
    # time gap (3 + 40 = 43 m) and the TTC rule (3 + 39 = 42 m)
    req, rule = required_gap(40.0, 27.0, P, lag=True, v_ego=27.0)
    assert rule == "UN R79"
    assert req == pytest.approx(13 * 0.4 + 13**2 / 6 + 27.0)


def test_required_gap_grows_with_speed_and_closing_speed():
    base = required_gap(25.0, 25.0, P, lag=True)[0]
    assert required_gap(30.0, 30.0, P, lag=True)[0] > base  # faster, same closing speed
    assert required_gap(30.0, 25.0, P, lag=True)[0] > required_gap(25.0, 25.0, P, lag=True)[0]
    # a rear vehicle slower than the front one still keeps at least D_s and its time gap
    assert required_gap(20.0, 30.0, P, lag=True)[0] >= 3.0 + 20.0 * P.min_time_gap - 1e-9


def test_rss_distance_by_hand_and_as_an_option():
    p = dataclasses.replace(P, gap_model="rss")
    # v_r = v_f = 30: 30*0.5 + 0.5*2*0.25 + (31)^2 / 8 - 900 / 16 = 15 + 0.25 + 120.125 - 56.25
    d = rss_distance(30.0, 30.0, p)
    assert d == pytest.approx(79.125)
    req, rule = required_gap(30.0, 30.0, p, lag=True)
    assert (req, rule) == (pytest.approx(79.125), "RSS")
    # the default model ignores RSS
    assert required_gap(30.0, 30.0, P, lag=True)[1] != "RSS"
    # a much faster front car needs no RSS distance: clipped at 0
    assert rss_distance(5.0, 40.0, p) == 0.0


def test_lead_and_lag_checks_measure_bumper_to_bumper():
    e = ego(x=100.0)
    lead = car("L", 150.0, 1, 27.778)  # rear at 145: gap 45 m
    lag = car("G", 60.0, 1, 27.778)  # ego rear at 95: gap 35 m
    assert lead_check(e, lead, P).gap == pytest.approx(45.0)
    assert lag_check(e, lag, P).gap == pytest.approx(35.0)
    assert lead_check(e, lead, P).ok and lag_check(e, lag, P).ok  # 30.8 m required each


def test_lane_with_close_lag_is_refused_naming_the_lag_gap():
    e = ego(x=100.0)
    obs = Observation(0.0, e, (car("G", 85.0, 1, 33.0),), ROAD)
    rep = check_lane(obs, 1, P)
    assert not rep.ok
    assert "lag gap to 'G' 10.0 m <" in rep.describe()


def test_vehicle_alongside_refuses_the_lane():
    e = ego(x=100.0)
    obs = Observation(0.0, e, (car("A", 102.0, 1, 27.0),), ROAD)
    rep = check_lane(obs, 1, P)
    assert not rep.ok and rep.alongside == ("A",)
    assert "alongside" in rep.describe()


def test_empty_lane_and_far_vehicles_are_accepted():
    e = ego(x=100.0)
    far = car("F", 100.0 + P.sensing_range + 50.0, 1, 10.0)  # beyond sensing range: not seen
    rep = check_lane(Observation(0.0, e, (far,), ROAD), 1, P)
    assert rep.ok
    assert rep.lead.vehicle == "" and rep.lag.vehicle == ""


# --- braking needed to avoid a vehicle ahead --------------------------------------------------


def _min_gap_braking(gap, v_rear, v_front, a_front, b, dt=1e-3, horizon=60.0):
    """Smallest gap over time when the rear brakes at b from now (both stop at zero speed)."""
    import numpy as np

    t = np.arange(0.0, horizon, dt)
    tr = np.minimum(t, v_rear / b) if b > 0 else t
    xr = v_rear * tr - 0.5 * b * tr * tr
    d = max(-a_front, 0.0)
    tf = np.minimum(t, v_front / d) if d > 0 else t
    xf = gap + v_front * tf - 0.5 * d * tf * tf
    return float((xf - xr).min())


@pytest.mark.parametrize(
    "gap, v_rear, v_front, a_front",
    [
        (40.0, 30.0, 0.0, 0.0),  # a standing obstacle: v^2 / (2 gap)
        (40.0, 30.0, 20.0, 0.0),  # a slower leader at constant speed
        (10.0, 20.0, 20.0, -6.0),  # equal speeds, the leader brakes hard until it stops
        (30.0, 30.0, 25.0, -2.0),  # the speeds match while the leader still moves
        (25.0, 30.0, 8.0, -4.0),  # the leader stops before the speeds match
    ],
)
def test_braking_to_avoid_is_just_enough(gap, v_rear, v_front, a_front):
    from lcplanner.safety import braking_to_avoid

    b = braking_to_avoid(gap, v_rear, v_front, a_front)
    assert b > 0.0
    # braking at b keeps the bodies apart (to the sampling step), 3 % less does not
    assert _min_gap_braking(gap, v_rear, v_front, a_front, b) >= -0.01
    assert _min_gap_braking(gap, v_rear, v_front, a_front, 0.97 * b) < 0.0


def test_braking_to_avoid_closed_forms():
    from lcplanner.safety import braking_to_avoid

    assert braking_to_avoid(40.0, 30.0, 0.0) == pytest.approx(30.0**2 / 80.0)
    assert braking_to_avoid(40.0, 30.0, 20.0) == pytest.approx(10.0**2 / 80.0)
    assert braking_to_avoid(40.0, 20.0, 30.0) == 0.0  # opening: nothing to do
    assert braking_to_avoid(40.0, 20.0, 30.0, a_front=1.5) == 0.0  # acceleration not counted on
    assert braking_to_avoid(0.0, 20.0, 30.0) == float("inf")  # already touching
