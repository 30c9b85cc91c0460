"""Replans from the ego's current state while a manoeuvre is driven (docs/planner.md, rule 6).

The abort (:func:`abort_candidate`: back to the centre of the lane being left), the slower end
after a cut-in (:func:`slow_end`: the rest of the change replanned to end at the new lead's speed)
and the return from a slower passing lane (:func:`give_up`: a change back from the ego's state,
x'' as it is).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from .candidates import (
    MIN_SPEED,
    Choice,
    Scene,
    binding_text,
    change_limits,
    ego_paths,
    end_gaps,
    first_clear,
)
from .clearance import EPS, Profile, Traffic, clear_text, danger
from .neighbours import follower, leader
from .observation import Decision, DecisionKind, Manoeuvre, Observation
from .params import COMFORT_LIMITS, PlannerParams
from .polynomial import Polynomial, pad_coeffs, solve_boundary_values, values_at
from .safety import CLOSING_TOL, end_lead_gap
from .trajectory import (
    WIDTH,
    LaneChangeTrajectory,
    evaluate_candidates,
    excess_between_samples,
)

FloatArray = NDArray[np.float64]


_EXCURSION_TOL = 0.05  # [m] abort candidates whose excursions differ by less than this tie


def _state_now(man: Manoeuvre, time: float) -> tuple[float, float, float, float, float]:
    """``(vx, ax, vy, ay, jy)`` of ``man`` at ``time``: the start of a replan from it."""
    now = man.at(time)
    return (
        float(now.vx[0]),
        float(now.ax[0]),
        float(now.vy[0]),
        float(now.ay[0]),
        float(now.jy[0]),
    )


def _from_state(
    state: tuple[float, float, float, float, float],
    w: float,
    vt: float,
    grid: FloatArray,
    lat_order: int,
) -> tuple[FloatArray, FloatArray]:
    """Coefficient rows ``(k, WIDTH)`` of replans from ``state`` (:func:`_state_now`), one per
    T of ``grid``, both displacements from the ego's position now.

    x(t) is the quartic from speed vx and acceleration ax to ``vt`` [m/s] with x'' = 0
    (the quintic and the sextic with a6 = 0 through the quartic's own end are this quartic);
    y(t) of ``lat_order`` moves by ``w`` [m] and ends at rest.
    """
    vx, ax, vy, ay, jy = state
    lon = solve_boundary_values(4, grid, [0.0, vx, ax], [None, vt, 0.0])
    if lat_order == 5:
        lat = solve_boundary_values(5, grid, [0.0, vy, ay], [w, 0.0, 0.0])
    else:
        lat = solve_boundary_values(7, grid, [0.0, vy, ay, jy], [w, 0.0, 0.0, 0.0])
    return pad_coeffs(lon, WIDTH), pad_coeffs(lat, WIDTH)


def _trajectory(lon: FloatArray, lat: FloatArray, T: float, lat_order: int) -> LaneChangeTrajectory:
    """The checked candidate itself as a trajectory (rows of :func:`_from_state`)."""
    return LaneChangeTrajectory(Polynomial(lon[:5]), Polynomial(lat[: lat_order + 1]), T)


def slow_end(
    obs: Observation, man: Manoeuvre, prof: Profile, params: PlannerParams
) -> Choice | None:
    """Rule 6, a new leader: the rest of ``man`` replanned to end at the destination lane lead's
    speed, if the current plan ends faster than it and too close behind it
    (:func:`~lcplanner.safety.end_lead_gap`): a vehicle cut in ahead, or changed lane alongside.

    Among the replans from the current state (T from the remaining time up, every limit met,
    collision-free, the lag's end gap kept) the shortest that keeps the lead's end gap, else
    the one ending farthest behind the lead, if that is better than the current plan's end.
    ``None`` when the plan's end holds (or there is no lead); a choice without a manoeuvre when no
    replan is better.

    Parameters
    ----------
    obs
        The observation now.
    man
        The manoeuvre being driven.
    prof
        ``man`` sampled (:func:`~lcplanner.clearance.profile`).
    params
        The ``[planner]`` table.
    """
    lead = leader(obs, man.to_lane, params)
    if lead is None or lead.speed < MIN_SPEED:
        return None
    rem = man.t_end - obs.time
    x_end, v_end = prof.x_end, prof.v_end
    need, rule = end_lead_gap(v_end, lead.speed, params)
    gap = lead.rear + lead.speed * rem - x_end
    if gap >= need or v_end <= lead.speed + CLOSING_TOL:
        return None
    why = f"ends {gap:.1f} m behind {lead.id!r}, {need:.1f} m required ({rule})"
    ego = obs.ego
    vt = lead.speed
    grid = params.t_grid(max(rem, params.abort_t_min))
    if grid.size == 0:
        return Choice(None, why)
    w = obs.road.center(man.to_lane) - ego.y
    lon, lat = _from_state(_state_now(man, obs.time), w, vt, grid, params.lat_order)
    d = values_at(lon, grid)
    new_need = end_lead_gap(vt, lead.speed, params)[0]
    margin = lead.rear + lead.speed * grid - (ego.x + d) - new_need
    lag_ok, _ = end_gaps(ego, None, follower(obs, man.to_lane, params), vt, grid, d, params)
    batch = evaluate_candidates(lon, lat, grid, params.limits, dt=params.check_dt)
    # better than the current end: a larger margin to what the end speed requires
    ok = np.flatnonzero(batch.feasible & lag_ok & (margin > gap - need))
    if ok.size == 0:
        return Choice(None, why)
    kept = ok[margin[ok] >= 0.0]
    order = kept if kept.size else ok[np.argsort(-margin[ok], kind="stable")]
    traffic = Traffic.of(obs, params)
    i, sep, _ = first_clear(order, lon, lat, grid, Scene(traffic, ego, man.to_lane, params))
    if i is None:
        return Choice(None, why)
    T = float(grid[i])
    traj = _trajectory(lon[i], lat[i], T, params.lat_order)
    end_gap = margin[i] + new_need
    decision = Decision(
        DecisionKind.REPLAN,
        a6=0.0 if params.lon_order == 6 else None,
        d=float(d[i]),
        end_speed=vt,
        detail=why,
    )
    name = f"replan from the current state to end at the new lead's speed {vt:.1f} m/s"
    label = "change back" if man.to_lane == obs.home_lane else "change"
    reason = (
        f"{label}: the plan {why}; {name}, T = {T:.2f} s, ending {end_gap:.1f} m behind it "
        f"({new_need:.1f} m required), all limits met, {clear_text(sep)}"
    )
    return Choice(
        Manoeuvre(traj, obs.time, ego.x, ego.y, man.from_lane, man.to_lane, decision),
        reason,
        clearance=sep,
    )


def abort_candidate(
    obs: Observation, man: Manoeuvre, lane: int, traffic: Traffic, params: PlannerParams
) -> Choice:
    """Rule 6: the best abort from the ego's current state back to ``lane``'s centre.

    Parameters
    ----------
    obs
        The observation now.
    man
        The manoeuvre being driven (its state now is the abort's start).
    lane
        The lane to get back to.
    traffic
        The neighbours (:meth:`~lcplanner.clearance.Traffic.of`).
    params
        The ``[planner]`` table.

    Returns
    -------
    Choice
        The abort with its clearance [m] and first predicted body contact [s], or why none.
    """
    ego = obs.ego
    state = _state_now(man, obs.time)
    vx = state[0]
    y = ego.y
    y_target = obs.road.center(lane)
    if vx < MIN_SPEED:
        return Choice(None, "no abort possible from this state")
    # at the lane centre still (a change cancelled on its first steps) the abort is a y(t)
    # that only brings the lateral speed back to 0: the slow-downs of lcplanner.braking can
    # then brake in the lane
    vt = vx
    grid = params.t_grid(min(params.abort_t_min, params.t_max))
    lon, lat = _from_state(state, y_target - y, vt, grid, params.lat_order)
    # one batch; comfort-feasible candidates first (shortest T first), then those meeting only
    # the dynamic limits (a_min, f_a, forward motion): an abort may need to be brisker
    # the comfort limits are kept between the check's samples too: an abort is chosen at their
    # edge (the shortest T meeting them), where a peak between two samples can break them (seed
    # 168 at flow 1500: |y''| 0.0005 m/s^2 above lat_acc_max between two samples 0.1 s apart).
    # The dynamic limits stay sample-exact: an abort starts from the state being driven, whose
    # f_a or x'' may sit at the limit at t = 0, where the bound between samples cannot tell a
    # peak from the start
    batch = evaluate_candidates(lon, lat, grid, params.limits, dt=params.check_dt)
    excess = batch.excess.copy()
    comfort_cols = slice(3, 6)  # lat_acc, lat_jerk, lon_jerk (constraints.CONSTRAINTS)
    between = excess_between_samples(batch, lon, lat, params.limits, params.check_dt)
    excess[:, comfort_cols] = between[:, comfort_cols]
    feasible = np.all(excess <= EPS, axis=1)
    # the dynamic limits (a_min, f_a, forward motion) and the heading
    dynamic = np.all(np.delete(excess, np.s_[3:6], axis=1) <= EPS, axis=1)
    comfort = np.flatnonzero(feasible)
    brisk = np.flatnonzero(dynamic & ~feasible)
    order = np.concatenate((comfort, brisk))
    if order.size == 0:
        return Choice(
            None,
            f"no abort trajectory meets the limits "
            f"({binding_text(excess, grid, np.arange(grid.size))})",
        )
    path = ego_paths(lon[order], lat[order], grid[order], ego.x, y, params.check_dt)
    contact, sep = danger(path, traffic, ego, lane, params)
    # an abort answers a threat from the lane being left: get out of it fast. The excursion is
    # how much farther towards that lane the ego's centre still goes (its lateral speed carries
    # it on until the abort reverses it); the neighbours' predicted motion cannot be trusted to
    # leave room (the lag that forced the abort may still be accelerating), so excursions within
    # _EXCURSION_TOL of each other tie and only then comfort, clearance and the shorter T decide
    towards = math.copysign(1.0, obs.road.center(man.to_lane) - y_target)
    excursion = np.where(path.valid, towards * (path.y - y), 0.0).max(axis=1)
    excursion_bin = np.floor(np.maximum(excursion, 0.0) / _EXCURSION_TOL)
    relaxed_rank = ~feasible[order]
    # lexsort: last key first; best = latest body contact, then the smallest excursion, then
    # comfort limits met, then the largest clearance, then the shortest T
    i = int(np.lexsort((np.arange(order.size), -sep, relaxed_rank, excursion_bin, -contact))[0])
    # the quickest way back (smallest excursion, comfort, then the shortest T), whatever its
    # contact at the planned speed: with a slow-down (lcplanner.braking) it may be the one
    # that stays behind a braking vehicle ahead, where the latest contact at the planned speed
    # is often a long abort that runs on alongside it
    q = int(np.lexsort((grid[order], relaxed_rank, excursion_bin))[0])

    def manoeuvre(i: int) -> Manoeuvre:
        j = int(order[i])
        T = float(grid[j])
        traj = _trajectory(lon[j], lat[j], T, params.lat_order)
        decision = Decision(
            DecisionKind.ABORT,
            relaxed=frozenset() if feasible[j] else COMFORT_LIMITS,
            a6=0.0 if params.lon_order == 6 else None,
            d=float(values_at(lon[j : j + 1], grid[j : j + 1])[0]),
            end_speed=vt,
            detail=(
                f"T = {T:.2f} s, "
                f"{max(float(excursion[i]), 0.0):.2f} m farther towards lane {man.to_lane}"
            ),
        )
        return Manoeuvre(traj, obs.time, ego.x, y, man.to_lane, lane, decision)

    best = manoeuvre(i)
    return Choice(
        best,
        best.decision.text(),
        clearance=float(sep[i]),
        contact=float(contact[i]),
        others=() if q == i else (manoeuvre(q),),
    )


def give_up(
    obs: Observation, to_lane: int, speeds: tuple[float, ...], params: PlannerParams
) -> Choice:
    """Rule 7, giving up the pass: a change into ``to_lane`` from the ego's current state.

    The closed-form changes start at x'' = 0; the ego giving up a pass is usually braking
    behind a slower (or braking) passing-lane lead, which the simulator's car following does
    not let it ease off. So the return starts from x' and x'' as they are: quartics to each end
    speed of ``speeds`` (in order; x''(T) = 0), y(t) of ``lat_order`` to the lane centre, T on
    the grid from ``t_min``; every limit met with x' above ``MIN_CHANGE_SPEED``, the
    destination lane's end gaps kept (:func:`~lcplanner.change_ends.end_gaps`), and clear of
    every safety-critical area by ``clearance_buffer``; the shortest T of the first end speed
    that has one.
    """
    ego = obs.ego
    w = obs.road.center(to_lane) - ego.y
    state = (ego.speed, ego.acc, ego.lat_speed, ego.lat_acc, ego.lat_jerk)
    grid = params.t_grid(params.t_min)
    # f_a may start above a_max where the ego brakes harder (behind the slower lane's lead):
    # bounded then by that braking combined with lat_acc_max, as a slow-down's (braking.py)
    a_max = max(params.a_max, math.hypot(min(ego.acc, 0.0), params.lat_acc_max))
    limits = dataclasses.replace(change_limits(params), a_max=a_max)
    lead, lag = leader(obs, to_lane, params), follower(obs, to_lane, params)
    scene = Scene(Traffic.of(obs, params), ego, to_lane, params)
    notes = []
    for vt in speeds:
        lon, lat = _from_state(state, w, vt, grid, params.lat_order)
        d = values_at(lon, grid)
        gaps_ok, note = end_gaps(ego, lead, lag, vt, grid, d, params)
        batch = evaluate_candidates(lon, lat, grid, limits, dt=params.check_dt)
        ok = np.flatnonzero(batch.feasible & gaps_ok)
        if ok.size == 0:
            why = (
                note
                if not gaps_ok.any()
                else binding_text(batch.excess, grid, np.arange(grid.size))
            )
            notes.append(f"at end speed {vt:.1f} m/s {why}")
            continue
        i, sep, blocker = first_clear(ok, lon, lat, grid, scene)
        if i is None:
            notes.append(f"at end speed {vt:.1f} m/s every feasible T collides ({blocker})")
            continue
        T = float(grid[i])
        decision = Decision(
            DecisionKind.RETURN,
            a6=0.0 if params.lon_order == 6 else None,
            d=float(d[i]),
            end_speed=vt,
            detail=f"from the current state (x'' {ego.acc:.2f} m/s^2), T = {T:.2f} s",
            notes=tuple(notes),
            limits=limits,
        )
        traj = _trajectory(lon[i], lat[i], T, params.lat_order)
        man = Manoeuvre(traj, obs.time, ego.x, ego.y, ego.lane, to_lane, decision)
        return Choice(man, f"{decision.text()}, all limits met, {clear_text(sep)}", clearance=sep)
    return Choice(None, "no return from the current state: " + "; ".join(notes))
