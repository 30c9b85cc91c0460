"""The Behaviour Planning Module (paper, section II-B): a pure state machine over :class:`Phase`.

``plan(observation, state, params) -> Plan`` is called every simulation step and keeps no memory
of its own. The phases, the decision rules and their reasons are specified in docs/planner.md;
the change search is :mod:`lcplanner.candidates`, the clearance machinery
:mod:`lcplanner.clearance`, the replans while acting :mod:`lcplanner.replans`, whether and how fast
to pass :mod:`lcplanner.passing`, the longitudinal command in the lane :mod:`lcplanner.in_lane`,
and a finished run's status and message :mod:`lcplanner.outcome` (re-exported here).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from .braking import handover_need, respond, resume
from .candidates import MIN_SPEED, Choice, choose_change
from .clearance import (
    EPS,
    Traffic,
    clear_text,
    first_contact,
    nobody_near,
    profile,
    remaining_clearance,
)
from .failsafe import EMERGENCY_JERK, FailSafe, check, check_plan
from .in_lane import _ACTING, _lon_plan, _with_longitudinal
from .longitudinal import (
    PULL_OUT_GAP,
    LonCommand,
    LonMode,
    in_path_leaders,
    longitudinal_command,
)
from .neighbours import follower, leader
from .observation import (
    DecisionKind,
    Manoeuvre,
    Observation,
    Phase,
    Plan,
    PlannerState,
    builder,
    replacer,
)
from .outcome import manoeuvre_limits, run_message, run_status
from .params import PlannerParams
from .passing import (
    RETURN_SPEED_STEP,
    _by_id,
    _return_speeds,
    _slower_lane,
    _wants_overtake,
    _worth_passing,
    lane_speed,
    passing_lane,
)
from .replans import abort_candidate, give_up, slow_end
from .safety import check_lane, required_gap
from .tuning import TUNING

_ACC_ZERO = 1e-6  # [m/s^2] x'' this close to 0 lets a change (x''(0) = 0) start without a jump
# the constants of rules 8 and 9, from the one validated table (lcplanner.tuning)
PULL_OUT_SPEED = TUNING.pull_out_speed
PULL_AWAY_ACC = TUNING.pull_away_acc
PULL_OUT_ROOM = TUNING.pull_out_room
PULL_AWAY_BELOW = TUNING.pull_away_below
PULL_OUT_TIME = TUNING.pull_out_time
# every step builds a plan or two and often a state: the fast constructors (observation.builder)
_new_plan, _replace_state = builder(Plan), replacer(PlannerState)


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
        ``plan.state.manoeuvre`` is the trajectory to follow now; where there is none,
        ``plan.longitudinal`` is the ego's longitudinal command in its lane; ``plan.reason`` says
        why, in one line.
    """
    phase = state.phase
    if phase in _ACTING:
        out = _acting(observation, state, params)
        m = out.state.manoeuvre
        emergency = m is not None and m.decision.kind is DecisionKind.EMERGENCY
        if emergency and not out.emergency and out.state.phase in _ACTING:
            out = dataclasses.replace(out, emergency=True)  # still driving an emergency braking
    elif phase is Phase.KEEP_LANE:
        out = _keep_lane(observation, state, params)
    elif phase is Phase.PASS:
        out = _passing(observation, state, params)
    else:
        out = _new_plan(state, "done: no further manoeuvre")
    return _keep_invariant(observation, state, _with_longitudinal(observation, out, params), params)


def _keep_invariant(
    obs: Observation, state: PlannerState, out: Plan, params: PlannerParams
) -> Plan:
    """The fail-safe invariant (lcplanner.failsafe) outside the re-check of a manoeuvre being
    driven (``_acting`` keeps it there): a change or return is started, and a longitudinal
    command driven, only if from its next step the ego can still brake to a stop clear of
    everyone ahead under the prediction's bounds. A change that cannot is not started (and
    not tried again before ``retry_interval``); a command that cannot is replaced by the
    mildest braking that can; where none can, the command stands (the rules' own contact
    check chose it)."""
    if out.state.phase in _ACTING and out.longitudinal is None:
        if out.state.manoeuvre is None:
            return out
        if state.phase in _ACTING:  # the re-check of the manoeuvre being driven has kept it
            return out if out.fail_safe is not None else _checked(obs, out, params)
        out = _checked(obs, out, params)
        if _kept(out):
            return out
        fs = out.fail_safe
        assert fs is not None
        refused = _refuse(
            state, f"{out.reason}; not started: {fs.text()}",
            hold_until=obs.time + params.retry_interval,
        )  # fmt: skip
        out = _with_longitudinal(obs, refused, params)
    cmd = out.longitudinal
    if cmd is None:
        return out
    fs = check(obs, None, cmd, params)
    if fs.ok:
        return dataclasses.replace(out, fail_safe=fs)
    ego = obs.ego
    harder = (
        (params.a_min, params.lon_jerk_max, LonMode.FOLLOW),
        (params.a_min, EMERGENCY_JERK, LonMode.EMERGENCY),
        (0.5 * (params.a_min + params.a_emergency), EMERGENCY_JERK, LonMode.EMERGENCY),
        (params.a_emergency, EMERGENCY_JERK, LonMode.EMERGENCY),
    )
    for a_target, jerk, mode in harder:
        if a_target > cmd.a_target:
            continue  # no milder than the command itself
        braking = LonCommand(
            obs.time, ego.x, ego.speed, ego.acc, a_target, jerk, mode, fs.binding, cmd.a_wanted
        )
        kept = check(obs, None, braking, params)
        if kept.ok:
            reason = f"{out.reason}; keeping a fail-safe continuation ({fs.text()})"
            plan = _lon_plan(_new_plan(out.state, reason, out.emergency), braking)
            return dataclasses.replace(plan, fail_safe=kept)
    # no braking keeps it (the state had none, or lost it to a move outside the bounds): the
    # command the rules chose stands (its own contact check: a cut-in the ego passes clear at
    # its speed is run into by braking)
    return dataclasses.replace(out, fail_safe=fs)


def _ease(obs: Observation, state: PlannerState, params: PlannerParams, why: str) -> Plan | None:
    """Rule 8: a change starts at x'' = 0; before it, x'' is brought there at the jerk limit.

    ``None`` when x'' is 0 already (the change may start); otherwise the plan of this step.
    """
    if abs(obs.ego.acc) <= _ACC_ZERO:
        return None
    # the room kept behind a standing vehicle is the pulling-out ego's to use (rule 9)
    standing = None if obs.ego.speed < MIN_SPEED else PULL_OUT_GAP
    cmd = longitudinal_command(
        obs, params, obs.target_speed, a_emergency=params.a_emergency, ease=True,
        standing_gap=standing,
    )  # fmt: skip
    what = "easing x'' to 0 before the change" if cmd.mode is LonMode.EASE else "braking first"
    return _lon_plan(Plan(state, f"{why}; {what} ({cmd.text()})"), cmd)


def _refuse(state: PlannerState, reason: str, **changes: Any) -> Plan:
    return _new_plan(_replace_state(state, last_refusal=reason, **changes), reason)


def _keep_lane(obs: Observation, state: PlannerState, params: PlannerParams) -> Plan:
    ego = obs.ego
    home = ego.lane
    target = passing_lane(obs.road, home)
    if target is None:
        return _refuse(state, "keep lane: the road has no other lane")
    lead = leader(obs, home, params)
    if params.behaviour == "overtake":
        want, why = _wants_overtake(obs, lead, params)
        if want and lead is not None:
            want, why = _worth_passing(obs, lead, target, why, params)
        if not want:
            return _refuse(state, f"keep lane: {why}")
    else:
        why = "change mode: one lane change wanted"
    if obs.time < state.hold_until:
        reason = f"keep lane: waiting until t = {state.hold_until:.2f} s ({state.last_refusal})"
        return _new_plan(state, reason)
    gaps = check_lane(obs, target, params)
    if not gaps.ok:
        return _refuse(state, f"keep lane: {why}; {gaps.describe()}")
    if ego.speed < PULL_OUT_SPEED:
        return _pull_away(obs, state, params, target, f"keep lane: {why}; {gaps.describe()}")
    easing = _ease(obs, state, params, f"keep lane: {why}; {gaps.describe()}")
    if easing is not None:
        return easing
    choice = choose_change(obs, params, home, target, obs.target_speed, lead, back=False)
    return _start(
        obs, state, params, choice, Phase.CHANGE,
        f"keep lane: {why}; {gaps.describe()}",
        f"change to lane {target}: {why}; {gaps.describe()}",
        overtaken=lead.id if lead is not None else "",
    )  # fmt: skip


def _start(
    obs: Observation,
    state: PlannerState,
    params: PlannerParams,
    choice: Choice,
    phase: Phase,
    refused: str,
    started: str,
    **changes: Any,
) -> Plan:
    """A change out or back begins with ``choice``'s manoeuvre (the reason ``started``), or,
    where the search found none, is refused (the reason ``refused``) and not searched again
    before ``retry_interval``; ``changes``: more fields of the new state."""
    if choice.manoeuvre is None:
        return _refuse(
            state,
            f"{refused}; {choice.reason}",
            hold_until=obs.time + params.retry_interval,
            infeasible=choice.infeasible,
        )
    new = dataclasses.replace(
        state,
        phase=phase,
        manoeuvre=choice.manoeuvre,
        profile=profile(choice.manoeuvre, params.check_dt),
        changes=state.changes + 1,
        infeasible=False,
        **changes,
    )
    return Plan(new, f"{started}; {choice.reason}")


def _pull_away(
    obs: Observation, state: PlannerState, params: PlannerParams, target: int, why: str
) -> Plan:
    """Rule 9: from (nearly) a stand a change is not planned (the polynomials need x' > 0); the
    ego first pulls away gently in its lane, towards the vehicle ahead (IDM with its plain
    standstill gap, x'' at most PULL_AWAY_ACC), into the room it kept behind a standing vehicle
    (longitudinal.PULL_OUT_GAP), and the change is searched once it has PULL_OUT_SPEED."""
    speed = f"ego speed {obs.ego.speed:.2f} m/s < {PULL_OUT_SPEED:g} m/s"
    if obs.ego.speed >= PULL_AWAY_BELOW and obs.ego.acc <= 0.0:
        # slowing down: it comes to its stand (PULL_OUT_GAP behind a standing vehicle) first
        return _refuse(state, f"{why}; {speed} and not accelerating: no pull-away while slowing")
    ahead = [v.rear - obs.ego.x for v in in_path_leaders(obs, params)]
    if ahead and min(ahead) < PULL_OUT_ROOM:
        return _refuse(
            state, f"{why}; {speed}, and less than {PULL_OUT_ROOM:g} m ahead to pull out"
        )
    lag = follower(obs, target, params)
    if lag is not None and lag.speed > obs.ego.speed:
        reach = (obs.ego.rear - lag.x) / (lag.speed - obs.ego.speed)
        if reach < PULL_OUT_TIME:
            return _refuse(
                state,
                f"{why}; {speed}, and the lag '{lag.id}' would reach the ego in {reach:.1f} s "
                f"< {PULL_OUT_TIME:g} s: waiting before pulling away",
            )
    cmd = longitudinal_command(
        obs, params, obs.target_speed, a_emergency=params.a_emergency, a_cap=PULL_AWAY_ACC
    )
    if cmd.a_wanted <= 0.0 or cmd.emergency:
        return _refuse(state, f"{why}; {speed}, and no room ahead to pull away ({cmd.text()})")
    return _lon_plan(Plan(state, f"{why}; {speed}: pulling away first ({cmd.text()})"), cmd)


def _passing(obs: Observation, state: PlannerState, params: PlannerParams) -> Plan:
    ego = obs.ego
    home = obs.home_lane
    if obs.time < state.hold_until:
        reason = f"pass: waiting until t = {state.hold_until:.2f} s ({state.last_refusal})"
        return _new_plan(state, reason)
    b = _by_id(obs.neighbours, state.overtaken)
    # the passing lane slower than the home lane (or blocked): the pass is given up (rule 7)
    slower = _slower_lane(obs, b, params)
    where = "ahead of B"
    if b is not None and b.lane == home:
        ahead = ego.rear - b.x
        need, rule = required_gap(b.speed, ego.speed, params, lag=True, v_ego=ego.speed)
        if ahead < need and slower is None:
            return _refuse(
                state,
                f"pass: rear {abs(ahead):.1f} m {'ahead of' if ahead >= 0.0 else 'behind'} "
                f"the front of B ({b.id!r}), {need:.1f} m ahead required ({rule})",
            )
        if ahead < need:
            where = f"giving up the pass: {slower}"
    gaps = check_lane(obs, home, params)
    if ego.speed < PULL_OUT_SPEED and (gaps.ok or slower is not None):
        # from a stand or a crawl: rule 9, as from the home lane. Giving up, the pull-away
        # (in the lane) does not wait for the home lane's gaps: a vehicle standing beside or
        # behind the ego there (B, which would not pass it on the right) opens its gap as the
        # ego pulls away, and the change is searched, its gaps checked, at PULL_OUT_SPEED
        return _pull_away(obs, state, params, home, f"pass: {where}; {gaps.describe()}")
    if not gaps.ok:
        return _refuse(state, f"pass: {where}; {gaps.describe()}")
    lead_home = leader(obs, home, params)
    if slower is not None:
        # from the state as it is: the braking it escapes is the passing lane's (rule 7)
        # end speeds: the home lane's, the present one, then the passing lane's (the return
        # brakes on behind the slower lead it leaves until the bodies are clear sideways)
        v_home = lane_speed(obs, home, params.t_max, params)[0]
        v_pass = lane_speed(obs, ego.lane, params.t_max, params)[0]
        choice = give_up(obs, home, _return_speeds(ego.speed, v_home, v_pass), params)
    else:
        easing = _ease(obs, state, params, f"pass: {where}; {gaps.describe()}")
        if easing is not None:
            return easing
        choice = choose_change(obs, params, ego.lane, home, ego.speed, lead_home, back=True)
    return _start(
        obs, state, params, choice, Phase.CHANGE_BACK, f"pass: {gaps.describe()}",
        f"change back to lane {home}: {where}; {gaps.describe()}",
    )  # fmt: skip


def _acting(obs: Observation, state: PlannerState, params: PlannerParams) -> Plan:
    man = state.manoeuvre
    if man is None:  # a state built by hand without its manoeuvre: nothing to follow
        return Plan(dataclasses.replace(state, phase=Phase.KEEP_LANE), "no manoeuvre to follow")
    if obs.time >= man.t_end - EPS:
        return _finish(obs, state, params)
    prof = state.profile
    if prof is None or prof.manoeuvre is not man or prof.dt != params.check_dt:
        # a state made without its profile (by hand, or by another planner)
        prof = profile(man, params.check_dt)
        state = dataclasses.replace(state, profile=prof)
    label = state.phase.value
    # where the plan would hand over a state from which braking within a_min cannot avoid a
    # braking vehicle ahead (predicted braking to a stop), its rest is unsafe although it stays
    # clear until its end
    handover = handover_need(obs, man, prof, params)
    braking_ahead = handover is not None
    if state.phase is not Phase.ABORT and obs.time >= state.hold_until and not braking_ahead:
        # a vehicle that cut in ahead in the destination lane may leave the plan's end too close
        # behind it: the end speed is then lowered to its speed (rule 6); not for a braking
        # lead, whose speed is no end speed: the braking re-check below answers it
        adj = slow_end(obs, man, prof, params)
        if adj is not None and adj.manoeuvre is not None:
            new = dataclasses.replace(
                state, manoeuvre=adj.manoeuvre, profile=profile(adj.manoeuvre, params.check_dt)
            )
            replanned = _checked(obs, Plan(new, adj.reason), params)
            if _kept(replanned):  # the invariant, as for every plan adopted
                return replanned
        if adj is not None:  # no better end from here: not again before retry_interval
            state = dataclasses.replace(state, hold_until=obs.time + params.retry_interval)
    hands_over_badly = handover is not None and not handover[2]
    # a plan that is still clear goes on where it keeps the fail-safe invariant (from its next
    # step the ego can still brake to a stop clear of everyone ahead: lcplanner.failsafe);
    # one that does not is answered like a plan that has become unsafe
    lost: FailSafe | None = None
    if not hands_over_badly and nobody_near(obs, man, prof, params):  # the common case
        out = _checked(
            obs,
            _clear(obs, state, params, f"{label}: remaining plan clear (nobody near)", None),
            params,
        )
        if _kept(out):
            return out
        lost = out.fail_safe
    traffic = Traffic.of(obs, params)
    clear, who, path = remaining_clearance(obs, man, prof, traffic, params)
    if clear > 0.0 and not hands_over_badly and lost is None:
        why = f"{label}: remaining plan clear ({clear_text(clear)})"
        out = _checked(obs, _clear(obs, state, params, why, traffic), params)
        if _kept(out):
            return out
        lost = out.fail_safe
    if clear > 0.0 and lost is not None:
        who = lost.text()
    elif clear > 0.0 and handover is not None:
        who = (
            f"it would end needing {handover[0]:.1f} m/s^2 of braking for {handover[1]!r} "
            f"(braking ahead), beyond braking within a_min = {params.a_min:g} m/s^2"
        )
    # the plan has become unsafe: continue or abort, each at the planned speed or slowed down,
    # and emergency braking only where none of those avoids contact (lcplanner.braking)
    contact = float(first_contact(path, traffic, obs.ego, man.to_lane, params)[0])
    cur = f"{who} ({clear_text(clear)}{_contact_text(contact)})"
    back_to = man.from_lane
    alt = _abort_option(obs, state, man, traffic, params)
    pick, kinds = respond(
        obs, man, alt.manoeuvre, traffic, params, alt.others,
        accept=lambda o: check(obs, o.manoeuvre or man, None, params).ok,
    )  # fmt: skip
    others = "; ".join(o.describe() for o in kinds if o is not pick)
    if pick.manoeuvre is None:
        why = alt.reason if alt.manoeuvre is None else others or "no alternative"
        return Plan(state, f"{label}: continuing although {cur}: not better: {why}")
    if not pick.abort:
        what = "emergency braking" if pick.emergency else "slowing down"
        reason = f"{label}: {what}: {cur}; {pick.describe()} instead of: {others}"
        new = dataclasses.replace(
            state, manoeuvre=pick.manoeuvre, profile=profile(pick.manoeuvre, params.check_dt),
            resume_at=obs.time + params.retry_interval,
        )  # fmt: skip
        return Plan(new, reason, emergency=pick.emergency)
    # an abort of an abort heads back to the lane the abort left, and counts once
    n_aborts = state.aborts + (state.phase is not Phase.ABORT)
    what = "; emergency braking" if pick.emergency else ""
    reason = (
        f"abort {label} to lane {back_to}{what}: {cur}; back to the lane centre instead: "
        f"{pick.describe()}; {alt.reason}; instead of: {others}"
    )
    new = dataclasses.replace(
        state,
        phase=Phase.ABORT,
        manoeuvre=pick.manoeuvre,
        profile=profile(pick.manoeuvre, params.check_dt),
        aborts=n_aborts,
        reversals=state.reversals + 1,
        reversed_at=obs.time,
        last_abort=reason,
    )
    return Plan(new, reason, emergency=pick.emergency)


def _checked(obs: Observation, out: Plan, params: PlannerParams) -> Plan:
    """``out`` with its fail-safe check (:func:`lcplanner.failsafe.check_plan`) recorded."""
    return dataclasses.replace(out, fail_safe=check_plan(obs, out, params))


def _kept(out: Plan) -> bool:
    """Whether ``out`` keeps the fail-safe invariant (its recorded check passed)."""
    return out.fail_safe is not None and out.fail_safe.ok


def reached(obs: Observation, man: Manoeuvre) -> bool:
    """Whether the ego's body is wholly within the lane ``man`` drives to (its centre line at
    most half the lane width less half the ego's width from the lane's centre)."""
    room = 0.5 * (obs.road.lane_width - obs.ego.width)
    return abs(obs.ego.y - obs.road.center(man.to_lane)) <= room + EPS


def _abort_option(
    obs: Observation, state: PlannerState, man: Manoeuvre, traffic: Traffic, params: PlannerParams
) -> Choice:
    """Rule 6: the abort weighed beside the manoeuvre, or why there is none. An abort starts
    only while the manoeuvre is under way: not once the ego's body is wholly within the lane it
    was heading to (going back would be a new lane change, without its gap acceptance), and an
    abort of an abort not within ``retry_interval`` of the abort it reverses (no flapping)."""
    if reached(obs, man):
        return Choice(None, f"no abort: the ego is within lane {man.to_lane} already")
    if state.phase is Phase.ABORT and obs.time < state.reversed_at + params.retry_interval:
        return Choice(
            None,
            f"no abort of the abort before t = {state.reversed_at + params.retry_interval:.2f} s",
        )
    return abort_candidate(obs, man, man.from_lane, traffic, params)


def _clear(
    obs: Observation, state: PlannerState, params: PlannerParams, why: str, traffic: Traffic | None
) -> Plan:
    """A clear plan goes on; a slowed-down change (out or back) takes back the speed it gave up
    where that is clear again (rule 6: ``lcplanner.braking.resume``), tried every
    ``retry_interval``."""
    man = state.manoeuvre
    assert man is not None
    if (
        man.decision.kind is not DecisionKind.SLOW_DOWN
        or state.phase is Phase.ABORT
        or obs.time < state.resume_at
    ):
        return _new_plan(state, why)  # the common case, every step of a manoeuvre
    up = resume(obs, man, traffic or Traffic.of(obs, params), params)
    later = obs.time + params.retry_interval
    if up is None:
        return _new_plan(_replace_state(state, resume_at=later), why)
    new = dataclasses.replace(
        state, manoeuvre=up, profile=profile(up, params.check_dt), resume_at=later
    )
    return Plan(new, f"{why}; resuming: {up.decision.text()}")


def _contact_text(t: float) -> str:
    return "" if math.isinf(t) else f", body contact predicted at +{t:.1f} s"


def _finish(obs: Observation, state: PlannerState, params: PlannerParams) -> Plan:
    man = state.manoeuvre
    assert man is not None
    done = state.completed + 1
    hold = obs.time + params.retry_interval
    if state.phase is Phase.CHANGE:
        if params.behaviour == "change":
            new = dataclasses.replace(
                state, phase=Phase.DONE, manoeuvre=None, profile=None, completed=done
            )
            return Plan(new, f"done: change to lane {man.to_lane} completed")
        new = dataclasses.replace(
            state, phase=Phase.PASS, manoeuvre=None, profile=None, completed=done
        )
        return Plan(new, f"pass: change to lane {man.to_lane} completed, passing B")
    if state.phase is Phase.CHANGE_BACK:
        b = _by_id(obs.neighbours, state.overtaken)
        if b is not None and b.lane == man.to_lane and b.rear > obs.ego.x:
            # back behind B (rule 7, giving up): the overtake was not made; another may be
            reason = f"keep_lane: back in lane {man.to_lane} behind B {b.id!r}, pass given up"
            new = dataclasses.replace(
                state, phase=Phase.KEEP_LANE, manoeuvre=None, profile=None, completed=done,
                given_up=state.given_up + 1, hold_until=hold, last_refusal=reason,
                last_abort=reason,
            )  # fmt: skip
            return Plan(new, reason)
        new = dataclasses.replace(
            state, phase=Phase.DONE, manoeuvre=None, profile=None, completed=done
        )
        return Plan(new, f"done: back in lane {man.to_lane}, overtake completed")
    # an abort ended: back in the home lane (KEEP_LANE) or in the passing lane (PASS)
    phase = Phase.KEEP_LANE if man.to_lane == obs.home_lane else Phase.PASS
    reason = f"{phase.value}: abort completed, back in lane {man.to_lane}"
    new = dataclasses.replace(
        state, phase=phase, manoeuvre=None, profile=None, hold_until=hold, last_refusal=reason
    )
    return Plan(new, reason)


__all__ = [
    "RETURN_SPEED_STEP",
    "lane_speed",
    "manoeuvre_limits",
    "passing_lane",
    "plan",
    "reached",
    "run_message",
    "run_status",
]
