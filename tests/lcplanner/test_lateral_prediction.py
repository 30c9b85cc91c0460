"""Neighbours changing lanes are predicted moving sideways (lcplanner.clearance.Traffic)."""

from __future__ import annotations

import numpy as np
import pytest

from lcplanner.clearance import Traffic
from lcplanner.observation import EgoState, Observation, VehicleState
from lcplanner.params import PlannerParams

TAU = np.array([0.0, 0.5, 1.0, 2.0, 5.0])


def traffic_of(*cars: VehicleState) -> Traffic:
    ego = EgoState(0.0, -1.8, 20.0, 0.0, 0.0, 0.0, 0.0, 5.0, 1.8, 0)
    return Traffic.of(Observation(0.0, ego, cars), PlannerParams())


def car(y: float, lateral: float, lane: int, speed: float = 15.0) -> VehicleState:
    """A car 30 m behind the ego moving sideways at ``lateral`` [m/s]."""
    return VehicleState("c", -30.0, y, speed, 0.0, 5.0, 1.8, lane, 0.0, lateral)


def test_a_car_changing_out_of_the_egos_lane_reaches_the_next_lane_centre_and_stays():
    # left at 1.2 m/s (SUMO: 3.6 m in --lanechange.duration 3 s), 0.72 m left of the line
    y = traffic_of(car(0.72, 1.2, 1)).predict_y(TAU)[0]
    assert y == pytest.approx([0.72, 1.32, 1.8, 1.8, 1.8])


def test_a_car_changing_into_the_egos_lane_is_predicted_into_it():
    # from 0.12 m right of the passing lane's centre, moving right: heading for lane 0's centre
    y = traffic_of(car(1.68, -1.2, 1)).predict_y(TAU)[0]
    assert y == pytest.approx([1.68, 1.08, 0.48, -0.72, -1.8])


def test_a_car_keeping_its_lane_keeps_its_y():
    y = traffic_of(car(1.8, 0.0, 1), car(-1.75, 0.01, 0)).predict_y(TAU)
    assert np.array_equal(y, np.array([[1.8] * 5, [-1.75] * 5]))
