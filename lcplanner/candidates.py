"""The change search (docs/planner.md, rules 3 to 5): the trajectory of a lane change, or why none.

eq. 9 first (paper mode), else the T grid (x a6) in one batch per end speed: each candidate's end
gaps (:func:`end_gaps`), its limits (:func:`~lcplanner.trajectory.evaluate_candidates`), its cost
(optimal mode) and its clearance (:func:`first_clear`). Also the batch helpers the replans share:
sampled ego paths of coefficient rows (:func:`ego_paths`) and the binding constraint's text.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .clearance import EPS, EgoPath, Traffic, clear_text, min_clearance, reach_text
from .closed_forms import lat_terms, lon_terms
from .errors import InfeasibleManeuver
from .neighbours import follower, leader
from .observation import (
    Decision,
    DecisionKind,
    EgoState,
    Eq9Failure,
    Manoeuvre,
    Observation,
    VehicleState,
)
from .params import Limits, PlannerParams
from .polynomial import Polynomial, derivative_matrix, pad_coeffs, values_at, vandermonde
from .safety import end_lead_gap, required_gap
from .timing import lane_change_duration
from .trajectory import CONSTRAINTS, WIDTH, LaneChangeTrajectory, evaluate_candidates

FloatArray = NDArray[np.float64]


MIN_SPEED = 1.0  # [m/s] below this the polynomial model (x' > 0 throughout) is not used


@dataclasses.dataclass(frozen=True, slots=True)
class Choice:
    """The outcome of a search: a manoeuvre (``None``: none found) and the reason, in words."""

    manoeuvre: Manoeuvre | None
    reason: str
    infeasible: bool = False  # no candidate met the limits (as opposed to: none was safe)
    clearance: float = math.inf  # [m] to the safety-critical areas
    contact: float = math.inf  # [s] first predicted body contact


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
    limits = params.limits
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

    basis = Decision(DecisionKind.OPTIMAL, detail="min J over T x a6")
    if back:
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
            lon, lat = _closed_form_batch(
                params, vi, np.array([speeds[0]]), np.array([t9]), np.array([params.a6]), w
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
                path = ego_paths(lon, lat, np.array([t9]), ego.x, ego.y, params.check_dt)
                sep, who, when = min_clearance(path, traffic, ego, to_lane, params)
                if sep[0] > params.clearance_buffer:
                    d = traj.lon(t9)
                    a6_used = params.a6 if params.lon_order == 6 else None
                    used = Decision(DecisionKind.EQ9, a6=a6_used, d=float(d), end_speed=speeds[0])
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
    """The search over the T grid (x a6) for each end speed in turn, one batch per speed.

    Inside a speed's batch the fixed a6 is tried before a6 = 0 (paper mode); the shortest T
    (paper mode) or the lowest cost J (optimal mode) that is collision-free wins. Later speeds are
    evaluated only when the earlier ones have no safe candidate.
    """
    ego = obs.ego
    grid = params.t_grid(params.t_min)
    optimal = params.mode == "optimal"
    if params.lon_order != 6:
        a6_groups = [[0.0]]
    elif optimal:
        a6_groups = [list(np.linspace(-params.a6_span, params.a6_span, 9))]
    elif params.a6 != 0.0:
        a6_groups = [[params.a6], [0.0]]
    else:
        a6_groups = [[0.0]]
    T = np.concatenate([np.repeat(grid, len(a6s)) for a6s in a6_groups])
    a6 = np.concatenate([np.tile(np.asarray(a6s, float), grid.size) for a6s in a6_groups])
    gid = np.concatenate([np.full(grid.size * len(a6s), g) for g, a6s in enumerate(a6_groups)])
    notes: list[str] = []
    any_feasible = False
    gap_blocked = False  # some end speed was refused on its end gaps alone
    binding = ""
    lead, lag = leader(obs, to_lane, params), follower(obs, to_lane, params)
    n = T.size
    # the coefficients of every end speed in one batch (cheap), and each candidate's distance
    # d = x(T): the end gaps are checked first, so that the costly sampling of the limits is
    # spent only on candidates that can be accepted, and speeds are evaluated one at a time
    lon_all, lat_all = _closed_form_batch(
        params, ego.speed, np.repeat(np.asarray(speeds, float), n), np.tile(T, len(speeds)),
        np.tile(a6, len(speeds)), w,
    )  # fmt: skip
    d_all = values_at(lon_all, np.tile(T, len(speeds)))
    for s_i, vt in enumerate(speeds):
        lon, lat, d = (
            lon_all[s_i * n : (s_i + 1) * n],
            lat_all[s_i * n : (s_i + 1) * n],
            d_all[s_i * n : (s_i + 1) * n],
        )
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
        for g in range(len(a6_groups)):
            members = np.flatnonzero(gid == g)
            ok = members[feasible[members]]
            if ok.size == 0:
                if g == 0 and len(a6_groups) > 1 and feasible.any():
                    tried = members[end_ok[members]]
                    notes.append(
                        f"a6 = {params.a6:g} breaks {binding_text(excess, T, tried)} for every T: "
                        "a6 = 0"
                    )
                continue
            if optimal:
                ok = ok[np.argsort(_cost(lon[ok], lat[ok], T[ok], params), kind="stable")]
            # otherwise ok is in grid order: the shortest T first
            i, sep, blocker = first_clear(ok, lon, lat, T, traffic, ego, to_lane, params)
            if i is None:
                if g == len(a6_groups) - 1:
                    notes.append(f"at end speed {vt:.1f} m/s every feasible T collides ({blocker})")
                continue
            traj = LaneChangeTrajectory(Polynomial(lon[i]), Polynomial(lat[i]), float(T[i]))
            a6_note = f", a6 = {a6[i]:.4g}" if params.lon_order == 6 else ""
            decision = dataclasses.replace(
                basis,
                a6=float(a6[i]) if params.lon_order == 6 else None,
                d=float(d[i]),
                end_speed=vt,
                end_speed_lowered=vt != speeds[0],
                notes=tuple(notes),
            )
            if optimal:
                cost = _cost(lon[i : i + 1], lat[i : i + 1], T[i : i + 1], params)[0]
                decision = dataclasses.replace(
                    decision,
                    kind=DecisionKind.OPTIMAL,
                    eq9=None,
                    detail=f"min J = {cost:.3g} over T x a6",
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
    if lead is not None:
        need, rule = end_lead_gap(v_end, lead.speed, params)
        gap = lead.rear + lead.speed * T - (ego.x + d)
        ok &= gap >= need
        if not ok.any():
            note = f"ends {gap.max():.1f} m behind {lead.id!r}, {need:.1f} m required ({rule})"
    if lag is not None:
        need, rule = required_gap(lag.speed, v_end, params, lag=True, v_ego=v_end)
        gap = ego.rear + d - (lag.x + lag.speed * T)
        lag_ok = gap >= need
        if not (ok & lag_ok).any() and not note:
            note = f"ends {gap.max():.1f} m ahead of {lag.id!r}, {need:.1f} m required ({rule})"
        ok &= lag_ok
    return ok, note


def binding_text(excess: FloatArray, T: FloatArray, members: NDArray[np.int_]) -> str:
    """The constraint whose breach is smallest for the least-bad candidate among ``members``.

    ``excess`` is :attr:`~lcplanner.trajectory.CandidateBatch.excess` (one column per
    :data:`~lcplanner.trajectory.CONSTRAINTS`), ``T`` [s] the candidates' durations.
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
    traffic: Traffic,
    ego: EgoState,
    to_lane: int,
    params: PlannerParams,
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
    traffic, ego, to_lane, params
        As for :func:`~lcplanner.clearance.min_clearance`.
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
        path = ego_paths(lon[ids], lat[ids], T[ids], ego.x, ego.y, params.check_dt)
        sep, who, when = min_clearance(path, traffic, ego, to_lane, params)
        good = np.flatnonzero(sep > params.clearance_buffer)
        if good.size:
            return int(ids[good[0]]), float(sep[good[0]]), ""
        if not blocker:
            blocker = reach_text(traffic, int(who[0]), float(path.tau[when[0]]))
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
