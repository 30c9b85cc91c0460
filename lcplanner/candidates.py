"""The change search (docs/planner.md, rules 3 to 5): the trajectory of a lane change, or why none.

eq. 9 first (paper mode), else the T grid (x a6) in one batch per end speed: each candidate's end
gaps (:func:`~lcplanner.change_ends.end_gaps`), its limits
(:func:`~lcplanner.batches.evaluate_candidates`), its free parameter
(:mod:`lcplanner.free_parameter`), its cost (optimal mode, :mod:`lcplanner.change_cost`) and its
clearance (:func:`~lcplanner.candidate_paths.first_clear`). The batch helpers the replans share
(sampled ego paths of coefficient rows, the scene, the binding constraint's text) are
:mod:`lcplanner.candidate_paths`; they and the end gaps are re-exported here.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .candidate_paths import Scene, binding_text, ego_paths, first_clear
from .change_cost import _cost
from .change_ends import end_gaps, eq10_distance
from .clearance import EPS, Traffic, clear_text, reach_text
from .closed_forms import lat_terms, lon_terms
from .errors import InfeasibleManeuver
from .free_parameter import _free_choice, _FreeChoice, _paper_a6
from .neighbours import follower, leader
from .observation import (
    Decision,
    DecisionKind,
    Eq9Failure,
    Manoeuvre,
    Observation,
    VehicleState,
)
from .params import Limits, PlannerParams
from .polynomial import Polynomial, pad_coeffs, values_at
from .timing import lane_change_duration
from .trajectory import WIDTH, LaneChangeTrajectory, evaluate_candidates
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


__all__ = [
    "MIN_CHANGE_SPEED",
    "MIN_SPEED",
    "Choice",
    "Scene",
    "binding_text",
    "change_limits",
    "choose_change",
    "ego_paths",
    "end_gaps",
    "eq10_distance",
    "first_clear",
]
