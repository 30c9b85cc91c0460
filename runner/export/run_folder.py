"""A finished run's folder read back into one value, and where each format puts a vehicle.

A run folder (``lcsim run --out DIR``) holds ``scenario.toml`` (every key of the scenario),
``summary.csv``, ``trace.csv`` (the ego, one row a step, full precision), ``neighbours.csv``
(the ego and every vehicle within the planner's sensing range after each step, to the mm) and
``manoeuvres.csv``. :func:`read_run` turns them into a :class:`RunRecord`; nothing else is
needed: the road is the one of :mod:`runner.road`, the vehicles' sizes are in
``neighbours.csv``.

Reference points. lcsim's (and SUMO's) ``x, y`` of a vehicle is the centre of its **front
bumper**; ``heading`` is the direction of travel (the tangent of the front bumper's path).
The exchange formats place a vehicle by another point:

- OpenSCENARIO: the vehicle's reference point, by convention the centre of the rear axle
  projected to the ground; the ``BoundingBox`` declared in the file says where the body is
  relative to it. lcsim's vehicles (5.0 x 1.8 m boxes; SUMO's type has no axles) are given the
  axles of CommonRoad's BMW 320i (vehicle type 2) about the box centre: the rear axle
  :data:`CENTRE_TO_REAR_AXLE` behind the centre, the front axle :data:`CENTRE_TO_FRONT_AXLE`
  ahead. So the reference point is ``length / 2 + CENTRE_TO_REAR_AXLE`` = 3.922 m behind the
  front bumper, and the bounding box's centre is 1.422 m ahead of it.
- CommonRoad: a state's position is the centre of the obstacle's shape (a rectangle of the
  vehicle's length and width), ``length / 2`` behind the front bumper. For the ego's solution
  (kinematic single-track model, BMW 320i) it is the point ``b`` = 1.422 m ahead of the model's
  rear axle, the same point: CommonRoad's vehicle models keep their rear axle ``b`` behind the
  position they are given.

Both formats thus put the rear axle of a vehicle at the same place.
"""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError, Scenario, check_input_file, load_scenario
from ..results import ROLES
from ..road import SCRIPTED_MAX_SPEED, VEHICLE_LENGTH, VEHICLE_WIDTH, ego_start_x
from ..sim.network import lane_center_y

#: [m] the rear axle behind the centre of a vehicle's box (CommonRoad's BMW 320i, ``b``)
CENTRE_TO_REAR_AXLE = 1.422
#: [m] the front axle ahead of the centre of a vehicle's box (CommonRoad's BMW 320i, ``a``)
CENTRE_TO_FRONT_AXLE = 1.156
#: [m] a vehicle's height, which neither lcsim nor SUMO's 2-D model uses (OpenSCENARIO asks)
VEHICLE_HEIGHT = 1.5
#: roles whose motion the scenario scripts (held speed, then ``accel`` from a start time)
SCRIPTED_ROLES = ("B", "target_lead", "target_lag")
#: [m] a scripted actor seen this far from its lane's centre is exported as recorded
LATERAL_TOLERANCE = 0.1
#: the files a run folder must hold
RUN_FILES = ("scenario.toml", "summary.csv", "trace.csv", "neighbours.csv", "manoeuvres.csv")


@dataclasses.dataclass(frozen=True, slots=True)
class Track:
    """One vehicle's recorded states, one row per step it was seen (run time ascending).

    ``x, y`` [m] the front bumper centre; ``heading`` [rad] from +x, counterclockwise;
    ``speed`` [m/s]; ``acc`` [m/s^2]; ``lane`` the lane index SUMO had it on.
    """

    id: str
    role: str
    length: float  # [m]
    width: float  # [m]
    time: np.ndarray  # [s] run time
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    acc: np.ndarray
    lane: np.ndarray


@dataclasses.dataclass(frozen=True, slots=True)
class Start:
    """A vehicle at run time 0, as the scenario places it (front bumper centre, along +x)."""

    id: str
    role: str
    x: float  # [m] front bumper
    y: float  # [m]
    speed: float  # [m/s]
    lane: int
    length: float = VEHICLE_LENGTH
    width: float = VEHICLE_WIDTH
    heading: float = 0.0


@dataclasses.dataclass(frozen=True, slots=True)
class SpeedScript:
    """A scripted vehicle's speed: held at ``speed`` until ``start`` [s], then changed at
    ``accel`` [m/s^2] until it reaches ``target`` [m/s] (0 for braking: at most to a stop)."""

    start: float
    accel: float
    target: float


@dataclasses.dataclass(frozen=True, slots=True)
class RunRecord:
    """What a run folder says, read back (:func:`read_run`)."""

    folder: Path
    scenario: Scenario
    summary: Mapping[str, str]
    step_length: float  # [s]
    end_time: float  # [s] run time of the last trace row
    ego: Track  # from trace.csv (x, y, speed, lon_acc, lane) and neighbours.csv (heading)
    others: tuple[Track, ...]  # every other vehicle seen, in the order first seen
    starts: tuple[Start, ...]  # the ego and the scripted actors at run time 0 (ego first)
    scripts: Mapping[str, SpeedScript]  # by vehicle id, the scripted actors that accelerate
    first_change: float | None  # [s] run time of the ego's first lane change, if any

    @property
    def ego_start(self) -> Start:
        """The ego at run time 0."""
        return self.starts[0]

    def track(self, vehicle_id: str) -> Track:
        """The recorded track of one vehicle (KeyError if it was never seen)."""
        for t in self.others:
            if t.id == vehicle_id:
                return t
        raise KeyError(vehicle_id)

    def scripted_ids(self) -> tuple[str, ...]:
        """Ids of the vehicles the scenario places and whose motion its speed script says (B,
        the target-lane pair): those seen to leave their lane's centre by more than
        :data:`LATERAL_TOLERANCE` (a lateral move of a scenario, such as a cut-out, that the
        script does not hold) are exported as recorded instead."""
        ids = []
        for s in self.starts[1:]:
            seen = [t for t in self.others if t.id == s.id]
            if seen and np.max(np.abs(seen[0].y - s.y)) > LATERAL_TOLERANCE:
                continue
            ids.append(s.id)
        return tuple(ids)

    def scripted_starts(self) -> tuple[Start, ...]:
        """The ego's and the scripted actors' starts (:meth:`scripted_ids`), the ego first."""
        scripted = set(self.scripted_ids())
        return tuple(s for s in self.starts if s.id == "ego" or s.id in scripted)

    def recorded(self, background: bool = True) -> tuple[Track, ...]:
        """The vehicles exported as recorded trajectories: every one seen that the scenario
        does not script (other named actors, such as a cut-in, always; the background if
        ``background``)."""
        scripted = set(self.scripted_ids())
        return tuple(
            t
            for t in self.others
            if t.id not in scripted and (background or t.role != "background")
        )


def read_run(folder: Path) -> RunRecord:
    """Read a run folder written by ``lcsim run``.

    Raises
    ------
    ConfigError
        The folder or one of its files is missing, or a file is not what ``lcsim run`` writes.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"{folder}: no such run folder (lcsim run --out DIR writes one)")
    for name in RUN_FILES:
        check_input_file(
            folder / name, f"file of a run folder ({name}, written by lcsim run)", "RUN_DIR"
        )
    scenario = load_scenario(folder / "scenario.toml")
    summary = _rows(folder / "summary.csv")
    if len(summary) != 1:
        raise ConfigError(f"{folder / 'summary.csv'}: one row expected, found {len(summary)}")
    if summary[0].get("status") == "error":
        raise ConfigError(f"{folder}: the run failed (status error): nothing to export")
    trace = _columns(folder / "trace.csv", ("time", "x", "y", "speed", "lon_acc", "lane"))
    tracks = _tracks(folder / "neighbours.csv")
    ego_seen = tracks.pop("ego", None)
    if ego_seen is None or len(ego_seen.time) != len(trace["time"]):
        raise ConfigError(f"{folder / 'neighbours.csv'}: the ego's rows do not match trace.csv")
    ego = dataclasses.replace(
        ego_seen,
        x=trace["x"],
        y=trace["y"],
        speed=trace["speed"],
        acc=trace["lon_acc"],
        lane=trace["lane"].astype(int),
    )
    first_change = _first_change(folder / "manoeuvres.csv")
    starts, scripts = _scripted(scenario, first_change)
    return RunRecord(
        folder=folder,
        scenario=scenario,
        summary=summary[0],
        step_length=scenario.scenario.step_length,
        end_time=float(trace["time"][-1]),
        ego=ego,
        others=tuple(tracks.values()),
        starts=starts,
        scripts=scripts,
        first_change=first_change,
    )


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _columns(path: Path, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    rows = _rows(path)
    if not rows:
        raise ConfigError(f"{path}: no rows")
    missing = [n for n in names if n not in rows[0]]
    if missing:
        raise ConfigError(f"{path}: no column {missing[0]!r}")
    return {n: np.array([float(r[n]) for r in rows]) for n in names}


def _tracks(path: Path) -> dict[str, Track]:
    """neighbours.csv as one :class:`Track` per vehicle id, in the order first seen."""
    by_id: dict[str, list[list[str]]] = {}
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader)
        col = {name: i for i, name in enumerate(header)}
        for row in reader:
            by_id.setdefault(row[col["id"]], []).append(row)
    numeric = [col[n] for n in _NUMERIC]
    tracks = {}
    for vid, rows in by_id.items():
        v = np.array([[float(r[i]) for i in numeric] for r in rows])
        tracks[vid] = Track(
            id=vid, role=rows[0][col["role"]], length=float(v[0, 4]), width=float(v[0, 5]),
            time=v[:, 0], x=v[:, 1], y=v[:, 2], heading=v[:, 3], speed=v[:, 6], acc=v[:, 7],
            lane=v[:, 8].astype(int),
        )  # fmt: skip
    return tracks


_NUMERIC = ("time", "x", "y", "heading", "length", "width", "speed", "acc", "lane")


def _first_change(path: Path) -> float | None:
    """[s] run time of the first manoeuvre of phase ``change`` (the planner's first lane
    change, when the scripted accelerations with no start time begin), or None."""
    for row in _rows(path):
        if row["phase"] == "change":
            return float(row["t0"])
    return None


def _scripted(
    sc: Scenario, first_change: float | None
) -> tuple[tuple[Start, ...], dict[str, SpeedScript]]:
    """The ego and the scripted actors at run time 0, placed as ``runner.sim.simulation`` places
    them, and the speed scripts of those that accelerate."""
    ids = {role: vid for vid, role in ROLES.items()}
    length = VEHICLE_LENGTH
    x0 = ego_start_x(sc)
    own, other = sc.ego.lane, 1 - sc.ego.lane
    starts = [Start("ego", "ego", x0, lane_center_y(own), sc.ego.speed, own)]
    starts.append(
        Start(ids["B"], "B", x0 + sc.lead.gap + length, lane_center_y(own), sc.lead.speed, own)
    )
    t = sc.target
    if t.lead_gap is not None and t.lead_speed is not None:
        starts.append(
            Start(ids["target_lead"], "target_lead", x0 + t.lead_gap + length,
                  lane_center_y(other), t.lead_speed, other)
        )  # fmt: skip
    if t.lag_gap is not None and t.lag_speed is not None:
        starts.append(
            Start(ids["target_lag"], "target_lag", x0 - length - t.lag_gap,
                  lane_center_y(other), t.lag_speed, other)
        )  # fmt: skip
    scripts = {}
    lead_start = sc.lead.accel_start if sc.lead.accel_start is not None else first_change
    if sc.lead.accel != 0.0 and lead_start is not None:
        scripts[ids["B"]] = _script(lead_start, sc.lead.accel)
    pair_start = t.accel_start if t.accel_start is not None else first_change
    for role, speed, accel in (
        ("target_lead", t.lead_speed, t.lead_accel),
        ("target_lag", t.lag_speed, t.lag_accel),
    ):
        if speed is not None and accel != 0.0 and pair_start is not None:
            scripts[ids[role]] = _script(pair_start, accel)
    return tuple(starts), scripts


def _script(start: float, accel: float) -> SpeedScript:
    return SpeedScript(start=start, accel=accel, target=0.0 if accel < 0.0 else SCRIPTED_MAX_SPEED)


def behind_front(x: Any, y: Any, heading: Any, distance: float) -> tuple[np.ndarray, np.ndarray]:
    """[m] the point ``distance`` behind the front bumper centre ``(x, y)`` along ``heading``."""
    h = np.asarray(heading, dtype=float)
    return (
        np.asarray(x, dtype=float) - distance * np.cos(h),
        np.asarray(y, dtype=float) - distance * np.sin(h),
    )


def rear_axle_offset(length: float) -> float:
    """[m] the rear axle (OpenSCENARIO's reference point) behind the front bumper."""
    return 0.5 * length + CENTRE_TO_REAR_AXLE


def filled(track: Track, dt: float) -> Track:
    """The track on every step from its first to its last row: steps where the vehicle was out
    of the sensing range are linearly interpolated (CommonRoad's trajectories have no holes)."""
    k = np.rint(track.time / dt).astype(int)
    steps = np.arange(k[0], k[-1] + 1)
    if len(steps) == len(k):
        return track
    t = steps * dt
    kt = k * dt

    def interp(a: np.ndarray) -> np.ndarray:
        return np.interp(t, kt, a)

    heading = np.interp(t, kt, np.unwrap(track.heading))
    lane = track.lane[np.searchsorted(k, steps, side="right") - 1]
    return dataclasses.replace(
        track, time=t, x=interp(track.x), y=interp(track.y), heading=heading,
        speed=interp(track.speed), acc=interp(track.acc), lane=lane,
    )  # fmt: skip


def fmt_time(t: float) -> float:
    """A run time rounded to the microsecond (the trace's times are multiples of the step)."""
    return round(float(t), 6)
