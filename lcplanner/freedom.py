"""The free parameter of the higher orders as a design variable: the quintic's end position d and
the sextic's a6.

For one duration T the longitudinal polynomials of order 5 and 6 through the boundary conditions
form a one-parameter family around the quartic x4 (docs/errata.md, entries 5 and 6)::

    sextic:  x(t) = x4(t) + a6 t^3 (t - T)^3                     (d from eq. 10)
    quintic: x(t) = x4(t) + (d - d10) (10 s^3 - 15 s^4 + 6 s^5),  s = t / T, d10 = eq. 10's d

So x and all its derivatives are affine in the free parameter u (a6, or d - d10), with a basis
b(t) that vanishes, with its first two derivatives, at both ends (the quintic's step: at t = 0, and
at T after its value 1). Every limit of :class:`~lcplanner.params.Limits` at one sample time is
then linear or convex in u:

- ``a_min <= x''``, ``x' > min_speed`` and ``|x'''| <= lon_jerk_max``: linear, a half-line each;
- ``f_a = sqrt(x''^2 + y''^2) <= a_max`` (as :meth:`LaneChangeTrajectory.check` and
  :func:`~lcplanner.batches.evaluate_candidates` compute it): y'' does not depend on u, so it is
  ``|x''| <= sqrt(a_max^2 - y''^2)``, an interval (empty where |y''| > a_max); f_a itself, the norm
  of an affine function of u, is convex in u;
- the lateral limits do not depend on u.

The set of u meeting every limit at every sample is therefore an intersection of intervals: one
interval (or empty), computed here exactly from the same samples the constraint check uses
(k dt < T and T itself). The peak of f_a over the samples is a maximum of convex functions of u,
so it is convex, and its minimiser (a one-variable minimax) is found by bisection on the sign of
its slope, finished exactly at the intersection or vertex of the active parabolas.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .closed_forms import lat_terms, lon_terms
from .params import Limits
from .polynomial import derivative_matrix

FloatArray = NDArray[np.float64]
WIDTH = 8  # padded coefficient count, as lcplanner.batches
_TOL = 1e-9  # the constraint check's slack (lcplanner.constraints._TOL)
_FORWARD_EPS = 1e-6  # [m/s] x' must exceed min_speed strictly: the bound is kept this far inside
_BISECT = 20  # rounds of pruning and three halvings of the minimax bracket, at most

_D = tuple(derivative_matrix(WIDTH, k) for k in range(6))


# --- the family -------------------------------------------------------------------------------


def basis_coeffs(order: int, T: ArrayLike) -> FloatArray:
    """Coefficients (k, 8) of the basis b(t) that the free parameter multiplies.

    ``order`` 6: ``t^3 (t - T)^3`` (the parameter is a6 [m/s^6]); ``order`` 5: the smooth step
    ``10 s^3 - 15 s^4 + 6 s^5`` with s = t / T (the parameter is d - d10 [m]).
    """
    T_ = np.atleast_1d(np.asarray(T, dtype=float))
    out = np.zeros((T_.size, WIDTH))
    if order == 6:
        out[:, 3], out[:, 4], out[:, 5], out[:, 6] = -(T_**3), 3 * T_**2, -3 * T_, 1.0
    elif order == 5:
        out[:, 3], out[:, 4], out[:, 5] = 10 / T_**3, -15 / T_**4, 6 / T_**5
    else:
        raise ValueError(f"lon_order = {order!r}: only orders 5 and 6 have a free parameter")
    return out


def family(
    order: int, vi: float, vt: ArrayLike, T: ArrayLike, w: float, lat_order: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(x4, b, y) coefficient rows (k, 8) of the family at each (vt, T), broadcast together:
    the quartic (the member with u = 0), the basis of :func:`basis_coeffs`, the lateral step."""
    vt_, T_ = np.broadcast_arrays(np.atleast_1d(np.asarray(vt, float)), np.atleast_1d(T))
    T_ = np.asarray(T_, float)
    x4 = _rows(lon_terms(4, vi, vt_, T_, 0.0, None), T_.size)
    y = _rows(lat_terms(lat_order, w + 0.0 * T_, T_), T_.size)
    return x4, basis_coeffs(order, T_), y


def _rows(terms: list, k: int) -> FloatArray:
    out = np.zeros((k, WIDTH))
    for j, c in enumerate(terms):
        out[:, j] = c
    return out


# --- samples ----------------------------------------------------------------------------------


class _Samples:
    """The check's samples (k dt < T, then T) of polynomials for k candidates, padded to a common
    count m + 1 (column m is T itself); ``valid`` marks the real ones."""

    def __init__(self, T: FloatArray, dt: float):
        n = np.maximum(np.ceil(T / dt - 1e-9).astype(int), 1)  # grid samples before T
        m = int(n.max())
        self.grid = _grid_powers_t(m, float(dt))  # (8, m)
        self.end = np.power.outer(T, np.arange(WIDTH))  # (k, 8)
        self.valid = np.ones((T.size, m + 1), bool)
        self.valid[:, :m] = np.arange(m)[None, :] < n[:, None]

    def rows(self, c: FloatArray, k: int) -> FloatArray:
        """The k-th derivative of the polynomials ``c`` (k, 8) at the samples: (k, m + 1)."""
        ck = c @ _D[k].T
        return np.concatenate((ck @ self.grid, (ck * self.end).sum(axis=1)[:, None]), axis=1)


@lru_cache(maxsize=64)
def _grid_powers_t(m: int, dt: float) -> FloatArray:
    out = np.ascontiguousarray(np.power.outer(np.arange(m) * dt, np.arange(WIDTH)).T)
    out.setflags(write=False)
    return out


def _affine_interval(
    c: FloatArray,
    s: FloatArray,
    lo: FloatArray | float,
    hi: FloatArray | float,
    valid: NDArray[np.bool_],
) -> tuple[FloatArray, FloatArray]:
    """For each row, the u with ``lo <= c + u s <= hi`` at every valid column: (lo_u, hi_u);
    lo_u > hi_u where there is none. Columns where s is zero (relative to the row) must hold
    as they are, within the check's slack."""
    size = np.abs(s)
    scale = np.where(valid, size, 0.0).max(axis=1, keepdims=True)
    zero = size <= 1e-12 * np.maximum(scale, 1e-300)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (lo - c) / s
        b = (hi - c) / s
    pos = s > 0
    x_lo, x_hi = np.where(pos, a, b), np.where(pos, b, a)
    # bounds only from the valid columns where s is not zero (and not NaN: 0 / 0)
    use = valid & ~zero
    u_lo = np.where(use & ~np.isnan(x_lo), x_lo, -np.inf)
    u_hi = np.where(use & ~np.isnan(x_hi), x_hi, np.inf)
    fixed_bad = valid & zero & ((c < lo - _TOL) | (c > hi + _TOL))
    lo_u, hi_u = u_lo.max(axis=1), u_hi.min(axis=1)
    bad = fixed_bad.any(axis=1)
    return np.where(bad, np.inf, lo_u), np.where(bad, -np.inf, hi_u)


# --- the feasible set -------------------------------------------------------------------------


def feasible_interval(
    x4: FloatArray,
    b: FloatArray,
    y: FloatArray,
    T: ArrayLike,
    limits: Limits,
    dt: float = 0.05,
    fa: bool = True,
) -> FeasibleSet:
    """The interval [lo, hi] of the free parameter u meeting every limit, per candidate.

    Parameters
    ----------
    x4, b, y
        Coefficient rows (k, 8) from :func:`family`.
    T
        [s] durations (k,).
    limits
        The limits of :meth:`~lcplanner.trajectory.LaneChangeTrajectory.check`.
    dt
        [s] the check's sampling step.
    fa
        False leaves out f_a <= a_max (the other limits' interval, within which the f_a minimax
        is sought).

    Returns
    -------
    FeasibleSet
        Unpacks as ``lo, hi``, arrays (k,); ``lo > hi`` (inf, -inf) where no u meets every
        limit. Exact for the samples: every u inside passes the check (within its slack of
        1e-9), every u outside fails it. :meth:`FeasibleSet.between` gives the interval kept
        between the samples too, from the same samples.
    """
    T_ = np.atleast_1d(np.asarray(T, float))
    return FeasibleSet(_Samples(T_, dt), x4, b, y, T_, limits, fa, dt)


class FeasibleSet:
    """The values of the free parameter meeting every limit (:func:`feasible_interval`): the
    sample-exact interval ``lo, hi`` (what the object unpacks as) and :meth:`between`."""

    def __init__(
        self,
        smp: _Samples,
        x4: FloatArray,
        b: FloatArray,
        y: FloatArray,
        T: FloatArray,
        limits: Limits,
        fa: bool,
        dt: float,
    ) -> None:
        self._smp, self._x4, self._b, self._y, self._T = smp, x4, b, y, T
        self._limits, self._fa, self._dt = limits, fa, dt
        # the samples of each family member's derivatives, made once: both intervals and the
        # bounds of between() ask for the same ones
        self._samples: dict[tuple[str, int], FloatArray] = {}
        self._lat_bad: NDArray[np.bool_] | None = None
        self.lo, self.hi = self._interval(None)

    def _lateral_bad(self) -> NDArray[np.bool_]:
        """Per candidate, whether a lateral limit fails at a sample (made once: the lateral
        limits do not depend on u, nor on the margins of between(); they hold for every u or
        for none)."""
        if self._lat_bad is None:
            limits, v = self._limits, self._smp.valid
            bad = np.zeros(self._T.size, bool)
            if limits.lat_acc_max is not None:
                bad |= (v & (np.abs(self._rows("y", 2)) > limits.lat_acc_max + _TOL)).any(axis=1)
            if limits.lat_jerk_max is not None:
                bad |= (v & (np.abs(self._rows("y", 3)) > limits.lat_jerk_max + _TOL)).any(axis=1)
            self._lat_bad = bad
        return self._lat_bad

    def _rows(self, which: str, k: int) -> FloatArray:
        """The k-th derivative of ``x4``, ``b`` or ``y`` (``which``) at the samples
        (:meth:`_Samples.rows`), computed on the first call."""
        got = self._samples.get((which, k))
        if got is None:
            c = {"x4": self._x4, "b": self._b, "y": self._y}[which]
            got = self._samples[(which, k)] = self._smp.rows(c, k)
        return got

    def __iter__(self) -> Iterator[FloatArray]:
        return iter((self.lo, self.hi))

    def between(self) -> tuple[FloatArray, FloatArray]:
        """The interval (inside the sample-exact one) whose values meet the limits between the
        samples too: each bound on x', x'', x''' and f_a^2 is first tightened by dt^2 / 8 times a
        bound on the quantity's second derivative over the sample-exact interval (a function
        sampled every dt exceeds its largest sample by at most that), so that a value at an end
        meets the limits at any finer step too. The planner uses it, since its choices sit at an
        end of the interval (the a6 nearest the given one)."""
        dt = self._dt
        lo, hi = self.lo, self.hi
        U = np.where(lo <= hi, np.maximum(np.abs(lo), np.abs(hi)), 0.0)
        U = np.where(np.isfinite(U), U, 0.0)  # an unbounded interval: b = 0 (the quartic)
        v = self._smp.valid

        def peak(which: str, k: int) -> FloatArray:
            return np.where(v, np.abs(self._rows(which, k)), 0.0).max(axis=1)

        def bound(k: int) -> FloatArray:
            # max |x^(k)| over the interval, from the samples, with a quarter to spare
            return 1.25 * (peak("x4", k) + U * peak("b", k))

        x2, x3, x4_, x5 = bound(2), bound(3), bound(4), bound(5)
        y2, y3, y4 = (1.25 * peak("y", k) for k in (2, 3, 4))
        c = dt * dt / 8
        margins = (c * x3, c * x4_, c * x5, c * 2 * (x3 * x3 + x2 * x4_ + y3 * y3 + y2 * y4))
        return self._interval(margins)

    def _interval(self, margins: tuple[FloatArray, ...] | None) -> tuple[FloatArray, FloatArray]:
        """The sample-exact interval, each bound tightened by ``margins`` (per candidate: on x',
        x'', x''' and f_a^2) where given."""
        T_, limits, rows = self._T, self._limits, self._rows
        k = T_.size
        zero = np.zeros((k, 1))
        m1, m2, m3, mh = (zero,) * 4 if margins is None else (m[:, None] for m in margins)
        v = self._smp.valid
        inf = np.inf
        ax0, axb = rows("x4", 2), rows("b", 2)
        ay = rows("y", 2)
        lo_x2 = limits.a_min + m2 + 0.0 * ax0
        hi_x2 = np.full_like(ax0, inf)
        fa_bad = np.zeros(T_.size, bool)  # |y''| alone above a_max somewhere
        if self._fa:
            r2 = limits.a_max**2 - mh - ay**2
            fa_bad |= (v & (r2 < -2 * limits.a_max * _TOL)).any(axis=1)
            r = np.sqrt(np.maximum(r2, 0.0))
            lo_x2, hi_x2 = np.maximum(lo_x2, -r), r
        lo, hi = _affine_interval(ax0, axb, lo_x2, hi_x2, v)
        vx0, vxb = rows("x4", 1), rows("b", 1)
        lo1, hi1 = _affine_interval(vx0, vxb, limits.min_speed + _FORWARD_EPS + m1, inf, v)
        lo, hi = np.maximum(lo, lo1), np.minimum(hi, hi1)
        if limits.lon_jerk_max is not None:
            j = limits.lon_jerk_max - m3
            lo3, hi3 = _affine_interval(rows("x4", 3), rows("b", 3), -j, j, v)
            lo, hi = np.maximum(lo, lo3), np.minimum(hi, hi3)
        empty = fa_bad | self._lateral_bad() | (lo > hi)
        return np.where(empty, inf, lo), np.where(empty, -inf, hi)


def nearest(u: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> FloatArray:
    """The value of each interval nearest ``u`` (NaN where the interval is empty)."""
    lo_, hi_ = np.asarray(lo, float), np.asarray(hi, float)
    return np.where(lo_ <= hi_, np.clip(u, lo_, np.maximum(lo_, hi_)), np.nan)


# --- minimax of f_a ---------------------------------------------------------------------------


def peak_fa(
    x4: FloatArray, b: FloatArray, y: FloatArray, T: ArrayLike, u: ArrayLike, dt: float = 0.05
) -> FloatArray:
    """[m/s^2] the peak f_a over the check's samples of each candidate at parameter u."""
    T_ = np.atleast_1d(np.asarray(T, float))
    smp = _Samples(T_, dt)
    u_ = np.broadcast_to(np.asarray(u, float), T_.shape)
    q = smp.rows(x4, 2) + u_[:, None] * smp.rows(b, 2)
    fa2 = np.where(smp.valid, q * q + smp.rows(y, 2) ** 2, -np.inf)
    return np.sqrt(fa2.max(axis=1))


def minimax_fa(
    x4: FloatArray,
    b: FloatArray,
    y: FloatArray,
    T: ArrayLike,
    lo: ArrayLike = -np.inf,
    hi: ArrayLike = np.inf,
    dt: float = 0.05,
) -> tuple[FloatArray, FloatArray]:
    """The u in [lo, hi] minimising the peak f_a over the check's samples, and that peak.

    g(u) = max_j q_j(u), q_j(u) = (A_j + u B_j)^2 + y''_j^2, is a maximum of convex parabolas,
    so convex. Its minimiser over [lo, hi] lies between the smallest and largest vertex
    -A_j / B_j (clipped to [lo, hi]). On a bracket [L, R] no parabola whose largest value there
    is below the largest of the parabolas' smallest values can be the maximum anywhere in it:
    those are dropped, the bracket is halved on the slope of the active parabola until a few
    remain, and the minimum is then taken exactly among the bracket's ends, the remaining
    parabolas' vertices and their pairwise crossings. NaN where the interval is empty.
    """
    T_ = np.atleast_1d(np.asarray(T, float))
    k = T_.size
    smp = _Samples(T_, dt)
    A, B = smp.rows(x4, 2), smp.rows(b, 2)
    Y2 = smp.rows(y, 2) ** 2
    lo_ = np.broadcast_to(np.asarray(lo, float), (k,))
    hi_ = np.broadcast_to(np.asarray(hi, float), (k,))
    u = np.full(k, np.nan)
    peak = np.full(k, np.nan)
    for i in range(k):
        if lo_[i] <= hi_[i]:
            v = smp.valid[i]
            u[i], g = _minimax_one(A[i, v], B[i, v], Y2[i, v], float(lo_[i]), float(hi_[i]))
            peak[i] = math.sqrt(g)
    return u, peak


def _minimax_one(
    A: FloatArray, B: FloatArray, Y2: FloatArray, lo: float, hi: float
) -> tuple[float, float]:
    """(argmin, min) over [lo, hi] of max_j (A_j + u B_j)^2 + Y2_j for one candidate."""
    moving = B != 0
    if not moving.any():  # g does not depend on u
        u0 = min(max(0.0, lo), hi)
        return u0, float((A * A + Y2).max())
    vert = -A[moving] / B[moving]
    left = min(max(float(vert.min()), lo), hi)
    right = min(max(float(vert.max()), lo), hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        vx = np.where(moving, -A / B, 0.0)
    for _ in range(_BISECT):
        # drop the parabolas that cannot be the maximum anywhere in [left, right]
        qmin = A + np.clip(vx, left, right) * B
        qmin = qmin * qmin + Y2
        ql, qr = A + left * B, A + right * B
        qmax = np.maximum(ql * ql, qr * qr) + Y2
        keep = qmax >= qmin.max() - 1e-12 * max(float(qmax.max()), 1.0)
        A, B, Y2, vx = A[keep], B[keep], Y2[keep], vx[keep]
        if A.size <= 6 or right - left <= 1e-15 * max(abs(left), abs(right), 1e-300):
            break
        for _ in range(3):
            mid = 0.5 * (left + right)
            q = A + mid * B
            j = int((q * q + Y2).argmax())
            if B[j] * (A[j] + mid * B[j]) > 0:  # g rises at mid: the minimum is to its left
                right = mid
            else:
                left = mid
    # exact: the ends, the vertices, the pairwise crossings of what remains
    cands = [np.array([left, right]), vx[B != 0]]
    ii, jj = np.triu_indices(A.size, 1)
    qa = B[ii] ** 2 - B[jj] ** 2
    qb = 2 * (A[ii] * B[ii] - A[jj] * B[jj])
    qc = A[ii] ** 2 + Y2[ii] - A[jj] ** 2 - Y2[jj]
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = np.sqrt(np.maximum(qb * qb - 4 * qa * qc, 0.0))
        quad = np.abs(qa) > 1e-300
        cands += [
            np.where(quad, (-qb + disc) / (2 * qa), -qc / qb),
            np.where(quad, (-qb - disc) / (2 * qa), -qc / qb),
        ]
    c = np.concatenate(cands)
    c = np.clip(c[np.isfinite(c)], left, right)
    q = A[None, :] + c[:, None] * B[None, :]
    g = (q * q + Y2[None, :]).max(axis=1)
    best = int(g.argmin())
    return float(c[best]), float(g[best])


# --- the shortest feasible duration -----------------------------------------------------------


def shortest_duration(
    order: int,
    vi: float,
    vt: float,
    w: float,
    lat_order: int,
    limits: Limits,
    t_lo: float,
    t_hi: float,
    dt: float = 0.05,
    t_step: float = 0.25,
    tol: float = 1e-3,
) -> tuple[float, float]:
    """[s] the shortest T in [t_lo, t_hi] at which some value of the order's free parameter meets
    every limit (order 4: the quartic itself), and the parameter chosen there (the f_a minimax
    within the feasible interval; NaN for order 4). ``(nan, nan)`` where no T works.

    The grid t_lo, t_lo + t_step, ... finds the first feasible T; bisection between it and the
    grid point before narrows it to ``tol``.
    """

    def rows(T: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        # the family at durations T; the quartic is the sextic's member with b = 0
        x4, b, y = family(6 if order == 4 else order, vi, vt, T, w, lat_order)
        return (x4, np.zeros_like(b), y) if order == 4 else (x4, b, y)

    def feasible_at(T: FloatArray) -> NDArray[np.bool_]:
        lo, hi = feasible_interval(*rows(T), T, limits, dt)
        return lo <= hi

    grid = np.arange(t_lo, t_hi + 0.5 * t_step, t_step)
    grid = grid[grid <= t_hi + 1e-9]
    ok = feasible_at(grid)
    if not ok.any():
        return math.nan, math.nan
    i = int(np.argmax(ok))
    if i > 0:
        a, c = float(grid[i - 1]), float(grid[i])
        while c - a > tol:
            m = 0.5 * (a + c)
            if feasible_at(np.array([m]))[0]:
                c = m
            else:
                a = m
        t_best = c
    else:
        t_best = float(grid[0])
    if order == 4:
        return t_best, math.nan
    T = np.array([t_best])
    x4, b, y = rows(T)
    # the f_a minimax within the interval of the other limits: a6, or d - d10 for the quintic
    lo_o, hi_o = feasible_interval(x4, b, y, T, limits, dt, fa=False)
    u = float(minimax_fa(x4, b, y, T, lo_o, hi_o, dt)[0][0])
    return t_best, u if order == 6 else u + t_best * (vi + vt) / 2


__all__ = [
    "basis_coeffs",
    "family",
    "FeasibleSet",
    "feasible_interval",
    "minimax_fa",
    "nearest",
    "peak_fa",
    "shortest_duration",
]
