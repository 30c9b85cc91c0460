"""The change search (docs/planner.md, rules 3 to 5): the trajectory of a lane change, or why none.

eq. 9 first (paper mode), else the T grid (x a6) in one batch per end speed: each candidate's end
gaps (:func:`end_gaps`), its limits (:func:`~lcplanner.batches.evaluate_candidates`), its cost
(optimal mode) and its clearance (:func:`first_clear`). Also the batch helpers the replans share:
sampled ego paths of coefficient rows (:func:`ego_paths`) and the binding constraint's text.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from . import freedom
from .clearance import EPS, EgoPath, Traffic, clear_text, min_clearance, reach_text
from .closed_forms import lat_terms, lon_terms
from .errors import InfeasibleManeuver
from .neighbours import follower, leader
from .observation import (
    Decision,
    DecisionKind,
    EgoState,
    Eq9Failure,
    Freedom,
    Manoeuvre,
    Observation,
    VehicleState,
)
from .params import Limits, PlannerParams
from .polynomial import Polynomial, derivative_matrix, pad_coeffs, values_at, vandermonde
from .safety import end_lead_gap, required_gap
from .timing import lane_change_duration
from .trajectory import CONSTRAINTS, WIDTH, LaneChangeTrajectory, evaluate_candidates
from .tuning import TUNING

FloatArray = NDArray[np.float64]


#: [m/s] below this the polynomial model (x' > 0 throughout) is not used (lcplanner.tuning)
MIN_SPEED = TUNING.min_speed
#: [m/s] x' stays above this throughout a lane change (lcplanner.tuning, docs/planner.md rule
#: 9): a slower polynomial change moves the car sideways more than forward, which no car can do
#: (from 0.5 m/s a change of T = 4.75 s travelled 2.6 m and turned the body by 89 degrees: the
#: third adversarial set's draws 32 and 355)
MIN_CHANGE_SPEED = TUNING.min_change_speed


def change_limits(params: PlannerParams) -> Limits:
    """The limits of a lane change: ``params.limits`` with x' kept above MIN_CHANGE_SPEED,
    or above the limits' own ``min_speed`` where that is higher (never lowered)."""
    floor = max(params.limits.min_speed, MIN_CHANGE_SPEED)
    return dataclasses.replace(params.limits, min_speed=floor)


@dataclasses.dataclass(frozen=True, slots=True)
class Choice:
    """The outcome of a search: a manoeuvre (``None``: none found) and the reason, in words."""

    manoeuvre: Manoeuvre | None
    reason: str
    infeasible: bool = False  # no candidate met the limits (as opposed to: none was safe)
    clearance: float = math.inf  # [m] to the safety-critical areas
    contact: float = math.inf  # [s] first predicted body contact
    # other manoeuvres worth weighing beside it (an abort: the quickest one back)
    others: tuple[Manoeuvre, ...] = ()


_D1 = derivative_matrix(WIDTH, 1)
_D2 = derivative_matrix(WIDTH, 2)
_D3 = derivative_matrix(WIDTH, 3)


def ego_paths(
    lon: FloatArray, lat: FloatArray, T: FloatArray, x0: float, y0: float, dt: float
) -> EgoPath:
    """Sampled ego paths of candidates with coefficient rows ``lon``, ``lat`` (k, W).

    Parameters
    ----------
    lon, lat
        Coefficient rows of x(t) and y(t), ascending powers, padded to ``WIDTH``.
    T
        [s] ``(k,)`` durations; samples beyond a candidate's T are marked invalid.
    x0, y0
        [m] added to x(t) and y(t) (the start of displacement polynomials).
    dt
        [s] sampling step, from 0 to the longest T.
    """
    tau = np.arange(0.0, float(T.max()) + 0.5 * dt, dt)
    p = vandermonde(tau, WIDTH).T  # (W, m)
    return EgoPath(
        tau,
        x0 + lon @ p,
        y0 + lat @ p,
        (lon @ _D1.T) @ p,
        (lat @ _D1.T) @ p,
        tau[None, :] <= T[:, None] + EPS,
    )


@dataclasses.dataclass(frozen=True, slots=True)
class Scene:
    """What candidate paths are checked against: the predicted traffic, the ego now, the lane
    the candidates drive to and the planner's parameters (:func:`min_clearance`'s)."""

    traffic: Traffic
    ego: EgoState
    to_lane: int
    params: PlannerParams

    def clearance(
        self, lon: FloatArray, lat: FloatArray, T: FloatArray
    ) -> tuple[FloatArray, NDArray[np.int_], NDArray[np.int_], EgoPath]:
        """:func:`min_clearance` of the candidate rows (displacements from the ego's position
        now, :func:`ego_paths`): ``(sep, who, when, path)``."""
        path = ego_paths(lon, lat, T, self.ego.x, self.ego.y, self.params.check_dt)
        sep, who, when = min_clearance(path, self.traffic, self.ego, self.to_lane, self.params)
        return sep, who, when, path


def _closed_form_batch(
    params: PlannerParams, vi: float, vt: FloatArray, T: FloatArray, a6: FloatArray, w: float
) -> tuple[FloatArray, FloatArray]:
    """Coefficient rows (k, W) of the paper's polynomials (x''(0) = 0, d from eq. 10)."""
    lon = np.stack(np.broadcast_arrays(*lon_terms(params.lon_order, vi, vt, T, a6, None)), axis=1)
    lat = np.stack(np.broadcast_arrays(*lat_terms(params.lat_order, w + 0.0 * T, T)), axis=1)
    return pad_coeffs(lon, WIDTH), pad_coeffs(lat, WIDTH)


def choose_change(
    obs: Observation,
    params: PlannerParams,
    from_lane: int,
    to_lane: int,
    vt_pref: float,
    lead: VehicleState | None,
    back: bool,
) -> Choice:
    """Rules 3 to 5: the trajectory of a change from ``from_lane`` to ``to_lane``, or why none.

    Parameters
    ----------
    obs
        The observation the change starts from.
    params
        The ``[planner]`` table.
    from_lane, to_lane
        The lanes left and entered.
    vt_pref
        [m/s] the preferred end speed (other end speeds are tried after it).
    lead
        B, the vehicle ahead that eq. 9 closes on (``None``: eq. 9 is undefined).
    back
        A change back (eq. 9 does not apply).
    """
    ego = obs.ego
    vi = ego.speed
    w = obs.road.center(to_lane) - ego.y
    # a car moves sideways only by moving forward: x' above MIN_CHANGE_SPEED bounds the path's
    # curvature and heading (docs/planner.md, rule 9)
    limits = change_limits(params)
    traffic = Traffic.of(obs, params)
    target_lead = leader(obs, to_lane, params)
    speeds = [min(max(vt_pref, MIN_SPEED), 100.0)]
    if target_lead is not None and MIN_SPEED <= target_lead.speed < speeds[0] - 0.5:
        speeds.append(target_lead.speed)
    if all(abs(vi - s) > 0.5 for s in speeds):
        speeds.append(min(vi, 100.0))

    def anchor(traj: LaneChangeTrajectory, decision: Decision) -> Manoeuvre:
        return Manoeuvre(traj, obs.time, ego.x, ego.y, from_lane, to_lane, decision)

    def fallback(why: Eq9Failure, detail: str) -> Decision:
        return Decision(DecisionKind.FALLBACK, eq9=why, detail=detail)

    basis = Decision(DecisionKind.OPTIMAL, detail="min J over T" + _FREEDOM_NAME[params.lon_order])
    if params.mode == "min_time":
        basis = Decision(DecisionKind.MIN_TIME, detail="change back" if back else "")
    elif back:
        basis = fallback(Eq9Failure.NOT_APPLICABLE, "eq. 9 does not apply (no lead to close on)")
    elif lead is None:
        basis = fallback(Eq9Failure.UNDEFINED, "no vehicle B ahead")
    elif params.mode == "paper":
        dr = lead.rear - ego.x
        try:
            t9 = lane_change_duration(dr, params.safety_distance, vi, speeds[0], lead.speed)
        except InfeasibleManeuver as exc:
            t9 = None
            closing = speeds[0] + vi - 2 * lead.speed
            cond = "vt + vi <= 2 vB" if closing <= 0 else "Dr <= Ds"
            basis = fallback(Eq9Failure.INFEASIBLE, f"{cond} ({exc})")
        if t9 is not None and not params.t_min <= t9 <= params.t_max:
            bound = "t_min" if t9 < params.t_min else "t_max"
            op = "<" if t9 < params.t_min else ">"
            lim = params.t_min if t9 < params.t_min else params.t_max
            basis = fallback(Eq9Failure.OUT_OF_RANGE, f"T = {t9:.2f} s {op} {bound} = {lim:g} s")
        elif t9 is not None:
            a6_9, a6_how, a6_feasible = _paper_a6(params, vi, speeds[0], t9, w, limits)
            lon, lat = _closed_form_batch(
                params, vi, np.array([speeds[0]]), np.array([t9]), np.array([a6_9]), w
            )
            traj = LaneChangeTrajectory(Polynomial(lon[0]), Polynomial(lat[0]), t9)
            report = traj.check(limits, dt=params.check_dt)
            lag = follower(obs, to_lane, params)
            d9 = np.array([traj.lon(t9)])
            end_ok, end_note = end_gaps(
                ego, target_lead, lag, speeds[0], np.array([t9]), d9, params
            )
            if not report.ok:
                basis = fallback(Eq9Failure.VIOLATES, f"T = {t9:.2f} s breaks {report}")
            elif not end_ok[0]:
                basis = fallback(Eq9Failure.END_GAP, f"T = {t9:.2f} s {end_note}")
            else:
                scene = Scene(traffic, ego, to_lane, params)
                sep, who, when, path = scene.clearance(lon, lat, np.array([t9]))
                if sep[0] > params.clearance_buffer:
                    d = traj.lon(t9)
                    sextic = params.lon_order == 6
                    used = Decision(
                        DecisionKind.EQ9,
                        a6=a6_9 if sextic else None,
                        d=float(d),
                        end_speed=speeds[0],
                        freedom=a6_how if sextic else None,
                        given=params.a6 if sextic else None,
                        feasible=a6_feasible,
                    )
                    return Choice(
                        anchor(traj, used),
                        f"T = {t9:.2f} s from eq. 9, d = {d:.1f} m from eq. 10, all limits met, "
                        f"{clear_text(float(sep[0]))}",
                        clearance=float(sep[0]),
                    )
                reached = reach_text(traffic, int(who[0]), float(path.tau[when[0]]))
                basis = fallback(Eq9Failure.COLLIDES, f"T = {t9:.2f} s, {reached}")
    return _search(obs, params, traffic, speeds, w, from_lane, to_lane, basis, limits, anchor)


def _search(
    obs: Observation,
    params: PlannerParams,
    traffic: Traffic,
    speeds: list[float],
    w: float,
    from_lane: int,
    to_lane: int,
    basis: Decision,
    limits: Limits,
    anchor: Callable[[LaneChangeTrajectory, Decision], Manoeuvre],
) -> Choice:
    """The search over the T grid for each end speed in turn, one batch per speed.

    The free parameter of the quintic (d) and the sextic (a6) is chosen for each candidate within
    the interval of values meeting every limit (:func:`_free_choice`). The shortest T (paper and
    min_time modes) or the lowest cost J (optimal mode) that is collision-free wins; where every
    feasible one collides, the free parameter is moved to its largest clearance
    (:func:`_clearest`). Later speeds are evaluated only when the earlier ones have no safe
    candidate.
    """
    ego = obs.ego
    T = params.t_grid(params.t_min)
    optimal = params.mode == "optimal"
    notes: list[str] = []
    any_feasible = False
    gap_blocked = False  # some end speed was refused on its end gaps alone
    binding = ""
    lead, lag = leader(obs, to_lane, params), follower(obs, to_lane, params)
    scene = Scene(traffic, ego, to_lane, params)
    n = T.size
    # the coefficients of every end speed in one batch (cheap), and each candidate's distance
    # d = x(T): the end gaps are checked first, so that the costly sampling of the limits is
    # spent only on candidates that can be accepted, and speeds are evaluated one at a time
    lon_all, lat_all = _closed_form_batch(
        params, ego.speed, np.repeat(np.asarray(speeds, float), n), np.tile(T, len(speeds)),
        np.zeros(n * len(speeds)), w,
    )  # fmt: skip
    d_all = values_at(lon_all, np.tile(T, len(speeds)))
    for s_i, vt in enumerate(speeds):
        lon, lat, d = (
            lon_all[s_i * n : (s_i + 1) * n],
            lat_all[s_i * n : (s_i + 1) * n],
            d_all[s_i * n : (s_i + 1) * n],
        )
        free = None
        if params.lon_order == 6:
            # a6 leaves x(T) at eq. 10's distance, so the end gaps do not depend on it: they are
            # checked before its search (every T of an end speed often fails them)
            d = eq10_distance(T, ego.speed, vt)
            end_ok, end_note = end_gaps(ego, lead, lag, vt, T, d, params)
        if params.lon_order != 6 or end_ok.any():
            if params.lon_order != 4 or params.mode == "min_time":
                # the free parameter chosen per candidate from its feasible interval (freedom.py)
                free = _free_choice(params, ego, vt, T, w, lead, lag, limits)
                lon, d = free.lon, free.d
            if params.lon_order != 6:
                end_ok, end_note = end_gaps(ego, lead, lag, vt, T, d, params)
        if not end_ok.any():
            notes.append(f"at end speed {vt:.1f} m/s every T {end_note}")
            gap_blocked = True
            continue
        idx = np.flatnonzero(end_ok)
        batch = evaluate_candidates(lon[idx], lat[idx], T[idx], limits, dt=params.check_dt)
        feasible = np.zeros(n, bool)
        feasible[idx] = batch.feasible
        excess = np.full((n, batch.excess.shape[1]), np.inf)
        excess[idx] = batch.excess
        any_feasible = any_feasible or bool(feasible.any())
        if not feasible.any():
            binding = binding_text(excess, T, idx)
            continue
        ok = np.flatnonzero(feasible)
        if optimal:
            ok = ok[np.argsort(_cost(lon[ok], lat[ok], T[ok], params), kind="stable")]
        # otherwise ok is in grid order: the shortest T first
        i, sep, blocker = first_clear(ok, lon, lat, T, scene)
        chosen = free.fields(i) if free is not None and i is not None else {}
        if i is None and free is not None and params.lon_order != 4:
            i, sep, lon, d, u = _clearest(free, ok, lon, lat, T, scene)
            chosen = free.fields(i, u) if i is not None else {}
        elif i is not None and free is not None and params.mode == "min_time":
            k, f, lon, lat, T, d = _shorter(free, i, vt, lon, lat, T, d, scene, w, lead, lag,
                                            limits)  # fmt: skip
            if k != i:
                i, chosen = k, f.fields(0)
        if i is None:
            notes.append(f"at end speed {vt:.1f} m/s every feasible T collides ({blocker})")
            continue
        traj = LaneChangeTrajectory(Polynomial(lon[i]), Polynomial(lat[i]), float(T[i]))
        sextic = params.lon_order == 6
        a6_note = f", a6 = {lon[i, 6]:.4g}" if sextic else ""
        decision = dataclasses.replace(
            basis,
            a6=float(lon[i, 6]) if sextic else None,
            d=float(d[i]),
            end_speed=vt,
            end_speed_lowered=vt != speeds[0],
            notes=tuple(notes),
            **chosen,
        )
        if optimal:
            cost = _cost(lon[i : i + 1], lat[i : i + 1], T[i : i + 1], params)[0]
            decision = dataclasses.replace(
                decision,
                kind=DecisionKind.OPTIMAL,
                eq9=None,
                detail=f"min J = {cost:.3g} over T" + _FREEDOM_NAME[params.lon_order],
            )
        name = decision.text()
        return Choice(
            anchor(traj, decision),
            f"T = {T[i]:.2f} s{a6_note}, d = {d[i]:.1f} m ({name}), "
            f"all limits met, {clear_text(sep)}",
            clearance=sep,
        )
    if not any_feasible and not gap_blocked:
        return Choice(
            None,
            f"no trajectory in T = [{params.t_min:g}, {params.t_max:g}] s meets the limits "
            f"(binding: {binding}); {basis.text()}",
            infeasible=True,
        )
    return Choice(None, "no safe trajectory: " + "; ".join(dict.fromkeys(notes)))


_FREEDOM_NAME = {
    4: "",
    5: ", the quintic's end position d chosen for it",
    6: ", the sextic's a6 chosen for it",
}
_REFINE = 5  # bisections of T between two grid points in min_time mode (t_step / 32)
_CLEAR_SAMPLES = 5  # values of the free parameter tried across its interval for clearance
_CLEAR_T = 6  # feasible durations (shortest first) tried for clearance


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


def _cost_argmin(
    x4: FloatArray, b: FloatArray, y: FloatArray, T: FloatArray, params: PlannerParams
) -> FloatArray:
    """The u minimising J(x4 + u b) of each candidate: J is quadratic in u, so exactly
    -<b, x4> / <b, b> in J's bilinear form (0 where b = 0)."""
    j = np.arange(WIDTH)
    e = j[:, None] + j[None, :] + 1
    h = np.power(T[:, None, None], e) / e
    m = np.einsum("ia,kab,jb->kij", _D3, h, _D3) + params.cost_w_acc * np.einsum(
        "ia,kab,jb->kij", _D2, h, _D2
    )
    bb = np.einsum("ki,kij,kj->k", b, m, b)
    bx = np.einsum("ki,kij,kj->k", b, m, x4)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(bb > 0, -bx / bb, 0.0)


def _clearest(
    free: _FreeChoice,
    ok: NDArray[np.int_],
    lon: FloatArray,
    lat: FloatArray,
    T: FloatArray,
    scene: Scene,
) -> tuple[int | None, float, FloatArray, FloatArray, float]:
    """Obstacle avoidance with the free parameter: when every feasible candidate at its chosen
    value collides, the value of largest clearance within each candidate's interval (the
    interval sampled at _CLEAR_SAMPLES points, the best refined once between its neighbours)
    for the shortest _CLEAR_T feasible durations (the widest intervals); the shortest T that is
    then clear wins (optimal mode: the one of lowest cost J).
    Returns ``(index or None, clearance, lon, d, u)``, ``lon`` and ``d`` with the new row."""
    ids = np.sort(ok[np.isfinite(free.lo[ok]) & np.isfinite(free.hi[ok])])[:_CLEAR_T]
    if ids.size == 0:
        return None, -math.inf, lon, free.d, math.nan
    s = np.linspace(0.0, 1.0, _CLEAR_SAMPLES)
    u = free.lo[ids, None] + s[None, :] * (free.hi[ids] - free.lo[ids])[:, None]  # (n, S)
    params = scene.params
    best_u, best_sep = _best_clearance(free, ids, u, lat, T, scene)
    step = (free.hi[ids] - free.lo[ids]) / (_CLEAR_SAMPLES - 1)
    u2 = best_u[:, None] + np.array([-0.5, 0.5])[None, :] * step[:, None]
    u2 = np.clip(u2, free.lo[ids, None], free.hi[ids, None])
    u3, sep3 = _best_clearance(free, ids, u2, lat, T, scene)
    better = sep3 > best_sep
    best_u, best_sep = np.where(better, u3, best_u), np.where(better, sep3, best_sep)
    good = np.flatnonzero(best_sep > params.clearance_buffer)
    if good.size == 0:
        return None, -math.inf, lon, free.d, math.nan
    if params.mode == "optimal":
        rows = free.x4[ids[good]] + best_u[good, None] * free.b[ids[good]]
        good = good[np.argsort(_cost(rows, lat[ids[good]], T[ids[good]], params), kind="stable")]
    i = int(ids[good[0]])
    lon = lon.copy()
    lon[i] = free.x4[i] + best_u[good[0]] * free.b[i]
    d = free.d.copy()
    if not free.b[i, 6]:
        d[i] = free.d10[i] + best_u[good[0]]
    return i, float(best_sep[good[0]]), lon, d, float(best_u[good[0]])


def _best_clearance(
    free: _FreeChoice,
    ids: NDArray[np.int_],
    u: FloatArray,
    lat: FloatArray,
    T: FloatArray,
    scene: Scene,
) -> tuple[FloatArray, FloatArray]:
    n, k = u.shape
    rows = np.repeat(ids, k)
    lon = free.x4[rows] + u.reshape(-1)[:, None] * free.b[rows]
    sep = scene.clearance(lon, lat[rows], T[rows])[0].reshape(n, k)
    j = sep.argmax(axis=1)
    return u[np.arange(n), j], sep[np.arange(n), j]


def _shorter(
    free: _FreeChoice,
    i: int,
    vt: float,
    lon: FloatArray,
    lat: FloatArray,
    T: FloatArray,
    d: FloatArray,
    scene: Scene,
    w: float,
    lead: VehicleState | None,
    lag: VehicleState | None,
    limits: Limits,
) -> tuple[int, _FreeChoice, FloatArray, FloatArray, FloatArray, FloatArray]:
    """min_time: T between the grid point before candidate ``i`` and ``i`` itself, by bisection
    on feasibility (every limit with the free parameter re-chosen at each T, the end gaps, the
    clearance). Returns ``(i, free, lon, lat, T, d)``: unchanged, or the shorter candidate as a
    new last row and its own :class:`_FreeChoice` (index 0)."""
    ego, params = scene.ego, scene.params
    t_hi = float(T[i])
    t_lo = t_hi - params.t_step
    if t_lo < params.t_min - EPS:
        return i, free, lon, lat, T, d
    best = None
    for _ in range(_REFINE):
        t = np.array([0.5 * (t_lo + t_hi)])
        f = _free_choice(params, ego, vt, t, w, lead, lag, limits)
        ok = bool(f.lo[0] <= f.hi[0]) and bool(end_gaps(ego, lead, lag, vt, t, f.d, params)[0][0])
        if ok:
            row_lat = _closed_form_batch(params, ego.speed, np.array([vt]), t, t * 0.0, w)[1]
            ok = scene.clearance(f.lon, row_lat, t)[0][0] > params.clearance_buffer
            if ok:
                best = (f, row_lat)
        if ok:
            t_hi = float(t[0])
        else:
            t_lo = float(t[0])
    if best is None:
        return i, free, lon, lat, T, d
    f, row_lat = best
    k = T.size
    return (k, f, np.vstack((lon, f.lon)), np.vstack((lat, row_lat)), np.append(T, t_hi),
            np.append(d, f.d))  # fmt: skip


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


def binding_text(excess: FloatArray, T: FloatArray, members: NDArray[np.int_]) -> str:
    """The constraint whose breach is smallest for the least-bad candidate among ``members``.

    ``excess`` is :attr:`~lcplanner.batches.CandidateBatch.excess` (one column per
    :data:`~lcplanner.constraints.CONSTRAINTS`), ``T`` [s] the candidates' durations.
    """
    ex = excess[members]
    i = int(np.argmin(ex.max(axis=1)))
    j = int(np.argmax(ex[i]))
    return f"{CONSTRAINTS[j]} by {ex[i, j]:.3g} at best (T = {T[members[i]]:.2f} s)"


def first_clear(
    order: NDArray[np.int_],
    lon: FloatArray,
    lat: FloatArray,
    T: FloatArray,
    scene: Scene,
    chunk: int = 8,
) -> tuple[int | None, float, str]:
    """The first candidate in ``order`` that enters no safety-critical area (chunks of 8).

    Parameters
    ----------
    order
        Indices into ``lon``, ``lat`` and ``T``, best first.
    lon, lat, T
        The candidates' coefficient rows (displacements from the ego's position now) and
        durations [s].
    scene
        What the paths are checked against.
    chunk
        Candidates sampled at a time.

    Returns
    -------
    tuple
        ``(index, clearance [m], "")`` of the first clear candidate, or ``(None, -inf, text)``
        naming the area the first candidate reached.
    """
    blocker = ""
    for start in range(0, order.size, chunk):
        ids = order[start : start + chunk]
        sep, who, when, path = scene.clearance(lon[ids], lat[ids], T[ids])
        good = np.flatnonzero(sep > scene.params.clearance_buffer)
        if good.size:
            return int(ids[good[0]]), float(sep[good[0]]), ""
        if not blocker:
            blocker = reach_text(scene.traffic, int(who[0]), float(path.tau[when[0]]))
    return None, -math.inf, blocker


def _cost(lon: FloatArray, lat: FloatArray, T: FloatArray, params: PlannerParams) -> FloatArray:
    """J of the optimal mode: exact integrals of jerk^2 and acceleration^2 plus weighted T."""
    j = np.arange(WIDTH)
    e = j[:, None] + j[None, :] + 1  # exponents of T in int_0^T t^i t^j dt
    h = np.power(T[:, None, None], e) / e  # (k, W, W)

    def quad(c: FloatArray) -> FloatArray:
        return np.einsum("ki,kij,kj->k", c, h, c)

    jerk = quad(lon @ _D3.T) + quad(lat @ _D3.T)
    acc = quad(lon @ _D2.T) + quad(lat @ _D2.T)
    return jerk + params.cost_w_acc * acc + params.cost_w_time * T
