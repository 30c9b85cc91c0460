"""``lcsim export --format commonroad`` on real SUMO runs, checked by CommonRoad's own tools:
commonroad-io reads the files back, the drivability checker finds the ego's trajectory
feasible (the default run, and a run that brakes at -8 m/s^2), and CriMe's TTC equals lcsim's
where both measure the same vehicle with the same formula."""

from __future__ import annotations

import csv
import logging
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from export_support import lcsim, missing_extra_error, summary

pytest.importorskip("commonroad")
pytest.importorskip("commonroad_dc")

from commonroad.common.file_reader import CommonRoadFileReader  # noqa: E402
from commonroad.common.solution import (  # noqa: E402
    CommonRoadSolutionReader,
    VehicleModel,
    VehicleType,
)

from lcplanner.observation import VehicleState  # noqa: E402
from runner.sim.safety_monitor import SafetyMonitor  # noqa: E402

pytestmark = pytest.mark.sumo


def export(run_dir: Path, out: Path, *extra: str) -> Path:
    p = lcsim("export", str(run_dir), "--format", "commonroad", "--out", str(out), "--quiet",
              *extra)  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert p.stdout == "" and p.stderr == ""
    return out


def read(out: Path):
    scenario, problems = CommonRoadFileReader(str(out / "scenario.xml")).open()
    solution = CommonRoadSolutionReader.open(str(out / "solution.xml"))
    with (out / "obstacles.csv").open(newline="") as f:
        ids = {r["lcsim_id"]: int(r["commonroad_id"]) for r in csv.DictReader(f)}
    return scenario, problems, solution, ids


@pytest.fixture(scope="module")
def default_export(default_run, tmp_path_factory):
    return read(export(default_run, tmp_path_factory.mktemp("cr_default")))


@pytest.fixture(scope="module")
def braking_export(braking_run, tmp_path_factory):
    return read(export(braking_run, tmp_path_factory.mktemp("cr_braking")))


def test_the_files_read_back_with_the_road_the_obstacles_and_the_ego(default_export, default_run):
    scenario, problems, solution, ids = default_export
    seen = pd.read_csv(default_run / "neighbours.csv")
    trace = pd.read_csv(default_run / "trace.csv")
    assert scenario.dt == pytest.approx(0.05)
    lanelets = sorted(scenario.lanelet_network.lanelets, key=lambda la: la.lanelet_id)
    assert [la.center_vertices[0, 1] for la in lanelets] == pytest.approx([-1.8, 1.8])
    for la in lanelets:
        assert la.center_vertices[-1, 0] - la.center_vertices[0, 0] == pytest.approx(12000.0)
        width = la.left_vertices[:, 1] - la.right_vertices[:, 1]
        assert width == pytest.approx(3.6)
    assert lanelets[0].adj_left == lanelets[1].lanelet_id and lanelets[0].adj_left_same_direction
    # every vehicle seen is an obstacle, its states the centre of its box, where it was seen
    assert set(ids) == set(seen.id) - {"ego"}
    for vid, oid in ids.items():
        rows = seen[seen.id == vid]
        obstacle = scenario.obstacle_by_id(oid)
        assert (obstacle.obstacle_shape.length, obstacle.obstacle_shape.width) == (5.0, 1.8)
        k0 = round(rows.time.iloc[0] / 0.05)
        assert obstacle.initial_state.time_step == k0
        for _, r in rows.iloc[:: max(1, len(rows) // 7)].iterrows():
            state = obstacle.state_at_time(round(r.time / 0.05))
            centre = (r.x - 2.5 * math.cos(r.heading), r.y - 2.5 * math.sin(r.heading))
            assert state.position == pytest.approx(centre, abs=1e-3)
            assert state.velocity == pytest.approx(r.speed, abs=1e-3)
    # the ego: the planning problem's start, and the solution's KS states over the trace
    (problem,) = problems.planning_problem_dict.values()
    assert problem.initial_state.time_step == 0
    assert problem.initial_state.position == pytest.approx((500.0 - 2.5, -1.8), abs=1e-3)
    assert problem.initial_state.velocity == pytest.approx(27.778)
    (pps,) = solution.planning_problem_solutions
    assert pps.planning_problem_id == problem.planning_problem_id
    assert (pps.vehicle_model, pps.vehicle_type) == (VehicleModel.KS, VehicleType.BMW_320i)
    states = pps.trajectory.state_list
    assert [s.time_step for s in states] == list(range(len(trace) + 1))
    xy = np.array([s.position for s in states[1:]])
    h = np.array([s.orientation for s in states[1:]])
    # the centre of lcsim's box (2.5 m behind the trace's front bumper), to the centimetre
    np.testing.assert_allclose(xy[:, 0] + 2.5 * np.cos(h), trace.x, atol=0.01)
    np.testing.assert_allclose(xy[:, 1] + 2.5 * np.sin(h), trace.y, atol=0.01)
    np.testing.assert_allclose([s.velocity for s in states[1:]], trace.speed, atol=1e-9)


def feasible(solution, dt: float) -> tuple[bool, bool]:
    """(KS, point mass) feasibility of the solution's trajectory, by the drivability checker."""
    import commonroad_dc.feasibility.feasibility_checker as checker
    from commonroad_dc.feasibility.vehicle_dynamics import VehicleDynamics

    trajectory = solution.planning_problem_solutions[0].trajectory
    ks, _ = checker.trajectory_feasibility(trajectory, VehicleDynamics.KS(VehicleType.BMW_320i), dt)
    pm, _ = checker.trajectory_feasibility(trajectory, VehicleDynamics.PM(VehicleType.BMW_320i), dt)
    return bool(ks), bool(pm)


def test_the_drivability_checker_finds_the_default_run_feasible(default_export):
    scenario, _, solution, _ = default_export
    assert feasible(solution, scenario.dt) == (True, True)


def test_the_drivability_checker_finds_emergency_braking_feasible(braking_export, braking_run):
    row = summary(braking_run)
    assert int(row["emergency_brakes"]) > 0
    assert float(row["min_lon_acc"]) == pytest.approx(-8.0)  # planner.a_emergency
    assert row["collisions"] == "0"
    scenario, _, solution, _ = braking_export
    assert feasible(solution, scenario.dt) == (True, True)


def monitor_ttc(run_dir: Path) -> dict[int, tuple[str, float, float, float]]:
    """lcsim's TTC to the lead in the ego's path at every step, by its own safety monitor over
    neighbours.csv: {step: (lead id, TTC [s], ego acc, lead acc)} where it is closing."""
    seen = pd.read_csv(run_dir / "neighbours.csv")
    monitor = SafetyMonitor("ego")
    out = {}
    for t, rows in seen.groupby("time", sort=True):
        states = [
            VehicleState(r.id, r.x, r.y, r.speed, r.acc, r.length, r.width, r.lane, r.heading)
            for r in rows.itertuples()
        ]
        ego = states[0]
        monitor.update(t, ego, states[1:])
        lead = monitor.path.lead
        if lead is None:
            continue
        closing = ego.speed * math.cos(ego.heading) - lead.speed
        if closing > 1e-9:
            out[round(t / 0.05)] = (lead.id, monitor.path.lead_gap / closing, ego.acc, lead.acc)
    return out


def crime_ttc(out: Path, vehicle: str, steps: list[int]) -> dict[int, float]:
    """CriMe's TTC from the ego to ``vehicle`` at ``steps``, the ego added to the exported
    scenario as an obstacle of lcsim's size (5.0 x 1.8 m) moving as the solution says."""
    from commonroad.geometry.shape import Rectangle
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
    from commonroad.scenario.state import CustomState, InitialState
    from commonroad.scenario.trajectory import Trajectory
    from commonroad_crime.data_structure.configuration import CriMeConfiguration
    from commonroad_crime.measure import TTC

    scenario, _, solution, ids = read(out)
    # the velocity as world components: CriMe takes the speed as their norm (a state of
    # velocity v and velocity_y would count v sin(orientation) twice)
    states = [
        CustomState(time_step=s.time_step, position=s.position,
                    velocity=s.velocity * math.cos(s.orientation),
                    velocity_y=s.velocity * math.sin(s.orientation), orientation=s.orientation,
                    acceleration=0.0)
        for s in solution.planning_problem_solutions[0].trajectory.state_list
    ]  # fmt: skip
    first = states[0]
    initial = InitialState(
        time_step=0, position=first.position, velocity=first.velocity,
        orientation=first.orientation, acceleration=0.0, yaw_rate=0.0, slip_angle=0.0,
    )  # fmt: skip
    shape = Rectangle(5.0, 1.8)
    ego_id = scenario.generate_object_id()
    ego = DynamicObstacle(
        ego_id, ObstacleType.CAR, shape, initial,
        TrajectoryPrediction(Trajectory(1, states[1:]), shape),
    )  # fmt: skip
    scenario.add_objects(ego)
    scenario.assign_obstacles_to_lanelets(obstacle_ids={ego_id})
    config = CriMeConfiguration()
    config.update(ego_id, scenario)
    logging.disable(logging.WARNING)  # CriMe logs every projection outside its road
    try:
        measure = TTC(config)
        return {k: measure.compute(ids[vehicle], k, verbose=False) for k in steps}
    finally:
        logging.disable(logging.NOTSET)


def test_crimes_ttc_equals_lcsims_on_the_same_vehicle_with_the_same_formula(
    constant_speed_run, tmp_path
):
    out = export(constant_speed_run, tmp_path / "cr", "--no-background")
    lcsim_ttc = monitor_ttc(constant_speed_run)
    b_steps = sorted(k for k, (vid, *_rest) in lcsim_ttc.items() if vid == "lead")
    assert len(b_steps) > 20  # the ego closes on B for a while before it leaves B's path
    crime = crime_ttc(out, "lead", b_steps)
    # CriMe's TTC is lcsim's constant-speed formula where the two accelerations differ by at
    # most 0.1 m/s^2 (CriMe takes the ego's from its speeds' gradient), else a
    # constant-acceleration one
    trace = pd.read_csv(constant_speed_run / "trace.csv")
    t = np.concatenate(([0.0], trace.time))
    v = np.concatenate(([30.0], trace.speed))
    ego_acc = np.gradient(v, t)
    same_formula = [k for k in b_steps if abs(lcsim_ttc[k][3] - ego_acc[k]) <= 0.1]
    assert len(same_formula) > 20
    for k in same_formula:
        # CriMe rounds to 0.01 s; neighbours.csv's speeds are rounded to 1 mm/s
        assert crime[k] == pytest.approx(lcsim_ttc[k][1], abs=0.011), k
    # the run's minimum: lcsim's min_ttc_s is B's, at a step of the same formula
    min_ttc = float(summary(constant_speed_run)["min_ttc_s"])
    k_min = min(lcsim_ttc, key=lambda k: lcsim_ttc[k][1])
    assert lcsim_ttc[k_min][0] == "lead" and k_min in same_formula
    assert crime[k_min] == pytest.approx(min_ttc, abs=0.011)
    # where they differ: CriMe measures B along the road whatever the lateral offset, so it
    # still has a TTC to B after lcsim's lateral-overlap test has let B go
    later = [k for k in range(b_steps[-1] + 1, b_steps[-1] + 10)]
    after = crime_ttc(out, "lead", later)
    assert all(math.isfinite(after[k]) and after[k] < 2 * min_ttc for k in later)
    assert not any(lcsim_ttc.get(k, ("",))[0] == "lead" for k in later)


def test_a_missing_extra_is_one_line_naming_it(default_run, tmp_path):
    line = missing_extra_error("commonroad", "commonroad", default_run, tmp_path / "x")
    assert "lcsim[commonroad]" in line
