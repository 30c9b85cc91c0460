"""Physical facts of SUMO that the runner relies on, checked through the adapter.

libsumo runs one simulation per process; pytest-xdist's ``--dist loadfile`` keeps this file in one
process, and the ``sim`` fixture closes every simulation it starts.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import pytest

import runner
from runner.road import SPEED_LIMIT
from runner.sim.network import lane_center_y
from runner.sim.sumo_adapter import SumoAdapter
from runner.sim.sumo_values import rear_point
from runner.sim.traffic import write_routes
from sumo_net import NET_FILE

pytestmark = pytest.mark.sumo

DT = 0.05  # [s]


@pytest.fixture
def sim():
    adapter = SumoAdapter()
    yield adapter
    adapter.close()


@pytest.fixture
def empty_routes(tmp_path):
    return write_routes(tmp_path / "empty.rou.xml", flow_per_lane=0, end_time=100.0)


@pytest.fixture
def busy_routes(tmp_path):
    return write_routes(tmp_path / "busy.rou.xml", flow_per_lane=1200, end_time=3600.0)


def start(sim, routes, **kwargs):
    sim.start(NET_FILE, routes, step_length=DT, seed=kwargs.pop("seed", 1), **kwargs)


def ego_in_warm_traffic(sim, routes, *, warm, pos):
    """Traffic driven ``warm`` s (seed 2), then the actor "e" put in at ``pos`` on lane 0 at
    25 m/s and stepped once."""
    start(sim, routes, seed=2)
    while sim.time < warm:
        sim.step()
    sim.add_vehicle("e", "actor", lane=0, pos=pos, speed=25.0, force=True)
    sim.step()


def test_added_vehicle_stands_at_its_front_bumper_position_and_speed(sim, empty_routes):
    start(sim, empty_routes)
    sim.add_vehicle("a", "actor", lane=1, pos=100.0, speed=25.0, max_speed=25.0)
    sim.step()
    st = sim.state("a")
    assert (st.x, st.y) == pytest.approx((100.0, lane_center_y(1)))
    assert st.speed == pytest.approx(25.0)
    assert (st.id, st.lane, st.heading, sim.lat_offset("a")) == ("a", 1, 0.0, pytest.approx(0.0))
    assert rear_point(st) == pytest.approx((100.0 - st.length, lane_center_y(1)))
    sim.step()
    assert sim.state("a").x == pytest.approx(100.0 + 25.0 * DT)


def test_leader_gap_is_bumper_to_bumper(sim, empty_routes):
    start(sim, empty_routes)
    sim.add_vehicle("e", "ego", lane=0, pos=100.0, speed=20.0, max_speed=20.0)
    sim.add_vehicle("b", "lead", lane=0, pos=150.0, speed=20.0, max_speed=20.0)
    sim.step()
    length = sim.state("b").length
    assert sim.leader("e") == ("b", pytest.approx(50.0 - length))
    assert sim.follower("b") == ("e", pytest.approx(50.0 - length))
    assert sim.leader("b") is None


def test_move_to_xy_lands_exactly_at_the_end_of_the_next_step(sim, empty_routes):
    start(sim, empty_routes)
    sim.add_vehicle("e", "ego", lane=0, pos=100.0, speed=30.0)
    sim.disable_lane_changes("e")
    sim.step()
    sim.move_to_xy("e", 101.5, -1.1, heading=0.1)
    assert sim.state("e").y == pytest.approx(-1.8)  # not applied before the step
    sim.step()
    st = sim.state("e")
    assert (st.x, st.y, st.heading) == pytest.approx((101.5, -1.1, 0.1))
    assert st.speed == pytest.approx(1.5 / DT)  # distance along the road / step


def test_straddling_vehicle_belongs_to_the_lane_of_its_front_bumper_centre(sim, empty_routes):
    start(sim, empty_routes)
    sim.add_vehicle("e", "ego", lane=0, pos=100.0, speed=30.0)
    sim.step()
    for k, (y, lane, offset) in enumerate([(-0.2, 0, 1.6), (0.2, 1, -1.6), (1.0, 1, -0.8)]):
        sim.move_to_xy("e", 101.5 + 1.5 * k, y, heading=0.05)
        sim.step()
        assert (sim.state("e").lane, sim.lat_offset("e")) == (lane, pytest.approx(offset))


def test_overlap_across_the_lane_line_is_not_a_sumo_collision(sim, empty_routes):
    """The reason for the runner's own overlap check."""
    start(sim, empty_routes, collision_check=True)
    # e1 and t overlap by 0.3 m across the lane line, each in its own lane.
    sim.add_vehicle("e1", "ego", lane=0, pos=100.0, speed=30.0, lane_changes=False)
    sim.add_vehicle("t", "actor", lane=1, pos=102.0, speed=30.0, lane_changes=False)
    # e2 is in lane 1 by its front, turned 12 deg left; its rear corner lies inside q (lane 0).
    sim.add_vehicle("e2", "ego", lane=1, pos=300.0, speed=30.0, lane_changes=False)
    sim.add_vehicle("q", "actor", lane=0, pos=300.0, speed=30.0, lane_changes=False)
    # control: a same-lane overlap is reported
    sim.add_vehicle("c1", "actor", lane=0, pos=500.0, speed=30.0, lane_changes=False)
    sim.add_vehicle("c2", "ego", lane=0, pos=480.0, speed=30.0, lane_changes=False)
    sim.step()
    seen = set()
    for k in range(1, 6):
        dx = 1.5 * k
        sim.move_to_xy("e1", 100.0 + dx, -0.3)
        sim.move_to_xy("t", 102.0 + dx, 1.2)
        sim.move_to_xy("e2", 300.0 + dx, 0.3, heading=math.radians(12.0))
        sim.move_to_xy("c2", 497.0 + dx, lane_center_y(0))
        sim.step()
        seen.update(sim.collisions())
        e2 = sim.state("e2")
        corner_y = rear_point(e2)[1] - 0.5 * e2.width * math.cos(e2.heading)
        assert (sim.state("e1").lane, sim.state("t").lane, e2.lane) == (0, 1, 1)
        assert corner_y < lane_center_y(0) + 0.5 * sim.state("q").width  # inside q
    assert ("c2", "c1") in seen
    assert not {v for pair in seen for v in pair} & {"e1", "t", "e2", "q"}


def test_hand_over_from_move_to_xy_continues_the_speed(sim, empty_routes):
    start(sim, empty_routes)
    sim.add_vehicle("e", "ego", lane=0, pos=100.0, speed=30.0, max_speed=40.0)
    sim.step()
    x, v = 100.0, 30.0
    for _ in range(40):
        v += 1.0 * DT
        x += v * DT
        sim.move_to_xy("e", x, lane_center_y(0))
        sim.step()
    assert sim.state("e").speed == pytest.approx(v)
    sim.step()  # no more moves: SUMO's car following from the last speed
    st = sim.state("e")
    assert v < st.speed <= v + 2.6 * DT + 1e-9  # ego accel 2.6 m/s^2 (SUMO default)
    assert st.x == pytest.approx(x + st.speed * DT)


def test_ego_cruises_at_its_max_speed_above_the_limit(sim, empty_routes):
    start(sim, empty_routes)
    # The ego's car following is IDM: it approaches its desired speed without overshoot and,
    # once there, keeps it, although that is above the lane's limit.
    sim.add_vehicle("e", "ego", lane=0, pos=100.0, speed=45.0, max_speed=50.0)
    sim.add_vehicle("c", "ego", lane=1, pos=100.0, speed=50.0, max_speed=50.0)
    sim.step()
    speeds = []
    for _ in range(int(10.0 / DT)):
        sim.step()
        speeds.append(sim.state("e").speed)
        assert sim.state("c").speed == pytest.approx(50.0)
    assert all(b >= a for a, b in zip(speeds, speeds[1:], strict=False))
    assert 48.5 < speeds[-1] <= 50.0
    assert 50.0 > SPEED_LIMIT


def test_held_lead_keeps_its_speed_and_lane(sim, empty_routes):
    """B at v_B passes a slower left-lane car (SUMO would not overtake on the right)."""
    start(sim, empty_routes)
    sim.add_vehicle("b", "lead", lane=0, pos=100.0, speed=30.5, max_speed=30.5)
    sim.add_vehicle("s", "actor", lane=1, pos=140.0, speed=25.0, max_speed=25.0)
    sim.disable_lane_changes("b")
    sim.hold_speed("b", 30.5)
    sim.step()
    for _ in range(int(10.0 / DT)):
        sim.step()
        st = sim.state("b")
        assert (st.speed, st.lane) == (pytest.approx(30.5), 0)
    assert sim.state("b").x == pytest.approx(100.0 + 30.5 * 10.0, abs=1e-6)
    assert sim.state("b").x > sim.state("s").x


def test_ssm_min_ttc_of_a_moved_ego_is_gap_over_closing_speed(sim, empty_routes):
    start(sim, empty_routes, ssm_vehicle="e")
    sim.add_vehicle("e", "ego", lane=0, pos=100.0, speed=35.0, lane_changes=False)
    sim.step()
    assert sim.ssm_min_ttc("e") == math.inf  # nobody around yet
    x = 100.0 + 35.0 * DT
    sim.add_vehicle("b", "lead", lane=0, pos=x + 85.0, speed=30.0, max_speed=30.0)
    for _ in range(20):
        sim.move_to_xy("e", x, lane_center_y(0))
        sim.step()
        x += 35.0 * DT
    gap = sim.state("b").x - sim.state("b").length - sim.state("e").x
    assert gap < 80.0
    assert sim.ssm_min_ttc("e") == pytest.approx(gap / 5.0, abs=0.011)


def test_neighbours_are_the_others_within_the_radius(sim, empty_routes):
    start(sim, empty_routes)
    for veh_id, lane, pos in [("e", 0, 500.0), ("n1", 1, 540.0), ("n2", 0, 430.0), ("far", 1, 700)]:
        sim.add_vehicle(veh_id, "actor", lane=lane, pos=pos, speed=0.0)
    sim.step()
    near = sim.neighbours("e", 100.0)
    assert [n.id for n in near] == ["n2", "n1"]
    assert near[1].y == pytest.approx(lane_center_y(1))
    sim.step()
    assert [n.id for n in sim.neighbours("e", 250.0)] == ["n2", "n1", "far"]


def test_actors_land_exactly_in_a_cleared_window_of_warm_traffic(sim, busy_routes):
    start(sim, busy_routes, seed=3)
    while sim.time < 60.0:
        sim.step()
    assert len(sim.vehicle_ids()) > 15
    removed = sim.remove_vehicles_between(700.0, 1100.0)
    assert removed
    assert all(not 700.0 <= sim.state(v).x <= 1105.0 for v in sim.vehicle_ids())
    sim.add_vehicle("ego", "ego", lane=0, pos=900.0, speed=27.8, lane_changes=False)
    sim.add_vehicle("B", "lead", lane=0, pos=945.0, speed=30.5, lane_changes=False)
    sim.add_vehicle("lag", "actor", lane=1, pos=870.0, speed=30.0, max_speed=30.0)
    sim.step()
    sim.check_inserted(["ego", "B", "lag"])
    for veh_id, lane, pos, speed in [
        ("ego", 0, 900, 27.8),
        ("B", 0, 945, 30.5),
        ("lag", 1, 870, 30),
    ]:
        st = sim.state(veh_id)
        assert (st.x, st.y, st.speed) == pytest.approx((pos, lane_center_y(lane), speed))


def test_blocked_insertion_waits_unless_forced(sim, empty_routes):
    start(sim, empty_routes)
    sim.add_vehicle("slow", "actor", lane=0, pos=200.0, speed=20.0, max_speed=20.0)
    sim.step()
    # 8 m behind a slower car at 35 m/s: unsafe by SUMO's insertion checks
    sim.add_vehicle("fast", "actor", lane=0, pos=193.0, speed=35.0)
    sim.step()
    assert "fast" in sim.pending()
    with pytest.raises(ValueError, match="not on the road"):
        sim.state("fast")
    with pytest.raises(RuntimeError, match="could not insert"):
        sim.check_inserted(["fast"])
    x_slow = sim.state("slow").x
    sim.add_vehicle("forced", "actor", lane=1, pos=x_slow, speed=35.0, force=True)
    sim.add_vehicle("beside", "actor", lane=1, pos=x_slow + 3.0, speed=20.0)
    sim.step()
    assert sim.state("forced").x == pytest.approx(x_slow)
    assert sim.state("forced").speed == pytest.approx(35.0)


def test_background_drives_its_own_speed_distribution(sim, tmp_path):
    routes = write_routes(
        tmp_path / "bg.rou.xml", flow_per_lane=1800, speed_mean=25.0, speed_dev=0.1, end_time=60
    )
    start(sim, routes, seed=5)
    while sim.time < 40.0:
        sim.step()
    speeds = [sim.state(v).speed for v in sim.vehicle_ids()]
    assert len(speeds) > 20
    assert sum(speeds) / len(speeds) == pytest.approx(25.0, rel=0.1)
    assert max(speeds) <= 25.0 * 1.2 + 1e-6  # clipped at two deviations


def test_traci_and_libsumo_give_identical_positions(tmp_path, busy_routes):
    runs = []
    for backend in ("libsumo", "traci"):
        with SumoAdapter() as sim:
            start(sim, busy_routes, seed=11, backend=backend)
            while sim.time < 30.0:
                sim.step()
            runs.append({v: (sim.state(v).x, sim.state(v).y) for v in sim.vehicle_ids()})
    assert len(runs[0]) > 10
    assert runs[0] == runs[1]


def test_adapter_is_the_only_module_importing_sumo_bindings():
    root = Path(runner.__file__).parent.parent
    pattern = re.compile(r"^\s*(import|from)\s+(libsumo|traci)\b", re.MULTILINE)
    importers = sorted(
        str(path.relative_to(root))
        for package in ("lcplanner", "runner")
        for path in (root / package).rglob("*.py")
        if pattern.search(path.read_text(encoding="utf-8"))
    )
    assert importers == ["runner/sim/sumo_adapter.py"]


def test_a_vehicles_size_is_its_own_after_its_id_comes_back_with_another_type(
    sim, empty_routes, tmp_path
):
    # the adapter reads length and width once per vehicle, not every step: an id removed and
    # added again as a longer type must report the new size
    routes = tmp_path / "two-sizes.rou.xml"
    text = Path(empty_routes).read_text()
    truck = '    <vType id="truck" length="12" width="2.5" vClass="passenger"/>\n'
    routes.write_text(text.replace("</routes>", truck + "</routes>"))
    start(sim, routes)
    sim.add_vehicle("e", "actor", lane=0, pos=500.0, speed=0.0)
    sim.add_vehicle("x", "actor", lane=1, pos=540.0, speed=0.0)
    sim.step()
    first = sim.neighbours("e", 100.0)[0]
    sim.remove(["x"])
    sim.step()
    assert sim.neighbours("e", 100.0) == ()
    sim.add_vehicle("x", "truck", lane=1, pos=540.0, speed=0.0)
    sim.step()
    seen = sim.neighbours("e", 100.0)[0]
    assert (first.id, first.length, first.width) == ("x", 5.0, 1.8)
    assert (seen.id, seen.length, seen.width) == ("x", 12.0, 2.5)
    assert (sim.state("x").length, sim.state("x").width) == (12.0, 2.5)


def test_around_gives_the_egos_own_state_and_its_neighbours(sim, busy_routes):
    # the loop reads the ego from its own context subscription: it must be state()'s value
    ego_in_warm_traffic(sim, busy_routes, warm=30.0, pos=400.0)
    for _ in range(40):
        sim.drive_at("e", 25.0)
        sim.step()
        ego, near = sim.around("e", 150.0)
        # state() reads one instant and cannot measure the lateral speed; the rest is the same
        assert dataclasses.replace(ego, lat_speed=0.0) == sim.state("e")
        assert near == sim.neighbours("e", 150.0) and "e" not in {n.id for n in near}
        assert near and all(abs(n.x - ego.x) <= 150.0 for n in near)


@pytest.mark.parametrize(
    ("step_length", "backend"),
    [(0.05, "libsumo"), (0.1, "libsumo"), (0.0333, "libsumo"), (1.0, "libsumo"), (0.05, "traci")],
)
def test_time_is_sumos_own_step_for_step(tmp_path, step_length, backend):
    # the adapter counts the time instead of asking SUMO twice a step: it must be SUMO's value
    # to the last bit, including a step length SUMO rounds to whole milliseconds (0.0333 s: 33 ms)
    routes = write_routes(tmp_path / "r.rou.xml", flow_per_lane=600, end_time=100.0)
    with SumoAdapter() as sim:
        sim.start(NET_FILE, routes, step_length=step_length, seed=3, backend=backend)
        times = []
        for _ in range(250):
            times.append((sim.time, sim._s.simulation.getTime()))
            sim.step()
    assert all(ours == sumos for ours, sumos in times)
    assert times[-1][1] > 248 * 0.033


def test_the_egos_own_subscription_goes_once_its_context_holds_it(sim, busy_routes):
    # state() subscribes the vehicle's variables; once around() reads them from its context, a
    # second copy a step would be work for SUMO that nobody reads
    ego_in_warm_traffic(sim, busy_routes, warm=20.0, pos=300.0)
    first = sim.state("e")
    sim.step()
    assert sim._s.vehicle.getSubscriptionResults("e")  # subscribed by state()
    ego, near = sim.around("e", 150.0)
    assert near and ego.x > first.x
    sim.step()
    assert not sim._s.vehicle.getSubscriptionResults("e")  # SUMO no longer collects them
    ego, _ = sim.around("e", 150.0)
    assert dataclasses.replace(ego, lat_speed=0.0) == sim.state("e")
