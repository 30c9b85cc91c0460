"""``lcsim export --format openscenario`` on real SUMO runs: the files validate against the ASAM
schemas, SUMO's netconvert reads the road back as lcsim's road, and the scenario read back as
plain XML holds the run's initial speeds and gaps, the ego's trace and the scripts."""

from __future__ import annotations

import shutil
import subprocess
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from export_support import lcsim, missing_extra_error, summary

from runner.sim.network import netconvert_binary
from sumo_net import NET_FILE

xmlschema = pytest.importorskip("xmlschema")
pytest.importorskip("scenariogeneration")

from runner.export.openscenario import schema_dir  # noqa: E402

pytestmark = pytest.mark.sumo


def export(run_dir: Path, out: Path, *extra: str) -> tuple[Path, Path]:
    p = lcsim("export", str(run_dir), "--format", "openscenario", "--out", str(out), "--quiet",
              *extra)  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert p.stdout == "" and p.stderr == ""
    return out / "scenario.xosc", out / "road.xodr"


@pytest.fixture(scope="module")
def default_files(default_run, tmp_path_factory):
    return export(default_run, tmp_path_factory.mktemp("xosc_default"))


@pytest.fixture(scope="module")
def braking_files(braking_run, tmp_path_factory):
    return export(braking_run, tmp_path_factory.mktemp("xosc_braking"))


@pytest.fixture(scope="module")
def osc_schema():
    return xmlschema.XMLSchema(str(schema_dir() / "OpenSCENARIO_1_2.xsd"))


@pytest.fixture(scope="module")
def odr_schema():
    return xmlschema.XMLSchema(str(schema_dir() / "opendrive_17_core.xsd"))


def scenario_of(run_dir: Path) -> dict:
    return tomllib.loads((run_dir / "scenario.toml").read_text())


def test_every_file_validates_against_the_asam_schemas(
    default_files, braking_files, default_run, tmp_path, osc_schema, odr_schema
):
    bare = export(default_run, tmp_path / "bare", "--no-background")
    for xosc, xodr in (default_files, braking_files, bare):
        root = ET.parse(xosc).getroot()
        header = root.find("FileHeader")
        assert (header.get("revMajor"), header.get("revMinor")) == ("1", "2")
        odr_header = ET.parse(xodr).getroot().find("header")
        assert (odr_header.get("revMajor"), odr_header.get("revMinor")) == ("1", "7")
        osc_schema.validate(str(xosc))
        odr_schema.validate(str(xodr))


def lanes_of(net_file: Path) -> list[dict[str, str]]:
    edges = [
        e for e in ET.parse(net_file).getroot().iter("edge") if e.get("function") != "internal"
    ]
    assert len(edges) == 1
    return [dict(lane.attrib) for lane in edges[0].iter("lane")]


def test_netconvert_reads_the_road_back_as_lcsims_road(default_files, tmp_path):
    _, xodr = default_files
    net = tmp_path / "back.net.xml"
    # no offset: the network keeps the OpenDRIVE file's world coordinates, which are lcsim's
    p = subprocess.run(
        [netconvert_binary(), "--opendrive-files", str(xodr), "--offset.disable-normalization",
         "-o", str(net)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    back, ours = lanes_of(net), lanes_of(NET_FILE)
    assert [lane["index"] for lane in back] == [lane["index"] for lane in ours] == ["0", "1"]
    for b, o in zip(back, ours, strict=True):
        for key in ("width", "length", "shape", "speed"):
            assert b[key] == o[key], key


def world(elem: ET.Element) -> tuple[float, float, float]:
    w = elem.find(".//WorldPosition")
    return float(w.get("x")), float(w.get("y")), float(w.get("h", "0"))


def front_and_rear(root: ET.Element, name: str, x: float, y: float, h: float):
    """[m] x of a vehicle's front and rear bumper from its reference point and BoundingBox."""
    vehicle = root.find(f"Entities/ScenarioObject[@name='{name}']/Vehicle")
    centre = float(vehicle.find("BoundingBox/Center").get("x"))
    length = float(vehicle.find("BoundingBox/Dimensions").get("length"))
    return x + (centre + length / 2) * np.cos(h), x + (centre - length / 2) * np.cos(h)


def init_state(root: ET.Element, name: str) -> tuple[float, float, float, float]:
    """(x, y, h, speed) of one entity's Init actions."""
    private = root.find(f"Storyboard/Init/Actions/Private[@entityRef='{name}']")
    x, y, h = world(private.find(".//TeleportAction"))
    speed = float(private.find(".//AbsoluteTargetSpeed").get("value"))
    return x, y, h, speed


def test_the_initial_speeds_and_gaps_read_back_to_the_centimetre(braking_files, braking_run):
    sc = scenario_of(braking_run)
    root = ET.parse(braking_files[0]).getroot()
    ego_x, ego_y, ego_h, ego_v = init_state(root, "ego")
    ego_front, ego_rear = front_and_rear(root, "ego", ego_x, ego_y, ego_h)
    assert ego_v == pytest.approx(sc["ego"]["speed"], abs=0.01)
    assert ego_y == pytest.approx(-1.8, abs=0.01)  # lane 0, the right lane
    expected = {
        "lead": (sc["lead"]["speed"], sc["lead"]["gap"], -1.8),
        "target_lead": (sc["target"]["lead_speed"], sc["target"]["lead_gap"], 1.8),
        "target_lag": (sc["target"]["lag_speed"], sc["target"]["lag_gap"], 1.8),
    }
    for name, (speed, gap, lane_y) in expected.items():
        x, y, h, v = init_state(root, name)
        front, rear = front_and_rear(root, name, x, y, h)
        assert v == pytest.approx(speed, abs=0.01), name
        assert y == pytest.approx(lane_y, abs=0.01), name
        measured = ego_rear - front if name == "target_lag" else rear - ego_front
        assert measured == pytest.approx(gap, abs=0.01), name


def group_of(root: ET.Element, name: str) -> ET.Element:
    """The ManeuverGroup whose actor is ``name``."""
    for group in root.iter("ManeuverGroup"):
        if group.find("Actors/EntityRef").get("entityRef") == name:
            return group
    raise KeyError(name)


def trajectory_of(root: ET.Element, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Times and (x, y, h) of the polyline an entity follows."""
    vertices = group_of(root, name).findall(".//FollowTrajectoryAction//Polyline/Vertex")
    times = np.array([float(v.get("time")) for v in vertices])
    return times, np.array([world(v) for v in vertices])


def test_the_ego_follows_its_trace_by_its_rear_axle(default_files, default_run):
    import pandas as pd

    root = ET.parse(default_files[0]).getroot()
    times, xyh = trajectory_of(root, "ego")
    trace = pd.read_csv(default_run / "trace.csv")
    assert times[0] == 0.0
    np.testing.assert_allclose(times[1:], trace["time"], atol=1e-9)
    front, _ = front_and_rear(root, "ego", xyh[:, 0], xyh[:, 1], xyh[:, 2])
    vehicle = root.find("Entities/ScenarioObject[@name='ego']/Vehicle")
    to_front = float(vehicle.find("BoundingBox/Center").get("x")) + 2.5
    front_y = xyh[:, 1] + to_front * np.sin(xyh[:, 2])
    np.testing.assert_allclose(front[1:], trace["x"], atol=1e-3)
    np.testing.assert_allclose(front_y[1:], trace["y"], atol=1e-3)
    action = group_of(root, "ego").find(".//FollowTrajectoryAction")
    assert action.find("TrajectoryFollowingMode").get("followingMode") == "position"
    assert action.find("TimeReference/Timing").get("domainAbsoluteRelative") == "absolute"
    assert float(
        root.find(".//StopTrigger//SimulationTimeCondition").get("value")
    ) == pytest.approx(trace["time"].iloc[-1])


def test_background_is_recorded_within_the_sensing_range_and_can_be_left_out(
    default_files, default_run, tmp_path
):
    import pandas as pd

    seen = pd.read_csv(default_run / "neighbours.csv")
    background = sorted(set(seen.loc[seen.role == "background", "id"]))
    assert background  # the default traffic puts someone within 150 m
    root = ET.parse(default_files[0]).getroot()
    names = {o.get("name") for o in root.iter("ScenarioObject")}
    assert names == {"ego", "lead", *background}
    for vid in background:
        times, xyh = trajectory_of(root, vid)
        rows = seen[seen.id == vid]
        assert times[-1] == pytest.approx(rows.time.iloc[-1])
        assert len(times) >= len(rows)
    bare, _ = export(default_run, tmp_path / "bare", "--no-background")
    bare_root = ET.parse(bare).getroot()
    assert {o.get("name") for o in bare_root.iter("ScenarioObject")} == {"ego", "lead"}


def test_other_named_actors_are_recorded_by_role(default_run, tmp_path, osc_schema):
    """A role lcsim's scenario does not script (a cut-in, an obstacle) is exported like the
    background, with its role, even with --no-background."""
    import pandas as pd

    run = tmp_path / "run"
    shutil.copytree(default_run, run)
    seen = pd.read_csv(run / "neighbours.csv")
    vid = seen.loc[seen.role == "background", "id"].iloc[0]
    seen.loc[seen.id == vid, "role"] = "cut_in"
    seen.to_csv(run / "neighbours.csv", index=False)
    xosc, _ = export(run, tmp_path / "out", "--no-background")
    osc_schema.validate(str(xosc))
    root = ET.parse(xosc).getroot()
    assert {o.get("name") for o in root.iter("ScenarioObject")} == {"ego", "lead", vid}
    role = root.find(f".//ScenarioObject[@name='{vid}']//Property[@name='lcsim:role']")
    assert role.get("value") == "cut_in"
    times, _ = trajectory_of(root, vid)
    assert times[-1] == pytest.approx(seen.loc[seen.id == vid, "time"].iloc[-1])


def test_cut_in_and_cut_out_runs_export_their_actors_by_role(
    cut_in_run, cut_out_run, tmp_path, osc_schema
):
    """Real runs of issue 23's scenarios: the cut-in vehicle, and in a cut-out B and the
    obstacle it reveals, follow their recorded trajectories (B leaves its lane, which its speed
    script does not say), with their roles."""
    import pandas as pd

    for run, moved in ((cut_in_run, "cut_in"), (cut_out_run, "lead")):
        xosc, _ = export(run, tmp_path / run.name, "--no-background")
        osc_schema.validate(str(xosc))
        root = ET.parse(xosc).getroot()
        seen = pd.read_csv(run / "neighbours.csv")
        named = seen[seen.role != "background"]
        roles = {
            o.get("name"): o.find(".//Property[@name='lcsim:role']").get("value")
            for o in root.iter("ScenarioObject")
        }
        assert roles == dict(zip(named.id, named.role, strict=True))
        rows = seen[seen.id == moved]
        assert rows.y.max() - rows.y.min() > 3.0  # it changed lanes
        times, xyh = trajectory_of(root, moved)
        box = root.find(f"Entities/ScenarioObject[@name='{moved}']/Vehicle/BoundingBox")
        to_front = (
            float(box.find("Center").get("x")) + float(box.find("Dimensions").get("length")) / 2
        )
        front_y = xyh[:, 1] + to_front * np.sin(xyh[:, 2])
        at = rows.time.to_numpy()
        np.testing.assert_allclose(np.interp(at, times, front_y), rows.y, atol=0.002)


def test_a_scripted_actor_that_leaves_its_lane_is_recorded(default_run, tmp_path, osc_schema):
    """B moved sideways (as a cut-out scenario moves it) is not what its speed script says: it
    is exported as its recorded trajectory, placed and moved once."""
    import pandas as pd

    run = tmp_path / "run"
    shutil.copytree(default_run, run)
    seen = pd.read_csv(run / "neighbours.csv")
    late = (seen.id == "lead") & (seen.time > 6.0)
    seen.loc[late, "y"] = seen.loc[late, "y"] + 1.0
    seen.to_csv(run / "neighbours.csv", index=False)
    xosc, _ = export(run, tmp_path / "out", "--no-background")
    osc_schema.validate(str(xosc))
    root = ET.parse(xosc).getroot()
    assert len(root.findall("Entities/ScenarioObject[@name='lead']")) == 1
    assert len(root.findall("Storyboard/Init/Actions/Private[@entityRef='lead']")) == 1
    times, xyh = trajectory_of(root, "lead")
    assert times[-1] == pytest.approx(seen.loc[seen.id == "lead", "time"].iloc[-1])
    assert xyh[-1, 1] == pytest.approx(seen.loc[seen.id == "lead", "y"].iloc[-1], abs=1e-3)


def test_a_scripted_acceleration_becomes_a_speed_action(default_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(default_run, run)
    text = (run / "scenario.toml").read_text()
    text = text.replace('accel = 0.0\naccel_start = "none"', "accel = -3.0\naccel_start = 2.5")
    (run / "scenario.toml").write_text(text)
    xosc, _ = export(run, tmp_path / "out")
    root = ET.parse(xosc).getroot()
    group = group_of(root, "lead")
    start = float(group.find(".//SimulationTimeCondition").get("value"))
    dynamics = group.find(".//SpeedActionDynamics")
    target = float(group.find(".//AbsoluteTargetSpeed").get("value"))
    assert start == 2.5
    assert (dynamics.get("dynamicsShape"), dynamics.get("dynamicsDimension")) == ("linear", "rate")
    assert float(dynamics.get("value")) == 3.0
    assert target == 0.0  # braking: at most to a stop
    assert summary(run)["status"] == summary(default_run)["status"]


def test_same_run_folder_same_bytes(default_run, default_files, tmp_path):
    again = export(default_run, tmp_path / "again")
    for a, b in zip(default_files, again, strict=True):
        assert a.read_bytes() == b.read_bytes()


def test_a_missing_extra_is_one_line_naming_it(default_run, tmp_path):
    # scenariogeneration made unimportable in a child process: the error a user without the
    # extra sees
    line = missing_extra_error("scenariogeneration", "openscenario", default_run, tmp_path / "x")
    assert "lcsim[openscenario]" in line


def test_not_a_run_folder_is_exit_2(tmp_path):
    (tmp_path / "empty").mkdir()
    for folder in (tmp_path / "missing", tmp_path / "empty"):
        p = lcsim("export", str(folder), "--format", "openscenario", "--out", str(tmp_path / "o"))
        assert p.returncode == 2
        assert p.stderr.startswith("lcsim: error: ") and len(p.stderr.splitlines()) == 1
