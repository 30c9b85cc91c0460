"""Closed-loop runs in the real SUMO (libsumo): what the control loop must guarantee physically.

pytest-xdist's ``--dist loadfile`` keeps this file in one process; each run starts and closes its
own simulation (libsumo allows one at a time).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lcplanner.observation import Manoeuvre, Phase, Plan, PlannerState, VehicleState
from lcplanner.params import PlannerParams
from lcplanner.trajectory import plan_lane_change
from runner.config import load_scenario
from runner.sim.actors import EGO_ID
from runner.sim.metrics import start_unavoidable
from runner.sim.network import lane_center_y
from runner.sim.safety_monitor import SafetyMonitor
from runner.sim.simulation import run_scenario
from runner.sim.sumo_adapter import SumoAdapter
from runner.sim.traffic import write_routes
from sumo_net import NET_FILE

pytestmark = pytest.mark.sumo


def scenario(*overrides: str):
    return load_scenario(None, list(overrides))


def change_now(duration: float, w: float = 3.6):
    """A scripted planner: one lane change of ``duration`` at the first step, blind to traffic."""

    def plan(obs, state, params):
        if state.phase is Phase.KEEP_LANE:
            traj = plan_lane_change(
                obs.ego.speed,
                obs.ego.speed,
                duration,
                w=w,
                lon_order=params.lon_order,
                lat_order=params.lat_order,
                a6=0.0,
            )
            m = Manoeuvre(traj, obs.time, obs.ego.x, obs.ego.y, obs.ego.lane, obs.ego.lane + 1)
            return Plan(PlannerState(Phase.CHANGE, m, changes=1), "scripted change")
        if state.phase is Phase.CHANGE and obs.time >= state.manoeuvre.t_end:
            return Plan(PlannerState(Phase.DONE, None, changes=1), "scripted change done")
        return Plan(state)

    return plan


def keep_lane(obs, state, params):
    """A scripted planner that never changes lane."""
    return Plan(state, "scripted: keep lane")


def manoeuvre_rows(trace):
    return np.flatnonzero(~np.isnan(trace["planned_x"]))


def test_lane_change_into_a_free_lane_follows_the_plan_and_ends_centred():
    sc = scenario("traffic.flow=0", "planner.behaviour='change'", "scenario.duration=25")
    r = run_scenario(sc)
    tr = r.trace
    rows = manoeuvre_rows(tr)
    assert r.summary["status"] == "changed", r.summary["message"]
    assert rows.size > 20
    err = np.hypot(tr["x"][rows] - tr["planned_x"][rows], tr["y"][rows] - tr["planned_y"][rows])
    assert err.max() < 0.01  # executed = planned at every step of the manoeuvre
    assert tr["lane"][-1] == 1
    assert abs(tr["lat_offset"][-1]) < 0.05
    assert abs(tr["y"][-1] - lane_center_y(1)) < 0.05
    # the speed is continuous where SUMO takes over: no jump beyond what the limits allow
    last = rows[-1]
    dv = np.abs(np.diff(tr["speed"][last - 3 : last + 6]))
    assert dv.max() <= 3.0 * sc.scenario.step_length + 1e-6
    assert r.summary["collisions"] == 0


def test_same_seed_same_trace_other_seed_other_trace(tmp_path):
    from runner.results import TRACE_COLUMNS, write_columns

    def trace_bytes(seed: int, name: str) -> bytes:
        sc = scenario(f"scenario.seed={seed}", "scenario.duration=12", "traffic.flow=1500")
        r = run_scenario(sc, planner=keep_lane)
        path = write_columns(tmp_path / name, {c: r.trace[c] for c in TRACE_COLUMNS})
        return path.read_bytes()

    a, b, c = trace_bytes(7, "a.csv"), trace_bytes(7, "b.csv"), trace_bytes(8, "c.csv")
    assert a == b
    assert a != c


def test_traci_backend_gives_the_libsumo_results():
    sc = scenario("scenario.duration=8", "traffic.flow=1200", "scenario.seed=3")
    lib = run_scenario(sc, planner=change_now(4.0), backend="libsumo")
    tra = run_scenario(sc, planner=change_now(4.0), backend="traci")
    for col in ("x", "y", "speed", "gap_lead", "gap_target_lag"):
        np.testing.assert_array_equal(lib.trace[col], tra.trace[col])
    assert lib.summary["min_gap_m"] == tra.summary["min_gap_m"]


def test_own_time_to_collision_matches_sumo_ssm():
    # the ego (IDM, wants 36 m/s) closes on B at 20 m/s in its lane and never changes lane
    sc = scenario(
        "traffic.flow=0",
        "lead.speed=20.0",
        "lead.gap=80.0",
        "ego.speed=30.0",
        "scenario.duration=20",
    )
    r = run_scenario(sc, planner=keep_lane)
    own = r.summary["min_ttc_s"]
    assert 0.5 < own < 20.0
    assert r.summary["ssm_min_ttc_s"] == pytest.approx(own, abs=0.06)


def test_scripted_blind_change_into_an_occupied_lane_is_a_collision():
    # a lag car alongside and faster: the blind scripted change must end in a recorded collision
    sc = scenario(
        "traffic.flow=0",
        "target.lag_gap=1.0",
        "target.lag_speed=31.0",
        "ego.speed=28.0",
        "scenario.duration=10",
    )
    r = run_scenario(sc, planner=change_now(3.0))
    assert r.summary["status"] == "collision"
    assert r.summary["collisions"] >= 1
    assert "target_lag" in r.summary["message"]


@pytest.fixture
def sim():
    adapter = SumoAdapter()
    yield adapter
    adapter.close()


def test_overlap_check_finds_half_way_sideswipes_that_sumo_misses(sim, tmp_path):
    """Scripted positions: (a) the ego's front still in lane 0 beside a car drifting off-centre
    in lane 1; (b) the ego's front just in lane 1, turned, its rear swinging into a lane-0 car."""
    routes = write_routes(tmp_path / "r.rou.xml", flow_per_lane=0, end_time=100.0)
    sim.start(NET_FILE, routes, step_length=0.05, seed=1, collision_check=True)
    sim.add_vehicle("ego", "ego", lane=0, pos=100.0, speed=30.0, lane_changes=False)
    sim.add_vehicle("t", "actor", lane=1, pos=102.0, speed=30.0, lane_changes=False)
    sim.add_vehicle("ego2", "ego", lane=1, pos=300.0, speed=30.0, lane_changes=False)
    sim.add_vehicle("q", "actor", lane=0, pos=300.0, speed=30.0, lane_changes=False)
    sim.step()
    mon_a, mon_b = SafetyMonitor("ego", sumo_checks=True), SafetyMonitor("ego2", sumo_checks=True)
    sumo_seen = set()
    for k in range(1, 6):
        dx = 1.5 * k
        sim.move_to_xy("ego", 100.0 + dx, -0.3, heading=0.02)  # half-way, front in lane 0
        sim.move_to_xy("t", 102.0 + dx, 1.2)  # lane-1 car drifting 0.6 m to the right
        sim.move_to_xy("ego2", 300.0 + dx, 0.3, heading=math.radians(12.0))
        sim.step()
        sumo_seen.update(sim.collisions())
        t = k * 0.05
        mon_a.update(t, sim.state("ego"), [sim.state("t")], sim.collisions())
        mon_b.update(t, sim.state("ego2"), [sim.state("q")], sim.collisions())
    assert sim.state("ego").lane == 0 and sim.state("t").lane == 1
    assert not sumo_seen  # SUMO saw nothing
    for mon, other in ((mon_a, "t"), (mon_b, "q")):
        assert mon.collided
        ev = mon.events[other]
        assert ev.by_geometry and not ev.by_sumo
        assert ev.overlap_m > 0.05
        assert "SUMO did not report it" in mon.describe()


def test_ego_state_is_read_after_the_move_is_applied(sim, tmp_path):
    """The loop's timing assumption: the position commanded before a step holds after it."""
    routes = write_routes(tmp_path / "r.rou.xml", flow_per_lane=0, end_time=100.0)
    sim.start(NET_FILE, routes, step_length=0.05, seed=1)
    sim.add_vehicle(EGO_ID, "ego", lane=0, pos=100.0, speed=30.0)
    sim.step()
    sim.move_to_xy(EGO_ID, 101.5, -1.5, heading=0.1)
    assert sim.state(EGO_ID).x == pytest.approx(100.0)
    sim.step()
    st = sim.state(EGO_ID)
    assert (st.x, st.y, st.heading) == pytest.approx((101.5, -1.5, 0.1))


def test_emergency_brakes_counts_episodes_of_the_plans_flag():
    # the real planner, its plans flagged as emergency braking in two separate intervals: the
    # summary counts two episodes, from the flag alone (the reasons are untouched)
    from lcplanner.behaviour import plan as real_plan

    def flagged(obs, state, params):
        p = real_plan(obs, state, params)
        t = obs.time - flagged.t0 if hasattr(flagged, "t0") else 0.0
        if not hasattr(flagged, "t0"):
            flagged.t0 = obs.time
        return dataclasses.replace(p, emergency=0.5 <= t < 1.0 or 2.0 <= t < 2.2)

    r = run_scenario(scenario("traffic.flow=0", "scenario.duration=3"), planner=flagged)
    assert r.summary["emergency_brakes"] == 2
    assert r.summary["collision_with"] == "" and r.summary["collision_kind"] == ""


def test_start_unavoidable_from_the_initial_gap_and_speeds():
    # B 30 m ahead at 5 m/s, the ego at 30 m/s: braking needs 25^2 / 60 = 10.4 m/s^2 > 8
    hard = scenario("traffic.flow=0", "scenario.duration=1", "lead.gap=30", "lead.speed=5",
                    "ego.speed=30")  # fmt: skip
    assert run_scenario(hard, planner=keep_lane).summary["start_unavoidable"] is True
    # with a_emergency = -13 it is avoidable (11.8 m/s^2 needed after the 0.33 s ramp at
    # EMERGENCY_JERK); so is the default scenario
    soft = hard.with_values({"planner.a_emergency": -13.0})
    assert run_scenario(soft, planner=keep_lane).summary["start_unavoidable"] is False
    assert run_scenario(scenario("scenario.duration=1")).summary["start_unavoidable"] is False


def test_start_unavoidable_keeps_the_bodies_between_the_ego_and_a_stopped_car_ahead():
    # The ego at 30 m/s; a stopped car C with its rear 62 m ahead of the ego's front. Braking at
    # -8 m/s^2 after the 0.2 s ramp (x'' from 0 at 40 m/s^3): the ego travels 5.95 m and is at
    # 29.2 m/s, then needs 29.2^2 / (2 x 56.05) = 7.6 m/s^2: avoidable. With B (5 m long, at
    # the ego's speed, 10 m ahead) between them the ego must stop behind B's body, 5 m sooner:
    # 29.2^2 / (2 x 51.05) = 8.35 m/s^2, beyond a_emergency.
    def car(name: str, rear: float, speed: float) -> VehicleState:
        return VehicleState(name, rear + 5.0, 0.0, speed, 0.0, 5.0, 1.8, 0)

    ego = car("ego", -5.0, 30.0)
    stopped = car("C", 62.0, 0.0)
    params = PlannerParams()
    assert params.a_emergency == -8.0
    assert start_unavoidable(ego, (stopped,), params) is False
    assert start_unavoidable(ego, (stopped, car("B", 10.0, 30.0)), params) is True


def test_blind_change_into_a_lag_alongside_is_attributed_as_a_side_contact():
    sc = scenario(
        "traffic.flow=0", "target.lag_gap=1.0", "target.lag_speed=31.0", "ego.speed=28.0",
        "scenario.duration=10",
    )  # fmt: skip
    s = run_scenario(sc, planner=change_now(3.0)).summary
    assert (s["status"], s["collision_with"], s["collision_kind"]) == (
        "collision",
        "target_lag",
        "side",
    )
    assert s["start_unavoidable"] is False
