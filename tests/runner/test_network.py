"""The committed road: its geometry as SUMO sees it, and that it rebuilds identically."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from runner.road import LANE_WIDTH, LENGTH, N_LANES, SPEED_LIMIT
from runner.sim import network
from runner.sim.network import EDGE_ID, lane_center_y
from sumo_net import NET_FILE


def test_lane_centres_are_symmetric_about_the_node_line():
    assert lane_center_y(0) == pytest.approx(-1.8)
    assert lane_center_y(1) == pytest.approx(1.8)
    assert lane_center_y(1) - lane_center_y(0) == pytest.approx(LANE_WIDTH)


@pytest.mark.parametrize("lane", [-1, N_LANES])
def test_lane_outside_the_road_is_rejected(lane):
    with pytest.raises(ValueError, match="lane must be in"):
        lane_center_y(lane)


def test_committed_network_matches_the_constants():
    root = ET.parse(NET_FILE).getroot()
    edges = [e for e in root.iter("edge") if e.get("function") != "internal"]
    assert [e.get("id") for e in edges] == [EDGE_ID]
    lanes = sorted(edges[0].iter("lane"), key=lambda la: int(la.get("index")))
    assert len(lanes) == N_LANES
    for index, lane in enumerate(lanes):
        assert float(lane.get("width")) == pytest.approx(LANE_WIDTH)
        assert float(lane.get("length")) == pytest.approx(LENGTH)
        assert float(lane.get("speed")) == pytest.approx(SPEED_LIMIT)
        (x0, y0), (x1, y1) = (map(float, p.split(",")) for p in lane.get("shape").split())
        assert (x0, x1) == pytest.approx((0.0, LENGTH))
        assert y0 == y1 == pytest.approx(lane_center_y(index))


@pytest.mark.sumo
def test_rebuilding_gives_the_committed_network_byte_for_byte(tmp_path):
    rebuilt = network.build_network(tmp_path / "deep" / "highway.net.xml")
    assert rebuilt.read_bytes() == NET_FILE.read_bytes()
    assert b"generated on" not in rebuilt.read_bytes()


@pytest.mark.sumo
def test_sumo_places_vehicles_on_the_lane_centres(tmp_path):
    from runner.sim.sumo_adapter import SumoAdapter
    from runner.sim.traffic import write_routes

    routes = write_routes(tmp_path / "r.rou.xml", flow_per_lane=0, end_time=10.0)
    with SumoAdapter() as sim:
        sim.start(NET_FILE, routes, step_length=0.1, seed=1)
        for lane in range(N_LANES):
            sim.add_vehicle(f"v{lane}", "actor", lane=lane, pos=100.0, speed=0.0)
        sim.step()
        for lane in range(N_LANES):
            st = sim.state(f"v{lane}")
            assert st.lane == lane
            assert st.y == pytest.approx(lane_center_y(lane))
            assert sim.lat_offset(f"v{lane}") == pytest.approx(0.0)
