"""Who is around the ego in a lane: lead, lag and alongside, within sensing range.

The one neighbourhood query of the project: the planner's phases, its change search and replans
(:func:`leader`, :func:`follower`), the gap check (:func:`lcplanner.safety.check_lane`) and the
runner's recorded gaps all ask :func:`lane_neighbours`, so that the gaps the planner decides on
are the gaps the trace records.

Sensing range is the sensor's own definition (SUMO's context subscription): a vehicle is seen when
its front bumper is within ``sensing_range`` of the ego's along the road.

The runner's safety monitor asks :func:`along_road` (the split by bumpers that
:func:`lane_neighbours` makes of one lane) about the vehicles in the ego's *path*: those whose
lateral extent overlaps its footprint's, so both lanes while it straddles the line, with the
ego's bumpers taken from its rotated footprint.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping

from .observation import EgoState, Observation, VehicleState, builder
from .params import PlannerParams


@dataclasses.dataclass(frozen=True, slots=True)
class LaneNeighbours:
    """The vehicles of one lane around the ego at one instant."""

    lane: int | None  # None: not one lane (the safety monitor's path, see along_road)
    lead: VehicleState | None  # nearest whose rear is ahead of the ego's front (None: nobody)
    lag: VehicleState | None  # nearest whose front is behind the ego's rear (None: nobody)
    alongside: tuple[VehicleState, ...]  # overlapping the ego along the road
    lead_gap: float = math.inf  # [m] ego's front to the lead's rear; inf without a lead
    lag_gap: float = math.inf  # [m] the lag's front to the ego's rear; inf without a lag


_new_lane_neighbours = builder(LaneNeighbours)  # a few every step


def lane_neighbours(
    ego: EgoState | VehicleState,
    neighbours: Iterable[VehicleState],
    lane: int,
    sensing_range: float,
) -> LaneNeighbours:
    """Lead, lag and the vehicles alongside the ego in ``lane``.

    Parameters
    ----------
    ego
        The ego (its front bumper ``x`` and its ``rear``, in metres along the road).
    neighbours
        The other vehicles (any lanes).
    lane
        The lane looked at.
    sensing_range
        [m] vehicles whose front bumper is farther than this from the ego's are not seen.

    Returns
    -------
    LaneNeighbours
        Gaps are bumper to bumper (:func:`along_road`).
    """
    if type(neighbours) is not tuple:
        front, rear = ego.x, ego.rear
        seen = (v for v in neighbours if v.lane == lane and not abs(v.x - front) > sensing_range)
        return along_road(front, rear, seen, lane)
    found = lanes_of(ego, neighbours, sensing_range).get(lane)
    return found if found is not None else _new_lane_neighbours(lane, None, None, ())


def lanes_of(
    ego: EgoState | VehicleState, neighbours: tuple[VehicleState, ...], sensing_range: float
) -> Mapping[int, LaneNeighbours]:
    """:func:`lane_neighbours` of every lane of the snapshot ``neighbours`` that has a vehicle
    within range, by lane (a lane with nobody is absent)."""
    # A tuple is one instant's snapshot: every lane of it is split in one pass and kept until
    # the next snapshot, since the planner, its gap check and the runner's recorder ask the
    # same questions of the same step (the tuple itself is held, so its identity stays its own)
    front = ego.x
    rear = front - ego.length  # ego.rear
    last = _last
    if last[0] is neighbours and last[1] == front and last[2] == rear and last[3] == sensing_range:
        return last[4]
    return _split_lanes(front, rear, neighbours, sensing_range)


#: the last snapshot split by :func:`lane_neighbours`: (neighbours, front, rear, sensing range,
#: its lanes), one value so that a reader sees one snapshot's key with its own lanes
_Split = tuple[tuple[VehicleState, ...], float, float, float, dict[int, LaneNeighbours]]
_last: _Split = ((), math.nan, math.nan, math.nan, {})


def _split_lanes(
    front: float, rear: float, neighbours: tuple[VehicleState, ...], sensing_range: float
) -> dict[int, LaneNeighbours]:
    """:func:`along_road` of every lane of ``neighbours`` within range, in one pass (the same
    rules, ties and order as one call per lane), remembered as the last snapshot."""
    global _last
    lanes = _split(front, rear, neighbours, sensing_range, _BY_LANE)
    _last = (neighbours, front, rear, sensing_range, lanes)
    return lanes


#: :func:`_split`'s ``lane`` meaning "group by each vehicle's own lane"
_BY_LANE = object()


def _split(
    front: float, rear: float, vehicles: Iterable[VehicleState], sensing_range: float, lane: object
) -> dict:
    """The one split by bumpers (:func:`along_road`'s rules) of the vehicles within
    ``sensing_range`` of ``front``: by each vehicle's lane (``lane`` is :data:`_BY_LANE`),
    else all of them as one group recorded as ``lane``. Inlined in one loop, without a call per
    vehicle: every step runs it (issue 13)."""
    by_lane = lane is _BY_LANE
    # per group [lead, its rear, lag, its front, alongside]
    found: dict = {}
    for v in vehicles:
        x = v.x
        if abs(x - front) > sensing_range:
            continue
        key = v.lane if by_lane else lane
        acc = found.get(key)
        if acc is None:
            acc = found[key] = [None, math.inf, None, -math.inf, []]
        v_rear = x - v.length
        if v_rear >= front:
            if acc[0] is None or v_rear < acc[1]:
                acc[0], acc[1] = v, v_rear
        elif x <= rear:
            if acc[2] is None or x > acc[3]:
                acc[2], acc[3] = v, x
        else:
            acc[4].append(v)
    return {
        index: _new_lane_neighbours(
            index,
            lead,
            lag,
            tuple(alongside),
            math.inf if lead is None else lead_rear - front,
            math.inf if lag is None else rear - lag_front,
        )
        for index, (lead, lead_rear, lag, lag_front, alongside) in found.items()
    }


def along_road(
    front: float, rear: float, vehicles: Iterable[VehicleState], lane: int | None = None
) -> LaneNeighbours:
    """Split ``vehicles`` by their bumpers against the ego's ``front`` and ``rear`` [m along the
    road]: the lead is the nearest whose rear is at or ahead of the ego's front, the lag the
    nearest whose front is at or behind the ego's rear, the rest overlap it (alongside).

    ``lane`` is only recorded in the result; which vehicles count is the caller's choice.
    """
    found = _split(front, rear, vehicles, math.inf, lane).get(lane)
    return found if found is not None else _new_lane_neighbours(lane, None, None, ())


def neighbourhood(obs: Observation, lane: int, params: PlannerParams) -> LaneNeighbours:
    """:func:`lane_neighbours` of the observation's ego in ``lane``, within
    ``params.sensing_range``."""
    return lane_neighbours(obs.ego, obs.neighbours, lane, params.sensing_range)


def leader(obs: Observation, lane: int, params: PlannerParams) -> VehicleState | None:
    """The lead of ``lane`` (:func:`neighbourhood`): the nearest vehicle whose rear is ahead of
    the ego's front, or ``None``."""
    return neighbourhood(obs, lane, params).lead


def follower(obs: Observation, lane: int, params: PlannerParams) -> VehicleState | None:
    """The lag of ``lane`` (:func:`neighbourhood`): the nearest vehicle whose front is behind the
    ego's rear, or ``None``."""
    return neighbourhood(obs, lane, params).lag
