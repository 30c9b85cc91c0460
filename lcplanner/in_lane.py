"""Driving in the lane where no manoeuvre drives (docs/planner.md, rules 7 and 8): the plan's
longitudinal command, behind the lane's lead or, giving up a pass, behind B, and the speed of an
ego past B that waits for the home lane's gap. Used by :mod:`lcplanner.behaviour`.
"""

from __future__ import annotations

import dataclasses

from .longitudinal import PULL_OUT_GAP, LonCommand, longitudinal_command
from .neighbours import leader
from .observation import Observation, Phase, Plan, VehicleState, builder
from .params import PlannerParams
from .passing import _by_id, _slower_lane
from .safety import check_lane

_ACTING = (Phase.CHANGE, Phase.CHANGE_BACK, Phase.ABORT)  # the phases a manoeuvre drives
# every step builds a plan or two: the fast constructor (observation.builder)
_new_plan = builder(Plan)


def _with_longitudinal(obs: Observation, out: Plan, params: PlannerParams) -> Plan:
    """The plan with the ego's longitudinal command where no manoeuvre drives it (rule 8)."""
    if out.longitudinal is not None or (
        out.state.phase in _ACTING and out.state.manoeuvre is not None
    ):
        return out
    # giving up a pass (rule 7): where the ego can get ahead of B (it is faster, or B is
    # behind it already) it drives on behind its lane's lead and returns ahead of B; a B that
    # does not pass on the right (SUMO's, and European drivers) slows down with an ego braking
    # alongside it, so an ego that brakes to fall in behind a slower B never gets behind it.
    # Where it cannot, it falls in behind B (the home lane's vehicles ahead, as if it were
    # there already) and stops with room to pull out where its lane comes to a stand
    b = _by_id(obs.neighbours, out.state.overtaken) if out.state.phase is Phase.PASS else None
    giving_up = out.state.phase is Phase.PASS and _slower_lane(obs, b, params) is not None
    b_beside = (
        b is not None and b.lane == obs.home_lane and b.x > obs.ego.rear
    )  # B ahead of or alongside the ego
    behind = giving_up and b_beside and b is not None and b.speed >= obs.ego.speed
    v_des = obs.target_speed
    if out.state.phase is Phase.PASS and not giving_up and b is not None and not b_beside:
        v_des = _merge_speed(obs, b, params)
    cmd = longitudinal_command(
        obs, params, v_des, a_emergency=params.a_emergency, standing_gap=PULL_OUT_GAP,
        stop_short=giving_up and (behind or not b_beside),
    )  # fmt: skip
    if behind:
        there = dataclasses.replace(obs.ego, y=obs.road.center(obs.home_lane))
        behind_b = longitudinal_command(
            dataclasses.replace(obs, ego=there), params, obs.target_speed,
            a_emergency=params.a_emergency, standing_gap=PULL_OUT_GAP,
        )  # fmt: skip
        if not cmd.emergency and not behind_b.emergency and behind_b.a_target < cmd.a_target:
            cmd = behind_b
    return _lon_plan(out, cmd)


def _merge_speed(obs: Observation, b: VehicleState, params: PlannerParams) -> float:
    """Rule 7, returning: [m/s] the desired speed of an ego past B whose return waits for the
    home lane's lead gap. The gap a lead needs grows with the ego's speed (the time gap), so
    an ego passing the home lane's vehicles at v_t finds few gaps long enough; it drives at
    the speed of the home lane's vehicle ahead of it (not below B's, which then keeps its
    distance behind), and the gap it waits for comes to it at the speed difference. Where the
    lag gap or nobody binds, v_t."""
    gaps = check_lane(obs, obs.home_lane, params)
    if gaps.ok or gaps.alongside or not gaps.lag.ok or gaps.lead.ok:
        return obs.target_speed
    lead = leader(obs, obs.home_lane, params)
    if lead is None:
        return obs.target_speed
    return min(obs.target_speed, max(lead.speed, b.speed))


def _lon_plan(out: Plan, cmd: LonCommand) -> Plan:
    """``out`` with the longitudinal command ``cmd`` (Plan's fields by position: every step)."""
    if cmd.emergency:  # named in the reason (the trace) and flagged as data
        reason = f"{out.reason}; emergency brake: {cmd.text()}"
        return _new_plan(out.state, reason, True, cmd)
    return _new_plan(out.state, out.reason, out.emergency, cmd)
