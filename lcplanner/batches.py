"""Many candidate trajectories checked at once: :func:`evaluate_candidates` samples coefficient rows
of mixed orders against :class:`~lcplanner.params.Limits` in a few array operations, and
:func:`excess_between_samples` makes its verdict hold between the samples too.

The single trajectory and its own check are :mod:`lcplanner.trajectory`.
"""

from __future__ import annotations

import dataclasses
import math
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .closed_forms import check_positive
from .constraints import _TOL, CONSTRAINTS
from .params import Limits
from .polynomial import derivative_matrix, derivative_stack, pad_coeffs, vandermonde

FloatArray = NDArray[np.float64]
WIDTH = 8  # both axes are padded to this many coefficients


@dataclasses.dataclass(frozen=True, slots=True, eq=False)  # arrays: compared by identity
class CandidateBatch:
    """Constraint checks and peak values of n candidate trajectories (arrays of shape (n,))."""

    T: FloatArray  # [s]
    feasible: NDArray[np.bool_]
    excess: FloatArray  # (n, len(CONSTRAINTS)) worst excess per constraint; <= 0 where met
    max_lon_acc: FloatArray  # [m/s^2]
    min_lon_acc: FloatArray  # [m/s^2]
    max_lat_acc: FloatArray  # [m/s^2] of |y''|
    max_lon_jerk: FloatArray  # [m/s^3] of |x'''|
    max_lat_jerk: FloatArray  # [m/s^3] of |y'''|
    max_fa: FloatArray  # [m/s^2]
    min_speed: FloatArray  # [m/s] smallest x'
    distance: FloatArray  # [m] x(T)

    def failed(self, i: int) -> tuple[str, ...]:
        """Names of the constraints candidate ``i`` breaks."""
        return tuple(c for c, e in zip(CONSTRAINTS, self.excess[i], strict=True) if e > _TOL)


def evaluate_candidates(
    lon: ArrayLike,
    lat: ArrayLike,
    T: ArrayLike,
    limits: Limits,
    dt: float = 0.05,
    chunk: int = 256,
) -> CandidateBatch:
    """Sample and check many candidates at once.

    Parameters
    ----------
    lon, lat
        Coefficient arrays ``(n, <= 8)`` in ascending powers (zero-padded), for example from
        :func:`~lcplanner.closed_forms.longitudinal_coeffs` and
        :func:`~lcplanner.closed_forms.lateral_coeffs`, so that orders can be mixed.
    T
        [s] durations, shape ``(n,)``.
    limits
        The constraints to check.
    dt
        [s] sampling step; every candidate is sampled at k dt <= T and at T.
    """
    check_positive("dt", dt, "s")
    lon_c = pad_coeffs(np.atleast_2d(np.asarray(lon, float)), WIDTH)
    lat_c = pad_coeffs(np.atleast_2d(np.asarray(lat, float)), WIDTH)
    T_ = np.atleast_1d(np.asarray(T, float))
    if not (lon_c.shape[0] == lat_c.shape[0] == T_.size):
        raise ValueError("lon, lat and T must describe the same number of candidates")
    check_positive("T", T_, "s")
    # A chunk is sampled up to its longest T: chunks of similar durations waste no samples, so
    # the candidates are taken in order of T and the results put back in the callers' order.
    order = np.argsort(T_, kind="stable")
    lon_s, lat_s, T_s = lon_c[order], lat_c[order], T_[order]
    parts = [
        _evaluate_chunk(lon_s[i : i + chunk], lat_s[i : i + chunk], T_s[i : i + chunk], limits, dt)
        for i in range(0, T_.size, chunk)
    ]
    back = np.empty_like(order)
    back[order] = np.arange(order.size)
    fields = {
        f.name: np.concatenate([getattr(p, f.name) for p in parts])[back]
        for f in dataclasses.fields(CandidateBatch)
    }
    return CandidateBatch(**fields)


def excess_between_samples(
    batch: CandidateBatch,
    lon: ArrayLike,
    lat: ArrayLike,
    limits: Limits,
    dt: float = 0.05,
) -> FloatArray:
    """``batch.excess`` (k, 7) made to hold between the samples too, not at them alone (the
    heading's column as sampled).

    A function g sampled every dt (and at T) exceeds its largest sample by at most
    dt^2 / 8 max |g''| (the error of linear interpolation), so each constrained quantity's
    excess is raised by dt^2 / 8 times a bound on its second derivative: the third derivative
    of x for x', the fourth and fifth of x and y for x'', y'', x''' and y''', and for f_a that of
    f_a^2, 2 (x'''^2 + x'' x'''' + y'''^2 + y'' y''''). Each bound is the largest sampled value
    with a quarter to spare (as :func:`lcplanner.freedom.feasible_interval` does). A candidate
    whose row is <= 0 everywhere meets the limits at any finer step, such as the simulation's.

    Parameters
    ----------
    batch
        :func:`evaluate_candidates` of ``lon``, ``lat`` (with its T) at step ``dt``.
    lon, lat
        The same coefficient rows.
    limits
        The limits ``batch`` was checked against.
    dt
        [s] the step ``batch`` was sampled at.
    """
    lon_c = pad_coeffs(np.atleast_2d(np.asarray(lon, float)), WIDTH)
    lat_c = pad_coeffs(np.atleast_2d(np.asarray(lat, float)), WIDTH)
    T = batch.T
    n = max(int(math.floor(float(T.max()) / dt + 1e-9)) + 1, 1)
    tau = np.arange(n, dtype=np.float64) * dt
    valid = np.concatenate((tau[None, :] < T[:, None] - 1e-9, np.ones((T.size, 1), bool)), axis=1)
    grid = vandermonde(tau, WIDTH)  # (n, W)
    end = vandermonde(T, WIDTH)  # (k, W)

    def peak(c: FloatArray, k: int) -> FloatArray:
        ck = c @ derivative_matrix(WIDTH, k).T  # (k, W)
        vals = np.concatenate((ck @ grid.T, (ck * end).sum(axis=1)[:, None]), axis=1)
        return 1.25 * np.where(valid, np.abs(vals), 0.0).max(axis=1)

    x2, x3, x4, x5 = (peak(lon_c, k) for k in (2, 3, 4, 5))
    y2, y3, y4, y5 = (peak(lat_c, k) for k in (2, 3, 4, 5))
    c = dt * dt / 8.0
    excess = batch.excess.copy()
    excess[:, 0] += c * x4  # a_min <= x''
    a = limits.a_max
    m_fa2 = c * 2.0 * (x3 * x3 + x2 * x4 + y3 * y3 + y2 * y4)
    excess[:, 1] += a - np.sqrt(np.maximum(a * a - m_fa2, 0.0))  # f_a^2 <= a_max^2 - margin
    v_min = batch.min_speed - c * x3
    excess[:, 2] = np.where(
        v_min <= limits.min_speed, limits.min_speed - v_min + 2 * _TOL, excess[:, 2]
    )
    excess[:, 3] += c * y4
    excess[:, 4] += c * y5
    excess[:, 5] += c * x5
    return excess


@lru_cache(maxsize=16)
def _grid_matrix(n_steps: int, dt: float) -> FloatArray:
    """(4, n_steps, WIDTH): value and first three derivatives' rows of the Vandermonde matrix."""
    t = np.arange(n_steps, dtype=np.float64) * dt
    v = vandermonde(t, WIDTH)
    out = np.einsum("mi,kij->kmj", v, derivative_stack(WIDTH))
    out.setflags(write=False)
    return out


def _evaluate_chunk(
    lon: FloatArray, lat: FloatArray, T: FloatArray, limits: Limits, dt: float
) -> CandidateBatch:
    # one step past the longest T, so that every candidate has a sample beyond its T, which takes
    # its end value: without it the longest candidate's x'(T) etc. would never be sampled
    n_steps = int(math.floor(T.max() / dt + 1e-9)) + 2
    g = _grid_matrix(n_steps, dt)  # (4, m, W)
    # the end point T itself, which the grid may miss; rows: value and derivatives 1..3 at T
    tv = vandermonde(T, WIDTH)  # (n, W)
    d = derivative_stack(WIDTH)
    m_end = tv @ d  # (4, n, W): row k dotted with c gives the k-th derivative at T
    x_end = (m_end * lon).sum(axis=-1)  # (4, n)
    y_end = (m_end * lat).sum(axis=-1)
    t_grid = np.arange(n_steps) * dt
    beyond = t_grid[:, None] > T[None, :] + 1e-9  # (m, n) samples past a candidate's T

    def rows(g_k: FloatArray, c: FloatArray, end: FloatArray) -> FloatArray:
        # past T a candidate takes its end value, which is sampled anyway: peaks are unchanged
        a = g_k @ c.T
        np.copyto(a, np.broadcast_to(end, a.shape), where=beyond)
        return a

    vx = rows(g[1], lon, x_end[1])
    ax = rows(g[2], lon, x_end[2])
    jx = rows(g[3], lon, x_end[3])
    ay = rows(g[2], lat, y_end[2])
    jy = rows(g[3], lat, y_end[3])
    vy = rows(g[1], lat, y_end[1])
    max_ax, min_ax = ax.max(axis=0), ax.min(axis=0)
    max_ay = np.maximum(ay.max(axis=0), -ay.min(axis=0))
    max_jx = np.maximum(jx.max(axis=0), -jx.min(axis=0))
    max_jy = np.maximum(jy.max(axis=0), -jy.min(axis=0))
    max_fa = np.sqrt((ax * ax + ay * ay).max(axis=0))
    min_vx = vx.min(axis=0)
    max_heading = np.arctan2(np.abs(vy), vx).max(axis=0)
    off = np.full_like(T, -np.inf)
    excess = np.stack(
        [
            limits.a_min - min_ax,
            max_fa - limits.a_max,
            np.where(min_vx <= limits.min_speed, limits.min_speed - min_vx + 2 * _TOL, -1.0),
            max_ay - limits.lat_acc_max if limits.lat_acc_max is not None else off,
            max_jy - limits.lat_jerk_max if limits.lat_jerk_max is not None else off,
            max_jx - limits.lon_jerk_max if limits.lon_jerk_max is not None else off,
            max_heading - limits.max_heading if limits.max_heading is not None else off,
        ],
        axis=1,
    )
    return CandidateBatch(
        T=T,
        feasible=np.all(excess <= _TOL, axis=1),
        excess=excess,
        max_lon_acc=max_ax,
        min_lon_acc=min_ax,
        max_lat_acc=max_ay,
        max_lon_jerk=max_jx,
        max_lat_jerk=max_jy,
        max_fa=max_fa,
        min_speed=min_vx,
        distance=x_end[0],
    )


__all__ = ["WIDTH", "CandidateBatch", "evaluate_candidates", "excess_between_samples"]
