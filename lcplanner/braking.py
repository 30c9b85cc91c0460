"""Braking while a manoeuvre is driven (issue 9; docs/planner.md, rule 6).

When the re-check finds the rest of a manoeuvre (CHANGE, CHANGE_BACK or ABORT) entering a
neighbour's safety-critical area, :func:`respond` weighs the alternatives:

- **continue** the manoeuvre's lateral profile, with its planned speed profile or with a
  slow-down;
- **abort** to the lane being left (:func:`lcplanner.replans.abort_candidate`: the abort with
  the latest contact at the planned speed and, if another, the quickest one back), at its
  planned (current) speed or with a slow-down;
- only where none of those avoids body contact, or the best of them passes a vehicle ahead
  that brakes harder than ``follow_decel`` with less than ``lateral_margin`` between the bodies
  (its predicted braking leaves no margin for error there): **emergency braking**, the same
  lateral profiles with slow-downs down to ``a_emergency``.

A *slow-down* keeps the lateral polynomial (for ``continue``: the rest of the manoeuvre's own,
which, a quintic or septic with the same boundary conditions over the same remaining time, is the
same polynomial re-solved from the state now) and replaces the longitudinal one by a quartic from
the current speed and acceleration to an end speed and end acceleration at the lateral end time:
a grid of end speeds down to the one reachable at the braking limit and of end accelerations 0,
a_lim / 2 and a_lim. Every candidate must keep x'' >= a_lim (``a_min``; ``a_emergency`` for
emergency braking), x' > 0 and, except in an emergency, |x'''| <= ``lon_jerk_max``.

Each candidate is predicted beyond its end as what the car-following then does: x'' held at its
end value until it stops (a constant-speed tail when it ends at x'' = 0), for at least
``HORIZON`` seconds from now, so that a slow-down still under way at the end of a short
manoeuvre is compared fairly with one that has done its braking. Neighbours move as the
re-check predicts them: a vehicle ahead that brakes is predicted braking (constant deceleration
until it stops; :meth:`lcplanner.clearance.Traffic.predict`).

The choice: a candidate is *safe* when its predicted body never touches a neighbour's, it
stays out of every safety-critical area (clearance > 0) and it ends at least the required gap
(:func:`~lcplanner.safety.required_gap` at the end speeds) behind the destination lane's lead.
Among the safe ones the mildest braking wins (in steps of ``BRAKING_STEP``, every braking
within ``follow_decel`` in one: a change going on with a gentle slow-down is not given up for an
abort that needs none; ties: continue before abort, the planned speed before a slow-down, then
the slow-down keeping the most speed at its end, then the larger clearance); if
none is safe, the latest first body contact, then the largest clearance (the current plan wins
ties). Contacts are told apart: with a vehicle ahead now (the ego running into it) and with one
behind (predicted at constant speed, as if it never braked for the ego, and only while the
manoeuvre lasts: afterwards the ego is in a lane, where the follower's car following sees it);
running into one ahead ranks worst. Unless the best candidate is safe, or keeps clear of the
vehicles ahead (no contact, and ``lateral_margin`` from the bodies of those braking harder than
``follow_decel``), the emergency candidates are built: the mildest safe one is taken; if none
is safe, one is taken only where the best within a_min runs into a vehicle ahead and it is
better by the same rule. An emergency candidate's end gap is checked where its tail has done
its braking (it hands over while still braking). Without this, a B braking to a stop beside a
closing lag left no safe option within a_min; the best unsafe one passed B by millimetres
(bench_adversarial seed 9, draws 182 and 288).

The manoeuvre of a slow-down or of an emergency carries the limits it was planned to meet
(``Decision.limits``) and its kind (``DecisionKind.SLOW_DOWN`` or ``EMERGENCY``); the planner's
:class:`~lcplanner.observation.Plan` reports ``emergency`` while an emergency braking is
driven.

The slow-down candidates are built in :mod:`lcplanner.slowdowns`, the options ranked in
:mod:`lcplanner.options` (their public names re-exported here).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .batches import WIDTH, evaluate_candidates
from .clearance import EPS, Profile, Traffic, first_contact, min_clearance, profile
from .kinematics import brake_to_stop_at
from .longitudinal import brakes_in_time
from .observation import Decision, DecisionKind, Manoeuvre, Observation
from .options import BRAKING_STEP, SPEED_STEP, Option, _best, _best_of_kinds, _clear_ahead
from .params import Limits, PlannerParams
from .polynomial import Polynomial, solve_boundary_values
from .safety import braking_to_avoid, end_lead_gap
from .slowdowns import (
    _D1,
    HORIZON,
    _braking_limits,
    _end_gap_ok,
    _floor_speed,
    _group,
    _lat_rest,
    _lon_rest,
    _pad,
    _paths,
    _quartics,
    _speed_at,
    _subset,
    shifted,
)
from .trajectory import LaneChangeTrajectory

FloatArray = NDArray[np.float64]


def handover_need(
    obs: Observation, man: Manoeuvre, prof: Profile, params: PlannerParams
) -> tuple[float, str, bool] | None:
    """The braking [m/s^2] the ego would need when ``man`` ends to stay ``safety_distance``
    behind a *braking* vehicle ahead in its destination lane, that vehicle's id, and whether
    braking within a_min at the jerk limit from the plan's end (what the longitudinal controller
    does at most outside an emergency) stays clear of every such vehicle; ``None`` when no
    vehicle ahead there brakes (plain floats, every step).

    The vehicle is predicted at its constant deceleration until it stops, the ego at the plan's
    end state; the need is :func:`~lcplanner.safety.braking_to_avoid` from then on. A need above
    ``follow_decel`` alone does not make the end unsafe: a background car's momentary
    deceleration (SUMO's Krauss dawdling), predicted as held to a stop, often asks 2 to 3
    m/s^2 of an ego ending faster than it, which the controller brakes within a_min.
    """
    ego = obs.ego
    rem = max(man.t_end - obs.time, 0.0)
    x_end, v_end, a_end = prof.x_end, prof.v_end, prof.a_end
    worst: tuple[float, str] | None = None
    in_time = True
    for v in obs.neighbours:
        if v.acc >= 0.0 or v.x <= ego.x or v.lane != man.to_lane:
            continue
        if v.x - ego.x > params.sensing_range:
            continue
        travel, v_lead, _ = brake_to_stop_at(v.speed, v.acc, rem)
        x_lead = v.rear + travel
        gap = x_lead - x_end - params.safety_distance
        a_lead = v.acc if v_lead > 0.0 else 0.0
        need = braking_to_avoid(gap, v_end, v_lead, a_lead)
        in_time = in_time and brakes_in_time(gap, v_end, min(a_end, 0.0), v_lead, a_lead, params)
        if worst is None or need > worst[0]:
            worst = (need, v.id)
    return None if worst is None else (worst[0], worst[1], in_time)


#: [s] a slow-down's rest shorter than this is not taken back up (resume)
RESUME_T_MIN = 1.0


def resume(
    obs: Observation, man: Manoeuvre, traffic: Traffic, params: PlannerParams
) -> Manoeuvre | None:
    """The rest of a slowed-down manoeuvre back up to the highest end speed that is clear again.

    A slow-down answers a vehicle ahead predicted braking on to a stop; SUMO's cars often brake
    for a moment only (B at the start of the default run: 5 m/s^2 for 0.2 s), and the slow-down,
    held to the manoeuvre's end, then lost up to 8 m/s for nothing. The candidates keep the
    lateral polynomial and take quartics from the current speed and x'' to end speeds from
    ``v_t`` down (steps of ``SPEED_STEP``, above the slow-down's own end speed) with x''(T) = 0,
    within a_min, a_max (f_a, the paper's) and the jerk limit. The highest one is taken that is
    as safe as a new trajectory: no predicted body contact, at least ``clearance_buffer`` clear
    of every safety-critical area (over ``HORIZON``, ahead; while it lasts, behind), the end gap
    to the destination lane's lead that a change search requires
    (:func:`~lcplanner.safety.end_lead_gap`), and a hand-over from which braking within a_min
    avoids every braking vehicle ahead (:func:`handover_need`). ``None``: none is.
    """
    T = man.t_end - obs.time
    if T < RESUME_T_MIN:
        return None
    ego = obs.ego
    s = obs.time - man.t0
    slowed_end = _speed_at(_pad(man.trajectory.lon.coeffs), man.trajectory.duration)
    goals = np.arange(obs.target_speed, slowed_end + SPEED_STEP - 1e-9, -SPEED_STEP)
    if goals.size == 0:
        return None
    lat = _lat_rest(man, s)
    lon = _quartics(ego.speed, ego.acc, T, goals)
    limits = Limits(
        a_max=params.a_max, a_min=params.a_min, lat_acc_max=None, lat_jerk_max=None,
        lon_jerk_max=params.lon_jerk_max, max_heading=params.max_heading,
    )  # fmt: skip
    lat_rows = np.broadcast_to(lat, lon.shape)
    batch = evaluate_candidates(lon, lat_rows, np.full(lon.shape[0], T), limits, params.check_dt)
    if not batch.feasible.any():
        return None
    lon = lon[batch.feasible]
    dest = man.to_lane
    v_floor = _floor_speed(obs, traffic, dest, params)
    path, _ = _paths(lon, np.broadcast_to(lat, lon.shape), T, ego.x, 0.0, params.check_dt, v_floor)
    ahead = traffic.x > ego.x
    front, behind = _subset(traffic, ahead), _subset(traffic, ~ahead)
    during = dataclasses.replace(path, valid=np.broadcast_to(path.tau <= T + EPS, path.x.shape))
    sep = np.minimum(
        min_clearance(path, front, ego, dest, params)[0],
        min_clearance(during, behind, ego, dest, params)[0],
    )
    contact = first_contact(path, front, ego, dest, params)
    rear = first_contact(during, behind, ego, dest, params)
    pT = T ** np.arange(WIDTH, dtype=float)
    x_end, v_end = ego.x + lon @ pT, (lon @ _D1.T) @ pT
    good = (sep > params.clearance_buffer) & np.isinf(contact) & np.isinf(rear)
    good &= _end_gap_ok(obs, T, x_end, v_end, dest, traffic, params, rule=end_lead_gap)
    rel = lat.copy()
    rel[0] = 0.0  # a manoeuvre's y(t) is a displacement from its y0
    for i in np.flatnonzero(good):
        decision = Decision(
            DecisionKind.RESUME, end_speed=float(v_end[i]),
            detail=f"from the current state back up to {v_end[i]:.1f} m/s, the lateral profile "
            f"kept", notes=(man.decision.text(),), limits=limits,
        )  # fmt: skip
        traj = LaneChangeTrajectory(Polynomial(lon[i]), Polynomial(rel), T)
        m = Manoeuvre(traj, obs.time, ego.x, float(lat[0]), man.from_lane, man.to_lane, decision)
        need = handover_need(obs, m, profile(m, params.check_dt), params)
        if need is None or need[2]:
            return m
        break  # lower end speeds are tried at the next attempt
    return None


#: the factors by which the slow-downs' lateral profiles are stretched in time (respond)
STRETCH = (1.5, 2.5)


def _stretched(lat: FloatArray, T: float, T_new: float) -> FloatArray:
    """A lateral row from ``lat``'s state at 0 (y, y', y'') to its end y at ``T`` (at rest),
    over ``T_new`` [s]: a quintic, padded to WIDTH."""
    y_end = float(np.polyval(lat[::-1], T))
    row = solve_boundary_values(
        5, np.array([T_new]), [float(lat[0]), float(lat[1]), 2.0 * float(lat[2])],
        [y_end, 0.0, 0.0],
    )  # fmt: skip
    return _pad(row[0])


def _on_road(lat: FloatArray, T: float, obs: Observation) -> bool:
    """Whether the lateral profile ``lat`` (absolute y, ascending powers) keeps the ego's body
    on the road over [0, T]. A profile stretched in time keeps its lateral speed for longer
    and can swing far past the lane it heads to (a 2.5-fold abort from 1 m/s sideways
    reached y = 6.4 m, off the road: bench_adversarial seed 9, draw 392)."""
    road, half = obs.road, 0.5 * obs.ego.width
    lo = road.right_center - 0.5 * road.lane_width + half
    hi = road.center(road.n_lanes - 1) + 0.5 * road.lane_width - half
    y = np.polyval(lat[::-1], np.linspace(0.0, T, 41))
    return bool(np.all((y >= lo - EPS) & (y <= hi + EPS)))


def respond(
    obs: Observation,
    man: Manoeuvre,
    abort: Manoeuvre | None,
    traffic: Traffic,
    params: PlannerParams,
    other_aborts: tuple[Manoeuvre, ...] = (),
    accept: Callable[[Option], bool] | None = None,
) -> tuple[Option, list[Option]]:
    """The best alternative to the manoeuvre being driven, and the best option of each kind.

    Parameters
    ----------
    obs
        The observation now.
    man
        The manoeuvre being driven (its rest enters a safety-critical area).
    abort
        The abort back to the lane being left (:func:`lcplanner.replans.abort_candidate`), or
        ``None`` where there is none.
    traffic
        The neighbours with their prediction.
    params
        The ``[planner]`` table.
    other_aborts
        More lateral profiles back to the lane being left (the quickest abort,
        ``Choice.others`` of :func:`~lcplanner.replans.abort_candidate`), weighed like ``abort``.
    accept
        The fail-safe invariant (:mod:`lcplanner.failsafe`): whether an option leaves a
        fail-safe continuation from its next step. A safe option must pass it; where none
        does, the choice is made as without it.

    Returns
    -------
    tuple
        The chosen :class:`Option` (``manoeuvre`` None: keep the current one) and the best
        option of each of continue, continue slowed, abort, abort slowed and the emergency ones
        that were built (for the reason).
    """
    s = obs.time - man.t0
    t_rem = man.t_end - obs.time
    groups: list[tuple[Manoeuvre, bool, int, FloatArray | None, FloatArray, float]] = [
        (man, False, man.to_lane, _lon_rest(man, s), _lat_rest(man, s), t_rem)
    ]
    for a in (abort, *other_aborts) if abort is not None else ():
        groups.append(
            (a, True, a.to_lane, _pad(a.trajectory.lon.coeffs),
             _lat_rest(a, 0.0), a.trajectory.duration)
        )  # fmt: skip
    # y along the path, not along time, where x' falls: each lateral profile also stretched
    # over STRETCH times its remaining duration (re-solved from the lateral state now to the
    # same end), for its slow-downs only, so that braking harder does not turn the body
    # (every option's heading is bounded by Limits.max_heading in the one check)
    for base, is_abort, dest, _, lat, T in list(groups):
        for k in STRETCH:
            stretched = _stretched(lat, T, k * T)
            if _on_road(stretched, k * T, obs):
                groups.append((base, is_abort, dest, None, stretched, k * T))

    def build(a_lim: float, emergency: bool) -> list[Option]:
        out: list[Option] = []
        for base, is_abort, dest, lon_p, lat, T in groups:
            if T <= EPS:
                continue
            lon, contact, sep, braking, rear, slowed, gap_ok, gap_brake, v_end = _group(
                obs, None if emergency else lon_p, lat, T, obs.ego.x, dest, traffic, params,
                a_lim, emergency,
            )  # fmt: skip
            lim = _braking_limits(params, a_lim, emergency)
            for i in range(lon.shape[0]):
                if not slowed[i]:
                    m = None if base is man else base
                else:
                    y_now = float(lat[0])
                    rel = lat.copy()
                    rel[0] = 0.0  # a manoeuvre's y(t) is a displacement from its y0
                    traj = LaneChangeTrajectory(Polynomial(lon[i]), Polynomial(rel), T)
                    kind = DecisionKind.EMERGENCY if emergency else DecisionKind.SLOW_DOWN
                    decision = Decision(
                        kind, end_speed=_speed_at(lon[i], T),
                        detail=f"from the current state, the lateral profile of the "
                        f"{'abort' if is_abort else 'manoeuvre'} kept, x'' >= {a_lim:g} m/s^2",
                        notes=(base.decision.text(),), limits=lim,
                    )  # fmt: skip
                    m = Manoeuvre(
                        traj, obs.time, obs.ego.x, y_now, base.from_lane, base.to_lane, decision
                    )
                out.append(
                    Option(m, is_abort, bool(slowed[i]), emergency, float(contact[i]),
                           float(sep[i]), float(braking[i]), float(rear[i]), bool(gap_ok[i]),
                           float(gap_brake[i]), float(v_end[i]))
                )  # fmt: skip
        return out

    kept: dict[int, bool] = {}

    def passes(o: Option) -> bool:  # the fail-safe invariant, asked once per option
        if accept is None:
            return True
        if id(o) not in kept:
            kept[id(o)] = accept(o)
        return kept[id(o)]

    options = build(params.a_min, False)
    best = _best(options, params.follow_decel, passes)
    shown = _best_of_kinds(options)
    if best is not None and (best.safe or _clear_ahead(best, params)) and passes(best):
        return best, shown
    # the best within a_min runs into a vehicle ahead, or passes one that brakes (harder than
    # follow_decel) closer than lateral_margin, body to body: its predicted motion leaves no
    # margin there (the ego passed a B braking to a stop by millimetres); or it leaves no
    # fail-safe continuation (``accept``). Emergency braking where that is safe (and keeps
    # the invariant), else where it is better by Option.key
    emergency = build(params.a_emergency, True)
    shown += _best_of_kinds(emergency)
    safe = [o for o in emergency if o.safe and passes(o)]
    if safe:
        return _best(safe, params.follow_decel) or best, shown  # type: ignore[return-value]
    if accept is not None:  # nothing keeps the invariant: the order without it (least harm)
        if best is not None and (best.safe or _clear_ahead(best, params)):
            return best, shown
        safe = [o for o in emergency if o.safe]
        if safe:
            return _best(safe, params.follow_decel) or best, shown  # type: ignore[return-value]
    # nothing safe: an emergency braking clear of every vehicle ahead (no contact, and
    # lateral_margin to those braking) goes before a best within a_min that passes a braking
    # vehicle closer than that, whatever their clearances to the safety areas: a stop short of
    # a standing B inside its grown area is better than passing its side by centimetres (the
    # third set's draw 318: the ego threaded between B braking to a stand and a lag
    # accelerating in the passing lane, 9 cm from B, a collision by SUMO's lane check)
    clear = [o for o in emergency if _clear_ahead(o, params)]
    if clear and best is not None and not _clear_ahead(best, params):
        return max(clear, key=lambda o: o.key), shown
    if best is not None and math.isinf(best.contact):
        return best, shown
    pick = _best(options + emergency, params.follow_decel) if emergency else best
    if pick is None:  # nothing at all can be driven: keep the plan
        pick = Option(None, False, False, False, -math.inf, -math.inf, 0.0)
    return pick, shown


__all__ = [
    "BRAKING_STEP",
    "HORIZON",
    "RESUME_T_MIN",
    "SPEED_STEP",
    "STRETCH",
    "Option",
    "handover_need",
    "respond",
    "resume",
    "shifted",
]
