"""lcplanner: lane-change trajectories of high-order polynomials and a behaviour planner.

Pure planning: NumPy and the standard library only, no simulator, no files.
"""

from .closed_forms import (
    lateral_coeffs,
    lateral_quintic,
    lateral_septic,
    longitudinal_coeffs,
    longitudinal_quartic,
    longitudinal_quintic,
    longitudinal_sextic,
)
from .errors import BoundaryValueError, InfeasibleManeuver
from .params import Limits, PlannerParams
from .polynomial import Polynomial, PolynomialBatch, solve_boundary_value
from .timing import lane_change_distance, lane_change_duration
from .trajectory import (
    CandidateBatch,
    ConstraintReport,
    LaneChangeTrajectory,
    TrajectorySamples,
    Violation,
    evaluate_candidates,
    plan_lane_change,
    replan,
)

__all__ = [
    "BoundaryValueError",
    "CandidateBatch",
    "ConstraintReport",
    "InfeasibleManeuver",
    "LaneChangeTrajectory",
    "Limits",
    "PlannerParams",
    "Polynomial",
    "PolynomialBatch",
    "TrajectorySamples",
    "Violation",
    "evaluate_candidates",
    "lane_change_distance",
    "lane_change_duration",
    "lateral_coeffs",
    "lateral_quintic",
    "lateral_septic",
    "longitudinal_coeffs",
    "longitudinal_quartic",
    "longitudinal_quintic",
    "longitudinal_sextic",
    "plan_lane_change",
    "replan",
    "solve_boundary_value",
]
