"""The fail-safe invariant (issue 26; docs/planner.md, "The invariant").

A trajectory is adopted only if from its next step a *fail-safe continuation* exists (Pek and
Althoff, "Fail-safe motion planning for online verification of autonomous vehicles using convex
optimization", IEEE T-RO 2020; Magdici and Althoff, "Fail-safe motion planning of autonomous
vehicles", ITSC 2016): braking to a stop, x'' ramping to ``a_emergency`` at
:data:`EMERGENCY_JERK` and held until the ego stands, in a lane it can reach, clear of every
vehicle ahead of or alongside the ego in the lanes its body occupies on the way, under the
prediction's bounds on how the others may behave:

- a vehicle ahead of or alongside the ego may be anywhere between braking at
  ``failsafe_decel`` (or harder, where it already does) to a stop and keeping its speed (its
  acceleration, where it accelerates), from the instant it was seen;
- a vehicle moving sideways keeps moving so until the centre of the next lane in its
  direction, towards the ego at least at ``failsafe_lat_speed``;
- vehicles behind (their front not beyond the ego's rear) are not checked: they keep their
  own duty of a safe distance, and the gap acceptance gave them UN R79's lag gap when the ego
  moved in front of them (the continuation's braking asks more of them than R79's 3 m/s^2).

*In a lane it can reach*: the continuation's lateral part is a path y(t) into one lane: for a
lane change under way its own y(t) on to the lane it heads to, or the quickest way back
(a quintic to the centre of the lane it leaves in ``abort_t_min``, from its lateral state);
in a lane, that lane (its y kept). A vehicle matters while its body overlaps the ego's
sideways. The continuation exists where one path is clear. (Neither path is bounded in
heading as the planner's options are, and the re-check's options do not include the
continuation itself: mid-change, the invariant can be lost; docs/planner.md.)

The continuation is sampled every 0.05 s (bodies 10 m long together cannot pass through each
other between two samples below 200 m/s); the kinematics are :mod:`lcplanner.kinematics`'s.
The record :class:`FailSafe` is data (its ``text()`` is derived).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .command import LonCommand
from .kinematics import brake_to_stop, brake_to_stop_at, ramp_hold, ramp_hold_at, stop_time, touches
from .observation import EgoState, FailSafe, Manoeuvre, Observation, Plan, Road, VehicleState
from .params import PlannerParams
from .tuning import TUNING

EMERGENCY_JERK = TUNING.emergency_jerk  # [m/s^3] how fast the continuation's braking builds up
_LAT_MOVING = 0.05  # [m/s] a neighbour moving sideways slower than this keeps its y
_SAMPLE = 0.05  # [s] the continuation is sampled this often
_AT_CENTRE = 0.05  # [m] a neighbour this close to its lane's centre moves on to the next

FloatArray = NDArray[np.float64]
#: y(tau) [m] of the ego on a continuation, tau [s] from its start
LateralPath = Callable[[FloatArray], FloatArray]


def _lateral(y0: float, v0: float, a0: float, y1: float, T: float) -> LateralPath:
    """y(tau) of the quintic from (y0, y0', y0'') to (y1, 0, 0) in ``T`` [s], then y1."""
    h = y1 - y0
    c3 = (20.0 * h - 12.0 * v0 * T - 3.0 * a0 * T * T) / (2.0 * T**3)
    c4 = (-30.0 * h + 16.0 * v0 * T + 3.0 * a0 * T * T) / (2.0 * T**4)
    c5 = (12.0 * h - 6.0 * v0 * T - a0 * T * T) / (2.0 * T**5)

    def y(tau: FloatArray) -> FloatArray:
        t = np.minimum(tau, T)
        return y0 + t * (v0 + t * (0.5 * a0 + t * (c3 + t * (c4 + t * c5))))

    return y


class _Kept:
    """The lateral path that keeps y (the ego in its lane); checked without arrays against a
    neighbour that keeps its y too (the common case, every step)."""

    __slots__ = ("y",)

    def __init__(self, y: float) -> None:
        self.y = y

    def __call__(self, tau: FloatArray) -> FloatArray:
        return np.full(np.shape(tau), self.y)


def to_lane(ego: EgoState, road: Road, lane: int, params: PlannerParams) -> LateralPath:
    """The continuation's lateral path into ``lane``: where the ego is in it and not moving
    sideways, its y; otherwise the quintic to the lane's centre in ``abort_t_min`` (an
    abort's quickest duration) from its lateral state."""
    goal = road.center(lane)
    if abs(ego.lat_speed) < _LAT_MOVING and abs(ego.y - goal) <= 0.5 * road.lane_width:
        return _Kept(ego.y)
    return _lateral(ego.y, ego.lat_speed, ego.lat_acc, goal, params.abort_t_min)


def _neighbour_y(
    v: VehicleState, road: Road, params: PlannerParams, tau: FloatArray, ego_y: float
) -> FloatArray:
    """y(tau) of a neighbour: a vehicle moving sideways (a lane change under way, a cut-in)
    keeps moving so until it reaches the centre of the next lane in its direction, towards the
    ego at least at ``failsafe_lat_speed`` (away from it at its own lateral speed); every other
    keeps its y."""
    if abs(v.lat_speed) < _LAT_MOVING:
        return np.full(tau.shape, v.y)
    sign = math.copysign(1.0, v.lat_speed)
    lane = road.lane_at(v.y)
    goal = road.center(lane)
    if (goal - v.y) * sign <= _AT_CENTRE:  # at or past its lane's centre: on to the next one
        goal = road.center(min(max(lane + int(sign), 0), road.n_lanes - 1))
    if (goal - v.y) * sign <= 0.0:  # at the road's edge lane: nowhere further to go
        return np.full(tau.shape, v.y)
    towards = (ego_y - v.y) * sign > 0.0
    speed = max(abs(v.lat_speed), params.failsafe_lat_speed) if towards else abs(v.lat_speed)
    return v.y + sign * np.minimum(speed * tau, abs(goal - v.y))


def fail_safe(
    ego: EgoState,
    neighbours: tuple[VehicleState, ...],
    road: Road,
    params: PlannerParams,
    paths: tuple[tuple[int, LateralPath], ...] = (),
    ahead: float = 0.0,
) -> FailSafe:
    """Whether a fail-safe continuation exists from ``ego`` among ``neighbours``, observed
    ``ahead`` [s] before the ego's state (the bounds hold for them from the observation on: a
    leader may brake at the bound during that time already).

    ``paths``: the continuation's lateral paths to try, in order, each with the lane it ends
    in (default: :func:`to_lane` of the ego's lane). The answer is the first clear one, or
    the last tried. The ego brakes at ``a_emergency`` (x'' ramping there at
    :data:`EMERGENCY_JERK`) to a stop; a vehicle ahead of or alongside it (its front beyond
    the ego's rear) may brake at up to ``failsafe_decel`` (or harder where it does) to a stop,
    or keep its speed (its acceleration, where it accelerates); where their bodies overlap
    sideways (sampled every 0.05 s) the ego's body must be clear of every position in between
    along the road (a cut-in the braking ego would pass only if it braked too is no way out).
    """
    a_em = params.a_emergency
    v0, a0 = max(ego.speed, 0.0), ego.acc
    t_stop = stop_time(v0, a0, a_em, EMERGENCY_JERK)
    d_stop = ramp_hold_at(v0, a0, a_em, EMERGENCY_JERK, t_stop, t_stop)[0]
    # the vehicles that can matter: ahead of or alongside the ego, and not beyond where it
    # stands (no vehicle moves backwards)
    # the vehicles that can matter: ahead of or alongside the ego at its next state (each
    # moved on by ``ahead`` at its acceleration), and not beyond where the ego stands; their
    # motion is taken from the observation on, so that the bound holds from the instant they
    # were seen (a leader may start braking at the bound right away)
    near = []
    for v in neighbours:
        te = min(ahead, v.speed / -v.acc) if v.acc < 0.0 else ahead
        dx = v.speed * te + 0.5 * v.acc * te * te
        if v.x + dx > ego.rear and v.rear + dx < ego.x + d_stop:
            near.append(v)
    if not paths:
        paths = ((ego.lane, to_lane(ego, road, ego.lane, params)),)
    out = FailSafe(True, paths[0][0], stop_time=t_stop)
    if not near:
        return out
    tau: FloatArray | None = None
    front = rear = seen = np.zeros(0)
    for lane, path in paths:
        binding, least, ok = "", math.inf, True
        y_e: FloatArray | None = None  # the path's y at tau, once a neighbour needs it
        for v in near:
            a_l = min(-params.failsafe_decel, v.acc)
            v_l = max(v.speed, 0.0)
            if isinstance(path, _Kept) and abs(v.lat_speed) < _LAT_MOVING:
                # both keep their y: beside for the whole continuation or never (exact); the
                # leader braking at the bound from the observation, ``ahead`` before the ego's
                # continuation starts
                if abs(path.y - v.y) >= 0.5 * (ego.width + v.width):
                    continue
                dx_b, v_b, _ = brake_to_stop_at(v_l, a_l, ahead)
                rear_gap = v.rear + dx_b - ego.x
                g = rear_gap + v_b * v_b / (-2.0 * a_l) - d_stop
                hit = rear_gap < 0.0 or touches(
                    rear_gap, v0, a0, a_em, EMERGENCY_JERK, v_b, a_l, t_stop
                )
                if hit:
                    ok, binding, least = False, v.id, min(g, rear_gap)
                    break
                if g < least:
                    binding, least = v.id, g
                continue
            if tau is None:
                tau = np.append(np.arange(0.0, t_stop, _SAMPLE), t_stop)
                s = ramp_hold(v0, a0, a_em, EMERGENCY_JERK, tau)[0]
                front, rear = ego.x + s, ego.rear + s
                seen = tau + ahead  # the neighbours' time since they were observed
            if y_e is None:
                y_e = path(tau)
            y_v = _neighbour_y(v, road, params, seen, ego.y)
            beside = np.abs(y_e - y_v) < 0.5 * (ego.width + v.width)
            if not beside.any():
                continue
            # where it may be: between braking at the bound and keeping its speed (or its
            # acceleration): the ego must be clear of every position in between
            moved = brake_to_stop(0.0, v_l, a_l, seen)[0]
            farthest = v_l * seen + 0.5 * max(v.acc, 0.0) * seen * seen
            gaps = np.where(beside, v.rear + moved - front, np.inf)
            overlap = beside & (front >= v.rear + moved) & (rear <= v.x + farthest)
            g = float(gaps.min())
            if overlap.any():
                ok, binding, least = False, v.id, g
                break
            if g < least:
                binding, least = v.id, g
        out = FailSafe(ok, lane, binding, least, t_stop)
        if ok:
            return out
    return out


def next_state(
    obs: Observation,
    man: Manoeuvre | None,
    cmd: LonCommand | None,
    params: PlannerParams,
) -> tuple[EgoState, tuple[tuple[int, LateralPath], ...]]:
    """The ego's state ``check_dt`` after ``obs`` driving the manoeuvre ``man`` (or, where it
    is None, the longitudinal command ``cmd`` in its lane), and the continuation's lateral
    paths from there: a manoeuvre's own y(t) on to the lane it heads to, then the quickest way
    back to the lane it leaves; in a lane, that lane."""
    ego, dt = obs.ego, params.check_dt
    if man is not None:
        return on_manoeuvre(obs, man, obs.time + dt, params)
    if cmd is not None:
        x, v, a = cmd.state_at(obs.time + dt)
    else:  # left to the simulator's car following: its present motion
        x, v, a = ego.x + ego.speed * dt, ego.speed, ego.acc
    nxt = dataclasses.replace(ego, x=x, speed=v, acc=a)
    return nxt, ((ego.lane, to_lane(nxt, obs.road, ego.lane, params)),)


def on_manoeuvre(
    obs: Observation, man: Manoeuvre, time: float, params: PlannerParams
) -> tuple[EgoState, tuple[tuple[int, LateralPath], ...]]:
    """The ego's state on ``man`` at ``time`` and the continuation's lateral paths from there:
    the manoeuvre's own y(t) on to the lane it heads to, then the quickest way back to the
    lane it leaves."""
    traj, T = man.trajectory, man.trajectory.duration
    s = min(max(time - man.t0, 0.0), T)
    beyond = max(time - man.t0 - T, 0.0)  # past its end the ego drives on at its end speed
    ego = dataclasses.replace(
        obs.ego,
        x=man.x0 + float(traj.lon(s)) + beyond * float(traj.lon(T, deriv=1)),
        y=man.y0 + float(traj.lat(s)),
        speed=float(traj.lon(s, deriv=1)),
        acc=float(traj.lon(s, deriv=2)),
        lat_speed=float(traj.lat(s, deriv=1)),
        lat_acc=float(traj.lat(s, deriv=2)),
    )
    y0 = man.y0

    def onward(tau: FloatArray) -> FloatArray:
        return y0 + np.asarray(traj.lat(np.minimum(s + tau, T)), float)

    back = to_lane(ego, obs.road, man.from_lane, params)
    return ego, ((man.to_lane, onward), (man.from_lane, back))


def holds(obs: Observation, man: Manoeuvre | None, params: PlannerParams) -> FailSafe:
    """Whether a fail-safe continuation exists now, from the state of ``obs`` (on ``man``
    where a manoeuvre is driven, else in the ego's lane): the invariant's precondition."""
    if man is None:
        return fail_safe(obs.ego, obs.neighbours, obs.road, params)
    ego, paths = on_manoeuvre(obs, man, obs.time, params)
    return fail_safe(ego, obs.neighbours, obs.road, params, paths)


def check(
    obs: Observation, man: Manoeuvre | None, cmd: LonCommand | None, params: PlannerParams
) -> FailSafe:
    """The invariant for driving ``man`` (or ``cmd``, where ``man`` is None): a fail-safe
    continuation from the next step (``check_dt`` on, the neighbours predicted there as they
    move now)."""
    ego, paths = next_state(obs, man, cmd, params)
    return fail_safe(ego, obs.neighbours, obs.road, params, paths, ahead=params.check_dt)


def check_plan(obs: Observation, plan: Plan, params: PlannerParams) -> FailSafe:
    """:func:`check` of what ``plan`` drives: its manoeuvre while one is driven, else its
    longitudinal command."""
    man = plan.state.manoeuvre if plan.longitudinal is None else None
    return check(obs, man, plan.longitudinal, params)


__all__ = [
    "EMERGENCY_JERK",
    "FailSafe",
    "check",
    "check_plan",
    "fail_safe",
    "holds",
    "on_manoeuvre",
    "next_state",
]
