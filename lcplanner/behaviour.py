"""The Behaviour Planning Module (paper, section II-B): a pure state machine over :class:`Phase`.

``plan(observation, state, params) -> Plan`` is called every simulation step. It keeps no memory of
its own: everything it remembers is in the :class:`~lcplanner.observation.PlannerState` it returns.

Phases (``params.behaviour == "overtake"``)::

    KEEP_LANE --gaps ok, safe path--> CHANGE --t_end--> PASS --ahead of B, gaps ok--> CHANGE_BACK
        ^                                  |                ^                            |
        +----------- ABORT <---------------+                +--------- ABORT <-----------+
                                                            CHANGE_BACK --t_end--> DONE

With ``behaviour == "change"`` the state goes to DONE when the change out ends.

Decision rules (the paper's six factors: the gap between the target-lane vehicles, their speeds,
the speed of and the distance to B, the duration and the distance of the change):

1. **Wanting to overtake** (overtake mode): B, the nearest vehicle ahead in the ego's lane, is
   slower than the target speed v_t by at least ``speed_gain_min`` and close enough to matter:
   within the time headway ``desire_headway`` (3 s: the Highway Capacity Manual's follower), or
   near enough that eq. 9 gives a duration <= ``t_max`` (the ego would close on B within one lane
   change). In change mode the single change is the mission and is wanted from the first step.
2. **Gap acceptance** (:mod:`lcplanner.safety`): lead and lag gaps of the target lane, nobody
   alongside. Checked first every step because it is cheap; trajectories are built only when the
   gaps are acceptable and not before ``state.hold_until``.
3. **Trajectory** of the change out: T from eq. 9 with D_r the current gap to B, if it has a
   physical answer in [t_min, t_max] and its trajectory meets every limit and is collision-free;
   d from eq. 10. Otherwise the *fallback*, named in ``Manoeuvre.fallback``: the shortest T of the
   grid t_min, t_min + t_step, ..., t_max whose trajectory meets every acceleration and comfort
   limit (one batch through :func:`~lcplanner.trajectory.evaluate_candidates`) and is
   collision-free. Every candidate must also keep the destination lane's gaps at its END
   (neighbours at constant speed, required gaps at the end speeds; an ego ending faster than its
   new lead must end beyond ``desire_headway``: :func:`lcplanner.safety.end_lead_gap`), since a gap
   acceptable at the start can close during the change and car following (SUMO's IDM) then brakes
   hard. The end speed is v_t; if no T works at v_t, the speed of the target lane's lead
   (if slower: the ego does not end faster than a near leader), then the current speed, are
   tried in that order. With ``lon_order = 6`` and a
   fixed a6 that breaks the limits for every T, a6 = 0 is used (named). The change back uses the
   same search with the current speed, then the home lane's lead's speed, as end speed (eq. 9
   does not apply: there is no B to close on).
4. **Optimal mode**: T x a6 (a6 on a 9-point grid in [-a6_span, a6_span] for the sextic, 0
   otherwise) at the first end speed that has a safe candidate, minimising::

       J = int_0^T (x'''^2 + y'''^2) dt + cost_w_acc int_0^T (x''^2 + y''^2) dt + cost_w_time T

   subject to every limit and to collision freedom (integrals exact, from the coefficients).
5. **Collision freedom before acting**: the candidate is sampled every ``check_dt`` over its whole
   duration; the ego is an oriented rectangle (heading from the trajectory); every neighbour within
   ``sensing_range`` moves by constant speed (``prediction = "cv"``) or constant acceleration
   stopped at zero speed (``"ca"``) and is surrounded by its safety-critical area: its rectangle
   grown by ``lateral_margin`` on each side, at its rear by D_s + min_time_gap * max(v_ego - v, 0)
   and at its front by D_s + min_time_gap * max(v - v_ego, 0). A vehicle behind the ego in the lane
   the ego is leaving gets no front growth (it is its duty to keep its distance; its body is still
   checked). The check is :func:`lcplanner.geometry.sat_separation` (separating axes).
6. **Re-checking while acting**: every step of CHANGE, CHANGE_BACK and ABORT the remaining plan is
   checked against the fresh observation (the manoeuvre is sampled once; a neighbour that its
   extreme speeds rule out along the road is skipped without arrays, and only the others go
   to the exact check). If it now enters an area, the alternative is built: an
   abort, :func:`~lcplanner.trajectory.replan` from the ego's current state (lateral state from
   the manoeuvre at this instant) back to the centre of the lane it left, end speed the current
   speed, T on the grid from ``abort_t_min`` meeting at least the dynamic limits (a_min, f_a,
   forward motion; the comfort limits may be relaxed: an abort answers a threat and must get back
   fast). Among them: the latest first predicted body contact, then the smallest excursion
   farther towards the lane being left (the ego's lateral speed carries it on until the abort
   reverses it; excursions within 5 cm tie), then comfort limits met, then the largest clearance
   to the areas, then the shortest T. Clearance ranks late because the neighbours' predicted
   motion cannot be trusted here: the lag that forced the abort may still be accelerating, and a
   comfortable 5 s abort that the prediction called clear let it pass 0.5 s TTC away in SUMO.
   The two options (continue, abort) are ranked by the
   first predicted contact of the bodies (later is better; none is best), then by the minimum
   clearance to the areas; the current plan wins ties, so a change that has crossed far into the
   target lane is never abandoned for an abort that is no better. An abort of an abort re-targets
   the lane the abort left. A clear plan of CHANGE or CHANGE_BACK that would end faster than and
   too close behind the destination lane's current lead (one that cut in, or B changing lane
   alongside) is replanned from the current state to end at that lead's speed (every limit met,
   collision-free), if that ends farther behind it.
7. **Phase 3** starts when the ego's rear is ahead of B's front by the lag-gap requirement with B
   as the lag vehicle (:func:`lcplanner.safety.required_gap`) and the home lane's gaps (B or
   whatever is behind as lag, whatever is ahead as lead) are acceptable.

Every :class:`~lcplanner.observation.Plan` carries a one-line ``reason``; :func:`run_status` maps a
final state onto the run statuses of shared/CONTRACT.md and :func:`run_message` says why.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from .closed_forms import lat_terms, lon_terms
from .errors import InfeasibleManeuver
from .geometry import sat_separation
from .observation import EgoState, Manoeuvre, Observation, Phase, Plan, PlannerState, Road
from .params import Limits, PlannerParams
from .polynomial import Polynomial, derivative_matrix
from .safety import CLOSING_TOL, check_lane, end_lead_gap, required_gap
from .timing import lane_change_duration
from .trajectory import (
    CONSTRAINTS,
    WIDTH,
    LaneChangeTrajectory,
    evaluate_candidates,
    replan,
)

FloatArray = NDArray[np.float64]
_ACTING = (Phase.CHANGE, Phase.CHANGE_BACK, Phase.ABORT)
_MIN_SPEED = 1.0  # [m/s] below this the polynomial model (x' > 0 throughout) is not used
_EPS = 1e-9
_EXCURSION_TOL = 0.05  # [m] abort candidates whose excursions differ by less than this tie
_RELAXED = "comfort limits relaxed"  # named in an abort's fallback; see manoeuvre_limits


# --- public API -------------------------------------------------------------------------------


def plan(observation: Observation, state: PlannerState, params: PlannerParams) -> Plan:
    """One decision of the behaviour planner.

    Parameters
    ----------
    observation
        The ego and its neighbours at ``observation.time``.
    state
        The state returned by the previous call (``PlannerState()`` at the start).
    params
        The ``[planner]`` table.

    Returns
    -------
    Plan
        ``plan.state.manoeuvre`` is the trajectory to follow now (``None``: car-following in the
        current lane); ``plan.reason`` says why, in one line.
    """
    phase = state.phase
    if phase in _ACTING:
        return _acting(observation, state, params)
    if phase is Phase.KEEP_LANE:
        return _keep_lane(observation, state, params)
    if phase is Phase.PASS:
        return _passing(observation, state, params)
    return Plan(state, "done: no further manoeuvre")


def run_status(state: PlannerState, behaviour: str = "overtake") -> str:
    """The run status of shared/CONTRACT.md implied by the planner's final state.

    ``completed``: overtook and returned (DONE in overtake mode); ``changed``: a change out was
    completed (or is still being driven) without the return; ``aborted``: changes were started and
    all abandoned; ``infeasible``: none started and the latest search found no trajectory meeting
    the limits; ``no_change``: none started otherwise. ``collision`` and ``error`` are the runner's.
    """
    if state.phase is Phase.DONE:
        return "completed" if behaviour == "overtake" else "changed"
    if state.completed > 0 or state.phase is Phase.CHANGE:
        return "changed"
    if state.aborts > 0:
        return "aborted"
    return "infeasible" if state.infeasible else "no_change"


def run_message(state: PlannerState, behaviour: str = "overtake") -> str:
    """Why the run ended in :func:`run_status`: the abort's or the latest refusal's reason."""
    status = run_status(state, behaviour)
    if status == "aborted":
        return state.last_abort
    if status in ("no_change", "infeasible"):
        return state.last_refusal
    if status == "changed" and state.phase is Phase.PASS:
        return state.last_refusal or "changed lane; no return within the duration"
    return ""


def manoeuvre_limits(manoeuvre: Manoeuvre, params: PlannerParams) -> Limits:
    """The limits ``manoeuvre`` was planned to meet.

    ``params.limits``, except for an abort that had to relax the comfort limits (rule 6): it meets
    only the dynamic limits a_min, f_a <= a_max and forward motion.
    """
    if _RELAXED in manoeuvre.fallback:
        return Limits(
            a_max=params.a_max,
            a_min=params.a_min,
            lat_acc_max=None,
            lat_jerk_max=None,
            lon_jerk_max=None,
        )
    return params.limits


# --- phases -----------------------------------------------------------------------------------


def passing_lane(road: Road, home: int) -> int | None:
    """The lane an overtake uses: the one to the left of ``home``, else to the right."""
    if home + 1 < road.n_lanes:
        return home + 1
    if home - 1 >= 0:
        return home - 1
    return None


def _refuse(state: PlannerState, reason: str, **changes: object) -> Plan:
    return Plan(dataclasses.replace(state, last_refusal=reason, **changes), reason)


def _keep_lane(obs: Observation, state: PlannerState, params: PlannerParams) -> Plan:
    ego = obs.ego
    home = ego.lane
    target = passing_lane(obs.road, home)
    if target is None:
        return _refuse(state, "keep lane: the road has no other lane")
    lead = _leader(obs, home, params)
    if params.behaviour == "overtake":
        want, why = _wants_overtake(obs, lead, params)
        if not want:
            return _refuse(state, f"keep lane: {why}")
    else:
        why = "change mode: one lane change wanted"
    if obs.time < state.hold_until:
        reason = f"keep lane: waiting until t = {state.hold_until:.2f} s ({state.last_refusal})"
        return Plan(state, reason)
    gaps = check_lane(obs, target, params)
    if not gaps.ok:
        return _refuse(state, f"keep lane: {why}; {gaps.describe()}")
    if ego.speed < _MIN_SPEED:
        return _refuse(state, f"keep lane: ego speed {ego.speed:.2f} m/s too low to plan")
    choice = _choose_change(obs, params, home, target, obs.target_speed, lead, back=False)
    if choice.manoeuvre is None:
        return _refuse(
            state,
            f"keep lane: {why}; {gaps.describe()}; {choice.reason}",
            hold_until=obs.time + params.retry_interval,
            infeasible=choice.infeasible,
        )
    new = dataclasses.replace(
        state,
        phase=Phase.CHANGE,
        manoeuvre=choice.manoeuvre,
        changes=state.changes + 1,
        overtaken=lead.id if lead is not None else "",
        infeasible=False,
    )
    return Plan(new, f"change to lane {target}: {why}; {gaps.describe()}; {choice.reason}")


def _passing(obs: Observation, state: PlannerState, params: PlannerParams) -> Plan:
    ego = obs.ego
    home = obs.home_lane
    if obs.time < state.hold_until:
        reason = f"pass: waiting until t = {state.hold_until:.2f} s ({state.last_refusal})"
        return Plan(state, reason)
    b = next((v for v in obs.neighbours if v.id == state.overtaken), None)
    if b is not None and b.lane == home:
        ahead = ego.rear - b.x
        need, rule = required_gap(b.speed, ego.speed, params, lag=True, v_ego=ego.speed)
        if ahead < need:
            return _refuse(
                state,
                f"pass: rear {ahead:.1f} m ahead of B {b.id!r}'s front, {need:.1f} m required "
                f"({rule})",
            )
    gaps = check_lane(obs, home, params)
    if not gaps.ok:
        return _refuse(state, f"pass: ahead of B; {gaps.describe()}")
    lead_home = _leader(obs, home, params)
    vt = ego.speed
    choice = _choose_change(obs, params, ego.lane, home, vt, lead_home, back=True)
    if choice.manoeuvre is None:
        return _refuse(
            state,
            f"pass: {gaps.describe()}; {choice.reason}",
            hold_until=obs.time + params.retry_interval,
            infeasible=choice.infeasible,
        )
    new = dataclasses.replace(
        state,
        phase=Phase.CHANGE_BACK,
        manoeuvre=choice.manoeuvre,
        changes=state.changes + 1,
        infeasible=False,
    )
    return Plan(new, f"change back to lane {home}: ahead of B; {gaps.describe()}; {choice.reason}")


def _acting(obs: Observation, state: PlannerState, params: PlannerParams) -> Plan:
    man = state.manoeuvre
    if man is None:  # a state built by hand without its manoeuvre: nothing to follow
        return Plan(dataclasses.replace(state, phase=Phase.KEEP_LANE), "no manoeuvre to follow")
    if obs.time >= man.t_end - _EPS:
        return _finish(obs, state, params)
    prof = _profile(man, params.check_dt)
    label = state.phase.value
    if state.phase is not Phase.ABORT and obs.time >= state.hold_until:
        # a vehicle that cut in ahead in the destination lane may leave the plan's end too close
        # behind it: the end speed is then lowered to its speed (rule 6)
        adj = _slow_end(obs, man, prof, params)
        if adj is not None and adj.manoeuvre is not None:
            return Plan(dataclasses.replace(state, manoeuvre=adj.manoeuvre), adj.reason)
        if adj is not None:  # no better end from here: not again before retry_interval
            state = dataclasses.replace(state, hold_until=obs.time + params.retry_interval)
    if _nobody_near(obs, man, prof, params):  # the common case, without arrays
        return Plan(state, f"{label}: remaining plan clear (nobody near)")
    traffic = _Traffic.of(obs, params)
    clear, who, path = _remaining_clearance(obs, man, prof, traffic, params)
    if clear > 0.0:
        return Plan(state, f"{label}: remaining plan clear ({_clear_text(clear)})")
    # the plan has become unsafe: build the alternative and keep the better of the two, ranked
    # by the first predicted body contact (later is better), then by the clearance to the areas
    contact = float(_first_contact(path, traffic, obs.ego, man.to_lane, params)[0])
    cur = f"{who} (clearance {clear:.1f} m{_contact_text(contact)})"
    back_to = man.from_lane
    alt = _abort_candidate(obs, man, back_to, traffic, params)
    if alt.manoeuvre is None or (alt.contact, alt.clearance) <= (contact, clear):
        why = (
            alt.reason
            if alt.manoeuvre is None
            else f"an abort (clearance {alt.clearance:.1f} m{_contact_text(alt.contact)})"
        )
        return Plan(state, f"{label}: continuing although {cur}: {why} is not better")
    # an abort of an abort heads back to the lane the abort left, and counts once
    n_aborts = state.aborts + (state.phase is not Phase.ABORT)
    reason = (
        f"abort {label} to lane {back_to}: {cur}; back to the lane centre instead "
        f"(clearance {_clear_text(alt.clearance)}{_contact_text(alt.contact)}); {alt.reason}"
    )
    new = dataclasses.replace(
        state, phase=Phase.ABORT, manoeuvre=alt.manoeuvre, aborts=n_aborts, last_abort=reason
    )
    return Plan(new, reason)


def _contact_text(t: float) -> str:
    return "" if math.isinf(t) else f", body contact predicted at +{t:.1f} s"


def _finish(obs: Observation, state: PlannerState, params: PlannerParams) -> Plan:
    man = state.manoeuvre
    assert man is not None
    done = state.completed + 1
    hold = obs.time + params.retry_interval
    if state.phase is Phase.CHANGE:
        if params.behaviour == "change":
            new = dataclasses.replace(state, phase=Phase.DONE, manoeuvre=None, completed=done)
            return Plan(new, f"done: change to lane {man.to_lane} completed")
        new = dataclasses.replace(state, phase=Phase.PASS, manoeuvre=None, completed=done)
        return Plan(new, f"pass: change to lane {man.to_lane} completed, passing B")
    if state.phase is Phase.CHANGE_BACK:
        new = dataclasses.replace(state, phase=Phase.DONE, manoeuvre=None, completed=done)
        return Plan(new, f"done: back in lane {man.to_lane}, overtake completed")
    # an abort ended: back in the home lane (KEEP_LANE) or in the passing lane (PASS)
    phase = Phase.KEEP_LANE if man.to_lane == obs.home_lane else Phase.PASS
    reason = f"{phase.value}: abort completed, back in lane {man.to_lane}"
    new = dataclasses.replace(
        state, phase=phase, manoeuvre=None, hold_until=hold, last_refusal=reason
    )
    return Plan(new, reason)


# --- wanting a change -------------------------------------------------------------------------


def _leader(obs: Observation, lane: int, params: PlannerParams):  # -> VehicleState | None
    ego = obs.ego
    ahead = [
        v
        for v in obs.neighbours
        if v.lane == lane and v.rear >= ego.x and v.rear - ego.x <= params.sensing_range
    ]
    return min(ahead, key=lambda v: v.rear, default=None)


def _follower(obs: Observation, lane: int, params: PlannerParams):  # -> VehicleState | None
    ego = obs.ego
    behind = [
        v
        for v in obs.neighbours
        if v.lane == lane and v.x <= ego.rear and ego.rear - v.x <= params.sensing_range
    ]
    return max(behind, key=lambda v: v.x, default=None)


def _wants_overtake(obs: Observation, lead, params: PlannerParams) -> tuple[bool, str]:
    """Rule 1: a slower B within the time headway or within the eq. 9 horizon."""
    if lead is None:
        return False, "no vehicle ahead within sensing range"
    vt, vi = obs.target_speed, obs.ego.speed
    gap = lead.rear - obs.ego.x
    desc = f"B {lead.id!r} {gap:.1f} m ahead at {lead.speed:.1f} m/s"
    if lead.speed > vt - params.speed_gain_min:
        return False, f"{desc}, not slower than v_t = {vt:.1f} m/s by {params.speed_gain_min:g}"
    headway = gap / max(vi, _MIN_SPEED)
    if headway <= params.desire_headway:
        return True, f"{desc} < v_t = {vt:.1f} m/s, headway {headway:.1f} s"
    closing = vt + vi - 2 * lead.speed
    if closing > 0 and 2 * (gap - params.safety_distance) / closing <= params.t_max:
        return True, f"{desc} < v_t = {vt:.1f} m/s, within the eq. 9 horizon"
    return False, (
        f"{desc}: headway {headway:.1f} s > {params.desire_headway:g} s and beyond the eq. 9 "
        "horizon"
    )


# --- neighbours and their safety-critical areas -----------------------------------------------


@dataclasses.dataclass(frozen=True, slots=True)
class _Traffic:
    """The neighbours within sensing range as arrays (one entry per vehicle)."""

    ids: tuple[str, ...]
    x: FloatArray  # [m] front bumper
    y: FloatArray
    v: FloatArray
    a: FloatArray
    length: FloatArray
    width: FloatArray
    heading: FloatArray
    lane: NDArray[np.int_]

    @staticmethod
    def of(obs: Observation, params: PlannerParams) -> _Traffic:
        ex = obs.ego.x
        seen = [v for v in obs.neighbours if abs(v.x - ex) <= params.sensing_range]
        cols = (
            list(
                zip(
                    *((v.x, v.y, v.speed, v.acc, v.length, v.width, v.heading) for v in seen),
                    strict=True,
                )
            )
            or [()] * 7
        )
        arr = [np.asarray(c, dtype=float) for c in cols]
        return _Traffic(
            tuple(v.id for v in seen), *arr, np.asarray([v.lane for v in seen], dtype=int)
        )

    def predict(self, tau: FloatArray, mode: str) -> tuple[FloatArray, FloatArray]:
        """Front x and speed ``(n, m)`` at times ``tau`` from now."""
        v = self.v[:, None]
        t = tau[None, :]
        if mode == "cv":
            return self.x[:, None] + v * t, np.broadcast_to(v, (v.shape[0], t.shape[1]))
        a = self.a[:, None]
        # stop at zero speed when braking
        t_stop = np.where(a < 0, v / np.maximum(-a, _EPS), np.inf)
        te = np.minimum(t, t_stop)
        return self.x[:, None] + v * te + 0.5 * a * te * te, np.maximum(v + a * te, 0.0)


@dataclasses.dataclass(frozen=True, slots=True)
class _EgoPath:
    """Ego kinematics of k candidates at m times ``tau`` from now (world frame)."""

    tau: FloatArray  # (m,)
    x: FloatArray  # (k, m) front bumper
    y: FloatArray
    vx: FloatArray
    vy: FloatArray
    valid: NDArray[np.bool_]  # (k, m) inside the candidate's duration


def _clearance(
    path: _EgoPath, traffic: _Traffic, ego: EgoState, dest_lane: int, params: PlannerParams
) -> tuple[FloatArray, NDArray[np.int_], NDArray[np.int_]]:
    """Smallest signed separation [m] of each candidate from every safety-critical area.

    Returns ``(k,)`` minimum separations (inf when nothing is near) and the neighbour and time
    indices where it is reached.
    """
    k, m = path.x.shape
    out = _separations(path, traffic, ego, dest_lane, params, bare=False)
    if out is None:
        return np.full(k, np.inf), np.zeros(k, int), np.zeros(k, int)
    sep, idx = out
    flat = sep.reshape(k, -1)
    arg = flat.argmin(axis=1)
    best = flat[np.arange(k), arg]
    return best, idx[arg // m], arg % m


def _first_contact(
    path: _EgoPath, traffic: _Traffic, ego: EgoState, dest_lane: int, params: PlannerParams
) -> FloatArray:
    """[s] for each candidate, the first time its body touches a neighbour's body (inf: never)."""
    k, m = path.x.shape
    out = _separations(path, traffic, ego, dest_lane, params, bare=True)
    if out is None:
        return np.full(k, np.inf)
    hit = out[0].min(axis=1) <= 0.0  # (k, m)
    return np.where(hit.any(axis=1), path.tau[hit.argmax(axis=1)], np.inf)


def _danger(
    path: _EgoPath, traffic: _Traffic, ego: EgoState, dest_lane: int, params: PlannerParams
) -> tuple[FloatArray, FloatArray]:
    """Ranking keys of candidates in a conflict: (first body contact time, area clearance).

    A later body contact (inf: none predicted) is better; between equals, the larger clearance.
    """
    sep, _, _ = _clearance(path, traffic, ego, dest_lane, params)
    return _first_contact(path, traffic, ego, dest_lane, params), sep


def _separations(path, traffic, ego, dest_lane, params, bare):
    """Signed separations ``(k, n', m)`` from the areas (or, ``bare``, the bodies) of the
    neighbours that can come near, with their indices; ``None`` when none can."""
    k, m = path.x.shape
    n = len(traffic.ids)
    if n == 0:
        return None
    xf, vn = traffic.predict(path.tau, params.prediction)  # (n, m)
    ds, tg = (0.0, 0.0) if bare else (params.safety_distance, params.min_time_gap)
    # prune neighbours whose grown area cannot reach the ego's longitudinal envelope
    ve_hi = np.where(path.valid, path.vx, -np.inf).max(axis=0)
    ve_lo = np.where(path.valid, path.vx, np.inf).min(axis=0)
    ex_hi = np.where(path.valid, path.x, -np.inf).max(axis=0)
    ex_lo = np.where(path.valid, path.x, np.inf).min(axis=0) - ego.length
    rear_hi = ds + tg * np.maximum(ve_hi[None, :] - vn, 0.0)
    front_hi = ds + tg * np.maximum(vn - ve_lo[None, :], 0.0)
    n_rear = xf - traffic.length[:, None] - rear_hi
    n_front = xf + front_hi
    near = ((n_rear <= ex_hi[None, :] + 1.0) & (n_front >= ex_lo[None, :] - 1.0)).any(axis=1)
    idx = np.flatnonzero(near)
    if idx.size == 0:
        return None
    xf, vn = xf[idx], vn[idx]  # (n', m)
    ln = traffic.length[idx][:, None]
    wn = traffic.width[idx][:, None]
    hn = traffic.heading[idx][:, None]
    # a vehicle behind the ego in a lane the ego is leaving: no front growth
    exempt = ((traffic.lane[idx] != dest_lane) & (traffic.x[idx] <= ego.rear))[:, None]
    ve = path.vx[:, None, :]  # (k, 1, m)
    m_rear = ds + tg * np.maximum(ve - vn, 0.0)  # (k, n', m)
    m_front = np.where(exempt, 0.0, ds + tg * np.maximum(vn - ve, 0.0))
    cos_n, sin_n = np.cos(hn), np.sin(hn)
    # centre of the grown rectangle: body centre shifted by half the difference of the growths
    shift = 0.5 * (m_front - m_rear) - 0.5 * ln
    ncx = xf + shift * cos_n
    ncy = traffic.y[idx][:, None] + shift * sin_n
    nlen = ln + m_rear + m_front
    nwid = wn + (0.0 if bare else 2 * params.lateral_margin)
    he = np.arctan2(path.vy, path.vx)  # (k, m)
    half = 0.5 * ego.length
    ecx = path.x - half * np.cos(he)
    ecy = path.y - half * np.sin(he)
    sep = sat_separation(
        np.stack((ecx, ecy), axis=-1)[:, None],
        he[:, None],
        ego.length,
        ego.width,
        np.stack(np.broadcast_arrays(ncx, ncy), axis=-1),
        hn,
        nlen,
        nwid,
    )  # (k, n', m)
    return np.where(path.valid[:, None, :], sep, np.inf), idx


def _clear_text(sep: float) -> str:
    return "nobody near" if math.isinf(sep) else f"min clearance {sep:.1f} m"


def _who(traffic: _Traffic, i: int, t: float) -> str:
    return f"{traffic.ids[i]!r}'s safety area reached at +{t:.1f} s"


@dataclasses.dataclass(frozen=True, slots=True)
class _Profile:
    """A manoeuvre sampled once at ``t0 + k check_dt`` and at its end (SUMO times)."""

    t: FloatArray
    x: FloatArray
    y: FloatArray
    vx: FloatArray
    vy: FloatArray
    vx_max: FloatArray  # [m/s] max of vx over samples k.. (suffix maximum)
    vx_min: FloatArray


def _profile(man: Manoeuvre, dt: float) -> _Profile:
    """The manoeuvre sampled every ``dt``: computed once and kept with the manoeuvre (it is
    fixed once made, and its re-check runs every step of its life)."""
    prof = man.memo.get(("profile", dt))
    if prof is not None:
        return prof
    t = np.append(man.t0 + np.arange(0.0, man.trajectory.duration, dt), man.t_end)
    s = man.at(t)
    prof = _Profile(
        t,
        s.x,
        s.y,
        s.vx,
        s.vy,
        np.maximum.accumulate(s.vx[::-1])[::-1],
        np.minimum.accumulate(s.vx[::-1])[::-1],
    )
    man.memo[("profile", dt)] = prof
    return prof


def _nobody_near(obs: Observation, man: Manoeuvre, prof: _Profile, params: PlannerParams) -> bool:
    """True when no neighbour's safety-critical area can come within 1 m of the ego's body
    along the road during the rest of ``man`` (plain floats; constant-speed prediction only).

    Conservative: the ego's x is bounded by its extreme speeds over the rest, each neighbour's
    growth by the largest speed difference. Anything it cannot rule out goes to the exact check.
    """
    if params.prediction != "cv":
        return False
    ego = obs.ego
    rem = man.t_end - obs.time
    k = min(int(np.searchsorted(prof.t, obs.time, side="right")), prof.t.size - 1)
    v_hi = max(ego.speed, float(prof.vx_max[k]))
    v_lo = min(ego.speed, float(prof.vx_min[k]))
    ds, tg, rng = params.safety_distance, params.min_time_gap, params.sensing_range
    front, rear = ego.x, ego.rear
    for v in obs.neighbours:
        if abs(v.x - front) > rng:
            continue
        if v.rear >= front:  # ahead: the gap shrinks at most at v_hi - v
            gap = v.rear - front + min(0.0, (v.speed - v_hi) * rem)
            grow = ds + tg * max(v_hi - v.speed, 0.0)
        elif v.x <= rear:  # behind: it closes at most at v - v_lo
            gap = rear - v.x + min(0.0, (v_lo - v.speed) * rem)
            grow = ds + tg * max(v.speed - v_lo, 0.0)
        else:
            return False
        if gap <= grow + 1.0:
            return False
    return True


def _remaining_clearance(
    obs: Observation, man: Manoeuvre, prof: _Profile, traffic: _Traffic, params: PlannerParams
) -> tuple[float, str, _EgoPath]:
    """Minimum clearance of the rest of ``man`` from now, who limits it, and the sampled path:
    the ego now, then the manoeuvre's own samples after now."""
    ego = obs.ego
    k = int(np.searchsorted(prof.t, obs.time + 1e-9, side="right"))
    tau = np.concatenate(([0.0], prof.t[k:] - obs.time))
    path = _EgoPath(
        tau,
        np.concatenate(([ego.x], prof.x[k:]))[None],
        np.concatenate(([ego.y], prof.y[k:]))[None],
        np.concatenate(([ego.speed], prof.vx[k:]))[None],
        np.concatenate(([ego.lat_speed], prof.vy[k:]))[None],
        np.ones((1, tau.size), bool),
    )
    sep, who, when = _clearance(path, traffic, obs.ego, man.to_lane, params)
    if not np.isfinite(sep[0]):
        return math.inf, "nobody near", path
    return float(sep[0]), _who(traffic, int(who[0]), float(tau[when[0]])), path


# --- candidate trajectories -------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, slots=True)
class _Choice:
    manoeuvre: Manoeuvre | None
    reason: str
    infeasible: bool = False  # no candidate met the limits (as opposed to: none was safe)
    clearance: float = math.inf  # [m] to the safety-critical areas
    contact: float = math.inf  # [s] first predicted body contact


def _powers(tau: FloatArray) -> FloatArray:
    return np.power.outer(tau, np.arange(WIDTH, dtype=float))  # (m, W)


_D1 = derivative_matrix(WIDTH, 1)
_D2 = derivative_matrix(WIDTH, 2)
_D3 = derivative_matrix(WIDTH, 3)


def _pad(c: FloatArray) -> FloatArray:
    out = np.zeros((c.shape[0], WIDTH))
    out[:, : c.shape[1]] = c
    return out


def _path(lon: FloatArray, lat: FloatArray, T: FloatArray, x0: float, y0: float, dt: float):
    """Sampled ego paths of candidates with coefficient rows ``lon``, ``lat`` (k, W)."""
    tau = np.arange(0.0, float(T.max()) + 0.5 * dt, dt)
    p = _powers(tau).T  # (W, m)
    return _EgoPath(
        tau,
        x0 + lon @ p,
        y0 + lat @ p,
        (lon @ _D1.T) @ p,
        (lat @ _D1.T) @ p,
        tau[None, :] <= T[:, None] + _EPS,
    )


def _closed_form_batch(
    params: PlannerParams, vi: float, vt: FloatArray, T: FloatArray, a6: FloatArray, w: float
) -> tuple[FloatArray, FloatArray]:
    """Coefficient rows (k, W) of the paper's polynomials (x''(0) = 0, d from eq. 10)."""
    lon = np.stack(np.broadcast_arrays(*lon_terms(params.lon_order, vi, vt, T, a6, None)), axis=1)
    lat = np.stack(np.broadcast_arrays(*lat_terms(params.lat_order, w + 0.0 * T, T)), axis=1)
    return _pad(lon), _pad(lat)


def _choose_change(
    obs: Observation,
    params: PlannerParams,
    from_lane: int,
    to_lane: int,
    vt_pref: float,
    lead,
    back: bool,
) -> _Choice:
    """Rules 3 to 5: the trajectory of a change from ``from_lane`` to ``to_lane``, or why none."""
    ego = obs.ego
    vi = ego.speed
    w = obs.road.center(to_lane) - ego.y
    limits = params.limits
    traffic = _Traffic.of(obs, params)
    target_lead = _leader(obs, to_lane, params)
    speeds = [min(max(vt_pref, _MIN_SPEED), 100.0)]
    if target_lead is not None and _MIN_SPEED <= target_lead.speed < speeds[0] - 0.5:
        speeds.append(target_lead.speed)
    if all(abs(vi - s) > 0.5 for s in speeds):
        speeds.append(min(vi, 100.0))

    def anchor(traj: LaneChangeTrajectory, fallback: str) -> Manoeuvre:
        return Manoeuvre(traj, obs.time, ego.x, ego.y, from_lane, to_lane, fallback)

    fallback = ""
    if back:
        fallback = "change back: eq. 9 does not apply (no lead to close on); shortest feasible T"
    elif lead is None:
        fallback = "eq9_undefined: no vehicle B ahead; shortest feasible T"
    elif params.mode == "paper":
        dr = lead.rear - ego.x
        try:
            t9 = lane_change_duration(dr, params.safety_distance, vi, speeds[0], lead.speed)
        except InfeasibleManeuver as exc:
            t9 = None
            closing = speeds[0] + vi - 2 * lead.speed
            cond = "vt + vi <= 2 vB" if closing <= 0 else "Dr <= Ds"
            fallback = f"eq9_infeasible: {cond} ({exc}); shortest feasible T"
        if t9 is not None and not params.t_min <= t9 <= params.t_max:
            bound = "t_min" if t9 < params.t_min else "t_max"
            op = "<" if t9 < params.t_min else ">"
            lim = params.t_min if t9 < params.t_min else params.t_max
            fallback = (
                f"eq9_out_of_range: T = {t9:.2f} s {op} {bound} = {lim:g} s; shortest feasible T"
            )
        elif t9 is not None:
            lon, lat = _closed_form_batch(
                params, vi, np.array([speeds[0]]), np.array([t9]), np.array([params.a6]), w
            )
            traj = LaneChangeTrajectory(Polynomial(lon[0]), Polynomial(lat[0]), t9)
            report = traj.check(limits, dt=params.check_dt)
            lag = _follower(obs, to_lane, params)
            d9 = np.array([traj.lon(t9)])
            end_ok, end_note = _end_gaps(
                ego, target_lead, lag, speeds[0], np.array([t9]), d9, params
            )
            if not report.ok:
                fallback = f"eq9_violates: T = {t9:.2f} s breaks {report}; shortest feasible T"
            elif not end_ok[0]:
                fallback = f"eq9_end_gap: T = {t9:.2f} s {end_note}; shortest feasible T"
            else:
                path = _path(lon, lat, np.array([t9]), ego.x, ego.y, params.check_dt)
                sep, who, when = _clearance(path, traffic, ego, to_lane, params)
                if sep[0] > params.clearance_buffer:
                    d = traj.lon(t9)
                    return _Choice(
                        anchor(traj, ""),
                        f"T = {t9:.2f} s from eq. 9, d = {d:.1f} m from eq. 10, all limits met, "
                        f"{_clear_text(float(sep[0]))}",
                        clearance=float(sep[0]),
                    )
                fallback = (
                    f"eq9_collides: T = {t9:.2f} s, "
                    f"{_who(traffic, int(who[0]), float(path.tau[when[0]]))}; shortest feasible T"
                )
    else:
        fallback = "optimal: min J over T x a6"
    return _search(obs, params, traffic, speeds, w, from_lane, to_lane, fallback, limits, anchor)


def _search(obs, params, traffic, speeds, w, from_lane, to_lane, fallback, limits, anchor):
    """The search over the T grid (x a6) for each end speed in turn, one batch per speed.

    Inside a speed's batch the fixed a6 is tried before a6 = 0 (paper mode); the shortest T
    (paper mode) or the lowest cost J (optimal mode) that is collision-free wins. Later speeds are
    evaluated only when the earlier ones have no safe candidate.
    """
    ego = obs.ego
    grid = np.arange(params.t_min, params.t_max + 0.5 * params.t_step, params.t_step)
    grid = grid[grid <= params.t_max + _EPS]
    optimal = params.mode == "optimal"
    if params.lon_order != 6:
        a6_groups = [[0.0]]
    elif optimal:
        a6_groups = [list(np.linspace(-params.a6_span, params.a6_span, 9))]
    elif params.a6 != 0.0:
        a6_groups = [[params.a6], [0.0]]
    else:
        a6_groups = [[0.0]]
    T = np.concatenate([np.repeat(grid, len(a6s)) for a6s in a6_groups])
    a6 = np.concatenate([np.tile(np.asarray(a6s, float), grid.size) for a6s in a6_groups])
    gid = np.concatenate([np.full(grid.size * len(a6s), g) for g, a6s in enumerate(a6_groups)])
    notes: list[str] = []
    any_feasible = False
    gap_blocked = False  # some end speed was refused on its end gaps alone
    binding = ""
    lead, lag = _leader(obs, to_lane, params), _follower(obs, to_lane, params)
    n = T.size
    # the coefficients of every end speed in one batch (cheap), and each candidate's distance
    # d = x(T): the end gaps are checked first, so that the costly sampling of the limits is
    # spent only on candidates that can be accepted, and speeds are evaluated one at a time
    lon_all, lat_all = _closed_form_batch(
        params, ego.speed, np.repeat(np.asarray(speeds, float), n), np.tile(T, len(speeds)),
        np.tile(a6, len(speeds)), w,
    )  # fmt: skip
    d_all = (lon_all * np.power.outer(np.tile(T, len(speeds)), np.arange(WIDTH))).sum(axis=1)
    for s_i, vt in enumerate(speeds):
        lon, lat, d = (
            lon_all[s_i * n : (s_i + 1) * n],
            lat_all[s_i * n : (s_i + 1) * n],
            d_all[s_i * n : (s_i + 1) * n],
        )
        end_ok, end_note = _end_gaps(ego, lead, lag, vt, T, d, params)
        if not end_ok.any():
            notes.append(f"at end speed {vt:.1f} m/s every T {end_note}")
            gap_blocked = True
            continue
        idx = np.flatnonzero(end_ok)
        batch = evaluate_candidates(lon[idx], lat[idx], T[idx], limits, dt=params.check_dt)
        feasible = np.zeros(n, bool)
        feasible[idx] = batch.feasible
        excess = np.full((n, batch.excess.shape[1]), np.inf)
        excess[idx] = batch.excess
        any_feasible = any_feasible or bool(feasible.any())
        if not feasible.any():
            binding = _binding(excess, T, idx)
        for g in range(len(a6_groups)):
            members = np.flatnonzero(gid == g)
            ok = members[feasible[members]]
            if ok.size == 0:
                if g == 0 and len(a6_groups) > 1 and feasible.any():
                    tried = members[end_ok[members]]
                    notes.append(
                        f"a6 = {params.a6:g} breaks {_binding(excess, T, tried)} for every T: "
                        "a6 = 0"
                    )
                continue
            if optimal:
                ok = ok[np.argsort(_cost(lon[ok], lat[ok], T[ok], params), kind="stable")]
            # otherwise ok is in grid order: the shortest T first
            i, sep, blocker = _first_clear(ok, lon, lat, T, traffic, ego, to_lane, params)
            if i is None:
                if g == len(a6_groups) - 1:
                    notes.append(f"at end speed {vt:.1f} m/s every feasible T collides ({blocker})")
                continue
            traj = LaneChangeTrajectory(Polynomial(lon[i]), Polynomial(lat[i]), float(T[i]))
            speed_note = "" if vt == speeds[0] else f"; end speed {vt:.1f} m/s"
            a6_note = f", a6 = {a6[i]:.4g}" if params.lon_order == 6 else ""
            if optimal:
                cost = _cost(lon[i : i + 1], lat[i : i + 1], T[i : i + 1], params)[0]
                how = f"optimal: min J = {cost:.3g} over T x a6"
            else:
                how = fallback
            name = "; ".join([how, *notes]) + speed_note
            return _Choice(
                anchor(traj, name),
                f"T = {T[i]:.2f} s{a6_note}, d = {d[i]:.1f} m ({name}), "
                f"all limits met, {_clear_text(sep)}",
                clearance=sep,
            )
    if not any_feasible and not gap_blocked:
        return _Choice(
            None,
            f"no trajectory in T = [{params.t_min:g}, {params.t_max:g}] s meets the limits "
            f"(binding: {binding}); {fallback}",
            infeasible=True,
        )
    return _Choice(None, "no safe trajectory: " + "; ".join(dict.fromkeys(notes)))


def _end_gaps(ego, lead, lag, v_end, T, d, params):
    """Do the destination lane's gaps still hold when each candidate ends? ``(k,)`` and a note.

    The neighbours are predicted at constant speed; the ego is at ``x + d`` at ``v_end``. The lead
    gap must meet :func:`~lcplanner.safety.end_lead_gap`, the lag gap
    :func:`~lcplanner.safety.required_gap` at the end speeds.
    """
    ok = np.ones(T.shape, bool)
    note = ""
    if lead is not None:
        need, rule = end_lead_gap(v_end, lead.speed, params)
        gap = lead.rear + lead.speed * T - (ego.x + d)
        ok &= gap >= need
        if not ok.any():
            note = f"ends {gap.max():.1f} m behind {lead.id!r}, {need:.1f} m required ({rule})"
    if lag is not None:
        need, rule = required_gap(lag.speed, v_end, params, lag=True, v_ego=v_end)
        gap = ego.rear + d - (lag.x + lag.speed * T)
        lag_ok = gap >= need
        if not (ok & lag_ok).any() and not note:
            note = f"ends {gap.max():.1f} m ahead of {lag.id!r}, {need:.1f} m required ({rule})"
        ok &= lag_ok
    return ok, note


def _binding(excess: FloatArray, T: FloatArray, members: NDArray[np.int_]) -> str:
    """The constraint whose breach is smallest for the least-bad candidate among ``members``."""
    ex = excess[members]
    i = int(np.argmin(ex.max(axis=1)))
    j = int(np.argmax(ex[i]))
    return f"{CONSTRAINTS[j]} by {ex[i, j]:.3g} at best (T = {T[members[i]]:.2f} s)"


def _first_clear(order, lon, lat, T, traffic, ego, to_lane, params, chunk: int = 8, y0=None):
    """The first candidate in ``order`` that enters no safety-critical area (chunks of 8).

    ``y0``: the lateral offset of the ``lat`` polynomials (default the ego's y: they are
    displacements; 0 for the absolute y of a replan from the current state).
    """
    blocker = ""
    y_off = ego.y if y0 is None else y0
    for start in range(0, order.size, chunk):
        ids = order[start : start + chunk]
        path = _path(lon[ids], lat[ids], T[ids], ego.x, y_off, params.check_dt)
        sep, who, when = _clearance(path, traffic, ego, to_lane, params)
        good = np.flatnonzero(sep > params.clearance_buffer)
        if good.size:
            return int(ids[good[0]]), float(sep[good[0]]), ""
        if not blocker:
            blocker = _who(traffic, int(who[0]), float(path.tau[when[0]]))
    return None, -math.inf, blocker


def _cost(lon: FloatArray, lat: FloatArray, T: FloatArray, params: PlannerParams) -> FloatArray:
    """J of the optimal mode: exact integrals of jerk^2 and acceleration^2 plus weighted T."""
    j = np.arange(WIDTH)
    e = j[:, None] + j[None, :] + 1  # exponents of T in int_0^T t^i t^j dt
    h = np.power(T[:, None, None], e) / e  # (k, W, W)

    def quad(c: FloatArray) -> FloatArray:
        return np.einsum("ki,kij,kj->k", c, h, c)

    jerk = quad(lon @ _D3.T) + quad(lat @ _D3.T)
    acc = quad(lon @ _D2.T) + quad(lat @ _D2.T)
    return jerk + params.cost_w_acc * acc + params.cost_w_time * T


# --- aborts -----------------------------------------------------------------------------------


def _solve_from_state(
    order: int, start: list[float], end: list[float], T: FloatArray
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
        rhs = np.full(k, float(end[d]))
        for p in range(d, s):
            rhs -= math.perm(p, d) * known[p] * T ** (p - d)
        b[:, r] = rhs
    sol = np.linalg.solve(a, b[..., None])[..., 0]
    out = np.zeros((k, WIDTH))
    out[:, :s] = known
    out[:, s : order + 1] = sol
    return out


def _slow_end(obs, man, prof, params) -> _Choice | None:
    """Rule 6, a new leader: the rest of ``man`` replanned to end at the destination lane lead's
    speed, if the current plan ends faster than it and too close behind it
    (:func:`~lcplanner.safety.end_lead_gap`): a vehicle cut in ahead, or changed lane alongside.

    Among the replans from the current state (T from the remaining time up, every limit met,
    collision-free, the lag's end gap kept) the shortest that keeps the lead's end gap, else
    the one ending farthest behind the lead, if that is better than the current plan's end.
    ``None`` when the plan's end holds (or there is no lead); a choice without a manoeuvre when no
    replan is better.
    """
    lead = _leader(obs, man.to_lane, params)
    if lead is None or lead.speed < _MIN_SPEED:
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
    grid = np.arange(max(rem, params.abort_t_min), params.t_max + _EPS, params.t_step)
    if grid.size == 0:
        return _Choice(None, why)
    lon = _solve_from_state(4, [0.0, vx, ax], [None, vt, 0.0], grid)
    if params.lat_order == 5:
        lat = _solve_from_state(5, [y, vy, ay], [y_target, 0.0, 0.0], grid)
    else:
        lat = _solve_from_state(7, [y, vy, ay, jy], [y_target, 0.0, 0.0, 0.0], grid)
    d = (lon * np.power.outer(grid, np.arange(WIDTH))).sum(axis=1)
    new_need = end_lead_gap(vt, lead.speed, params)[0]
    margin = lead.rear + lead.speed * grid - (ego.x + d) - new_need
    lag_ok, _ = _end_gaps(ego, None, _follower(obs, man.to_lane, params), vt, grid, d, params)
    batch = evaluate_candidates(lon, lat, grid, params.limits, dt=params.check_dt)
    # better than the current end: a larger margin to what the end speed requires
    ok = np.flatnonzero(batch.feasible & lag_ok & (margin > gap - need))
    if ok.size == 0:
        return _Choice(None, why)
    kept = ok[margin[ok] >= 0.0]
    order = kept if kept.size else ok[np.argsort(-margin[ok], kind="stable")]
    traffic = _Traffic.of(obs, params)
    i, sep, _ = _first_clear(order, lon, lat, grid, traffic, ego, man.to_lane, params, y0=0.0)
    if i is None:
        return _Choice(None, why)
    T = float(grid[i])
    traj = replan(
        vx, ax, y, vy, ay, y_target, vt, T, params.lon_order, params.lat_order, 0.0, jy=jy
    )
    end_gap = margin[i] + new_need
    name = f"replan from the current state to end at the new lead's speed {vt:.1f} m/s"
    label = "change back" if man.to_lane == obs.home_lane else "change"
    reason = (
        f"{label}: the plan {why}; {name}, T = {T:.2f} s, ending {end_gap:.1f} m behind it "
        f"({new_need:.1f} m required), all limits met, {_clear_text(sep)}"
    )
    return _Choice(
        Manoeuvre(traj, obs.time, ego.x, 0.0, man.from_lane, man.to_lane, f"{name} ({why})"),
        reason,
        clearance=sep,
    )


def _abort_candidate(
    obs: Observation, man: Manoeuvre, lane: int, traffic: _Traffic, params: PlannerParams
) -> _Choice:
    """Rule 6: the shortest safe trajectory from the ego's current state to ``lane``'s centre."""
    ego = obs.ego
    now = man.at(obs.time)
    vx, ax = float(now.vx[0]), float(now.ax[0])
    vy, ay, jy = float(now.vy[0]), float(now.ay[0]), float(now.jy[0])
    y = ego.y
    y_target = obs.road.center(lane)
    if vx < _MIN_SPEED or abs(y_target - y) < 1e-3:
        return _Choice(None, "no abort possible from this state")
    vt = vx
    t_lo = min(params.abort_t_min, params.t_max)
    grid = np.arange(t_lo, params.t_max + 0.5 * params.t_step, params.t_step)
    grid = grid[grid <= params.t_max + _EPS]
    lon = _solve_from_state(4, [0.0, vx, ax], [None, vt, 0.0], grid)
    if params.lat_order == 5:
        lat = _solve_from_state(5, [y, vy, ay], [y_target, 0.0, 0.0], grid)
    else:
        lat = _solve_from_state(7, [y, vy, ay, jy], [y_target, 0.0, 0.0, 0.0], grid)
    # one batch; comfort-feasible candidates first (shortest T first), then those meeting only
    # the dynamic limits (a_min, f_a, forward motion): an abort may need to be brisker
    batch = evaluate_candidates(lon, lat, grid, params.limits, dt=params.check_dt)
    dynamic = np.all(batch.excess[:, :3] <= _EPS, axis=1)
    comfort = np.flatnonzero(batch.feasible)
    brisk = np.flatnonzero(dynamic & ~batch.feasible)
    order = np.concatenate((comfort, brisk))
    if order.size == 0:
        return _Choice(
            None,
            f"no abort trajectory meets the limits "
            f"({_binding(batch.excess, grid, np.arange(grid.size))})",
        )
    # lat polynomials are absolute y: the path starts at y0 = 0
    path = _path(lon[order], lat[order], grid[order], ego.x, 0.0, params.check_dt)
    contact, sep = _danger(path, traffic, ego, lane, params)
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
    relaxed = "" if batch.feasible[j] else f"; {_RELAXED} (to get back sooner)"
    name = (
        f"abort: replan from the current state, T = {T:.2f} s, "
        f"{max(float(excursion[i]), 0.0):.2f} m farther towards lane {man.to_lane}{relaxed}"
    )
    return _Choice(
        Manoeuvre(traj, obs.time, ego.x, 0.0, man.to_lane, lane, name),
        name,
        clearance=float(sep[i]),
        contact=float(contact[i]),
    )


__all__ = ["manoeuvre_limits", "passing_lane", "plan", "run_message", "run_status"]
