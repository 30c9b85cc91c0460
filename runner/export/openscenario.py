"""A run as ASAM OpenSCENARIO 1.2 (``scenario.xosc``) on its road as ASAM OpenDRIVE 1.7
(``road.xodr``), written with ``scenariogeneration`` (the ``openscenario`` extra).

The road: one OpenDRIVE road of :data:`runner.road.LENGTH` m along +x with two driving
lanes of :data:`runner.road.LANE_WIDTH` m on the right of its reference line, which lies on
the left edge of lane 1 (y = +3.6 m), so that the lanes' centres are where SUMO has them
(lane 1, OpenDRIVE's -1, at y = +1.8; lane 0, OpenDRIVE's -2, at y = -1.8); the speed limit
as the road type's speed. World coordinates are lcsim's.

The scenario (positions are each vehicle's reference point, the rear axle, see
:mod:`.run_folder`; times are run time, 0 when the actors are placed):

- ``Init``: the ego and the scripted actors (B ``lead``, the target-lane pair) at their
  scenario places with their initial speeds; the vehicles recorded from the first step on at
  their first recorded state taken back to time 0 at constant speed.
- the ego follows its executed trajectory (every trace row), ``FollowTrajectoryAction`` with
  absolute timing and following mode ``position``;
- a scripted actor that accelerates (``lead.accel``, ``target.*_accel``) gets a speed action
  at its start time with a linear transition at that rate (to a stop when braking); else it
  keeps its initial speed, as SUMO held it;
- every other vehicle seen within the sensing range (the background unless left out, any
  other named actor, such as a cut-in or an obstacle, and a scripted actor seen to leave its
  lane's centre, as in a cut-out) follows its recorded trajectory; one
  first seen later is added (``AddEntityAction``) when first seen, and one that leaves the
  range before the end is deleted when last seen.

Not carried: the planner and its decisions (the ego only replays its trajectory), SUMO's
car-following of the background (replayed, not simulated), the background outside the
sensing range. A player integrates a speed action continuously, SUMO step by step (Euler, with
the step's new speed), so an accelerating actor's place drifts by about ``|accel| * T * dt / 2``
after T seconds of it; and SUMO may hold a scripted actor back where its own checks intervene.
"""

from __future__ import annotations

import datetime
import importlib.metadata
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError
from ..road import LANE_WIDTH, LENGTH, N_LANES, SPEED_LIMIT
from .run_folder import (
    CENTRE_TO_FRONT_AXLE,
    CENTRE_TO_REAR_AXLE,
    VEHICLE_HEIGHT,
    RunRecord,
    Start,
    Track,
    behind_front,
    fmt_time,
    rear_axle_offset,
)

XOSC_NAME = "scenario.xosc"
XODR_NAME = "road.xodr"
OSC_MINOR = 2  # OpenSCENARIO 1.2
ODR_MINOR = 7  # OpenDRIVE 1.7
#: the files' dates: no wall-clock time, so that the same run folder gives the same bytes
FILE_DATE = datetime.datetime(2000, 1, 1)
ROAD_ID = 1
EXTRA = "openscenario"


def library() -> tuple[Any, Any]:
    """``(xosc, xodr)`` of scenariogeneration; ConfigError naming the extra if missing."""
    try:
        from scenariogeneration import xodr, xosc
    except ImportError:
        raise missing_extra(EXTRA, "scenariogeneration") from None
    return xosc, xodr


def missing_extra(extra: str, package: str) -> ConfigError:
    """The one-line error for a format whose extra is not installed."""
    return ConfigError(
        f"--format {extra} needs {package}: pip install 'lcsim[{extra}]' "
        f"(or pip install '.[{extra}]' in the repository)",
        key="--format",
    )


def schema_dir() -> Path:
    """The folder of the ASAM schemas that scenariogeneration installs (``schemas/``:
    ``OpenSCENARIO_1_2.xsd``, ``opendrive_17_core.xsd``, ...)."""
    for f in importlib.metadata.distribution("scenariogeneration").files or ():
        if f.name == "OpenSCENARIO_1_2.xsd":
            return Path(str(f.locate())).parent
    raise FileNotFoundError("scenariogeneration ships no OpenSCENARIO_1_2.xsd")


def write_openscenario(run: RunRecord, out: Path, background: bool = True) -> tuple[Path, Path]:
    """Write ``out/scenario.xosc`` and ``out/road.xodr`` for one run into the folder ``out``
    (created); the two paths, in that order.

    ``run`` is a run folder read by :func:`runner.export.run_folder.read_run`. The background
    vehicles seen within the sensing range are written too, as recorded trajectories, unless
    ``background`` is False.
    """
    xosc, xodr = library()
    out.mkdir(parents=True, exist_ok=True)
    xodr_path = out / XODR_NAME
    _write_element(_with_lane_speeds(_road(xodr).get_element()), xodr_path, date_at="header")
    scenario = _scenario(xosc, run, background)
    xosc_path = out / XOSC_NAME
    _write_element(scenario.get_element(), xosc_path)
    return xosc_path, xodr_path


def _write_element(element: Any, path: Path, date_at: str | None = None) -> None:
    from scenariogeneration.helpers import prettify

    if date_at is not None:
        # scenariogeneration dates an OpenDRIVE header with the wall clock, unasked
        element.find(date_at).set("date", FILE_DATE.isoformat())
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(prettify(element, encoding="utf-8"))
    tmp.replace(path)


def _road(xodr: Any) -> Any:
    lanes = [xodr.LaneDef(0.0, LENGTH, N_LANES, N_LANES, None, [LANE_WIDTH] * N_LANES)]
    road = xodr.create_road(
        xodr.Line(LENGTH), id=ROAD_ID, left_lanes=0, right_lanes=lanes, lane_width=LANE_WIDTH
    )
    road.add_type(xodr.RoadType.motorway, s=0.0, speed=SPEED_LIMIT, speed_unit="m/s")
    road.planview.set_start_point(0.0, N_LANES * LANE_WIDTH / 2.0, 0.0)
    odr = xodr.OpenDrive("lcsim highway", revMajor="1", revMinor=str(ODR_MINOR))
    odr.add_road(road)
    odr.adjust_roads_and_lanes()
    return odr


def _with_lane_speeds(element: Any) -> Any:
    """The road's element with each lane's speed limit: scenariogeneration writes the road
    type's speed only, and netconvert reads a lane's own ``<speed>`` record (OpenDRIVE 1.7
    section 9.5.3), so the limit is added there as well."""
    import xml.etree.ElementTree as ET

    for lane in element.iter("lane"):
        if lane.get("id") != "0":
            ET.SubElement(lane, "speed", sOffset="0.0", max=str(SPEED_LIMIT), unit="m/s")
    return element


def _vehicle(xosc: Any, length: float, width: float, role: str) -> Any:
    box = xosc.BoundingBox(
        width, length, VEHICLE_HEIGHT, CENTRE_TO_REAR_AXLE, 0.0, VEHICLE_HEIGHT / 2.0
    )
    wheel, track = 0.65, width - 0.2
    front = xosc.Axle(0.6, wheel, track, CENTRE_TO_REAR_AXLE + CENTRE_TO_FRONT_AXLE, wheel / 2)
    rear = xosc.Axle(0.0, wheel, track, 0.0, wheel / 2)
    vehicle = xosc.Vehicle(
        f"lcsim_{role}", xosc.VehicleCategory.car, box, front, rear,
        max_speed=70.0, max_acceleration=10.0, max_deceleration=10.0,
    )  # fmt: skip
    vehicle.add_property("lcsim:role", role)
    return vehicle


def _world(xosc: Any, x: float, y: float, h: float) -> Any:
    return xosc.WorldPosition(round(float(x), 4), round(float(y), 4), 0.0, round(float(h), 6))


def _start_position(xosc: Any, s: Start) -> Any:
    x, y = behind_front(s.x, s.y, s.heading, rear_axle_offset(s.length))
    return _world(xosc, float(x), float(y), s.heading)


def _at_time(t: float, name: str, xosc: Any, point: str = "start") -> Any:
    return xosc.ValueTrigger(
        name, 0.0, xosc.ConditionEdge.none,
        xosc.SimulationTimeCondition(fmt_time(t), xosc.Rule.greaterOrEqual), point,
    )  # fmt: skip


def _follow(xosc: Any, name: str, times: Sequence[float], points: Sequence[Any]) -> Any:
    trajectory = xosc.Trajectory(name, False)
    trajectory.add_shape(xosc.Polyline([fmt_time(t) for t in times], list(points)))
    return xosc.FollowTrajectoryAction(
        trajectory, xosc.FollowingMode.position, xosc.ReferenceContext.absolute, 1.0, 0.0
    )


def _track_points(xosc: Any, track: Track, t0: float | None = None) -> tuple[list, list]:
    """The track's rear-axle points and times; with ``t0``, a first point at that time taken
    back from the first row at constant speed and heading."""
    x, y = behind_front(track.x, track.y, track.heading, rear_axle_offset(track.length))
    times = list(track.time)
    points = [_world(xosc, *p) for p in zip(x, y, track.heading, strict=True)]
    if t0 is not None and track.time[0] > t0:
        back = (track.time[0] - t0) * track.speed[0]
        h = track.heading[0]
        times.insert(0, t0)
        points.insert(0, _world(xosc, x[0] - back * np.cos(h), y[0] - back * np.sin(h), h))
    return times, points


def _scenario(xosc: Any, run: RunRecord, background: bool) -> Any:
    entities = xosc.Entities()
    init = xosc.Init()
    act = xosc.Act("run", _at_time(0.0, "run_start", xosc))
    first_row = float(run.ego.time[0])
    step = xosc.TransitionDynamics(xosc.DynamicsShapes.step, xosc.DynamicsDimension.time, 0.0)

    def group(vid: str, events: list[Any]) -> None:
        if not events:
            return
        maneuver = xosc.Maneuver(f"{vid}_maneuver")
        for e in events:
            maneuver.add_event(e)
        mg = xosc.ManeuverGroup(f"{vid}_group")
        mg.add_actor(vid)
        mg.add_maneuver(maneuver)
        act.add_maneuver_group(mg)

    def event(name: str, t: float, action: Any) -> Any:
        e = xosc.Event(name, xosc.Priority.parallel)
        e.add_action(name, action)
        e.add_trigger(_at_time(t, f"{name}_at", xosc))
        return e

    for s in run.scripted_starts():
        entities.add_scenario_object(s.id, _vehicle(xosc, s.length, s.width, s.role))
        init.add_init_action(s.id, xosc.TeleportAction(_start_position(xosc, s)))
        init.add_init_action(s.id, xosc.AbsoluteSpeedAction(round(s.speed, 6), step))
    # the ego: its executed trajectory, from its start
    ego = run.ego_start
    ex, ey = behind_front(run.ego.x, run.ego.y, run.ego.heading, rear_axle_offset(ego.length))
    times = [0.0, *run.ego.time]
    points = [_start_position(xosc, ego)]
    points += [_world(xosc, *p) for p in zip(ex, ey, run.ego.heading, strict=True)]
    group("ego", [event("ego_follows_trace", 0.0, _follow(xosc, "ego_trace", times, points))])
    # the scripted actors' accelerations
    for s in run.scripted_starts()[1:]:
        script = run.scripts.get(s.id)
        if script is None:
            continue
        dyn = xosc.TransitionDynamics(
            xosc.DynamicsShapes.linear, xosc.DynamicsDimension.rate, abs(script.accel)
        )
        action = xosc.AbsoluteSpeedAction(script.target, dyn)
        group(s.id, [event(f"{s.id}_accel", script.start, action)])
    # every other vehicle seen: its recorded trajectory
    for track in run.recorded(background):
        entities.add_scenario_object(
            track.id, _vehicle(xosc, track.length, track.width, track.role)
        )
        from_start = track.time[0] <= first_row + 1e-9
        times, points = _track_points(xosc, track, 0.0 if from_start else None)
        events = []
        if from_start:
            init.add_init_action(track.id, xosc.TeleportAction(points[0]))
            init.add_init_action(track.id, xosc.AbsoluteSpeedAction(float(track.speed[0]), step))
        else:
            add = xosc.AddEntityAction(track.id, points[0])
            events.append(event(f"{track.id}_appears", times[0], add))
        if len(times) >= 2:
            follow = _follow(xosc, f"{track.id}_track", times, points)
            events.append(event(f"{track.id}_follows_track", times[0], follow))
        if track.time[-1] < run.end_time - 1e-9:
            gone = xosc.DeleteEntityAction(track.id)
            events.append(event(f"{track.id}_leaves_range", float(track.time[-1]), gone))
        group(track.id, events)
    story = xosc.Story("replay", xosc.ParameterDeclarations())
    story.add_act(act)
    stop = _at_time(run.end_time, "run_end", xosc, "stop")
    storyboard = xosc.StoryBoard(init, stop)
    storyboard.add_story(story)
    description = (
        f"lcsim run {run.folder.name}: status {run.summary.get('status', '')}, "
        f"seed {run.scenario.scenario.seed}"
    )
    return xosc.Scenario(
        description, "lcsim export", xosc.ParameterDeclarations(), entities, storyboard,
        xosc.RoadNetwork(roadfile=XODR_NAME), xosc.Catalog(), osc_minor_version=OSC_MINOR,
        creation_date=FILE_DATE,
    )  # fmt: skip
