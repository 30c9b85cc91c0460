"""Whether, where and how fast to pass (docs/planner.md, rules 1 and 7): the passing lane, the
speed a lane allows (:func:`lane_speed`), whether a B is worth passing, when a pass is given up,
and the end speeds of the return. The state machine that uses them is :mod:`lcplanner.behaviour`
(which re-exports :func:`passing_lane` and :func:`lane_speed`).
"""

from __future__ import annotations

import math

from .candidates import MIN_CHANGE_SPEED, MIN_SPEED
from .kinematics import time_to_gap
from .neighbours import leader
from .observation import Observation, Road, VehicleState
from .params import PlannerParams
from .safety import required_gap

RETURN_SPEED_STEP = 2.5  # [m/s] between the end speeds a return from the passing lane tries


def passing_lane(road: Road, home: int) -> int | None:
    """The lane an overtake uses: the one to the left of ``home``, else to the right."""
    if home + 1 < road.n_lanes:
        return home + 1
    if home - 1 >= 0:
        return home - 1
    return None


def lane_speed(
    obs: Observation, lane: int, horizon: float, params: PlannerParams
) -> tuple[float, VehicleState | None]:
    """[m/s] the speed the ego can drive in ``lane`` over the next ``horizon`` [s], and the
    vehicle that sets it (``None``: v_t, nobody binds).

    The lane's lead (within sensing range) binds where the ego, driving at v_t, would reach
    the gap it must keep behind it (:func:`~lcplanner.safety.required_gap`) within
    ``horizon``; its speed is then its present speed. Its present deceleration is not held:
    SUMO's cars brake for a step or two (dawdling, following) all the time in dense traffic,
    and a lane judged by that braking held to a stop looked slower than it was, so that passes
    were given up and started again every few seconds (issue 26). A lead that brakes for long
    shows it in its speed.
    """
    vt = obs.target_speed
    lead = leader(obs, lane, params)
    if lead is None or lead.speed >= vt:
        return vt, None
    need = required_gap(vt, lead.speed, params, lag=False)[0]
    t_reach = time_to_gap(lead.rear - obs.ego.x - need, vt - lead.speed)
    if t_reach > horizon:
        return vt, None
    return lead.speed, lead


def _pass_time(obs: Observation, b: VehicleState, speed: float, params: PlannerParams) -> float:
    """[s] how long the ego at ``speed`` needs until its rear is ahead of B's front by the
    lag gap the change back requires (rule 7); inf where ``speed`` does not exceed B's."""
    if speed <= b.speed:
        return math.inf
    need = required_gap(b.speed, speed, params, lag=True, v_ego=speed)[0]
    return time_to_gap(b.x - obs.ego.rear + need, speed - b.speed)


def _worth_passing(
    obs: Observation, b: VehicleState, target: int, why: str, params: PlannerParams
) -> tuple[bool, str]:
    """Rule 1, the passing lane: B is overtaken only if it is slower than the ego would be in
    the passing lane while passing it (:func:`lane_speed` over the time the pass takes at v_t):
    not a B that drives as fast as the passing lane's lead or faster. (The pass is given up
    where the passing lane is slower than the home lane by ``speed_gain_min``, rule 7: the
    margin between the two rules keeps them from alternating.)"""
    horizon = _pass_time(obs, b, obs.target_speed, params)
    v_lane, by = lane_speed(obs, target, horizon, params)
    if b.speed < v_lane:
        return True, why
    who = f"its lead {by.id!r}" if by is not None else "v_t"
    return False, (
        f"{why}, but not slower than the ego in lane {target} ({v_lane:.1f} m/s, set by {who}): "
        "not worth passing"
    )


def _wants_overtake(
    obs: Observation, lead: VehicleState | None, params: PlannerParams
) -> tuple[bool, str]:
    """Rule 1: a slower B within the time headway or within the eq. 9 horizon."""
    if lead is None:
        return False, "no vehicle ahead within sensing range"
    vt, vi = obs.target_speed, obs.ego.speed
    gap = lead.rear - obs.ego.x
    desc = f"B {lead.id!r} {gap:.1f} m ahead at {lead.speed:.1f} m/s"
    if lead.speed > vt - params.speed_gain_min:
        return False, f"{desc}, not slower than v_t = {vt:.1f} m/s by {params.speed_gain_min:g}"
    headway = gap / max(vi, MIN_SPEED)
    if headway <= params.desire_headway:
        return True, f"{desc} < v_t = {vt:.1f} m/s, headway {headway:.1f} s"
    closing = vt + vi - 2 * lead.speed
    if closing > 0 and 2 * (gap - params.safety_distance) / closing <= params.t_max:
        return True, f"{desc} < v_t = {vt:.1f} m/s, within the eq. 9 horizon"
    return False, (
        f"{desc}: headway {headway:.1f} s > {params.desire_headway:g} s and beyond the eq. 9 "
        "horizon"
    )


def _return_speeds(v_now: float, v_home: float, v_pass: float) -> tuple[float, ...]:
    """End speeds of a return from the passing lane (rule 7), highest first: the home lane's,
    every ``RETURN_SPEED_STEP`` from there down to the present speed, the present speed, and
    the passing lane's (at least ``MIN_CHANGE_SPEED + 0.5``). An ego braking behind a slow
    passing-lane lead often has a return only at an end speed between its own and the home
    lane's: ahead of a B that closes in from behind, or clear of a lead standing ahead."""
    floor = max(v_pass, MIN_CHANGE_SPEED + 0.5)
    steps = max(0, math.ceil((v_home - v_now) / RETURN_SPEED_STEP))
    between = [v_home - k * RETURN_SPEED_STEP for k in range(1, steps)]
    out = [v_home, *(v for v in between if v > v_now), v_now, floor]
    return tuple(dict.fromkeys(v for v in out if v >= floor))


def _slower_lane(obs: Observation, b: VehicleState | None, params: PlannerParams) -> str | None:
    """Rule 7, giving up: why the ego, not yet past B, returns to the home lane (behind B or
    into any acceptable gap), or ``None`` where it goes on passing. It returns where the
    passing lane lets it drive slower, by ``speed_gain_min``, than the home lane would
    (:func:`lane_speed` over ``t_max``; in the home lane B and its lead bind): a passing-lane
    lead slower than B, or one braking or standing, blocks the pass."""
    home = obs.home_lane
    v_pass, by = lane_speed(obs, obs.ego.lane, params.t_max, params)
    v_home, _ = lane_speed(obs, home, params.t_max, params)
    if b is not None and b.lane == home and b.x > obs.ego.rear:
        # B ahead of or alongside the ego: the ego would return behind it
        v_home = min(v_home, b.speed)
    if v_pass > v_home - params.speed_gain_min:
        return None
    who = f"its lead {by.id!r}" if by is not None else "v_t"
    return (
        f"lane {obs.ego.lane} allows {v_pass:.1f} m/s (set by {who}), lane {home} {v_home:.1f} m/s"
    )


def _by_id(vehicles: tuple[VehicleState, ...], vid: str) -> VehicleState | None:
    """The first of ``vehicles`` with id ``vid``, or ``None``."""
    for v in vehicles:
        if v.id == vid:
            return v
    return None


__all__ = ["RETURN_SPEED_STEP", "lane_speed", "passing_lane"]
