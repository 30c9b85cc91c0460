"""The run-time half of ``start_unavoidable``: can braking at once avoid the vehicle ahead as it
actually drove? (issue 9: a B forced by its own slower leader to brake from t = 0)."""

from __future__ import annotations

import numpy as np
import pytest

from lcplanner.longitudinal import EMERGENCY_JERK
from runner.config import load_scenario
from runner.sim.metrics import unavoidable_behind_path
from runner.sim.simulation import run_scenario

T = np.round(np.arange(1, 201) * 0.05, 6)  # 10 s of run time at the default step


def braking(rear0: float, v: float, decel: float) -> np.ndarray:
    """The rear bumper of a vehicle braking at ``decel`` from run time 0 to a stand."""
    t_stop = v / decel
    t = np.minimum(T, t_stop)
    return rear0 + v * t - 0.5 * decel * t**2


def test_a_vehicle_at_the_egos_speed_is_never_reached():
    assert not unavoidable_behind_path(T, 10.0 + 30.0 * T, 0.0, 30.0, -8.0)


def test_b_braking_from_the_start_can_need_more_than_a_emergency():
    # the second set's draw 140: ego 33.84 m/s, B 17.17 m/s 28.65 m ahead, braking at 4.5 m/s^2
    # from t = 0 (forced by a slower car ahead of it). The ego at -8 m/s^2 closes at 3.5 m/s^2
    # relative: 16.67^2 / 7 = 39.7 m > 28.65 m, so braking alone cannot avoid it ...
    assert unavoidable_behind_path(T, braking(28.65, 17.17, 4.5), 0.0, 33.84, -8.0)
    # ... while with 45 m it can (the ramp costs about 0.4 m more than the 39.7 m)
    assert not unavoidable_behind_path(T, braking(45.0, 17.17, 4.5), 0.0, 33.84, -8.0)


def test_a_stand_ahead_at_the_stopping_distance_boundary():
    # a car standing ahead; the ego at 20 m/s: the ramp (0.2 s) travels 20 t - J t^3 / 6 and
    # leaves 20 - J t^2 / 2, then it brakes at 8 m/s^2 to a stand
    t_r = 8.0 / EMERGENCY_JERK
    v_r = 20.0 - 0.5 * EMERGENCY_JERK * t_r**2
    stop = 20.0 * t_r - EMERGENCY_JERK * t_r**3 / 6.0 + v_r**2 / 16.0
    assert not unavoidable_behind_path(T, np.full(T.size, stop + 0.05), 0.0, 20.0, -8.0)
    assert unavoidable_behind_path(T, np.full(T.size, stop - 0.05), 0.0, 20.0, -8.0)


def test_after_the_record_the_vehicle_keeps_its_last_speed():
    # the record ends at 1 s while the ego, braking, still closes on B at 10 m/s: B kept at its
    # last speed is reached after the record; a B never seen counts for nothing
    short = T[:20]
    rear = 12.0 + 10.0 * short
    assert unavoidable_behind_path(short, rear, 0.0, 35.0, -8.0)
    assert not unavoidable_behind_path(short, rear + 60.0, 0.0, 35.0, -8.0)
    assert not unavoidable_behind_path(T, np.full(T.size, np.nan), 0.0, 35.0, -8.0)


@pytest.mark.sumo
def test_a_collision_with_b_braking_from_t0_is_labelled_unavoidable():
    # B scripted to brake at 4.5 m/s^2 from t = 0: the constant-speed bound at t = 0 finds it
    # avoidable (16.67 m/s closing over 28.65 m needs about 5.3 m/s^2), B's real motion does
    # not. With 60 m the planner's braking stops the ego behind B and nothing is unavoidable.
    keys = ["traffic.flow=0", "scenario.duration=8", "ego.speed=33.84", "ego.target_speed=39.5",
            "lead.speed=17.17", "lead.accel=-4.5", "lead.accel_start=0"]  # fmt: skip
    hard = run_scenario(load_scenario(None, [*keys, "lead.gap=28.65"])).summary
    assert (hard["status"], hard["collision_with"]) == ("collision", "lead")
    assert hard["start_unavoidable"] is True
    soft = run_scenario(load_scenario(None, [*keys, "lead.gap=60"])).summary
    assert soft["collisions"] == 0 and soft["start_unavoidable"] is False
