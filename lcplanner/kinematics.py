"""Kinematics of one vehicle along the road, in one place (issue 26): every part that predicts
motion asks it.

- **Ramp and hold** (:func:`ramp_hold`, array or float; :func:`ramp_hold_at`, plain floats for
  the per-step paths): x'' moves from ``a0`` to ``a_target`` at a constant jerk, then holds; a
  stop at v = 0 ends it (the vehicle then stands). The longitudinal controller's commands, its
  braking within a_min and its emergency braking, and the runner's start checks.
- **Braking to a stop** (:func:`brake_to_stop`, arrays; :func:`brake_to_stop_at`, floats): a
  constant acceleration held until the speed is 0: the prediction of a braking neighbour
  (:meth:`lcplanner.clearance.Traffic.predict`, the re-check's fast path, the hand-over).
- **Braking to a speed** (:func:`brake_to_speed`): the same down to a floor speed, then that
  speed (the tails of the re-check's slow-downs, :mod:`lcplanner.braking`).
- **Time to a gap** (:func:`time_to_gap`): how long a closing speed takes to close a gap.
- **Contact while braking** (:func:`touches`): whether an ego braking at a ramp and hold
  reaches a leader braking to a stop (exact, plain floats): the controller's braking within
  a_min and the fail-safe check (:mod:`lcplanner.failsafe`).
- :func:`stop_time` and :func:`quadratic_roots`, the ramp's stand and the roots it needs.

Plain floats and numpy only; the scalar and array forms are tested against each other
(tests/lcplanner/test_kinematics.py).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
EPS = 1e-9  # [m/s^2] a deceleration below this is taken as none (no division by it)


def ramp_hold_at(
    v0: float, a0: float, a_target: float, jerk: float, t: float, t_stop: float | None = None
) -> tuple[float, float, float]:
    """:func:`ramp_hold` at one time, in plain floats (the per-step paths); ``t_stop``, where
    given, is :func:`stop_time` of the same profile, computed already."""
    if t_stop is None and t * max(-a0, -a_target, 0.0) < 0.99 * v0 - 1e-9:
        # the speed falls at most at max(-a0, -a_target): no stand before v0 / that (with 1 %
        # and 1e-9 m/s to spare for rounding). The stop time only tells whether t is beyond
        # it, and most calls look one step ahead of a moving ego
        stopped = False
    else:
        if t_stop is None:
            t_stop = stop_time(v0, a0, a_target, jerk)
        stopped = t >= t_stop
        if stopped:
            t = t_stop
    t_r = abs(a_target - a0) / jerk
    sgn = math.copysign(1.0, a_target - a0) if a_target != a0 else 0.0
    tr = min(t, t_r)
    th = max(t - t_r, 0.0)
    a = a0 + sgn * jerk * tr if t <= t_r else a_target
    v = v0 + a0 * tr + 0.5 * sgn * jerk * tr * tr
    s = v0 * tr + 0.5 * a0 * tr * tr + sgn * jerk * tr**3 / 6.0 + v * th + 0.5 * a_target * th * th
    v += a_target * th
    if stopped:
        return s, 0.0, 0.0
    return s, max(v, 0.0), a


def stop_time(v0: float, a0: float, a_target: float, jerk: float) -> float:
    """[s] when the ramp-and-hold profile comes to a stand (inf if it never does)."""
    t_r = abs(a_target - a0) / jerk
    sgn = math.copysign(1.0, a_target - a0) if a_target != a0 else 0.0
    if v0 <= 0.0 and (a0 < 0.0 or (a0 == 0.0 and sgn <= 0.0)):
        return 0.0  # standing, and not pulling away
    if a_target >= a0 >= 0.0 and v0 > 0.0:
        return math.inf  # moving, and x'' stays >= 0: the ramp below has no root after 0
    # during the ramp: v0 + a0 t + sgn jerk t^2 / 2 = 0 (the first root after 0 is a stop)
    all_roots = quadratic_roots(0.5 * sgn * jerk, a0, v0)
    roots = [t for t in all_roots if 0.0 < t <= t_r]
    if roots:
        return min(roots)
    v_r = v0 + a0 * t_r + 0.5 * sgn * jerk * t_r * t_r
    if v_r <= 0.0:  # v reaches 0 within the ramp, at a root lost to rounding: one rounded to 0
        if any(t == 0.0 for t in all_roots):  # (v0 tiny), or a double root (at the vertex)
            return 0.0
        return min(max(-a0 / (sgn * jerk), 0.0), t_r) if sgn else 0.0
    if a_target < 0.0:
        return t_r + v_r / -a_target
    return math.inf


def quadratic_roots(a: float, b: float, c: float) -> list[float]:
    """Real roots of a t^2 + b t + c (the cancellation-free form: a tiny root stays exact)."""
    if a == 0.0:
        return [] if b == 0.0 else [-c / b]
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return []
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
    if q == 0.0:
        return [0.0]
    return [q / a, c / q]


def ramp_hold(
    v0: float, a0: float, a_target: float, jerk: float, tau: Any
) -> tuple[Any, Any, Any]:  # floats for a float tau, arrays for an array
    """Distance, speed and x'' at ``tau`` (float or array) of the ramp-and-hold profile, with a
    stop at v = 0 (then it stands: distance held, speed and x'' 0)."""
    t = np.asarray(tau, dtype=float)
    t_r = abs(a_target - a0) / jerk
    sgn = math.copysign(1.0, a_target - a0) if a_target != a0 else 0.0
    tr = np.minimum(t, t_r)
    th = np.maximum(t - t_r, 0.0)
    a_r = a0 + sgn * jerk * tr
    v_r = v0 + a0 * tr + 0.5 * sgn * jerk * tr * tr
    s_r = v0 * tr + 0.5 * a0 * tr * tr + sgn * jerk * tr**3 / 6.0
    acc = np.where(t <= t_r, a_r, a_target)
    vel = v_r + a_target * th
    dist = s_r + v_r * th + 0.5 * a_target * th * th
    t_stop = stop_time(v0, a0, a_target, jerk)
    if math.isfinite(t_stop):
        ts = np.array(t_stop)
        trs = np.minimum(ts, t_r)
        ths = np.maximum(ts - t_r, 0.0)
        vs = v0 + a0 * trs + 0.5 * sgn * jerk * trs * trs
        s_stop = v0 * trs + 0.5 * a0 * trs * trs + sgn * jerk * trs**3 / 6.0
        s_stop = s_stop + vs * ths + 0.5 * a_target * ths * ths
        stopped = t >= t_stop
        dist = np.where(stopped, s_stop, dist)
        vel = np.where(stopped, 0.0, vel)
        acc = np.where(stopped, 0.0, acc)
    if np.ndim(tau) == 0:
        return float(dist), max(float(vel), 0.0), float(acc)
    return dist, np.maximum(vel, 0.0), acc


def brake_to_stop(
    x0: Any, v0: Any, a: Any, tau: Any
) -> tuple[Any, Any]:  # broadcasting arrays (or floats)
    """Position and speed at ``tau`` [s] of vehicles from ``x0`` [m] at ``v0`` [m/s] keeping
    the acceleration ``a`` [m/s^2] until they stand (a < 0), or for ever (a >= 0)."""
    t_stop = np.where(a < 0, v0 / np.maximum(-a, EPS), np.inf)
    te = np.minimum(tau, t_stop)
    return x0 + v0 * te + 0.5 * a * te * te, np.maximum(v0 + a * te, 0.0)


def brake_to_stop_at(v0: float, a: float, t: float) -> tuple[float, float, float]:
    """Plain floats: ``(distance [m], speed [m/s], time braked [s])`` after ``t`` [s] of a
    vehicle at ``v0`` keeping ``a`` (< 0) until it stands (``a >= 0``: ``a`` for all of t)."""
    te = min(t, v0 / -a) if a < 0.0 else t
    return v0 * te + 0.5 * a * te * te, max(v0 + a * te, 0.0), te


def brake_to_speed(
    x0: Any, v0: Any, a: Any, v_floor: Any, tau: Any
) -> tuple[Any, Any]:  # broadcasting arrays
    """Position and speed at ``tau`` [s] of vehicles from ``x0`` at ``v0`` keeping ``a``
    (<= 0, else taken as 0) until their speed is down to ``v_floor`` [m/s], then that speed;
    ``a`` is 0 where ``v0`` is not above ``v_floor``."""
    a = np.where(v0 > v_floor, np.minimum(a, 0.0), 0.0)
    t_hold = np.where(a < 0.0, (v0 - v_floor) / np.maximum(-a, EPS), np.inf)
    te = np.minimum(tau, t_hold)
    v = v0 + a * te
    return x0 + v0 * te + 0.5 * a * te * te + v * (tau - te), np.maximum(v, 0.0)


def time_to_gap(gap: float, closing: float) -> float:
    """[s] until a ``closing`` speed [m/s] closes ``gap`` [m] (0 for a closed gap; inf when
    not closing)."""
    if gap <= 0.0:
        return 0.0
    return gap / closing if closing > 0.0 else math.inf


def touches(
    gap: float, v0: float, a0: float, a_min: float, j: float, v_l: float, a_l: float, t_se: float
) -> bool:
    """Does the ego, braking within a_min from (v0, a0) and standing at ``t_se``, touch a leader
    ``gap`` ahead at ``v_l`` keeping ``min(a_l, 0)`` until it stops?

    Exact, in plain floats: the gap is smallest where the relative speed changes sign or at a
    breakpoint of either profile (the end of the ego's ramp, either stop), so it is evaluated
    there only.
    """
    a_l = min(a_l, 0.0)
    v_l = max(v_l, 0.0)
    t_sl = v_l / -a_l if a_l < 0.0 else math.inf
    t_r = abs(a_min - a0) / j
    sgn = math.copysign(1.0, a_min - a0) if a_min != a0 else 0.0
    sj = sgn * j
    v_r = v0 + a0 * t_r + 0.5 * sj * t_r * t_r
    s_r = v0 * t_r + 0.5 * a0 * t_r * t_r + sj * t_r**3 / 6.0
    cuts = sorted({0.0, t_se, *(t for t in (t_r, t_sl) if 0.0 < t < t_se)})
    times = list(cuts)
    for lo, hi in zip(cuts[:-1], cuts[1:], strict=True):
        mid = 0.5 * (lo + hi)
        # relative speed v_l(t) - v_e(t) = c2 t^2 + c1 t + c0 on (lo, hi)
        c2, c1, c0 = 0.0, 0.0, 0.0
        if mid < t_sl:
            c1, c0 = a_l, v_l
        if mid < t_r:
            c2, c1, c0 = -0.5 * sj, c1 - a0, c0 - v0
        else:
            c1, c0 = c1 - a_min, c0 - (v_r - a_min * t_r)
        times.extend(t for t in quadratic_roots(c2, c1, c0) if lo < t < hi)
    for t in times:  # all within [0, t_se]: the ego's profile before its stop
        te = min(t, t_sl)
        s_lead = v_l * te + 0.5 * a_l * te * te
        if t <= t_r:
            s_ego = v0 * t + 0.5 * a0 * t * t + sj * t**3 / 6.0
        else:
            th = t - t_r
            s_ego = s_r + v_r * th + 0.5 * a_min * th * th
        if gap + s_lead - s_ego < 0.0:
            return True
    return False


__all__ = [
    "brake_to_speed",
    "brake_to_stop",
    "brake_to_stop_at",
    "quadratic_roots",
    "ramp_hold",
    "ramp_hold_at",
    "stop_time",
    "time_to_gap",
    "touches",
]
