"""The free parameter of a candidate change (the quintic's d, the sextic's a6), chosen as the mode
says within the interval that meets every limit (:mod:`lcplanner.freedom`), and for eq. 9's
trajectory (docs/planner.md, rules 3 and 4).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from . import freedom
from .change_cost import _cost_argmin
from .change_ends import _end_gap_bounds, eq10_distance
from .observation import EgoState, Freedom, VehicleState
from .params import Limits, PlannerParams

FloatArray = NDArray[np.float64]


@dataclasses.dataclass(frozen=True, slots=True)
class _FreeChoice:
    """The free parameter of each candidate of one end speed (lcplanner.freedom's family):
    x = x4 + u b; u is a6 (sextic) or d - d10 (quintic), in [lo, hi] (every limit and, for the
    quintic, the end gaps), ``pref`` the value the mode prefers, ``how`` the mode's rule."""

    x4: FloatArray
    b: FloatArray
    u: FloatArray
    lo: FloatArray
    hi: FloatArray
    pref: FloatArray
    how: Freedom
    lon: FloatArray  # (k, W) x4 + u b
    d: FloatArray  # [m] x(T)
    d10: FloatArray  # [m] eq. 10's distance
    lo0: FloatArray  # the interval exact for the samples ([lo, hi] keeps the limits between too)
    hi0: FloatArray

    def fields(self, i: int, u: float | None = None) -> dict:
        """The :class:`Decision` fields saying how candidate ``i``'s free parameter was chosen
        (none for the quartic); ``u`` given: it was moved there for clearance."""
        if not self.b[i].any():
            return {}
        sextic = bool(self.b[i, 6])
        off = 0.0 if sextic else float(self.d10[i])
        feasible = None  # reported: the interval meeting every limit at the check's samples
        if self.lo0[i] <= self.hi0[i]:
            feasible = (float(self.lo0[i]) + off, float(self.hi0[i]) + off)
        how = self.how
        if u is not None:
            how = Freedom.MAX_CLEARANCE
        elif how is not Freedom.AS_GIVEN and not self.lo[i] <= self.hi[i]:
            how = Freedom.AS_GIVEN  # met only at the samples: the mode's rule had nothing to pick
        elif how is Freedom.AS_GIVEN and abs(self.u[i] - self.pref[i]) > 1e-12 * max(
            abs(self.pref[i]), 1e-9
        ):
            how = Freedom.NEAREST_GIVEN
        return {"freedom": how, "given": float(self.pref[i]) + off, "feasible": feasible}


def _free_choice(
    params: PlannerParams,
    ego: EgoState,
    vt: float,
    T: FloatArray,
    w: float,
    lead: VehicleState | None,
    lag: VehicleState | None,
    limits: Limits,
) -> _FreeChoice:
    """The free parameter of each candidate at end speed ``vt`` chosen as ``params.mode`` says,
    within the interval meeting every limit (and, for the quintic's d, the end gaps).

    'paper': the sextic's a6 nearest ``params.a6`` at the durations where the given a6 or
    a6 = 0 meets the limits (the paper's method finds T; a6 does not shorten it), the quintic's
    d nearest eq. 10's within the limits and the end gaps;
    'optimal': the minimiser of J (a quadratic in the parameter, exact), clipped to the
    interval (and, for a6, to ``a6_span``); 'min_time': the f_a minimax at the shortest T with a
    non-empty interval (the mid-interval value at the others, which serve only if it collides).
    The quartic (only in min_time mode) has b = 0: its "interval" is everything or nothing.
    """
    order = params.lon_order
    vi = ego.speed
    x4, b, y = freedom.family(6 if order == 4 else order, vi, vt, T, w, params.lat_order)
    if order == 4:
        b = np.zeros_like(b)
    feasible = freedom.feasible_interval(x4, b, y, T, limits, params.check_dt)
    (lo0, hi0), (lo, hi) = feasible, feasible.between()
    d10 = eq10_distance(T, vi, vt)
    if order == 5:  # the end gaps bound d: lead.rear + v T - (x + d) >= need, and the lag's
        g_lo, g_hi = _end_gap_bounds(ego, lead, lag, vt, T, params)
        lo, hi = np.maximum(lo, g_lo - d10), np.minimum(hi, g_hi - d10)
        lo0, hi0 = np.maximum(lo0, g_lo - d10), np.minimum(hi0, g_hi - d10)
    has = lo <= hi
    if params.mode == "optimal":
        pref = _cost_argmin(x4, b, y, T, params)
        if order == 6:
            lo, hi = np.maximum(lo, -params.a6_span), np.minimum(hi, params.a6_span)
            lo0, hi0 = np.maximum(lo0, -params.a6_span), np.minimum(hi0, params.a6_span)
            has = lo <= hi
        how = Freedom.MIN_COST
    elif params.mode == "min_time":
        with np.errstate(invalid="ignore"):  # inf + -inf where the interval is empty
            mid = 0.5 * (lo + hi)
        pref = np.where(has & np.isfinite(mid), mid, 0.0)
        first = np.flatnonzero(has)[:1]
        how = Freedom.MINIMAX_FA
        if first.size and order != 4:
            i = first
            lo_o, hi_o = freedom.feasible_interval(
                x4[i], b[i], y[i], T[i], limits, params.check_dt, fa=False
            ).between()
            u_mm, _ = freedom.minimax_fa(x4[i], b[i], y[i], T[i], np.maximum(lo_o, lo[i]),
                                         np.minimum(hi_o, hi[i]), params.check_dt)  # fmt: skip
            pref = pref.copy()
            pref[i] = u_mm
    else:
        pref = np.full(T.shape, params.a6 if order == 6 else 0.0)
        how = Freedom.AS_GIVEN
    # the preferred value where the check accepts it, else the nearest value that keeps every
    # limit between the samples too (at the interval's end)
    inside = (lo0 <= pref) & (pref <= hi0)
    near = np.clip(pref, lo, np.maximum(lo, hi))
    u = np.where(inside, pref, np.where(has, near, pref))
    if params.mode == "paper" and order == 6:
        # T as the paper's method finds it: a duration counts where the given a6 or a6 = 0 (the
        # quartic) meets the limits, as before; a6 then shapes the path at that T, nearest the
        # given one (shortening T is min_time's). a6 = 0 stays where it is nearer than the
        # interval kept between the samples
        zero_ok = (lo0 <= 0.0) & (0.0 <= hi0)
        nearer = has & (np.abs(near - pref) < np.abs(pref))
        u = np.where(inside, pref, np.where(zero_ok, np.where(nearer, near, 0.0), pref))
    lon = x4 + u[:, None] * b
    d = d10 + (u if order == 5 else 0.0)
    return _FreeChoice(x4, b, u, lo, hi, pref, how, lon, d, d10, lo0, hi0)


def _paper_a6(
    params: PlannerParams, vi: float, vt: float, T: float, w: float, limits: Limits
) -> tuple[float, Freedom | None, tuple[float, float] | None]:
    """The a6 of eq. 9's trajectory, how it was chosen and the feasible interval: the given one
    if it meets every limit, else the feasible a6 nearest it (the given one where none is: the
    check then names the breach)."""
    if params.lon_order != 6:
        return params.a6, None, None
    x4, b, y = freedom.family(6, vi, vt, np.array([T]), w, params.lat_order)
    at_t = freedom.feasible_interval(x4, b, y, np.array([T]), limits, params.check_dt)
    (lo0, hi0), (lo, hi) = at_t, at_t.between()
    if not lo[0] <= hi[0]:
        return params.a6, Freedom.AS_GIVEN, None
    feasible = (float(lo[0]), float(hi[0]))
    if lo0[0] <= params.a6 <= hi0[0]:
        return params.a6, Freedom.AS_GIVEN, feasible
    return float(np.clip(params.a6, lo[0], hi[0])), Freedom.NEAREST_GIVEN, feasible
