"""Polynomials of time and a general boundary-value solver.

Coefficients are stored in ascending powers, ``[c0, c1, ..., cn]``. Evaluation of a value or any
derivative is vectorised over time, and :class:`PolynomialBatch` evaluates many polynomials of the
same (padded) order at once with one matrix product.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import BoundaryValueError

FloatArray = NDArray[np.float64]


@lru_cache(maxsize=64)
def derivative_matrix(n_coeffs: int, k: int) -> FloatArray:
    """Matrix ``D`` with ``D @ c`` the coefficients of the k-th derivative (same length, padded)."""
    d = np.zeros((n_coeffs, n_coeffs))
    for j in range(k, n_coeffs):
        d[j - k, j] = math.perm(j, k)
    d.setflags(write=False)
    return d


def _falling(j: np.ndarray, k: int) -> np.ndarray:
    """j (j-1) ... (j-k+1), elementwise; 1 for k = 0."""
    out = np.ones_like(j, dtype=float)
    for i in range(k):
        out = out * (j - i)
    return out


class Polynomial:
    """A polynomial of time, ``p(t) = sum_j coeffs[j] t**j``.

    Parameters
    ----------
    coeffs
        Coefficients in ascending powers. Stored as a read-only float array.
    """

    __slots__ = ("coeffs",)

    def __init__(self, coeffs: ArrayLike) -> None:
        c = np.array(coeffs, dtype=float)
        if c.ndim != 1 or c.size == 0:
            raise ValueError("coeffs must be a non-empty 1-D sequence")
        if isinstance(coeffs, list | tuple):
            # plain Python, several times cheaper than NumPy for a handful of numbers: a finite
            # sum has only finite terms (inf and NaN propagate); only an overflowing sum of
            # finite terms needs the term-by-term check
            finite = math.isfinite(sum(coeffs)) or all(map(math.isfinite, coeffs))
        else:
            finite = bool(np.isfinite(c).all())
        if not finite:
            raise ValueError("coeffs must be finite")
        c.setflags(write=False)
        self.coeffs = c

    @property
    def order(self) -> int:
        """Degree bound: ``len(coeffs) - 1``."""
        return self.coeffs.size - 1

    def __call__(self, t: ArrayLike, deriv: int = 0) -> FloatArray | float:
        """Value (``deriv=0``) or the ``deriv``-th derivative at scalar or array ``t``."""
        if deriv < 0:
            raise ValueError(f"deriv = {deriv}: must be a non-negative integer")
        c = self.coeffs
        n = c.size
        if deriv >= n:
            out = np.zeros_like(np.asarray(t, dtype=float))
            return float(out) if out.ndim == 0 else out
        if deriv:
            j = np.arange(deriv, n)
            c = c[deriv:] * _falling(j, deriv)
        tt = np.asarray(t, dtype=float)
        acc = np.full_like(tt, c[-1])
        for cj in c[-2::-1]:
            acc = acc * tt + cj
        return float(acc) if acc.ndim == 0 else acc

    def peak_abs(self, deriv: int, t0: float, t1: float) -> float:
        """Exact ``max |p^(deriv)(t)|`` over ``[t0, t1]``: at an end or where ``p^(deriv+1)``
        vanishes inside (no sampling, so a peak between samples is not missed)."""
        if not t0 <= t1:
            raise ValueError(f"[{t0}, {t1}]: need t0 <= t1")
        d = self.derivative(deriv + 1).coeffs
        # terms that cannot matter on the interval (rounding-size leading coefficients) would
        # send roots to infinity: drop them at their size on [t0, t1]
        size = np.abs(d) * max(1.0, abs(t0), abs(t1)) ** np.arange(d.size)
        keep = np.flatnonzero(size > 1e-14 * size.max()) if size.max() > 0 else np.zeros(0, int)
        d = d[: keep[-1] + 1] if len(keep) else d[:1]
        ts = [t0, t1]
        if d.size > 1:
            r = np.roots(d[::-1])
            r = r.real[np.abs(r.imag) <= 1e-9 * np.maximum(1.0, np.abs(r.real))]
            ts.extend(float(x) for x in r if t0 < x < t1)
        return float(np.max(np.abs(self(np.asarray(ts), deriv))))

    def derivative(self, k: int = 1) -> Polynomial:
        """The k-th derivative as a polynomial."""
        if k < 0:
            raise ValueError(f"k = {k}: must be a non-negative integer")
        if k >= self.coeffs.size:
            return Polynomial([0.0])
        j = np.arange(k, self.coeffs.size)
        return Polynomial(self.coeffs[k:] * _falling(j, k))

    def __repr__(self) -> str:
        return f"Polynomial({np.array2string(self.coeffs, precision=6, separator=', ')})"


class PolynomialBatch:
    """Many polynomials with coefficients padded to one length, evaluated together.

    Parameters
    ----------
    coeffs
        Array of shape ``(n, order + 1)``, ascending powers along the last axis.
    """

    __slots__ = ("coeffs",)

    def __init__(self, coeffs: ArrayLike) -> None:
        c = np.array(coeffs, dtype=float)
        if c.ndim != 2 or c.shape[1] == 0:
            raise ValueError("coeffs must have shape (n, order + 1)")
        c.setflags(write=False)
        self.coeffs = c

    def __len__(self) -> int:
        return self.coeffs.shape[0]

    def __getitem__(self, i: int) -> Polynomial:
        return Polynomial(self.coeffs[i])

    def __call__(self, t: ArrayLike, deriv: int = 0) -> FloatArray:
        """Values at ``t``: shape ``(n, len(t))`` for a 1-D common ``t``, or ``(n, m)`` for a
        per-polynomial ``t`` of shape ``(n, m)``."""
        tt = np.asarray(t, dtype=float)
        n_c = self.coeffs.shape[1]
        c = self.coeffs @ derivative_matrix(n_c, deriv).T  # derivative coefficients, padded
        if tt.ndim <= 1:
            return c @ vandermonde(tt.reshape(-1), n_c).T
        if tt.shape[0] != len(self):
            raise ValueError("per-polynomial t must have one row per polynomial")
        acc = np.repeat(c[:, -1:], tt.shape[1], axis=1)
        for j in range(n_c - 2, -1, -1):
            acc = acc * tt + c[:, j : j + 1]
        return acc


def vandermonde(t: FloatArray, n_coeffs: int) -> FloatArray:
    """``V[i, j] = t[i] ** j`` for ``j < n_coeffs``: the powers of a batch's sample times."""
    return np.power.outer(t, np.arange(n_coeffs, dtype=float))


@lru_cache(maxsize=8)
def derivative_stack(n_coeffs: int) -> FloatArray:
    """(4, n, n): ``D_k`` for k = 0..3, so that ``D @ c`` gives value, speed, acceleration and
    jerk coefficients of a padded coefficient vector (read-only)."""
    out = np.stack([derivative_matrix(n_coeffs, k) for k in range(4)])
    out.setflags(write=False)
    return out


def pad_coeffs(c: FloatArray, width: int) -> FloatArray:
    """Coefficient rows ``(k, n)`` zero-padded to ``(k, width)`` (``c`` itself if already so).

    Raises
    ------
    ValueError
        If ``n > width``: polynomial orders above ``width - 1`` are not supported.
    """
    if c.shape[1] > width:
        raise ValueError(f"polynomial orders above {width - 1} are not supported")
    if c.shape[1] == width:
        return c
    out = np.zeros((c.shape[0], width))
    out[:, : c.shape[1]] = c
    return out


def values_at(c: FloatArray, t: FloatArray) -> FloatArray:
    """``(k,)``: polynomial ``i`` of the rows ``c`` (k, n) at its own time ``t[i]``."""
    return (c * vandermonde(t, c.shape[1])).sum(axis=1)


Condition = Sequence[float | None]


def solve_boundary_value(
    order: int,
    duration: float,
    start: Condition,
    end: Condition,
    fixed: Mapping[int, float] | None = None,
) -> Polynomial:
    """Coefficients of the polynomial of degree ``order`` meeting conditions at 0 and at T.

    Parameters
    ----------
    order
        Degree of the polynomial (``order + 1`` coefficients).
    duration
        T [s], the time of the end conditions; must be positive and finite.
    start, end
        ``start[k]`` is the required k-th derivative at t = 0 (``end[k]`` at t = T); ``None``
        leaves that derivative free.
    fixed
        Coefficients fixed in advance, ``{power: value}`` (for example the sextic's free a6).

    Returns
    -------
    Polynomial
        The unique polynomial meeting every condition.

    Raises
    ------
    BoundaryValueError
        If the conditions do not determine the polynomial: fewer or more conditions than free
        coefficients, or a singular system.

    Notes
    -----
    One duration of :func:`solve_boundary_values`, the solver of every batch: the system is
    solved in normalised time s = t / T, where it is a matrix of small integers (falling
    factorials), so its conditioning does not depend on T; the coefficients are scaled back by
    T^-j afterwards.
    """
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration = {duration!r}: must be a finite number > 0")
    return Polynomial(solve_boundary_values(order, np.array([duration]), start, end, fixed)[0])


def solve_boundary_values(
    order: int,
    durations: FloatArray,
    start: Condition,
    end: Condition,
    fixed: Mapping[int, float] | None = None,
) -> FloatArray:
    """:func:`solve_boundary_value` for many durations at once: coefficient rows ``(k, order+1)``.

    The normalised system does not depend on T, so it is factorised once and solved for every
    duration's right-hand side together.

    Parameters
    ----------
    order, start, end, fixed
        As for :func:`solve_boundary_value` (the same conditions for every duration).
    durations
        T [s], shape ``(k,)``, each positive and finite.
    """
    if not isinstance(order, int) or isinstance(order, bool) or order < 0 or order > 20:
        raise ValueError(f"order = {order!r}: must be an integer in [0, 20]")
    T = np.asarray(durations, dtype=float)
    if T.ndim != 1 or not bool(np.all(np.isfinite(T) & (T > 0))):
        raise ValueError("durations must be finite numbers > 0, shape (k,)")
    fixed = dict(fixed or {})
    n = order + 1
    for j, value in fixed.items():
        if not 0 <= j < n:
            raise BoundaryValueError(f"fixed coefficient of power {j} outside 0..{order}")
        if not math.isfinite(value):
            raise BoundaryValueError(f"fixed coefficient of power {j} is not finite")
    free = [j for j in range(n) if j not in fixed]
    t_list = T.tolist()
    rows: list[np.ndarray] = []
    rhs: list[FloatArray] = []
    jj = np.arange(n)
    for at_end, conds in ((False, start), (True, end)):
        for k, cond in enumerate(conds):
            if cond is None:
                continue
            if not math.isfinite(cond):
                raise BoundaryValueError(f"condition on derivative {k} is not finite")
            # d^k/dt^k of q_j s^j with s = t/T is T^-k q_j j!/(j-k)! s^(j-k)
            if at_end:
                row = _falling(jj, k) * (jj >= k)
            else:
                row = np.where(jj == k, float(math.factorial(k)), 0.0)
            rows.append(row)
            # Python's float power, term by term: NumPy's integer power rounds differently
            rhs.append(np.array([cond * t**k for t in t_list]))
    n_eq, n_free = len(rows), len(free)
    if n_eq != n_free:
        what = "under" if n_eq < n_free else "over"
        raise BoundaryValueError(
            f"{what}-determined: {n_eq} conditions for {n_free} free coefficients of a "
            f"degree-{order} polynomial"
        )
    if n_free == 0:
        return np.tile(np.array([fixed[j] for j in range(n)], dtype=float), (T.size, 1))
    a = np.array(rows)
    b = np.array(rhs)  # (n_eq, k)
    scale = T[:, None] ** jj.astype(float)  # (k, n)
    q_fixed = np.array([fixed.get(j, 0.0) for j in range(n)]) * scale  # (k, n)
    b = b - a @ q_fixed.T
    a_free = a[:, free]
    if np.linalg.matrix_rank(a_free) < n_free:
        raise BoundaryValueError("singular system: the conditions are not independent")
    q = q_fixed.copy()
    q[:, free] = np.linalg.solve(a_free, b).T
    return q / scale
