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
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .clearance import (
    EPS,
    EgoPath,
    Profile,
    Traffic,
    body_gap,
    first_contact,
    min_clearance,
    profile,
)
from .kinematics import brake_to_speed, brake_to_stop_at
from .longitudinal import brakes_in_time
from .neighbours import leader
from .observation import Decision, DecisionKind, Manoeuvre, Observation
from .params import Limits, PlannerParams
from .polynomial import (
    Polynomial,
    derivative_matrix,
    pad_coeffs,
    solve_boundary_values,
    vandermonde,
)
from .safety import braking_to_avoid, end_lead_gap, required_gap
from .trajectory import WIDTH, LaneChangeTrajectory, evaluate_candidates

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

HORIZON = 6.0  # [s] candidates are compared over at least this long from now
BRAKING_STEP = 0.5  # [m/s^2] safe candidates whose braking differs by less than this tie
SPEED_STEP = 0.5  # [m/s] safe slow-downs whose end speeds differ by less than this tie
_CLEAR_STEP = 0.05  # [m] clearances within this tie (the current plan wins ties)
_D1 = derivative_matrix(WIDTH, 1)
_D2 = derivative_matrix(WIDTH, 2)


@dataclasses.dataclass(frozen=True, slots=True)
class Option:
    """One alternative of the re-check, with its ranking keys."""

    manoeuvre: Manoeuvre | None  # None: the current manoeuvre, unchanged
    abort: bool  # heads back to the lane being left
    slowed: bool  # a slow-down replaced the planned speed profile
    emergency: bool
    contact: float  # [s] first predicted body contact with a vehicle ahead now (inf: none)
    clearance: float  # [m] to the safety-critical areas
    braking: float  # [m/s^2] >= 0, the hardest deceleration it commands (its tail included)
    rear_contact: float = math.inf  # [s] ... with a vehicle behind now (it drives into the ego)
    end_gap_ok: bool = True  # it ends at least the required gap behind the destination's lead
    brake_gap: float = math.inf  # [m] least body separation from the braking vehicles ahead
    end_speed: float = math.nan  # [m/s] x' where the manoeuvre ends (its tail not counted)

    @property
    def key(self) -> tuple[float, float, float]:
        """Ranking where nothing is safe (larger is better): the ego running into a vehicle
        ahead is worse than one behind (predicted at its speed, as if it never braked) reaching
        the ego, which is worse than entering an area."""
        c = self.clearance
        binned = c if math.isinf(c) else math.floor(c / _CLEAR_STEP)
        return (self.contact, self.rear_contact, binned)

    @property
    def safe(self) -> bool:
        """No predicted body contact and outside every safety-critical area."""
        return (
            math.isinf(self.contact)
            and math.isinf(self.rear_contact)
            and self.clearance > 0.0
            and self.end_gap_ok
        )

    def describe(self) -> str:
        """A few words for the reason: what it does and how it was rated."""
        what = "abort" if self.abort else "continue"
        how = (
            f"emergency braking (down to {-self.braking:.1f} m/s^2)"
            if self.emergency
            else f"a slow-down (braking {self.braking:.1f} m/s^2)"
            if self.slowed
            else "the planned speed"
        )
        contact = ""
        if not math.isinf(self.contact):
            contact = f", body contact predicted at +{self.contact:.1f} s"
        if not math.isinf(self.rear_contact):
            contact += f", reached from behind at +{self.rear_contact:.1f} s"
        clear = "nobody near" if math.isinf(self.clearance) else f"{self.clearance:.1f} m"
        return f"{what} with {how} (clearance {clear}{contact})"


def shifted(coeffs: FloatArray, s: float) -> FloatArray:
    """Coefficients of p(t + s) given those of p(t) (ascending powers, any length)."""
    c = np.asarray(coeffs, float)
    n = c.size
    out = np.zeros(n)
    for j in range(n):
        i = np.arange(j, n)
        out[j] = float(np.sum(c[i] * np.array([math.comb(int(k), j) for k in i]) * s ** (i - j)))
    return out


def _speed_at(lon: FloatArray, t: float) -> float:
    """x'(t) of one coefficient row."""
    j = np.arange(1, lon.size)
    return float(np.sum(j * lon[1:] * t ** (j - 1)))


def _pad(c: FloatArray) -> FloatArray:
    """One coefficient row padded to WIDTH, as a new (writable) array."""
    return pad_coeffs(c[None, :], WIDTH)[0].copy()


def _paths(
    lon: FloatArray,
    lat: FloatArray,
    T: float,
    x0: float,
    y0: float,
    dt: float,
    v_floor: float,
) -> tuple[EgoPath, FloatArray]:
    """Sampled paths ``(k, m)`` of candidates sharing the duration T, with their tails: beyond T
    x'' is held at its end value until the speed is down to ``v_floor`` (then constant), y at its
    end; over max(T, HORIZON).

    Returns the :class:`~lcplanner.clearance.EgoPath` (every sample valid) and each
    candidate's end acceleration [m/s^2] (0 where it is > 0: the tail does not accelerate).
    """
    tau = np.arange(0.0, max(T, HORIZON) + 0.5 * dt, dt)
    tc = np.minimum(tau, T)
    p = vandermonde(tc, WIDTH).T  # (W, m)
    pT = T ** np.arange(WIDTH, dtype=float)
    x = lon @ p
    vx = (lon @ _D1.T) @ p
    xT, vT, aT = lon @ pT, (lon @ _D1.T) @ pT, (lon @ _D2.T) @ pT  # (k,)
    beyond = np.maximum(tau - T, 0.0)[None, :]
    x_tail, v_tail = brake_to_speed(xT[:, None], vT[:, None], aT[:, None], v_floor, beyond)
    x = np.where(beyond > 0.0, x_tail, x)
    vx = np.where(beyond > 0.0, v_tail, vx)
    y = np.broadcast_to(lat @ p, x.shape)
    vy = np.broadcast_to(np.where(tau <= T, (lat @ _D1.T) @ p, 0.0), x.shape)
    path = EgoPath(tau, x0 + x, y0 + y, vx, vy, np.ones(x.shape, bool))
    return path, np.minimum(aT, 0.0)


def _slow_lon(vx: float, ax: float, T: float, a_lim: float) -> FloatArray:
    """Coefficient rows ``(k, W)`` of the slow-downs over [0, T] from x'(0) = vx, x''(0) = ax.

    Two families: x''(t) = ax + (a_end - ax) (1 - (1 - t/T)^n) for n = 1, 2, 3, 5 (x of degree
    n + 2; the braking level a_end is reached the sooner the larger n, and the jerk is zero at T
    for n > 1), a_end = a_lim / 4, a_lim / 2, 3 a_lim / 4, a_lim; and quartics ending at
    x''(T) = 0 at end speeds down to about the lowest the limit allows.
    """
    rows = []
    for n in (1, 2, 3, 5):
        m = n + 2
        k = np.arange(1, m + 1)
        binom = np.array([math.comb(m, int(j)) for j in k], float)
        for f in (0.25, 0.5, 0.75, 1.0):
            da = f * a_lim - ax
            c = np.zeros(WIDTH)
            c[1], c[2] = vx, 0.5 * ax
            # da [t^2/2 - T t/(n+1) + T^2/((n+1)(n+2)) (1 - (1 - t/T)^(n+2))], expanded
            c[2] += 0.5 * da
            c[1] -= da * T / (n + 1)
            c[k] -= da * T * T / ((n + 1) * (n + 2)) * binom * (-1.0 / T) ** k
            rows.append(c)
    reach = max(-a_lim * T, 0.5)  # the speed drop at the limit, roughly
    ends = [max(vx - f * 0.66 * reach, 0.1) for f in (0.25, 0.5, 0.75, 1.0)]
    return np.vstack((np.array(rows), _quartics(vx, ax, T, np.array(ends))))


def _quartics(vx: float, ax: float, T: float, v_end: FloatArray) -> FloatArray:
    """Coefficient rows ``(k, W)`` of the quartics over [0, T] from x'(0) = vx, x''(0) = ax to
    x'(T) = ``v_end`` with x''(T) = 0 (x(0) = 0, x(T) free)."""
    dv = np.asarray(v_end, float) - vx - ax * T
    c4 = (-0.5 * T * ax - dv) / (2.0 * T**3)
    c3 = (-ax - 12.0 * c4 * T * T) / (6.0 * T)
    rows = np.zeros((dv.size, WIDTH))
    rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4] = vx, 0.5 * ax, c3, c4
    return rows


def _braking_limits(params: PlannerParams, a_lim: float, emergency: bool) -> Limits:
    """The limits a slow-down (or, ``emergency``, an emergency braking) down to ``a_lim`` is
    planned to meet: the dynamic ones with x'' >= a_lim, the jerk limit except in an emergency,
    no comfort limits on the lateral profile it keeps."""
    return Limits(
        a_max=max(math.hypot(a_lim, params.lat_acc_max), params.a_max),
        a_min=a_lim,
        lat_acc_max=None,
        lat_jerk_max=None,
        lon_jerk_max=None if emergency else params.lon_jerk_max,
        max_heading=params.max_heading,
    )


def _group(
    obs: Observation,
    lon_planned: FloatArray | None,
    lat: FloatArray,
    T: float,
    x0: float,
    dest: int,
    traffic: Traffic,
    params: PlannerParams,
    a_lim: float,
    emergency: bool,
) -> tuple[
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    BoolArray,
    BoolArray,
    FloatArray,
    FloatArray,
]:
    """Candidates of one lateral profile: the planned speed (if given) and the slow-downs that
    meet the limits. Returns lon rows, front contact [s], clearance [m], braking [m/s^2], rear
    contact [s], slowed, end gap kept, least body separation from the braking vehicles
    ahead [m], speed at T [m/s]."""
    ego = obs.ego
    now_vx, now_ax = ego.speed, ego.acc
    lon = _slow_lon(now_vx, now_ax, T, a_lim)
    lat_rows = np.broadcast_to(lat, lon.shape)
    limits = _braking_limits(params, a_lim, emergency)
    batch = evaluate_candidates(lon, lat_rows, np.full(lon.shape[0], T), limits, params.check_dt)
    lon = lon[batch.feasible]
    min_acc = batch.min_lon_acc[batch.feasible]
    slowed = np.ones(lon.shape[0], bool)
    if lon_planned is not None:
        lon = np.vstack((lon_planned[None], lon))
        planned_min = float(
            evaluate_candidates(
                lon_planned[None], lat, np.array([T]), limits, params.check_dt
            ).min_lon_acc[0]
        )
        min_acc = np.concatenate(([planned_min], min_acc))
        slowed = np.concatenate(([False], slowed))
    if lon.shape[0] == 0:
        empty = np.zeros(0)
        return lon, empty, empty, empty, empty, slowed, np.zeros(0, bool), empty, empty
    v_floor = _floor_speed(obs, traffic, dest, params)
    path, a_end = _paths(lon, np.broadcast_to(lat, lon.shape), T, x0, 0.0, params.check_dt, v_floor)
    # vehicles ahead are checked over the whole horizon; those behind only while the manoeuvre
    # lasts (afterwards the ego is in its lane, where their car following sees it)
    ahead = traffic.x > ego.x
    front, behind = _subset(traffic, ahead), _subset(traffic, ~ahead)
    during = dataclasses.replace(path, valid=np.broadcast_to(path.tau <= T + EPS, path.x.shape))
    sep_front = min_clearance(path, front, ego, dest, params)[0]
    sep = np.minimum(sep_front, min_clearance(during, behind, ego, dest, params)[0])
    # braking harder than the follower's comfortable deceleration (not a background car's
    # dawdling)
    braking_ahead = ahead & (traffic.a < -params.follow_decel)
    gap_brake = (
        body_gap(path, _subset(traffic, braking_ahead), ego, dest, params)
        if braking_ahead.any()
        else np.full(lon.shape[0], np.inf)
    )
    contact = first_contact(path, front, ego, dest, params)
    rear = first_contact(during, behind, ego, dest, params)
    braking = np.maximum(np.maximum(-min_acc, -a_end), 0.0)
    pT = T ** np.arange(WIDTH, dtype=float)
    x_end, v_end = obs.ego.x + lon @ pT, (lon @ _D1.T) @ pT
    if emergency:
        # an emergency braking hands over while still braking: its end gap counts where its
        # tail (the braking held on to the floor speed) has done the braking
        gap_ok = _end_gap_ok(
            obs, float(path.tau[-1]), path.x[:, -1], path.vx[:, -1], dest, traffic, params
        )
    else:
        gap_ok = _end_gap_ok(obs, T, x_end, v_end, dest, traffic, params)
    return lon, contact, sep, braking, rear, slowed, gap_ok, gap_brake, v_end


def _end_gap_ok(
    obs: Observation,
    t_end: float,
    x_end: FloatArray,
    v_end: FloatArray,
    dest: int,
    traffic: Traffic,
    params: PlannerParams,
    rule: Callable[..., tuple[float, str]] | None = None,
) -> NDArray[np.bool_]:
    """Whether each candidate, at ``x_end`` [m] with ``v_end`` [m/s] ``t_end`` [s] from now, is
    at least :func:`~lcplanner.safety.required_gap` (or ``rule(v_end, v_lead, params)``) behind
    the destination lane's lead (predicted as the re-check predicts it), at those speeds."""
    lead = leader(obs, dest, params)
    ok = np.ones(x_end.shape[0], bool)
    if lead is None or lead.id not in traffic.ids:
        return ok
    i = traffic.ids.index(lead.id)
    xf, vf = traffic.predict(np.array([t_end]), params.prediction)
    gap = xf[i, 0] - lead.length - x_end
    if rule is None:
        needs = [required_gap(float(v), float(vf[i, 0]), params, lag=False)[0] for v in v_end]
    else:
        needs = [rule(float(v), float(vf[i, 0]), params)[0] for v in v_end]
    need = np.array(needs)
    return gap >= need


def _subset(traffic: Traffic, mask: NDArray[np.bool_]) -> Traffic:
    """The neighbours of ``traffic`` selected by ``mask``."""
    return Traffic(
        tuple(i for i, keep in zip(traffic.ids, mask, strict=True) if keep),
        *(getattr(traffic, f.name)[mask] for f in dataclasses.fields(Traffic)[1:]),
    )


def _floor_speed(obs: Observation, traffic: Traffic, dest: int, params: PlannerParams) -> float:
    """[m/s] the speed down to which a candidate's tail keeps braking: the lowest speed predicted
    at ``HORIZON`` of the vehicles ahead in the ego's lane or the destination lane (none: the
    ego's speed, no braking in the tail)."""
    ahead = (traffic.x > obs.ego.x) & ((traffic.lane == dest) | (traffic.lane == obs.ego.lane))
    if not ahead.any():
        return obs.ego.speed
    _, v = traffic.predict(np.array([HORIZON]), params.prediction)
    return float(v[ahead, 0].min())


def _lat_rest(man: Manoeuvre, s: float) -> FloatArray:
    """The rest of ``man``'s lateral polynomial from ``s`` [s] into it, as absolute y."""
    c = shifted(_pad(man.trajectory.lat.coeffs), s)
    c[0] += man.y0
    return c


def _lon_rest(man: Manoeuvre, s: float) -> FloatArray:
    c = shifted(_pad(man.trajectory.lon.coeffs), s)
    c[0] = 0.0  # displacement from now
    return c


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


def _clear_ahead(o: Option, params: PlannerParams) -> bool:
    """No body contact with the vehicles ahead, and at least ``lateral_margin`` between the
    bodies of those that brake and the ego's."""
    return math.isinf(o.contact) and o.brake_gap > params.lateral_margin


def _best(
    options: list[Option], comfortable: float, passes: Callable[[Option], bool] | None = None
) -> Option | None:
    """The option to drive: among the safe ones the mildest braking, where every braking up to
    ``comfortable`` [m/s^2] (follow_decel) ties (so a safe change that goes on with a gentle
    slow-down is not given up for an abort that needs none), then continue before abort, the
    planned speed before a slow-down, among slow-downs the one that keeps the most speed at
    its end (in steps of ``SPEED_STEP``), then the larger clearance. Every safe option keeps
    clear of every safety-critical area; ranking the slow-downs by clearance instead took the
    hardest one within ``comfortable``: 1.5 m/s^2 held to the change's end, 27.8 -> 21 m/s for
    a B braking for a moment, in 30 of 200 runs at flow 1500, most of which then never got
    ahead of B. With ``passes`` (the fail-safe invariant), the first safe option in that order
    that passes it, else the first safe one."""
    if not options:
        return None
    safe = [o for o in options if o.safe]
    if safe:

        def level(o: Option) -> int:
            if o.braking <= comfortable + 1e-9:
                return 0
            return math.floor(o.braking / BRAKING_STEP + 1e-9)

        def kept(o: Option) -> float:
            return -math.floor(o.end_speed / SPEED_STEP) if o.slowed else 0.0

        ranked = sorted(safe, key=lambda o: (level(o), o.abort, o.slowed, kept(o), -o.clearance))
        if passes is not None:
            for o in ranked:
                if passes(o):
                    return o
        return ranked[0]
    # none safe: by Option.key; the current plan (listed first) wins ties
    return max(options, key=lambda o: o.key)


def _best_of_kinds(options: list[Option]) -> list[Option]:
    kinds: dict[tuple[bool, bool, bool], Option] = {}
    for o in options:
        k = (o.abort, o.slowed, o.emergency)
        cur = kinds.get(k)
        if cur is None or o.key > cur.key:
            kinds[k] = o
    return list(kinds.values())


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
