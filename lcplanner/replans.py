"""Replans from the ego's current state while a manoeuvre is driven (docs/planner.md, rule 6).

The abort (:func:`abort_candidate`: back to the centre of the lane being left) and the slower end
after a cut-in (:func:`slow_end`: the rest of the change replanned to end at the new lead's speed).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .candidates import (
    MIN_SPEED,
    Choice,
    binding_text,
    ego_paths,
    end_gaps,
    first_clear,
)
from .clearance import EPS, Profile, Traffic, clear_text, danger
from .neighbours import follower, leader
from .observation import Decision, DecisionKind, Manoeuvre, Observation
from .params import COMFORT_LIMITS, PlannerParams
from .safety import CLOSING_TOL, end_lead_gap
from .trajectory import WIDTH, evaluate_candidates, replan

FloatArray = NDArray[np.float64]


_EXCURSION_TOL = 0.05  # [m] abort candidates whose excursions differ by less than this tie


def _solve_from_state(
    order: int, start: list[float], end: list[float | None], T: FloatArray
) -> FloatArray:
    """Coefficients (k, W) of polynomials with derivatives ``start`` at 0 and ``end`` at T.

    ``start[i]`` and ``end[i]`` are the i-th derivatives (``end[0]`` may be ``None`` for a free end
    position); the remaining coefficients are solved for each T in one batched solve.
    """
    s = len(start)
    known = np.array([start[i] / math.factorial(i) for i in range(s)])
    derivs = [i for i, v in enumerate(end) if v is not None]
    unknown = np.arange(s, order + 1)
    k = T.size
    a = np.empty((k, len(derivs), unknown.size))
    b = np.empty((k, len(derivs)))
    for r, d in enumerate(derivs):
        for c, p in enumerate(unknown):
            a[:, r, c] = math.perm(p, d) * T ** (p - d)
        rhs = np.full(k, float(end[d]))  # type: ignore[arg-type]  # d is in derivs
        for p in range(d, s):
            rhs -= math.perm(p, d) * known[p] * T ** (p - d)
        b[:, r] = rhs
    sol = np.linalg.solve(a, b[..., None])[..., 0]
    out = np.zeros((k, WIDTH))
    out[:, :s] = known
    out[:, s : order + 1] = sol
    return out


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
    x_end, v_end = float(prof.x[-1]), float(prof.vx[-1])
    need, rule = end_lead_gap(v_end, lead.speed, params)
    gap = lead.rear + lead.speed * rem - x_end
    if gap >= need or v_end <= lead.speed + CLOSING_TOL:
        return None
    why = f"ends {gap:.1f} m behind {lead.id!r}, {need:.1f} m required ({rule})"
    ego = obs.ego
    now = man.at(obs.time)
    vx, ax = float(now.vx[0]), float(now.ax[0])
    vy, ay, jy = float(now.vy[0]), float(now.ay[0]), float(now.jy[0])
    y, y_target = ego.y, obs.road.center(man.to_lane)
    vt = lead.speed
    grid = np.arange(max(rem, params.abort_t_min), params.t_max + EPS, params.t_step)
    if grid.size == 0:
        return Choice(None, why)
    lon = _solve_from_state(4, [0.0, vx, ax], [None, vt, 0.0], grid)
    if params.lat_order == 5:
        lat = _solve_from_state(5, [y, vy, ay], [y_target, 0.0, 0.0], grid)
    else:
        lat = _solve_from_state(7, [y, vy, ay, jy], [y_target, 0.0, 0.0, 0.0], grid)
    d = (lon * np.power.outer(grid, np.arange(WIDTH))).sum(axis=1)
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
    i, sep, _ = first_clear(order, lon, lat, grid, traffic, ego, man.to_lane, params, y0=0.0)
    if i is None:
        return Choice(None, why)
    T = float(grid[i])
    traj = replan(
        vx, ax, y, vy, ay, y_target, vt, T, params.lon_order, params.lat_order, 0.0, jy=jy
    )
    end_gap = margin[i] + new_need
    decision = Decision(
        DecisionKind.REPLAN,
        a6=0.0 if params.lon_order == 6 else None,
        d=float(traj.lon(T)),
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
        Manoeuvre(traj, obs.time, ego.x, 0.0, man.from_lane, man.to_lane, decision),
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
    now = man.at(obs.time)
    vx, ax = float(now.vx[0]), float(now.ax[0])
    vy, ay, jy = float(now.vy[0]), float(now.ay[0]), float(now.jy[0])
    y = ego.y
    y_target = obs.road.center(lane)
    if vx < MIN_SPEED or abs(y_target - y) < 1e-3:
        return Choice(None, "no abort possible from this state")
    vt = vx
    t_lo = min(params.abort_t_min, params.t_max)
    grid = np.arange(t_lo, params.t_max + 0.5 * params.t_step, params.t_step)
    grid = grid[grid <= params.t_max + EPS]
    lon = _solve_from_state(4, [0.0, vx, ax], [None, vt, 0.0], grid)
    if params.lat_order == 5:
        lat = _solve_from_state(5, [y, vy, ay], [y_target, 0.0, 0.0], grid)
    else:
        lat = _solve_from_state(7, [y, vy, ay, jy], [y_target, 0.0, 0.0, 0.0], grid)
    # one batch; comfort-feasible candidates first (shortest T first), then those meeting only
    # the dynamic limits (a_min, f_a, forward motion): an abort may need to be brisker
    batch = evaluate_candidates(lon, lat, grid, params.limits, dt=params.check_dt)
    dynamic = np.all(batch.excess[:, :3] <= EPS, axis=1)
    comfort = np.flatnonzero(batch.feasible)
    brisk = np.flatnonzero(dynamic & ~batch.feasible)
    order = np.concatenate((comfort, brisk))
    if order.size == 0:
        return Choice(
            None,
            f"no abort trajectory meets the limits "
            f"({binding_text(batch.excess, grid, np.arange(grid.size))})",
        )
    # lat polynomials are absolute y: the path starts at y0 = 0
    path = ego_paths(lon[order], lat[order], grid[order], ego.x, 0.0, params.check_dt)
    contact, sep = danger(path, traffic, ego, lane, params)
    # an abort answers a threat from the lane being left: get out of it fast. The excursion is
    # how much farther towards that lane the ego's centre still goes (its lateral speed carries
    # it on until the abort reverses it); the neighbours' predicted motion cannot be trusted to
    # leave room (the lag that forced the abort may still be accelerating), so excursions within
    # _EXCURSION_TOL of each other tie and only then comfort, clearance and the shorter T decide
    towards = math.copysign(1.0, obs.road.center(man.to_lane) - y_target)
    excursion = np.where(path.valid, towards * (path.y - y), 0.0).max(axis=1)
    excursion_bin = np.floor(np.maximum(excursion, 0.0) / _EXCURSION_TOL)
    relaxed_rank = ~batch.feasible[order]
    # lexsort: last key first; best = latest body contact, then the smallest excursion, then
    # comfort limits met, then the largest clearance, then the shortest T
    i = int(np.lexsort((np.arange(order.size), -sep, relaxed_rank, excursion_bin, -contact))[0])
    j = int(order[i])
    T = float(grid[j])
    traj = replan(
        vx, ax, y, vy, ay, y_target, vt, T, params.lon_order, params.lat_order, 0.0, jy=jy
    )
    decision = Decision(
        DecisionKind.ABORT,
        relaxed=frozenset() if batch.feasible[j] else COMFORT_LIMITS,
        a6=0.0 if params.lon_order == 6 else None,
        d=float(traj.lon(T)),
        end_speed=vt,
        detail=(
            f"T = {T:.2f} s, "
            f"{max(float(excursion[i]), 0.0):.2f} m farther towards lane {man.to_lane}"
        ),
    )
    return Choice(
        Manoeuvre(traj, obs.time, ego.x, 0.0, man.to_lane, lane, decision),
        decision.text(),
        clearance=float(sep[i]),
        contact=float(contact[i]),
    )
