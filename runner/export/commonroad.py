"""A run as a CommonRoad scenario (``scenario.xml``: road, obstacles, the ego's planning
problem) and solution (``solution.xml``: the ego's executed trajectory), written with
``commonroad-io`` (the ``commonroad`` extra).

- The road: two lanelets of :data:`runner.road.LENGTH` m along +x, lane 0 (lanelet
  :data:`LANELET_RIGHT`, centre y = -1.8 m) and lane 1 (:data:`LANELET_LEFT`, y = +1.8 m),
  adjacent in the same direction, dashed between them, solid outside; world coordinates are
  lcsim's. The scenario's time step is the run's step; time step 0 is run time 0.
- Every other vehicle seen within the planner's sensing range (the background unless left
  out; the scenario's actors always) is a dynamic obstacle (a car, a rectangle of its length
  and width) with its recorded trajectory from the step it was first seen to the step it was
  last seen, the steps between two sightings interpolated linearly. Its states' positions
  are the rectangle's centre, ``length / 2`` behind lcsim's front bumper (:mod:`.run_folder`).
  ``obstacles.csv`` beside the files maps each CommonRoad obstacle id to lcsim's id and role.
- The ego is the planning problem (:data:`PLANNING_PROBLEM_ID`): its state at run time 0 and,
  as the goal, its lane and place (within :data:`GOAL_HALF_LENGTH` m) at the run's end.
- The solution: the ego's executed trajectory (every trace row) as states of the kinematic
  single-track model (KS) for vehicle type 2, the BMW 320i. A KS state's position is the point
  ``b`` = 1.422 m ahead of the model's rear axle; here it is the centre of lcsim's 5.0 m box
  (2.5 m behind the trace's front bumper), where the 320i's 4.508 m body is centred too. The
  orientation is the direction in which that rear axle moves (a kinematic car's rear axle moves
  along its heading), the steering angle the one that turns the car by the heading's rate,
  ``atan(wheelbase * yaw_rate / speed)``.

Not carried: the planner and its decisions; the scripted actors' scripts (they are
obstacles with trajectories, present only while seen); the background outside the sensing
range; the speed limit.
"""

from __future__ import annotations

import csv
import datetime
from pathlib import Path
from typing import Any

import numpy as np

from ..road import LANE_WIDTH, LENGTH
from ..sim.network import lane_center_y
from .openscenario import missing_extra
from .run_folder import CENTRE_TO_FRONT_AXLE, CENTRE_TO_REAR_AXLE, RunRecord, Track, filled

SCENARIO_NAME = "scenario.xml"
SOLUTION_NAME = "solution.xml"
OBSTACLES_NAME = "obstacles.csv"
LANELET_RIGHT = 1  # lane 0
LANELET_LEFT = 2  # lane 1
PLANNING_PROBLEM_ID = 10
FIRST_OBSTACLE_ID = 100
GOAL_HALF_LENGTH = 50.0  # [m] the goal's rectangle reaches this far ahead and behind the ego
VERTEX_SPACING = 10.0  # [m] between the vertices of a lanelet's bounds
EXTRA = "commonroad"
WHEELBASE = CENTRE_TO_FRONT_AXLE + CENTRE_TO_REAR_AXLE  # [m] the BMW 320i's a + b
#: the solution's date: no wall-clock time, so that the same run folder gives the same bytes
FILE_DATE = datetime.datetime(2000, 1, 1)


def library() -> Any:
    """The ``commonroad`` package; ConfigError naming the extra if missing."""
    try:
        import commonroad.common.solution
        import commonroad.scenario.scenario
    except ImportError:
        raise missing_extra(EXTRA, "commonroad-io") from None
    return commonroad


def write_commonroad(run: RunRecord, out: Path, background: bool = True) -> tuple[Path, ...]:
    """Write ``out/scenario.xml``, ``out/solution.xml`` and ``out/obstacles.csv`` for one run
    into the folder ``out`` (created); the files written.

    ``run`` is a run folder read by :func:`runner.export.run_folder.read_run`. The background
    vehicles seen within the sensing range are obstacles too unless ``background`` is False.
    """
    library()
    from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
    from commonroad.common.solution import CommonRoadSolutionWriter
    from commonroad.planning.planning_problem import PlanningProblemSet
    from commonroad.scenario.scenario import Location, Scenario, ScenarioID

    out.mkdir(parents=True, exist_ok=True)
    scenario_id = ScenarioID(country_id="ZAM", map_name="lcsimHighway", map_id=1)
    scenario = Scenario(dt=run.step_length, scenario_id=scenario_id)
    scenario.add_objects(_lanelets())
    rows = []
    tracks = [t for t in run.others if background or t.role != "background"]
    for i, track in enumerate(tracks):
        oid = FIRST_OBSTACLE_ID + i
        obstacle = _obstacle(oid, filled(track, run.step_length), run.step_length)
        if obstacle is not None:
            scenario.add_objects(obstacle)
            rows.append((oid, track.id, track.role))
    problems = PlanningProblemSet([_planning_problem(run)])
    # written under a fresh name, then moved: commonroad-io prints a line when it replaces a file
    scenario_path = out / SCENARIO_NAME
    tmp = out / f".{SCENARIO_NAME}.tmp"
    tmp.unlink(missing_ok=True)
    CommonRoadFileWriter(
        scenario, problems, author="lcsim export", affiliation="lcsim",
        source=f"lcsim run {run.folder.name}", tags=set(), location=Location(),
    ).write_to_file(str(tmp), OverwriteExistingFile.ALWAYS)  # fmt: skip
    tmp.replace(scenario_path)
    solution = _solution(run, scenario_id)
    tmp = out / f".{SOLUTION_NAME}.tmp"
    tmp.unlink(missing_ok=True)
    CommonRoadSolutionWriter(solution).write_to_file(str(out), tmp.name, overwrite=True)
    tmp.replace(out / SOLUTION_NAME)
    obstacles_path = out / OBSTACLES_NAME
    with obstacles_path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(("commonroad_id", "lcsim_id", "role"))
        w.writerows(rows)
    return scenario_path, out / SOLUTION_NAME, obstacles_path


def _lanelets() -> list[Any]:
    from commonroad.scenario.lanelet import Lanelet, LaneletType, LineMarking

    x = np.linspace(0.0, LENGTH, int(round(LENGTH / VERTEX_SPACING)) + 1)

    def line(y: float) -> np.ndarray:
        return np.column_stack((x, np.full_like(x, y)))

    lanelets = []
    for lane, lid in ((0, LANELET_RIGHT), (1, LANELET_LEFT)):
        c = lane_center_y(lane)
        lanelets.append(
            Lanelet(
                line(c + LANE_WIDTH / 2), line(c), line(c - LANE_WIDTH / 2), lid,
                adjacent_left=LANELET_LEFT if lane == 0 else None,
                adjacent_left_same_direction=True if lane == 0 else None,
                adjacent_right=LANELET_RIGHT if lane == 1 else None,
                adjacent_right_same_direction=True if lane == 1 else None,
                line_marking_left_vertices=LineMarking.DASHED if lane == 0 else LineMarking.SOLID,
                line_marking_right_vertices=LineMarking.SOLID if lane == 0 else LineMarking.DASHED,
                lanelet_type={LaneletType.HIGHWAY, LaneletType.MAIN_CARRIAGE_WAY},
            )
        )  # fmt: skip
    return lanelets


def _centre(track: Track) -> tuple[np.ndarray, np.ndarray]:
    h = track.heading
    half = 0.5 * track.length
    return track.x - half * np.cos(h), track.y - half * np.sin(h)


def _obstacle(oid: int, track: Track, dt: float) -> Any:
    from commonroad.geometry.shape import Rectangle
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
    from commonroad.scenario.state import ExtendedPMState, InitialState
    from commonroad.scenario.trajectory import Trajectory

    steps = np.rint(track.time / dt).astype(int)
    if len(steps) < 2:
        return None  # seen in one step only: CommonRoad's trajectory needs one state after it
    cx, cy = _centre(track)
    states = [
        ExtendedPMState(
            time_step=int(k),
            position=np.array([float(x), float(y)]),
            velocity=float(v),
            orientation=float(h),
            acceleration=float(a),
        )  # fmt: skip
        for k, x, y, v, h, a in zip(
            steps, cx, cy, track.speed, track.heading, track.acc, strict=True
        )
    ]
    first = states[0]
    initial = InitialState(
        time_step=first.time_step, position=first.position, velocity=first.velocity,
        orientation=first.orientation, acceleration=first.acceleration, yaw_rate=0.0,
        slip_angle=0.0,
    )  # fmt: skip
    shape = Rectangle(track.length, track.width)
    prediction = TrajectoryPrediction(Trajectory(first.time_step + 1, states[1:]), shape)
    return DynamicObstacle(oid, ObstacleType.CAR, shape, initial, prediction)


def ego_states(run: RunRecord) -> dict[str, np.ndarray]:
    """The ego's KS states at every step from run time 0 (the scenario's start, then every
    trace row): ``time_step``, ``x``, ``y`` (the box centre), ``orientation`` [rad],
    ``velocity`` [m/s], ``steering_angle`` [rad] (see the module's docstring)."""
    start = run.ego_start
    ego = run.ego
    length = start.length
    t = np.concatenate(([0.0], ego.time))
    fx = np.concatenate(([start.x], ego.x))
    fy = np.concatenate(([start.y], ego.y))
    heading = np.unwrap(np.concatenate(([start.heading], ego.heading)))
    speed = np.concatenate(([start.speed], ego.speed))
    # the rear axle of a box whose centre is length / 2 behind the front bumper
    back = 0.5 * length + CENTRE_TO_REAR_AXLE
    rx, ry = fx - back * np.cos(heading), fy - back * np.sin(heading)
    orientation = np.arctan2(np.gradient(ry, t), np.gradient(rx, t))
    cx = rx + CENTRE_TO_REAR_AXLE * np.cos(orientation)
    cy = ry + CENTRE_TO_REAR_AXLE * np.sin(orientation)
    yaw_rate = np.gradient(orientation, t)
    steering = np.arctan(WHEELBASE * yaw_rate / np.maximum(speed, 0.1))
    steering = np.where(speed > 0.1, steering, 0.0)  # standing: wheels straight
    return {
        "time_step": np.rint(t / run.step_length).astype(int),
        "x": cx,
        "y": cy,
        "orientation": orientation,
        "velocity": speed,
        "steering_angle": steering,
    }


def _planning_problem(run: RunRecord) -> Any:
    from commonroad.common.util import Interval
    from commonroad.geometry.shape import Rectangle
    from commonroad.planning.goal import GoalRegion
    from commonroad.planning.planning_problem import PlanningProblem
    from commonroad.scenario.state import CustomState, InitialState

    s = ego_states(run)
    initial = InitialState(
        time_step=0, position=np.array([s["x"][0], s["y"][0]]), velocity=float(s["velocity"][0]),
        orientation=float(s["orientation"][0]), yaw_rate=0.0, slip_angle=0.0,
        acceleration=0.0,
    )  # fmt: skip
    end = int(s["time_step"][-1])
    lane = int(run.ego.lane[-1])
    goal_area = Rectangle(
        2.0 * GOAL_HALF_LENGTH, LANE_WIDTH, np.array([float(s["x"][-1]), lane_center_y(lane)])
    )
    goal = GoalRegion(
        [CustomState(time_step=Interval(end, end), position=goal_area)],
        lanelets_of_goal_position={0: [LANELET_RIGHT if lane == 0 else LANELET_LEFT]},
    )
    return PlanningProblem(PLANNING_PROBLEM_ID, initial, goal)


def _solution(run: RunRecord, scenario_id: Any) -> Any:
    from commonroad.common.solution import (
        CostFunction,
        PlanningProblemSolution,
        Solution,
        VehicleModel,
        VehicleType,
    )
    from commonroad.scenario.state import KSState
    from commonroad.scenario.trajectory import Trajectory

    s = ego_states(run)
    states = [
        KSState(
            time_step=int(k),
            position=np.array([float(x), float(y)]),
            steering_angle=float(d),
            velocity=float(v),
            orientation=float(h),
        )  # fmt: skip
        for k, x, y, d, v, h in zip(
            s["time_step"],
            s["x"],
            s["y"],
            s["steering_angle"],
            s["velocity"],
            s["orientation"],
            strict=True,
        )  # fmt: skip
    ]
    pps = PlanningProblemSolution(
        planning_problem_id=PLANNING_PROBLEM_ID, vehicle_model=VehicleModel.KS,
        vehicle_type=VehicleType.BMW_320i, cost_function=CostFunction.WX1,
        trajectory=Trajectory(0, states),
    )  # fmt: skip
    return Solution(scenario_id, [pps], date=FILE_DATE, computation_time=None)
