"""The ego's longitudinal motion outside a lane change: cruise, follow, stop, emergency braking.

While no manoeuvre runs (phases KEEP_LANE, PASS, DONE and their waiting steps) the planner, not
the simulator, decides the ego's x'' every step (issue 9). :func:`longitudinal_command` returns a
:class:`LonCommand`: a short profile from the ego's current state in which x'' moves from its
present value towards a desired one at the jerk limit, then holds; the runner executes it until
the next decision. The desired x'' is a **jerk-limited Intelligent Driver Model**
(docs/longitudinal.md gives the sources and the choices):

1. **IDM** (Treiber, Hennecke and Helbing 2000) towards the desired speed v_0 with every vehicle
   ahead whose body overlaps the ego's lane band (so a vehicle changing into the lane is followed
   before its centre crosses the line)::

       a_IDM = a (1 - (v / v_0)^4 - (s* / s)^2)
       s*    = s_0 + max(0, v T + v (v - v_l) / (2 sqrt(a b)))

   with a = ``a_max``, b = ``follow_decel``, T = ``follow_time_gap``, s_0 = ``safety_distance``;
   above v_0 the free term is the IIDM's -b (1 - (v_0 / v)^(a delta / b)) (Treiber and Kesting
   2013), which does not brake hard for a small excess.
2. **A braking leader, predicted at constant acceleration until it stops**: the kinematic
   deceleration b_kin = v^2 / (2 (s + v_l^2 / (2 |a_l|) - s_0)) to stop behind the point where it
   stops, in IDM's law in place of its interaction term: a (1 - (v / v_0)^4) - b_kin^2 / b
   (gentle while b_kin < b, harder beyond: Treiber and Kesting 2013, the IDM's "intelligent
   braking strategy"); the smaller of the two laws is taken. A leader dawdling at -1 m/s^2
   costs almost nothing; one braking at 6 m/s^2 near the ego makes it brake at once.
3. The result is clipped to [a_min, a_max].
4. x'' moves towards it at most at j = ``lon_jerk_max``, so x'' is continuous from step to step;
   braking is released at j from the instant when v = x''^2 / (2 j), so that the ego stands
   still with x'' = 0 (no stopping jerk).
5. **Emergency braking** (:attr:`LonMode.EMERGENCY`): where braking within a_min (x'' ramping to
   a_min at the jerk limit, then held until the ego stops) would still touch a vehicle ahead
   predicted as in 2, the command is ``a_emergency`` reached at :data:`EMERGENCY_JERK`. It ends
   as soon as braking within a_min avoids contact again, and x'' then returns at the jerk limit.

A lane change starts from x'' = 0 (the closed-form trajectories of the paper do), so a state
machine that wants to start one asks for ``ease=True``: x'' is brought to 0 at the jerk limit
(giving up at most :data:`EASE_MAX` of braking) and the change starts once it is 0.
"""

from __future__ import annotations

import math

import numpy as np

from .command import LonCommand, LonMode
from .kinematics import ramp_hold as _ramp_hold
from .kinematics import ramp_hold_at as _profile
from .kinematics import stop_time as _stop_time
from .kinematics import touches as _touches
from .observation import Observation, VehicleState, builder
from .params import PlannerParams
from .tuning import TUNING

#: [m/s^3] how fast an emergency brake builds up (lcplanner.tuning)
EMERGENCY_JERK = TUNING.emergency_jerk
#: [m/s^2] the most braking given up to bring x'' to 0 before a lane change (lcplanner.tuning);
#: more than this and the change waits until the braking need has passed
EASE_MAX = TUNING.ease_max
#: [m] the standstill gap the behaviour planner keeps behind a standing vehicle: room to pull out
#: around it from a stand (lcplanner.tuning)
PULL_OUT_GAP = TUNING.pull_out_gap
_DELTA = 4.0  # IDM's acceleration exponent (Treiber et al. 2000)
_STOPPED = 0.1  # [m/s] below this a vehicle counts as standing (the command's mode, the text)


_new_command = builder(LonCommand)  # one a step (observation.builder)


#: [s] a vehicle moving sideways towards the ego's lane band counts as in its path this long
#: before its body enters the band, at its present lateral speed (a cut-in: UN R157's CCHDM
#: reacts 0.75 s after the lateral movement leaves a 0.375 m wandering zone, about 0.3 s at
#: 1 m/s; braking from the first sign of the move is what a cut-in 20 m ahead needs)
CUT_IN_HORIZON = 3.0


def in_path_leaders(obs: Observation, params: PlannerParams) -> list[VehicleState]:
    """Vehicles ahead of the ego within sensing range whose bodies overlap its lane band, or
    will within :data:`CUT_IN_HORIZON` at their present lateral speed towards it (a cut-in).

    Overlap: lateral distance of the centre lines below half the sum of the widths plus
    ``lateral_margin``; ahead: the rear beyond the ego's front bumper.
    """
    return [v for v, _ in _in_path(obs, params)]


def _in_path(obs: Observation, params: PlannerParams) -> list[tuple[VehicleState, float]]:
    """:func:`in_path_leaders` with, for each, the time [s] from now at which its body can first
    touch the ego's sideways (0 for one in the band already): a cut-in's contact lies after it.

    A vehicle moving towards the band counts, at both speeds held, if it is still ahead of the
    ego when it enters the band, or if it comes in beside the ego before the ego's rear has
    passed its front and emergency braking from now keeps the ego behind its rear then (the ego
    stays behind it). Not one that the ego passes clear of before the bodies could touch, nor
    one it can no longer stay behind: braking would keep the ego beside it.
    """
    ego = obs.ego
    x, y, half, rng = ego.x, ego.y, 0.5 * ego.width + params.lateral_margin, params.sensing_range
    out = []
    for v in obs.neighbours:
        if not 0.0 <= v.x - v.length - x <= rng:
            continue
        dy = v.y - y
        outside = abs(dy) - (0.5 * v.width + half)  # [m] lateral room left to the band
        if outside < 0.0:
            out.append((v, 0.0))
            continue
        towards = -v.lat_speed if dy > 0.0 else v.lat_speed  # [m/s] > 0: closing on the band
        if towards <= 0.0 or outside >= towards * CUT_IN_HORIZON:
            continue
        closing = v.speed - ego.speed  # [m/s] of its rear on the ego's front
        t_touch = max(abs(dy) - 0.5 * (v.width + ego.width), 0.0) / towards
        ahead_then = v.x - v.length - x + closing * (outside / towards) > 0.0
        if ahead_then:
            out.append((v, t_touch))
        elif (x - ego.length) - v.x - closing * t_touch <= 0.0:  # not past it by then
            s_brake = _profile(max(ego.speed, 0.0), ego.acc, params.a_emergency,
                               EMERGENCY_JERK, t_touch)[0]  # fmt: skip
            if v.x - v.length + v.speed * t_touch - (x + s_brake) > 0.0:
                out.append((v, t_touch))
    return out


def idm_acceleration(
    v: float, v_des: float, gap: float, v_lead: float, a_lead: float, params: PlannerParams
) -> float:
    """[m/s^2] the desired x'' behind one leader (rules 1 and 2 of the module), unclipped.

    ``gap`` [m] bumper to bumper; ``v_lead``, ``a_lead`` the leader's speed and acceleration.
    ``gap = inf`` gives the free-road term alone.
    """
    free = _free(v, v_des, params.a_max, params.follow_decel)
    if not math.isfinite(gap):
        return free
    return _behind(v, free, gap, v_lead, a_lead, params)


def _behind(
    v: float,
    free: float,
    gap: float,
    v_lead: float,
    a_lead: float,
    params: PlannerParams,
    stop_gap: float | None = None,
) -> float:
    """:func:`idm_acceleration` behind a leader at a finite ``gap``, given its free-road term
    ``free`` (the same for every leader of one step: computed once); ``stop_gap`` [m]: the
    gap kept behind the point where a braking leader is predicted to stop (default
    ``safety_distance``)."""
    a, b = params.a_max, params.follow_decel
    s = 1e-3 if gap < 1e-3 else gap  # max(gap, 1e-3)
    dynamic = v * params.follow_time_gap + v * (v - v_lead) / (2.0 * math.sqrt(a * b))
    s_star = params.safety_distance + (dynamic if dynamic > 0.0 else 0.0)  # max(0.0, dynamic)
    acc = free - a * (s_star / s) ** 2
    if a_lead < 0.0:
        # the same law with the leader's predicted stop in place of its present speed: the free
        # term less the intelligent braking of the kinematic deceleration
        s_stop = params.safety_distance if stop_gap is None else stop_gap
        room = s + v_lead * v_lead / (-2.0 * a_lead) - s_stop
        b_kin = v * v / (2.0 * room) if room > 0.0 else math.inf
        acc = min(acc, free - (b_kin * b_kin) / b)
    return acc


def longitudinal_command(
    obs: Observation,
    params: PlannerParams,
    v_des: float,
    *,
    a_emergency: float,
    ease: bool = False,
    standing_gap: float | None = None,
    a_cap: float | None = None,
    stop_short: bool = False,
) -> LonCommand:
    """The ego's longitudinal command for the next step (the module's rules 1 to 5).

    Parameters
    ----------
    obs
        The ego (its x, speed and x'') and its neighbours.
    params
        ``a_max``, ``a_min``, ``lon_jerk_max``, ``follow_time_gap``, ``follow_decel``,
        ``safety_distance``, ``lateral_margin``, ``sensing_range``.
    v_des
        [m/s] the desired speed (v_t).
    a_emergency
        [m/s^2] the hardest braking allowed where nothing within a_min avoids contact.
    ease
        Bring x'' to 0 (a lane change is wanted): the target is 0 unless that gives up more than
        :data:`EASE_MAX` of the braking wanted, and unless an emergency brake is needed.
    standing_gap
        [m] IDM's standstill gap behind a *standing* vehicle (default ``safety_distance``): the
        behaviour planner keeps :data:`PULL_OUT_GAP`, room to pull out around it later.
    a_cap
        [m/s^2] an upper bound on the desired x'' (a gentle pull-away from a stand).
    stop_short
        Keep ``standing_gap`` also behind the point where a braking leader is predicted to
        stop (the ego leaving a lane that is coming to a stand needs the room to pull out).
    """
    ego = obs.ego
    v, a0 = max(ego.speed, 0.0), ego.acc
    j = params.lon_jerk_max
    in_path = _in_path(obs, params)
    leaders = [lead for lead, _ in in_path]
    # the free-road term is the same behind every leader: idm_acceleration with gap = inf
    wanted = free = _free(v, v_des, params.a_max, params.follow_decel)
    mode, binding = LonMode.CRUISE, ""
    x = ego.x
    for lead in leaders:
        standing = lead.speed < _STOPPED
        gap = lead.x - lead.length - x  # lead.rear - ego.x
        acc = math.inf
        if standing and standing_gap is not None:
            gap = _standing_room(gap, standing_gap, params.safety_distance)
            # IDM brakes late where stopping there needs more than b and stops short of the
            # point (by 4.5 m from 20 m/s 90 m behind): the kinematic deceleration then binds
            room = gap - params.safety_distance
            b_kin = v * v / (2.0 * room) if room > 0.0 else math.inf
            if b_kin > params.follow_decel:
                acc = -b_kin
        stop_gap = standing_gap if stop_short else None
        behind = (
            _behind(v, free, gap, lead.speed, lead.acc, params, stop_gap)
            if math.isfinite(gap)
            else free
        )
        if behind < acc:  # min(acc, behind)
            acc = behind
        if acc < wanted:
            wanted, binding = acc, lead.id
            mode = LonMode.STOP if standing else LonMode.FOLLOW
    if a_cap is not None and wanted > a_cap:
        wanted = a_cap
    target = min(max(wanted, params.a_min), params.a_max)
    hit = _contact_within_a_min(obs, [v for v, t in in_path if t == 0.0], params)
    if hit is None:
        hit = _cut_in_within_a_min(obs, [(v, t) for v, t in in_path if t > 0.0], params)
    if hit is not None:
        return _new_command(
            obs.time, ego.x, v, a0, a_emergency, EMERGENCY_JERK, LonMode.EMERGENCY, hit.id, wanted
        )
    if ease and target >= -EASE_MAX:
        target, mode = 0.0, LonMode.EASE
    return _new_command(obs.time, ego.x, v, a0, target, j, mode, binding, wanted)


def _standing_room(gap: float, standing_gap: float, s0: float) -> float:
    """[m] the gap IDM is given behind a standing vehicle so that it stops ``standing_gap``
    behind it instead of ``s0``: the vehicle's rear moved back by the difference (IDM's approach
    to a stand is then its own, tested one), and scaled down within that room (continuous at
    ``gap = standing_gap``, where both give ``s0``)."""
    if standing_gap <= s0:
        return gap
    if gap >= standing_gap:
        return gap - (standing_gap - s0)
    return gap * s0 / standing_gap


def braking_profile(
    v0: float, a0: float, a_min: float, jerk: float, tau: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Distance [m] and speed [m/s] at times ``tau`` of braking within a_min from (v0, a0):
    x'' moves to ``a_min`` at ``jerk`` and is held until the ego stops (then it stands)."""
    s, v, _ = _ramp_hold(v0, a0, a_min, jerk, tau)
    return s, v


def brakes_in_time(
    gap: float, v0: float, a0: float, v_lead: float, a_lead: float, params: PlannerParams
) -> bool:
    """Does braking within a_min from ``(v0, a0)`` avoid a leader ``gap`` [m] ahead?

    The ego's x'' moves to ``a_min`` at ``lon_jerk_max`` and is held until it stands (what this
    controller does at most outside an emergency); the leader at ``v_lead`` [m/s] keeps
    ``min(a_lead, 0)`` [m/s^2] until it stops. Exact (:func:`_touches`); ``gap <= 0`` is False.
    """
    if gap <= 0.0:
        return False
    v0 = max(v0, 0.0)
    j = params.lon_jerk_max
    v_max = v0 + max(a0, 0.0) ** 2 / (2.0 * j)
    if _clear_of(gap, v_lead, a_lead, *_reach(v_max, a0, params)):
        return True  # the bound of _contact_within_a_min: no stopping profile needed
    t_stop = _stop_time(v0, a0, params.a_min, j)
    return not _touches(gap, v0, a0, params.a_min, j, v_lead, a_lead, t_stop)


def _contact_within_a_min(
    obs: Observation, leaders: list[VehicleState], params: PlannerParams
) -> VehicleState | None:
    """The first leader that braking within a_min cannot avoid (rule 5), or ``None``.

    Each leader keeps its acceleration (constant speed if it accelerates) until it stops.
    """
    ego = obs.ego
    v0, a0, j = max(ego.speed, 0.0), ego.acc, params.lon_jerk_max
    if not leaders:
        return None
    v_max = v0 + max(a0, 0.0) ** 2 / (2.0 * j)
    if _out_of_reach(leaders, ego.x, v0, a0, v_max, params):
        return None
    t_stop = _stop_time(v0, a0, params.a_min, j)
    d_stop = _profile(v0, a0, params.a_min, j, t_stop, t_stop)[0]
    # a bound first: the ego is never farther than min(v_max t, d_stop), and the leader's
    # distance is concave in t, so it cannot be reached if it is still d_stop ahead at d_stop /
    # v_max (the common case of following a leader that is not braking hard)
    t_d = d_stop / v_max if v_max > 0.0 else 0.0
    x = ego.x
    for lead in leaders:
        gap = lead.x - lead.length - x  # lead.rear - ego.x
        if gap >= d_stop:
            continue  # the ego stops short of where it is now (no vehicle moves backwards)
        v_l, a_l = max(lead.speed, 0.0), min(lead.acc, 0.0)
        te = min(t_d, v_l / -a_l) if a_l < 0.0 else t_d
        if gap + v_l * te + 0.5 * a_l * te * te >= d_stop:
            continue
        if _touches(gap, v0, a0, params.a_min, j, lead.speed, lead.acc, t_stop):
            return lead
    return None


def _cut_in_within_a_min(
    obs: Observation, cut_ins: list[tuple[VehicleState, float]], params: PlannerParams
) -> VehicleState | None:
    """The first cut-in (vehicle, the time its body can first touch the ego's sideways) that
    braking within a_min cannot keep clear of, or ``None``: from that time on, the two bodies
    overlap along the road at some instant (sampled every 0.05 s to the ego's stand, the cut-in
    keeping its acceleration until it stops)."""
    if not cut_ins:
        return None
    ego = obs.ego
    v0, a0, j = max(ego.speed, 0.0), ego.acc, params.lon_jerk_max
    # [s] to the ego's stand within a_min, 13 s at most (a_min > 0 would never stand)
    horizon = min(_stop_time(v0, a0, params.a_min, j), CUT_IN_HORIZON + 10.0)
    for lead, t_touch in cut_ins:
        if t_touch >= horizon:
            continue
        tau = np.append(np.arange(t_touch, horizon, 0.05), horizon)
        s, _, _ = _ramp_hold(v0, a0, params.a_min, j, tau)
        v_l, a_l = max(lead.speed, 0.0), min(lead.acc, 0.0)
        t_l = np.minimum(tau, v_l / -a_l) if a_l < 0.0 else tau
        moved = v_l * t_l + 0.5 * a_l * t_l * t_l
        front, rear = ego.x + s, ego.x - ego.length + s
        lead_rear, lead_front = lead.x - lead.length + moved, lead.x + moved
        if np.any((front >= lead_rear) & (rear <= lead_front)):
            return lead
    return None


def _out_of_reach(
    leaders: list[VehicleState],
    x: float,
    v0: float,
    a0: float,
    v_max: float,
    params: PlannerParams,
) -> bool:
    """Whether the bound of :func:`_contact_within_a_min` clears every leader already with an
    upper bound of the stopping distance (:func:`_reach`) in place of the stopping profile
    itself (cheaper: most steps, following a leader that is not braking hard, end here)."""
    reach, t_reach = _reach(v_max, a0, params)
    for lead in leaders:
        gap = lead.x - lead.length - x  # lead.rear - ego.x
        if not _clear_of(gap, lead.speed, lead.acc, reach, t_reach):
            return False
    return True


def _reach(v_max: float, a0: float, params: PlannerParams) -> tuple[float, float]:
    """[m] a bound above the distance in which braking within a_min from x'' ``a0`` stops an
    ego never faster than ``v_max``, and [s] the time to cover it at ``v_max``.

    x'' is at a_min after t_r = |a_min - a0| / j at the latest, so the ego stands within
    ``v_max (t_r + v_max / (2 |a_min|))``: this with 1 % and 1 m to spare for rounding.
    """
    a_min = params.a_min
    reach = 1.01 * v_max * (abs(a_min - a0) / params.lon_jerk_max + v_max / (-2.0 * a_min)) + 1.0
    return reach, (reach / v_max if v_max > 0.0 else 0.0)


def _clear_of(gap: float, v_lead: float, a_lead: float, reach: float, t_reach: float) -> bool:
    """Whether braking within a_min (stopping within ``reach``, :func:`_reach`) surely keeps
    clear of a leader ``gap`` [m] ahead at ``v_lead`` keeping ``min(a_lead, 0)`` until it stops:
    the bound of :func:`_contact_within_a_min` at ``reach`` instead of at the stopping distance
    d_stop (< reach).

    A leader ``reach`` ahead is beyond d_stop. Otherwise the bound's margin
    ``f(d) = gap + s(d / v_max) - d`` (s the leader's travel, concave in time) is concave in d,
    so on [0, reach] it is least at an end: where ``f(0) = gap`` and ``f(reach)`` are both at
    least 1 m, it is positive at d_stop, and the exact test would find no contact either.
    """
    if gap >= reach:
        return True
    v_l, a_l = max(v_lead, 0.0), min(a_lead, 0.0)
    te = min(t_reach, v_l / -a_l) if a_l < 0.0 else t_reach
    return gap >= 1.0 and gap + v_l * te + 0.5 * a_l * te * te - reach >= 1.0


def _free(v: float, v_des: float, a: float, b: float) -> float:
    """IDM's free-road term; above v_des the IIDM's gentler form (Treiber and Kesting 2013)."""
    v_des = max(v_des, 1e-3)
    if v <= v_des:
        return a * (1.0 - (v / v_des) ** _DELTA)
    return -b * (1.0 - (v_des / v) ** (a * _DELTA / b))


__all__ = [
    "EASE_MAX",
    "PULL_OUT_GAP",
    "EMERGENCY_JERK",
    "LonCommand",
    "LonMode",
    "brakes_in_time",
    "braking_profile",
    "idm_acceleration",
    "in_path_leaders",
    "longitudinal_command",
]
