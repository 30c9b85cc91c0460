"""Parameters of the trajectory generator and of the behaviour planner (the ``[planner]`` table).

Every threshold is declared once here with its default, its allowed range and its source; the
runner's scenario validator reads these declarations.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .fields import param, validate

FloatArray = NDArray[np.float64]

#: the comfort limits of :class:`Limits` (checked only if ``PlannerParams.comfort``; an abort
#: may relax them: ``Decision.relaxed``)
COMFORT_LIMITS = frozenset({"lat_acc_max", "lat_jerk_max", "lon_jerk_max"})


#: [rad] the default bound of the path's heading, atan(|y'| / x'), of every trajectory the
#: planner adopts (35 degrees; docs/planner.md, rule 9): a change at x' >= 2.5 m/s
#: (candidates.MIN_CHANGE_SPEED) within the comfort limits stays below about 31 degrees, a
#: slow-down that keeps y(t) while x' falls to a crawl would turn the body across the road
MAX_HEADING = 0.6108652381980153

#: The limits of a trajectory, each declared once: ``name: (default, doc, bounds)``. Both
#: :class:`Limits` (a trajectory's check) and :class:`PlannerParams` (the ``[planner]`` table)
#: take their fields from here, so the two cannot disagree on a default or a range.
_LIMITS: dict[str, tuple[float, str, dict[str, Any]]] = {
    "a_max": (2.0, "[m/s^2] bound of f_a (paper)", {"lo": 0.0, "hi": 10.0, "lo_open": True}),
    "a_min": (-3.0, "[m/s^2] bound of x'' (paper)", {"lo": -10.0, "hi": 0.0, "hi_open": True}),
    "lat_acc_max": (1.0, "[m/s^2] |y''| bound (UN R79)", {"lo": 0.0, "hi": 10.0, "lo_open": True}),
    "lat_jerk_max": (
        5.0,
        "[m/s^3] |y'''| bound (UN R79)",
        {"lo": 0.0, "hi": 50.0, "lo_open": True},
    ),
    "lon_jerk_max": (5.0, "[m/s^3] |x'''| bound", {"lo": 0.0, "hi": 50.0, "lo_open": True}),
}


def _limit(name: str) -> Any:
    """A new dataclass field for limit ``name`` from its one declaration in ``_LIMITS``; a
    comfort limit also accepts ``None``, where the field's type allows it (it is then off)."""
    default, doc, bounds = _LIMITS[name]
    return param(default, doc, optional=name in COMFORT_LIMITS, **bounds)


@dataclasses.dataclass(frozen=True, slots=True)
class Limits:
    """Dynamic and comfort limits a trajectory must respect.

    The paper's limits are ``a_min <= x''`` and ``f_a <= a_max`` (section III-D). The comfort
    limits default to UN Regulation No. 79 (automated lane change, ACSF category C): lateral
    acceleration at most 1 m/s^2 and lateral jerk at most 5 m/s^3 (moving average over 0.5 s in the
    regulation; here taken pointwise, which is stricter), and the longitudinal jerk to the same
    5 m/s^3. ``None`` switches a comfort limit off. Defaults and ranges are those of the
    ``[planner]`` table (:class:`PlannerParams`): both come from one declaration.
    """

    a_max: float = _limit("a_max")
    a_min: float = _limit("a_min")
    lat_acc_max: float | None = _limit("lat_acc_max")
    lat_jerk_max: float | None = _limit("lat_jerk_max")
    lon_jerk_max: float | None = _limit("lon_jerk_max")
    min_speed: float = param(
        0.0, "[m/s] x' must stay above this (paper: forward motion)", lo=0.0, hi=100.0
    )
    max_heading: float | None = param(
        None,
        "[rad] the path's heading atan(|y'| / x') must stay below this (a car moves sideways "
        "only by moving forward); None: unchecked (the planner's limits set it: "
        "PlannerParams.max_heading)",
        lo=0.0,
        hi=1.5,
        lo_open=True,
        optional=True,
    )

    def __post_init__(self) -> None:
        validate(self, "limits.")


@dataclasses.dataclass(frozen=True, slots=True)
class PlannerParams:
    """The ``[planner]`` table: trajectory generator and behaviour planner settings.

    Defaults and their sources:

    - ``a6``, ``safety_distance``, ``a_max``, ``a_min``: the paper (section III).
    - ``lat_acc_max`` and ``lat_jerk_max``: UN Regulation No. 79, 5.6.4.2.3 (lateral acceleration of
      an automated lane change at most 1 m/s^2, lateral jerk at most 5 m/s^3). The regulation
      averages the jerk over 0.5 s; the planner bounds it pointwise, which is stricter.
    - ``lon_jerk_max``: no regulation bounds the longitudinal jerk of a lane change; 5 m/s^3 is set
      equal to the lateral bound.
    - ``lag_decel``, ``lag_reaction``, ``min_time_gap``: UN R79, 5.6.4.7 (the "critical situation"
      test: an approaching vehicle in the target lane must not have to brake harder than 3 m/s^2,
      0.4 s after the lane change starts, to keep a 1 s time gap).
    - ``min_ttc``: 3 s, a common threshold for an uncomfortable approach (TTC below 1.5 s is
      generally taken as critical).
    - ``t_min``, ``t_max``: measured highway lane changes last about 3 to 8 s; eq. 9 answers outside
      [t_min, t_max] are replaced by the fallback.
    - ``rss_rho``, ``rss_a_accel``, ``rss_b_min``, ``rss_b_max`` (``gap_model = "rss"``): the safe
      longitudinal distance of Shalev-Shwartz, Shammah and Shashua, "On a Formal Model of Safe and
      Scalable Self-driving Cars", arXiv:1708.06374 (2017), Definition 1. The paper fixes the form,
      not the values; the defaults (0.5 s, 2 m/s^2 = the paper's a_max, 4 and 8 m/s^2) are of the
      order used in RSS evaluations, an assumption of this project, not a regulation.
    - ``a_emergency``: -8 m/s^2, about the full braking of a passenger car on dry asphalt
      (0.8 g; SUMO's own emergency deceleration of a passenger car is 9 m/s^2); used only where
      no trajectory within ``a_min`` avoids contact, and named and counted when it is.
    - ``desire_headway``: a vehicle within a 3 s time headway counts as following (the Highway
      Capacity Manual's definition of a follower on two-lane highways); a slower B that close makes
      the ego want to overtake. ``speed_gain_min`` (1 m/s) keeps it from overtaking a B that is
      barely slower than v_t: an engineering choice, like MOBIL's switching threshold.
    - ``follow_time_gap``, ``follow_decel`` (the longitudinal controller outside a lane change,
      :mod:`lcplanner.longitudinal`): the time gap T and the comfortable deceleration b of the
      Intelligent Driver Model (Treiber, Hennecke and Helbing 2000). T = 1 s is the IDM's highway
      value (Treiber and Kesting 2013), the time gap UN R79 asks to keep (``min_time_gap``) and
      the one SUMO's IDM drove the ego with before the planner took over; b = 2 m/s^2 is of the
      order of the IDM's 1.5 to 2 m/s^2 and two thirds of the paper's a_min.
    - ``t_step``, ``check_dt``, ``lateral_margin``, ``prediction``, ``retry_interval``,
      ``clearance_buffer``, ``abort_t_min``: engineering choices of this project, each explained
      in its field; none comes from the paper, which checks one trajectory of a fixed scenario.
    - ``failsafe_decel``, ``failsafe_lat_speed`` (:mod:`lcplanner.failsafe`, the invariant of
      Pek and Althoff 2020): how others may behave, for the check that a trajectory leaves the
      ego a way to stop clear. 8 m/s^2 is ``a_emergency``'s full braking of a passenger car
      (a vehicle ahead may brake as hard as the ego can); 1 m/s is of the order of a lane
      change's peak lateral speed (UN R157's cut-in tests go from 0.5 to 1.5 m/s).
    - ``a6_span``, ``cost_w_acc``, ``cost_w_time`` (``mode = "optimal"``): the paper's future work
      (optimising a6 and T) made concrete; see docs/planner.md for the cost.
    """

    lon_order: int = param(6, "order of x(t): 4, 5 or 6", choices=(4, 5, 6))
    lat_order: int = param(5, "order of y(t): 5 or 7", choices=(5, 7))
    behaviour: str = param(
        "overtake",
        "'overtake': change out, pass B, change back; 'change': one lane change, no return",
        choices=("overtake", "change"),
    )
    mode: str = param(
        "paper",
        "'paper': eq. 9's T, a6 as given (the feasible a6 nearest it); 'optimal': min J over T and "
        "the free parameter; 'min_time': the shortest feasible T, the free parameter (a6, d) "
        "chosen for it",
        choices=("paper", "optimal", "min_time"),
    )
    a6: float = param(0.01, "[m/s^6] the sextic's free coefficient (paper: 0.01)", lo=-0.1, hi=0.1)
    safety_distance: float = param(
        3.0, "[m] D_s of eq. 9 and the margin around neighbours", lo=0.0, hi=50.0
    )
    a_max: float = _limit("a_max")
    a_min: float = _limit("a_min")
    a_emergency: float = param(
        -8.0,
        "[m/s^2] hardest braking the planner may command (< a_min), only when no trajectory "
        "within a_min avoids contact",
        lo=-20.0,
        hi=0.0,
        hi_open=True,
    )
    comfort: bool = param(True, "check the comfort limits below", choices=(True, False))
    lat_acc_max: float = _limit("lat_acc_max")
    lat_jerk_max: float = _limit("lat_jerk_max")
    lon_jerk_max: float = _limit("lon_jerk_max")
    t_min: float = param(3.0, "[s] shortest lane-change duration", lo=0.5, hi=30.0)
    t_max: float = param(10.0, "[s] longest lane-change duration", lo=0.5, hi=30.0)
    min_time_gap: float = param(
        1.0, "[s] time gap kept to target-lane vehicles (UN R79)", lo=0.0, hi=5.0
    )
    min_ttc: float = param(3.0, "[s] smallest accepted time to collision", lo=0.0, hi=20.0)
    lag_decel: float = param(
        3.0, "[m/s^2] braking a lag vehicle may need (UN R79)", lo=0.5, hi=10.0
    )
    lag_reaction: float = param(0.4, "[s] lag vehicle's reaction time (UN R79)", lo=0.0, hi=3.0)
    gap_model: str = param(
        "ttc", "'ttc': time gap and TTC; 'rss': RSS safe distance too", choices=("ttc", "rss")
    )
    sensing_range: float = param(
        150.0, "[m] neighbours farther than this are not seen", lo=10.0, hi=1000.0
    )
    rss_rho: float = param(0.5, "[s] RSS response time rho (Shalev-Shwartz 2017)", lo=0.0, hi=3.0)
    rss_a_accel: float = param(
        2.0, "[m/s^2] RSS: rear car's worst acceleration during rho", lo=0.0, hi=10.0
    )
    rss_b_min: float = param(4.0, "[m/s^2] RSS: rear car's guaranteed braking", lo=0.5, hi=15.0)
    rss_b_max: float = param(8.0, "[m/s^2] RSS: front car's hardest braking", lo=0.5, hi=15.0)
    desire_headway: float = param(
        3.0, "[s] a slower B within this time headway is worth overtaking (HCM)", lo=0.0, hi=20.0
    )
    follow_time_gap: float = param(
        1.0, "[s] time gap kept behind a leader outside a lane change (IDM's T)", lo=0.1, hi=5.0
    )
    follow_decel: float = param(
        2.0,
        "[m/s^2] comfortable deceleration of the following controller (IDM's b)",
        lo=0.1,
        hi=10.0,
    )
    speed_gain_min: float = param(
        1.0, "[m/s] B must be slower than v_t by at least this", lo=0.0, hi=20.0
    )
    t_step: float = param(
        0.25, "[s] step of the T grid searched by the fallback and the optimiser", lo=0.05, hi=2.0
    )
    check_dt: float = param(
        0.1, "[s] sampling step of the collision check (2 simulation steps)", lo=0.01, hi=0.5
    )
    lateral_margin: float = param(
        0.3,
        "[m] each side of a neighbour's safety-critical area (leaves vehicles passing in adjacent "
        "3.6 m lanes 1.2 m apart)",
        lo=0.0,
        hi=1.5,
    )
    prediction: str = param(
        "cv",
        "neighbours' predicted motion: 'cv' constant speed, 'ca' constant acceleration stopped "
        "at zero speed",
        choices=("cv", "ca"),
    )
    retry_interval: float = param(
        0.5,
        "[s] after a refused trajectory or an abort, wait this long before building another",
        lo=0.0,
        hi=10.0,
    )
    clearance_buffer: float = param(
        0.5,
        "[m] a new trajectory must keep this clear of every safety-critical area; the re-check "
        "while acting aborts only below 0 (hysteresis against flapping)",
        lo=0.0,
        hi=10.0,
    )
    max_heading: float = param(
        MAX_HEADING,
        "[rad] no trajectory the planner adopts (change, abort, slow-down, emergency braking) "
        "turns its path beyond this heading, atan(|y'| / x')",
        lo=0.05,
        hi=1.5,
    )
    abort_t_min: float = param(
        2.0, "[s] shortest duration of an abort back to the lane centre", lo=0.5, hi=30.0
    )
    failsafe_decel: float = param(
        8.0,
        "[m/s^2] the fail-safe check's bound: a vehicle ahead may brake this hard (or harder "
        "where it already does), to a stop",
        lo=0.0,
        hi=20.0,
        lo_open=True,
    )
    failsafe_lat_speed: float = param(
        1.0,
        "[m/s] the fail-safe check's bound: a vehicle moving sideways towards the ego's lanes "
        "does so at least this fast (or faster where it already does)",
        lo=0.0,
        hi=5.0,
        lo_open=True,
    )
    a6_span: float = param(
        0.01, "[m/s^6] 'optimal' searches a6 in [-a6_span, a6_span]", lo=0.0, hi=0.1
    )
    cost_w_acc: float = param(
        1.0, "[1/s^2] 'optimal': weight of the acceleration integral against jerk's", lo=0.0, hi=1e3
    )
    cost_w_time: float = param(1.0, "[m^2/s^6] 'optimal': weight of the duration T", lo=0.0, hi=1e3)

    def __post_init__(self) -> None:
        validate(self, "planner.")
        if self.t_min > self.t_max:
            raise ValueError(
                f"planner.t_min = {self.t_min!r}: must be <= planner.t_max = {self.t_max!r}"
            )
        if not self.a_emergency < self.a_min:
            raise ValueError(
                f"planner.a_emergency = {self.a_emergency!r}: must be < planner.a_min = "
                f"{self.a_min!r}"
            )

    def t_grid(self, t_lo: float) -> FloatArray:
        """[s] the durations searched: ``t_lo, t_lo + t_step, ...`` up to ``t_max`` (empty if
        ``t_lo > t_max``). Every search and replan takes its T from here."""
        grid = np.arange(t_lo, self.t_max + 0.5 * self.t_step, self.t_step)
        return grid[grid <= self.t_max + 1e-9]

    @property
    def limits(self) -> Limits:
        """The dynamic (and, if ``comfort``, comfort) limits of a trajectory."""
        return Limits(
            a_max=self.a_max,
            a_min=self.a_min,
            lat_acc_max=self.lat_acc_max if self.comfort else None,
            lat_jerk_max=self.lat_jerk_max if self.comfort else None,
            lon_jerk_max=self.lon_jerk_max if self.comfort else None,
            max_heading=self.max_heading,
        )
