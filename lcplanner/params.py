"""Parameters of the trajectory generator and of the behaviour planner (the ``[planner]`` table).

Every threshold is declared once here with its default, its allowed range and its source; the
runner's scenario validator reads these declarations.
"""

from __future__ import annotations

import dataclasses

from .fields import param, validate


@dataclasses.dataclass(frozen=True, slots=True)
class Limits:
    """Dynamic and comfort limits a trajectory must respect.

    The paper's limits are ``a_min <= x''`` and ``f_a <= a_max`` (section III-D). The comfort
    limits default to UN Regulation No. 79 (automated lane change, ACSF category C): lateral
    acceleration at most 1 m/s^2 and lateral jerk at most 5 m/s^3 (moving average over 0.5 s in the
    regulation; here taken pointwise, which is stricter). ``None`` switches a comfort limit off.
    """

    a_max: float = param(
        2.0, "[m/s^2] upper bound of x'' and of f_a (paper)", lo=0.0, hi=20.0, lo_open=True
    )
    a_min: float = param(-3.0, "[m/s^2] lower bound of x'' (paper)", lo=-20.0, hi=0.0, hi_open=True)
    lat_acc_max: float | None = param(
        1.0, "[m/s^2] |y''| bound (UN R79 5.6.4.2.3)", lo=0.0, hi=20.0, lo_open=True
    )
    lat_jerk_max: float | None = param(
        5.0, "[m/s^3] |y'''| bound (UN R79 5.6.4.2.3)", lo=0.0, hi=100.0, lo_open=True
    )
    lon_jerk_max: float | None = param(
        None, "[m/s^3] |x'''| bound (off by default)", lo=0.0, hi=100.0, lo_open=True
    )
    min_speed: float = param(
        0.0, "[m/s] x' must stay above this (paper: forward motion)", lo=0.0, hi=100.0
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
    """

    lon_order: int = param(6, "order of x(t): 4, 5 or 6", choices=(4, 5, 6))
    lat_order: int = param(5, "order of y(t): 5 or 7", choices=(5, 7))
    behaviour: str = param(
        "overtake",
        "'overtake': change out, pass B, change back; 'change': one lane change, no return",
        choices=("overtake", "change"),
    )
    mode: str = param(
        "paper", "'paper': a6 as given; 'optimal': search T and a6", choices=("paper", "optimal")
    )
    a6: float = param(0.01, "[m/s^6] the sextic's free coefficient (paper: 0.01)", lo=-0.1, hi=0.1)
    safety_distance: float = param(
        3.0, "[m] D_s of eq. 9 and the margin around neighbours", lo=0.0, hi=50.0
    )
    a_max: float = param(2.0, "[m/s^2] bound of f_a (paper)", lo=0.0, hi=10.0, lo_open=True)
    a_min: float = param(-3.0, "[m/s^2] bound of x'' (paper)", lo=-10.0, hi=0.0, hi_open=True)
    comfort: bool = param(True, "check the comfort limits below", choices=(True, False))
    lat_acc_max: float = param(1.0, "[m/s^2] |y''| bound (UN R79)", lo=0.0, hi=10.0, lo_open=True)
    lat_jerk_max: float = param(5.0, "[m/s^3] |y'''| bound (UN R79)", lo=0.0, hi=50.0, lo_open=True)
    lon_jerk_max: float = param(5.0, "[m/s^3] |x'''| bound", lo=0.0, hi=50.0, lo_open=True)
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

    def __post_init__(self) -> None:
        validate(self, "planner.")
        if self.t_min > self.t_max:
            raise ValueError(
                f"planner.t_min = {self.t_min!r}: must be <= planner.t_max = {self.t_max!r}"
            )

    @property
    def limits(self) -> Limits:
        """The dynamic (and, if ``comfort``, comfort) limits of a trajectory."""
        return Limits(
            a_max=self.a_max,
            a_min=self.a_min,
            lat_acc_max=self.lat_acc_max if self.comfort else None,
            lat_jerk_max=self.lat_jerk_max if self.comfort else None,
            lon_jerk_max=self.lon_jerk_max if self.comfort else None,
        )
