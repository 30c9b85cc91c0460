"""Gap acceptance: is the gap between the ego and a target-lane vehicle large enough to move in?

Plain-Python arithmetic on floats (no NumPy): this runs every simulation step, before any
trajectory is built, and must cost microseconds.

A gap is bumper to bumper [m]. Its required size is the largest of these distances, each growing
with speed or with closing speed (``rear`` is the vehicle behind, ``front`` the one ahead):

``distance``
    ``safety_distance`` (D_s of the paper): never closer than this, whatever the speeds.
``time gap``
    ``min_time_gap * v_rear``: the rear vehicle keeps this time headway (UN R79 uses 1 s).
``ttc``
    ``min_ttc * (v_rear - v_front)`` when the rear vehicle is faster: the time to collision at the
    present speeds is at least ``min_ttc``.
``UN R79`` (lag vehicle only)
    ``(v_lag - v_ego) t_B + (v_lag - v_ego)^2 / (2 a) + v_ego t_G`` with ``t_B = lag_reaction``,
    ``a = lag_decel``, ``t_G = min_time_gap``: an approaching vehicle in the target lane must
    not have to brake harder than ``a`` starting ``t_B`` after the change begins to keep the
    distance the ego covers in ``t_G`` (UN Regulation No. 79, 5.6.4.7, ACSF category C).
``RSS`` (``gap_model = "rss"``)
    ``[v_r rho + a_accel rho^2 / 2 + (v_r + rho a_accel)^2 / (2 b_min) - v_f^2 / (2 b_max)]_+``,
    the safe longitudinal distance of Shalev-Shwartz et al. (2017), Definition 1.

The gaps are checked at the start of a change (:func:`check_lane`) and, predicted at constant
speed, at its end against the end speeds (:func:`end_lead_gap`; the lag's end gap by
:func:`required_gap`): a gap acceptable now may have closed by the time the change ends.
"""

from __future__ import annotations

import dataclasses
import math

from .neighbours import lane_neighbours
from .observation import EgoState, Observation, VehicleState, builder
from .params import PlannerParams


@dataclasses.dataclass(frozen=True, slots=True)
class GapCheck:
    """One gap against its required size."""

    role: str  # 'lead' (ahead of the ego in the target lane) or 'lag' (behind it)
    vehicle: str  # id of the other vehicle ('' when there is none)
    gap: float  # [m] bumper to bumper; inf when there is no vehicle
    required: float  # [m] the largest of the distances below
    binding: str  # which rule sets ``required``: 'distance', 'time gap', 'ttc', 'UN R79', 'RSS'

    @property
    def ok(self) -> bool:
        """The gap is at least the required one."""
        return self.gap >= self.required

    def describe(self) -> str:
        """One line, e.g. ``lag gap to 'f.3' 12.0 m < 31.4 m required (UN R79)``."""
        if not self.vehicle:
            return f"no {self.role} vehicle"
        op = ">=" if self.ok else "<"
        return (
            f"{self.role} gap to {self.vehicle!r} {self.gap:.1f} m {op} {self.required:.1f} m "
            f"required ({self.binding})"
        )


@dataclasses.dataclass(frozen=True, slots=True)
class GapReport:
    """Lead and lag gaps of one lane, and the vehicles alongside the ego in it."""

    lane: int
    lead: GapCheck
    lag: GapCheck
    alongside: tuple[str, ...]  # ids of vehicles overlapping the ego longitudinally in the lane

    @property
    def ok(self) -> bool:
        """Both gaps acceptable and nobody alongside."""
        return not self.alongside and self.lead.ok and self.lag.ok

    def describe(self) -> str:
        """Why the lane is (not) acceptable, naming the failing gap first."""
        if self.alongside:
            return f"lane {self.lane}: {', '.join(map(repr, self.alongside))} alongside the ego"
        if not self.lag.ok:
            return f"lane {self.lane}: {self.lag.describe()}"
        if not self.lead.ok:
            return f"lane {self.lane}: {self.lead.describe()}"
        return f"lane {self.lane}: {self.lead.describe()}; {self.lag.describe()}"


_new_check, _new_report = builder(GapCheck), builder(GapReport)  # a few every step


def rss_distance(v_rear: float, v_front: float, params: PlannerParams) -> float:
    """[m] RSS safe longitudinal distance (Shalev-Shwartz et al. 2017, Definition 1).

    The rear car accelerates at ``rss_a_accel`` for its response time ``rss_rho``, then brakes at
    ``rss_b_min``; the front car brakes at ``rss_b_max``; the rear car must still stop behind it.
    """
    rho, a = params.rss_rho, params.rss_a_accel
    v_resp = v_rear + rho * a
    d = v_rear * rho + 0.5 * a * rho * rho + v_resp * v_resp / (2 * params.rss_b_min)
    d -= v_front * v_front / (2 * params.rss_b_max)
    return max(d, 0.0)


def required_gap(
    v_rear: float, v_front: float, params: PlannerParams, lag: bool, v_ego: float | None = None
) -> tuple[float, str]:
    """[m] the smallest acceptable gap between a rear and a front vehicle, and the binding rule.

    Parameters
    ----------
    v_rear, v_front
        [m/s] speeds of the vehicle behind and of the vehicle ahead.
    params
        ``safety_distance``, ``min_time_gap``, ``min_ttc``, ``lag_decel``, ``lag_reaction`` and,
        with ``gap_model = "rss"``, the RSS parameters.
    lag
        True when the rear vehicle is a lag vehicle of the ego's target lane (the ego is in front):
        the UN R79 rule applies to it.
    v_ego
        [m/s] the ego's speed for the UN R79 rule (default ``v_front``).
    """
    # the largest of the rules, the first one named on a tie (as max() over them in this order)
    closing = max(v_rear - v_front, 0.0)
    d_s = params.safety_distance
    need, rule = d_s, "distance"
    time_gap = d_s + params.min_time_gap * v_rear
    if time_gap > need:
        need, rule = time_gap, "time gap"
    ttc = d_s + params.min_ttc * closing
    if ttc > need:
        need, rule = ttc, "ttc"
    if lag:
        ve = v_front if v_ego is None else v_ego
        dv = max(v_rear - ve, 0.0)
        r79 = dv * params.lag_reaction + dv * dv / (2 * params.lag_decel) + ve * params.min_time_gap
        if r79 > need:
            need, rule = r79, "UN R79"
    if params.gap_model == "rss":
        rss = rss_distance(v_rear, v_front, params)
        if rss > need:
            need, rule = rss, "RSS"
    return need, rule


def lead_check(ego: EgoState, lead: VehicleState | None, params: PlannerParams) -> GapCheck:
    """The gap from the ego's front to ``lead``'s rear against :func:`required_gap`."""
    if lead is None:
        return _new_check("lead", "", math.inf, 0.0, "none")
    req, rule = required_gap(ego.speed, lead.speed, params, lag=False)
    return _new_check("lead", lead.id, lead.rear - ego.x, req, rule)


def lag_check(ego: EgoState, lag: VehicleState | None, params: PlannerParams) -> GapCheck:
    """The gap from ``lag``'s front to the ego's rear against :func:`required_gap`."""
    if lag is None:
        return _new_check("lag", "", math.inf, 0.0, "none")
    req, rule = required_gap(lag.speed, ego.speed, params, lag=True, v_ego=ego.speed)
    return _new_check("lag", lag.id, ego.rear - lag.x, req, rule)


#: [m/s] an ego ending at most this much faster than its new lead counts as matching its speed
#: (car following absorbs it without braking noticeably; it also keeps the rule continuous in
#: the lead's measured speed, which varies by a few cm/s from step to step)
CLOSING_TOL = 0.5


def end_lead_gap(v_end: float, v_lead: float, params: PlannerParams) -> tuple[float, str]:
    """[m] the gap required to the destination lane's lead when a change ends, and its rule.

    At the end the ego hands over to car following behind that lead, so the start rules of
    :func:`required_gap` hold for the end speeds. An ego that ends faster than its lead (by more
    than ``CLOSING_TOL``) must moreover end beyond the ``desire_headway`` (3 s: the Highway
    Capacity Manual's follower), so that it is not yet following and car following can shed the
    closing speed gently; otherwise (e.g. IDM, whose desired gap grows with the closing speed) it
    brakes hard at once.
    """
    req, rule = required_gap(v_end, v_lead, params, lag=False)
    if v_end > v_lead + CLOSING_TOL and params.desire_headway * v_end > req:
        return params.desire_headway * v_end, "faster than the lead: headway"
    return req, rule


def braking_to_avoid(gap: float, v_rear: float, v_front: float, a_front: float = 0.0) -> float:
    """[m/s^2] the constant deceleration (>= 0) a rear vehicle needs from now on to never touch
    the vehicle ahead of it; ``inf`` when the bodies already touch (``gap <= 0``).

    Kinematics: both vehicles move along one line; the rear one brakes at once at a constant
    deceleration b until it stops (no reaction time, no jerk: the least any braking needs); the
    front one keeps its acceleration ``a_front`` (a value > 0 is taken as 0, so a leader that
    accelerates is not counted on), stopping at zero speed. With the closing speed
    ``w = v_rear - v_front`` and the front's deceleration ``d = -a_front >= 0``, contact is avoided
    iff both hold:

    - at the instant the speeds match, if that comes while the front still moves, the gap
      ``gap - w^2 / (2 (b - d))`` is >= 0, i.e. ``b >= d + w^2 / (2 gap)`` (w > 0);
    - the rear stops behind the front's stopping point:
      ``v_rear^2 / (2 b) <= gap + v_front^2 / (2 d)`` (only where d > 0).

    Parameters
    ----------
    gap
        [m] bumper to bumper.
    v_rear, v_front
        [m/s] speeds (>= 0).
    a_front
        [m/s^2] the front vehicle's acceleration (< 0: braking).
    """
    if gap <= 0.0:
        return math.inf
    w = v_rear - v_front
    d = max(-a_front, 0.0)
    need = 0.0
    if w > 0.0:
        b1 = d + w * w / (2.0 * gap)
        # the speeds match at t = w / (b1 - d) = 2 gap / w; the front is still moving then?
        if d == 0.0 or v_front - d * (2.0 * gap / w) >= 0.0:
            need = b1
    if d > 0.0:
        need = max(need, v_rear * v_rear / (2.0 * (gap + v_front * v_front / (2.0 * d))))
    return need


def check_lane(observation: Observation, lane: int, params: PlannerParams) -> GapReport:
    """Gap acceptance of ``lane`` for a change into it now (lead and lag within sensing range).

    Used for the change out (the passing lane) and for the change back (the home lane, where B is
    normally the lag vehicle).
    """
    ego = observation.ego
    near = lane_neighbours(ego, observation.neighbours, lane, params.sensing_range)
    return _new_report(
        lane,
        lead_check(ego, near.lead, params),
        lag_check(ego, near.lag, params),
        tuple([v.id for v in near.alongside]),
    )


__all__ = [
    "CLOSING_TOL",
    "GapCheck",
    "GapReport",
    "braking_to_avoid",
    "check_lane",
    "end_lead_gap",
    "lag_check",
    "lead_check",
    "required_gap",
    "rss_distance",
]
