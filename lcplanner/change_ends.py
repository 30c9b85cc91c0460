"""Where a lane change ends: eq. 10's distance, and whether the destination lane's gaps still hold
then (docs/planner.md, rule 3), for a batch of candidates.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .observation import EgoState, VehicleState
from .params import PlannerParams
from .safety import end_lead_gap, required_gap

FloatArray = NDArray[np.float64]


def eq10_distance(T: FloatArray, vi: float, vt: float) -> FloatArray:
    """[m] eq. 10's distance x(T) of a change from ``vi`` to ``vt`` [m/s] in ``T`` [s]: the
    quartic's and the sextic's (whatever a6), the quintic's at d = d10."""
    return T * (vi + vt) / 2


def _end_gap_bounds(
    ego: EgoState,
    lead: VehicleState | None,
    lag: VehicleState | None,
    v_end: float,
    T: FloatArray,
    params: PlannerParams,
) -> tuple[FloatArray, FloatArray]:
    """[m] the distances d (k,) at which :func:`end_gaps` holds: lo <= d <= hi."""
    hi = np.full(T.shape, np.inf)
    lo = np.full(T.shape, -np.inf)
    ahead, behind = _at_the_end(lead, lag, v_end, T, params)
    if ahead is not None:
        hi = ahead[0] - ego.x - ahead[1]
    if behind is not None:
        lo = behind[0] - ego.rear + behind[1]
    return lo, hi


def _at_the_end(
    lead: VehicleState | None,
    lag: VehicleState | None,
    v_end: float,
    T: FloatArray,
    params: PlannerParams,
) -> tuple[tuple[FloatArray, float, str] | None, tuple[FloatArray, float, str] | None]:
    """The destination lane's lead and lag when each candidate ends, predicted at constant
    speed: ``(lead's rear [m] (k,), the gap it needs [m], the rule)`` (the gap from
    :func:`~lcplanner.safety.end_lead_gap`), and the same with the lag's front (the gap from
    :func:`~lcplanner.safety.required_gap` at the end speeds); ``None`` where there is none."""
    ahead = behind = None
    if lead is not None:
        need, rule = end_lead_gap(v_end, lead.speed, params)
        ahead = (lead.rear + lead.speed * T, need, rule)
    if lag is not None:
        need, rule = required_gap(lag.speed, v_end, params, lag=True, v_ego=v_end)
        behind = (lag.x + lag.speed * T, need, rule)
    return ahead, behind


def end_gaps(
    ego: EgoState,
    lead: VehicleState | None,
    lag: VehicleState | None,
    v_end: float,
    T: FloatArray,
    d: FloatArray,
    params: PlannerParams,
) -> tuple[NDArray[np.bool_], str]:
    """Do the destination lane's gaps still hold when each candidate ends? ``(k,)`` and a note.

    The neighbours are predicted at constant speed; the ego is at ``x + d`` at ``v_end``. The lead
    gap must meet :func:`~lcplanner.safety.end_lead_gap`, the lag gap
    :func:`~lcplanner.safety.required_gap` at the end speeds.

    Parameters
    ----------
    ego
        The ego now.
    lead, lag
        The destination lane's lead and lag (``None``: no such vehicle).
    v_end
        [m/s] the candidates' end speed.
    T, d
        [s] and [m], ``(k,)``: each candidate's duration and distance x(T).
    params
        The ``[planner]`` table.

    Returns
    -------
    tuple
        ``(k,)`` booleans (both gaps hold) and, when none holds, why, in words.
    """
    ok = np.ones(T.shape, bool)
    note = ""
    ahead, behind = _at_the_end(lead, lag, v_end, T, params)
    if lead is not None and ahead is not None:
        rear, need, rule = ahead
        gap = rear - (ego.x + d)
        ok &= gap >= need
        if not ok.any():
            note = f"ends {gap.max():.1f} m behind {lead.id!r}, {need:.1f} m required ({rule})"
    if lag is not None and behind is not None:
        front, need, rule = behind
        gap = ego.rear + d - front
        lag_ok = gap >= need
        if not (ok & lag_ok).any() and not note:
            note = f"ends {gap.max():.1f} m ahead of {lag.id!r}, {need:.1f} m required ({rule})"
        ok &= lag_ok
    return ok, note


__all__ = ["end_gaps", "eq10_distance"]
