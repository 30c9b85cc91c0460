"""The slow-down candidates of the re-check while a manoeuvre is driven (docs/planner.md, rule 6):
the longitudinal rows from the state now (:func:`_slow_lon`, :func:`_quartics`), the rest of a
manoeuvre's polynomials (:func:`shifted`), sampled paths with the car-following tail
(:func:`_paths`), the limits they are planned to meet, and one lateral profile's candidates
checked against the traffic (:func:`_group`). Used by :mod:`lcplanner.braking`, which tells the
rules and re-exports :data:`HORIZON` and :func:`shifted`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .batches import WIDTH, evaluate_candidates
from .clearance import EPS, EgoPath, Traffic, body_gap, first_contact, min_clearance
from .kinematics import brake_to_speed
from .neighbours import leader
from .observation import Manoeuvre, Observation
from .params import Limits, PlannerParams
from .polynomial import derivative_matrix, pad_coeffs, vandermonde
from .safety import required_gap

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

HORIZON = 6.0  # [s] candidates are compared over at least this long from now
_D1 = derivative_matrix(WIDTH, 1)
_D2 = derivative_matrix(WIDTH, 2)


def shifted(coeffs: FloatArray, s: float) -> FloatArray:
    """Coefficients of p(t + s) given those of p(t) (ascending powers, any length)."""
    c = np.asarray(coeffs, float)
    n = c.size
    out = np.zeros(n)
    for j in range(n):
        i = np.arange(j, n)
        out[j] = float(np.sum(c[i] * np.array([math.comb(int(k), j) for k in i]) * s ** (i - j)))
    return out


def _speed_at(lon: FloatArray, t: float) -> float:
    """x'(t) of one coefficient row."""
    j = np.arange(1, lon.size)
    return float(np.sum(j * lon[1:] * t ** (j - 1)))


def _pad(c: FloatArray) -> FloatArray:
    """One coefficient row padded to WIDTH, as a new (writable) array."""
    return pad_coeffs(c[None, :], WIDTH)[0].copy()


def _paths(
    lon: FloatArray,
    lat: FloatArray,
    T: float,
    x0: float,
    y0: float,
    dt: float,
    v_floor: float,
) -> tuple[EgoPath, FloatArray]:
    """Sampled paths ``(k, m)`` of candidates sharing the duration T, with their tails: beyond T
    x'' is held at its end value until the speed is down to ``v_floor`` (then constant), y at its
    end; over max(T, HORIZON).

    Returns the :class:`~lcplanner.clearance.EgoPath` (every sample valid) and each
    candidate's end acceleration [m/s^2] (0 where it is > 0: the tail does not accelerate).
    """
    tau = np.arange(0.0, max(T, HORIZON) + 0.5 * dt, dt)
    tc = np.minimum(tau, T)
    p = vandermonde(tc, WIDTH).T  # (W, m)
    pT = T ** np.arange(WIDTH, dtype=float)
    x = lon @ p
    vx = (lon @ _D1.T) @ p
    xT, vT, aT = lon @ pT, (lon @ _D1.T) @ pT, (lon @ _D2.T) @ pT  # (k,)
    beyond = np.maximum(tau - T, 0.0)[None, :]
    x_tail, v_tail = brake_to_speed(xT[:, None], vT[:, None], aT[:, None], v_floor, beyond)
    x = np.where(beyond > 0.0, x_tail, x)
    vx = np.where(beyond > 0.0, v_tail, vx)
    y = np.broadcast_to(lat @ p, x.shape)
    vy = np.broadcast_to(np.where(tau <= T, (lat @ _D1.T) @ p, 0.0), x.shape)
    path = EgoPath(tau, x0 + x, y0 + y, vx, vy, np.ones(x.shape, bool))
    return path, np.minimum(aT, 0.0)


def _slow_lon(vx: float, ax: float, T: float, a_lim: float) -> FloatArray:
    """Coefficient rows ``(k, W)`` of the slow-downs over [0, T] from x'(0) = vx, x''(0) = ax.

    Two families: x''(t) = ax + (a_end - ax) (1 - (1 - t/T)^n) for n = 1, 2, 3, 5 (x of degree
    n + 2; the braking level a_end is reached the sooner the larger n, and the jerk is zero at T
    for n > 1), a_end = a_lim / 4, a_lim / 2, 3 a_lim / 4, a_lim; and quartics ending at
    x''(T) = 0 at end speeds down to about the lowest the limit allows.
    """
    rows = []
    for n in (1, 2, 3, 5):
        m = n + 2
        k = np.arange(1, m + 1)
        binom = np.array([math.comb(m, int(j)) for j in k], float)
        for f in (0.25, 0.5, 0.75, 1.0):
            da = f * a_lim - ax
            c = np.zeros(WIDTH)
            c[1], c[2] = vx, 0.5 * ax
            # da [t^2/2 - T t/(n+1) + T^2/((n+1)(n+2)) (1 - (1 - t/T)^(n+2))], expanded
            c[2] += 0.5 * da
            c[1] -= da * T / (n + 1)
            c[k] -= da * T * T / ((n + 1) * (n + 2)) * binom * (-1.0 / T) ** k
            rows.append(c)
    reach = max(-a_lim * T, 0.5)  # the speed drop at the limit, roughly
    ends = [max(vx - f * 0.66 * reach, 0.1) for f in (0.25, 0.5, 0.75, 1.0)]
    return np.vstack((np.array(rows), _quartics(vx, ax, T, np.array(ends))))


def _quartics(vx: float, ax: float, T: float, v_end: FloatArray) -> FloatArray:
    """Coefficient rows ``(k, W)`` of the quartics over [0, T] from x'(0) = vx, x''(0) = ax to
    x'(T) = ``v_end`` with x''(T) = 0 (x(0) = 0, x(T) free)."""
    dv = np.asarray(v_end, float) - vx - ax * T
    c4 = (-0.5 * T * ax - dv) / (2.0 * T**3)
    c3 = (-ax - 12.0 * c4 * T * T) / (6.0 * T)
    rows = np.zeros((dv.size, WIDTH))
    rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4] = vx, 0.5 * ax, c3, c4
    return rows


def _braking_limits(params: PlannerParams, a_lim: float, emergency: bool) -> Limits:
    """The limits a slow-down (or, ``emergency``, an emergency braking) down to ``a_lim`` is
    planned to meet: the dynamic ones with x'' >= a_lim, the jerk limit except in an emergency,
    no comfort limits on the lateral profile it keeps."""
    return Limits(
        a_max=max(math.hypot(a_lim, params.lat_acc_max), params.a_max),
        a_min=a_lim,
        lat_acc_max=None,
        lat_jerk_max=None,
        lon_jerk_max=None if emergency else params.lon_jerk_max,
        max_heading=params.max_heading,
    )


def _group(
    obs: Observation,
    lon_planned: FloatArray | None,
    lat: FloatArray,
    T: float,
    x0: float,
    dest: int,
    traffic: Traffic,
    params: PlannerParams,
    a_lim: float,
    emergency: bool,
) -> tuple[
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    BoolArray,
    BoolArray,
    FloatArray,
    FloatArray,
]:
    """Candidates of one lateral profile: the planned speed (if given) and the slow-downs that
    meet the limits. Returns lon rows, front contact [s], clearance [m], braking [m/s^2], rear
    contact [s], slowed, end gap kept, least body separation from the braking vehicles
    ahead [m], speed at T [m/s]."""
    ego = obs.ego
    now_vx, now_ax = ego.speed, ego.acc
    lon = _slow_lon(now_vx, now_ax, T, a_lim)
    lat_rows = np.broadcast_to(lat, lon.shape)
    limits = _braking_limits(params, a_lim, emergency)
    batch = evaluate_candidates(lon, lat_rows, np.full(lon.shape[0], T), limits, params.check_dt)
    lon = lon[batch.feasible]
    min_acc = batch.min_lon_acc[batch.feasible]
    slowed = np.ones(lon.shape[0], bool)
    if lon_planned is not None:
        lon = np.vstack((lon_planned[None], lon))
        planned_min = float(
            evaluate_candidates(
                lon_planned[None], lat, np.array([T]), limits, params.check_dt
            ).min_lon_acc[0]
        )
        min_acc = np.concatenate(([planned_min], min_acc))
        slowed = np.concatenate(([False], slowed))
    if lon.shape[0] == 0:
        empty = np.zeros(0)
        return lon, empty, empty, empty, empty, slowed, np.zeros(0, bool), empty, empty
    v_floor = _floor_speed(obs, traffic, dest, params)
    path, a_end = _paths(lon, np.broadcast_to(lat, lon.shape), T, x0, 0.0, params.check_dt, v_floor)
    # vehicles ahead are checked over the whole horizon; those behind only while the manoeuvre
    # lasts (afterwards the ego is in its lane, where their car following sees it)
    ahead = traffic.x > ego.x
    front, behind = _subset(traffic, ahead), _subset(traffic, ~ahead)
    during = dataclasses.replace(path, valid=np.broadcast_to(path.tau <= T + EPS, path.x.shape))
    sep_front = min_clearance(path, front, ego, dest, params)[0]
    sep = np.minimum(sep_front, min_clearance(during, behind, ego, dest, params)[0])
    # braking harder than the follower's comfortable deceleration (not a background car's
    # dawdling)
    braking_ahead = ahead & (traffic.a < -params.follow_decel)
    gap_brake = (
        body_gap(path, _subset(traffic, braking_ahead), ego, dest, params)
        if braking_ahead.any()
        else np.full(lon.shape[0], np.inf)
    )
    contact = first_contact(path, front, ego, dest, params)
    rear = first_contact(during, behind, ego, dest, params)
    braking = np.maximum(np.maximum(-min_acc, -a_end), 0.0)
    pT = T ** np.arange(WIDTH, dtype=float)
    x_end, v_end = obs.ego.x + lon @ pT, (lon @ _D1.T) @ pT
    if emergency:
        # an emergency braking hands over while still braking: its end gap counts where its
        # tail (the braking held on to the floor speed) has done the braking
        gap_ok = _end_gap_ok(
            obs, float(path.tau[-1]), path.x[:, -1], path.vx[:, -1], dest, traffic, params
        )
    else:
        gap_ok = _end_gap_ok(obs, T, x_end, v_end, dest, traffic, params)
    return lon, contact, sep, braking, rear, slowed, gap_ok, gap_brake, v_end


def _end_gap_ok(
    obs: Observation,
    t_end: float,
    x_end: FloatArray,
    v_end: FloatArray,
    dest: int,
    traffic: Traffic,
    params: PlannerParams,
    rule: Callable[..., tuple[float, str]] | None = None,
) -> NDArray[np.bool_]:
    """Whether each candidate, at ``x_end`` [m] with ``v_end`` [m/s] ``t_end`` [s] from now, is
    at least :func:`~lcplanner.safety.required_gap` (or ``rule(v_end, v_lead, params)``) behind
    the destination lane's lead (predicted as the re-check predicts it), at those speeds."""
    lead = leader(obs, dest, params)
    ok = np.ones(x_end.shape[0], bool)
    if lead is None or lead.id not in traffic.ids:
        return ok
    i = traffic.ids.index(lead.id)
    xf, vf = traffic.predict(np.array([t_end]), params.prediction)
    gap = xf[i, 0] - lead.length - x_end
    if rule is None:
        needs = [required_gap(float(v), float(vf[i, 0]), params, lag=False)[0] for v in v_end]
    else:
        needs = [rule(float(v), float(vf[i, 0]), params)[0] for v in v_end]
    need = np.array(needs)
    return gap >= need


def _subset(traffic: Traffic, mask: NDArray[np.bool_]) -> Traffic:
    """The neighbours of ``traffic`` selected by ``mask``."""
    return Traffic(
        tuple(i for i, keep in zip(traffic.ids, mask, strict=True) if keep),
        *(getattr(traffic, f.name)[mask] for f in dataclasses.fields(Traffic)[1:]),
    )


def _floor_speed(obs: Observation, traffic: Traffic, dest: int, params: PlannerParams) -> float:
    """[m/s] the speed down to which a candidate's tail keeps braking: the lowest speed predicted
    at ``HORIZON`` of the vehicles ahead in the ego's lane or the destination lane (none: the
    ego's speed, no braking in the tail)."""
    ahead = (traffic.x > obs.ego.x) & ((traffic.lane == dest) | (traffic.lane == obs.ego.lane))
    if not ahead.any():
        return obs.ego.speed
    _, v = traffic.predict(np.array([HORIZON]), params.prediction)
    return float(v[ahead, 0].min())


def _lat_rest(man: Manoeuvre, s: float) -> FloatArray:
    """The rest of ``man``'s lateral polynomial from ``s`` [s] into it, as absolute y."""
    c = shifted(_pad(man.trajectory.lat.coeffs), s)
    c[0] += man.y0
    return c


def _lon_rest(man: Manoeuvre, s: float) -> FloatArray:
    c = shifted(_pad(man.trajectory.lon.coeffs), s)
    c[0] = 0.0  # displacement from now
    return c


__all__ = ["HORIZON", "shifted"]
