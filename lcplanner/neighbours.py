"""Who is around the ego: the nearest vehicle ahead and behind in a lane, within sensing range.

Part of the behaviour planner (docs/planner.md); used by its phases, its change search and its
replans.
"""

from __future__ import annotations

from .observation import Observation, VehicleState
from .params import PlannerParams


def leader(obs: Observation, lane: int, params: PlannerParams) -> VehicleState | None:
    """The nearest vehicle in ``lane`` whose rear is ahead of the ego's front.

    Parameters
    ----------
    obs
        The observation.
    lane
        The lane searched.
    params
        ``params.sensing_range`` [m] bounds the distance from the ego's front to its rear.

    Returns
    -------
    VehicleState or None
        ``None`` when there is none within sensing range.
    """
    ego = obs.ego
    ahead = [
        v
        for v in obs.neighbours
        if v.lane == lane and v.rear >= ego.x and v.rear - ego.x <= params.sensing_range
    ]
    return min(ahead, key=lambda v: v.rear, default=None)


def follower(obs: Observation, lane: int, params: PlannerParams) -> VehicleState | None:
    """The nearest vehicle in ``lane`` whose front is behind the ego's rear.

    Parameters
    ----------
    obs
        The observation.
    lane
        The lane searched.
    params
        ``params.sensing_range`` [m] bounds the distance from its front to the ego's rear.

    Returns
    -------
    VehicleState or None
        ``None`` when there is none within sensing range.
    """
    ego = obs.ego
    behind = [
        v
        for v in obs.neighbours
        if v.lane == lane and v.x <= ego.rear and ego.rear - v.x <= params.sensing_range
    ]
    return max(behind, key=lambda v: v.x, default=None)
