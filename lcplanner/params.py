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

    The paper's limits are ``a_min <= x'' `` and ``f_a <= a_max`` (section III-D). The comfort limits
    default to UN Regulation No. 79 (automated lane change, ACSF category C): lateral acceleration at
    most 1 m/s^2 and lateral jerk at most 5 m/s^3 (moving average over 0.5 s in the regulation; here
    taken pointwise, which is stricter). ``None`` switches a comfort limit off.
    """

    a_max: float = param(2.0, "[m/s^2] upper bound of x'' and of f_a (paper)", lo=0.0, hi=20.0,
                         lo_open=True)
    a_min: float = param(-3.0, "[m/s^2] lower bound of x'' (paper)", lo=-20.0, hi=0.0,
                         hi_open=True)
    lat_acc_max: float | None = param(1.0, "[m/s^2] |y''| bound (UN R79 5.6.4.2.3)", lo=0.0,
                                      hi=20.0, lo_open=True)
    lat_jerk_max: float | None = param(5.0, "[m/s^3] |y'''| bound (UN R79 5.6.4.2.3)", lo=0.0,
                                       hi=100.0, lo_open=True)
    lon_jerk_max: float | None = param(None, "[m/s^3] |x'''| bound (off by default)", lo=0.0,
                                       hi=100.0, lo_open=True)
    min_speed: float = param(0.0, "[m/s] x' must stay above this (paper: forward motion)",
                             lo=0.0, hi=100.0)

    def __post_init__(self) -> None:
        validate(self, "limits.")
