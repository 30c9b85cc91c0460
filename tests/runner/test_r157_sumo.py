"""UN R157's critical scenarios in real SUMO: the scripted cut-in, cut-out and lead braking, the
reference drivers as egos, and the verdict ``preventable`` on a collision.

Free road (flow 0) and short runs: the actors' motion is checked against what the keys say,
then the planner against the regulation's three scenario types.
"""

from __future__ import annotations

import numpy as np
import pytest

from runner.config import load_scenario
from runner.results import write_neighbours
from runner.road import LANE_WIDTH
from runner.sim.network import lane_center_y
from runner.sim.simulation import run_scenario

KMH = 1.0 / 3.6
FREE = ("traffic.flow=0", "ego.speed=27.778", "ego.target_speed=27.778")


def scenario(*keys: str, duration: float = 10.0):
    return load_scenario(None, [*FREE, f"scenario.duration={duration}", *keys])


def lateral_path(r, vid: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(run time, x, y) of a named actor at every trace row where the ego saw it."""
    xy = r.actor_paths[vid]
    seen = np.isfinite(xy[:, 0])
    return np.asarray(r.trace["time"])[seen], xy[seen, 0], xy[seen, 1]


def test_the_cut_in_vehicle_moves_in_at_its_lateral_speed_and_held_speed():
    # far ahead, slower than nobody: its move is free of any leader, and the ego's too
    sc = scenario(
        "lead.gap=200", "lead.speed=27.778", "cut_in.gap=60", "cut_in.speed=25",
        "cut_in.lateral_speed=0.8", "cut_in.start=1.0", duration=10.0,
    )  # fmt: skip
    r = run_scenario(sc, keep_seen=True)
    t, x, y = lateral_path(r, "cut_in")
    y_from, y_to = lane_center_y(1), lane_center_y(0)
    # the centre of the lane beside the ego until run time 1.0 s, then 0.8 m/s towards the ego's
    assert np.allclose(y[t <= 1.0 + 1e-9], y_from)
    moving = (t > 1.0 + 1e-9) & (t < 1.0 + LANE_WIDTH / 0.8 - 1e-9)
    assert np.allclose(y[moving], y_from - 0.8 * (t[moving] - 1.0), atol=1e-6)
    assert np.allclose(y[t >= 1.0 + LANE_WIDTH / 0.8], y_to)  # centred in the ego's lane, stays
    assert np.allclose(np.diff(x) / np.diff(t), 25.0, atol=1e-6)  # its speed held all along
    assert r.summary["collisions"] == 0


def test_cut_out_reveals_a_standing_obstacle_and_neighbours_csv_names_the_actors(tmp_path):
    sc = scenario(
        "lead.gap=40", "lead.speed=27.778", "cut_out.lateral_speed=1.0", "cut_out.start=1",
        "cut_out.obstacle_gap=60", "cut_out.obstacle_speed=0", duration=8.0,
    )  # fmt: skip
    r = run_scenario(sc, keep_seen=True)
    t, x, y = lateral_path(r, "lead")
    assert np.allclose(y[t <= 1.0 + 1e-9], lane_center_y(0))
    moving = (t > 1.0 + 1e-9) & (t < 1.0 + LANE_WIDTH - 1e-9)
    assert np.allclose(y[moving], lane_center_y(0) + (t[moving] - 1.0), atol=1e-6)
    assert np.allclose(y[t >= 1.0 + LANE_WIDTH], lane_center_y(1))
    assert np.allclose(np.diff(x) / np.diff(t), 27.778, atol=1e-6)
    _, ox, oy = lateral_path(r, "obstacle")
    b_front0 = r.trace["x"][0] - 27.778 * r.trace["time"][0] + 40.0 + 5.0
    assert np.allclose(ox, ox[0]) and np.allclose(oy, lane_center_y(0))  # it stands
    assert ox[0] == pytest.approx(b_front0 + 60.0 + 5.0, abs=0.01)
    path = write_neighbours(tmp_path / "neighbours.csv", r.seen)
    roles = dict(line.split(",")[1:3] for line in path.read_text().splitlines()[1:])
    assert roles["lead"] == "B" and roles["obstacle"] == "obstacle"


def test_a_braking_lead_stops_and_stays_standing():
    sc = scenario(
        "lead.gap=41.667", "lead.speed=27.778", "lead.accel=-6", "lead.accel_start=1",
        duration=10.0,
    )  # fmt: skip
    r = run_scenario(sc)
    t, x, _ = lateral_path(r, "lead")
    v = np.diff(x) / np.diff(t)
    braking = (t[1:] > 1.0 + 0.1) & (t[1:] < 1.0 + 27.778 / 6.0 - 0.1)
    assert np.allclose(np.diff(v[braking]) / np.diff(t[1:][braking]), -6.0, atol=1e-3)
    stopped = t[1:] > 1.0 + 27.778 / 6.0 + 0.1
    assert stopped.any() and np.allclose(v[stopped], 0.0, atol=1e-9)


def test_runs_with_r157_actors_are_deterministic():
    keys = ("lead.gap=60", "cut_in.gap=20", "cut_in.speed=20", "cut_in.lateral_speed=1.5",
            "cut_out.lateral_speed=1", "cut_out.obstacle_gap=30", "cut_out.obstacle_speed=5",
            "traffic.flow=1500")  # fmt: skip
    sc = scenario(*keys, duration=6.0)
    a, b = run_scenario(sc), run_scenario(sc)
    assert {k: v for k, v in a.summary.items() if k != "wall_s"} == {
        k: v for k, v in b.summary.items() if k != "wall_s"
    }
    assert all(np.array_equal(a.trace[c], b.trace[c]) for c in ("x", "y", "speed"))


@pytest.mark.parametrize("driver", ["cchdm", "fsm"])
def test_a_reference_driver_brakes_in_its_lane_for_a_cut_in(driver):
    sc = scenario(
        "lead.gap=150", "lead.speed=27.778", "cut_in.gap=40", "cut_in.speed=16.667",
        "cut_in.lateral_speed=1.0", f'ego.driver="{driver}"', duration=8.0,
    )  # fmt: skip
    r = run_scenario(sc)
    tr = r.trace
    assert r.summary["collisions"] == 0 and r.summary["status"] == "no_change"
    assert np.allclose(tr["y"], lane_center_y(0)) and set(tr["lane"]) == {0}  # never leaves it
    v, t = np.asarray(tr["speed"]), np.asarray(tr["time"])
    # SUMO drives the ego at the speed integrated from the driver's commands, recorded as lon_acc
    assert np.allclose(np.diff(v), np.asarray(tr["lon_acc"])[1:] * np.diff(t), atol=1e-6)
    assert v.min() < 16.667 + 0.5  # it braked down to the cut-in vehicle's speed
    assert -8.0 < r.summary["min_lon_acc"] < -3.0


# -- the verdict -------------------------------------------------------------------------------
CUT_IN_AT = ("lead.gap=150", "lead.speed=27.778", "cut_in.speed=16.667")


def test_a_collision_the_cchdm_also_has_is_not_preventable():
    sc = scenario(*CUT_IN_AT, "cut_in.gap=8", "cut_in.lateral_speed=1.5", duration=6.0)
    r = run_scenario(sc)
    assert r.summary["status"] == "collision" and r.summary["collision_with"] == "cut_in"
    assert run_scenario(sc.with_values({"ego.driver": "cchdm"})).summary["status"] == "collision"
    assert r.summary["preventable"] is False and r.summary["reference"] == "cchdm"


def test_a_collision_the_cchdm_avoids_is_preventable_and_fsm_can_judge_it():
    # a planner crippled by public knobs: it may brake at 0.5 m/s^2, at 1 in an emergency
    crippled = ("planner.a_min=-0.5", "planner.a_emergency=-1")
    sc = scenario(*CUT_IN_AT, "cut_in.gap=40", "cut_in.lateral_speed=1.0", *crippled)
    r = run_scenario(sc)
    assert r.summary["status"] == "collision"
    assert run_scenario(sc.with_values({"ego.driver": "cchdm"})).summary["collisions"] == 0
    assert r.summary["preventable"] is True and r.summary["reference"] == "cchdm"
    by_fsm = run_scenario(sc.with_values({"scenario.reference": "fsm"})).summary
    assert run_scenario(sc.with_values({"ego.driver": "fsm"})).summary["collisions"] == 0
    assert by_fsm["preventable"] is True and by_fsm["reference"] == "fsm"


def test_without_a_collision_preventable_is_empty():
    r = run_scenario(scenario(*CUT_IN_AT, "cut_in.gap=60", "cut_in.lateral_speed=1.0"))
    assert r.summary["collisions"] == 0
    assert r.summary["preventable"] is None and r.summary["reference"] == "cchdm"


# -- the regulation's three scenario types, driven by the planner -------------------------------
def test_a_cut_in_at_20_m_and_1_m_s_is_avoided():
    sc = scenario(
        "lead.gap=150", "lead.speed=27.778", "cut_in.gap=20", f"cut_in.speed={60 * KMH}",
        "cut_in.lateral_speed=1.0", duration=8.0,
    )  # fmt: skip
    r = run_scenario(sc)
    assert r.summary["collisions"] == 0
    # it braked (below the cut-in vehicle's speed at some instant) or left the lane
    assert min(r.trace["speed"]) <= 60 * KMH + 0.5 or set(r.trace["lane"]) == {0, 1}


def test_a_cut_out_revealing_a_standing_vehicle_60_m_ahead_of_b_is_survived():
    sc = scenario(
        "lead.gap=41.667", "lead.speed=27.778", "cut_out.start=0", "cut_out.lateral_speed=1.0",
        "cut_out.obstacle_gap=60", "cut_out.obstacle_speed=0", duration=10.0,
    )  # fmt: skip
    r = run_scenario(sc)
    assert r.summary["collisions"] == 0
    obstacle = r.actor_paths["obstacle"][:, 0]
    x = np.asarray(r.trace["x"])
    ego_lane = np.asarray(r.trace["lane"])
    # the ego is behind the standing obstacle or has left its lane to pass it
    assert np.all((x < obstacle - 5.0) | (ego_lane == 1) | np.isnan(obstacle))


def test_a_lead_braking_at_6_m_s2_to_a_stop_from_1_5_s_headway_is_survived():
    sc = scenario(
        f"lead.gap={1.5 * 27.778}", "lead.speed=27.778", "lead.accel=-6", "lead.accel_start=1",
        duration=10.0,
    )  # fmt: skip
    r = run_scenario(sc)
    assert r.summary["collisions"] == 0 and r.summary["min_gap_m"] > 0.0
    b_rear = r.actor_paths["lead"][-1, 0] - 5.0
    assert r.trace["speed"][-1] == pytest.approx(0.0, abs=1e-6) and r.trace["x"][-1] < b_rear
