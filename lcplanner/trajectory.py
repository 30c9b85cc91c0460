"""Lane-change trajectories: x(t) paired with y(t), their kinematics and constraint checks.

A trajectory lives in the road frame: x along the road, y to the left, both in metres, time from
the start of the manoeuvre. Past its duration T it continues straight at the final speed, so it
can be evaluated (and checked for collisions) beyond the manoeuvre.

The constraints and the report of a check are :mod:`lcplanner.constraints`; many candidates
checked at once, :mod:`lcplanner.batches` (both re-exported here).
"""

from __future__ import annotations

import dataclasses
import math
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .batches import WIDTH, CandidateBatch, evaluate_candidates, excess_between_samples
from .closed_forms import (
    LAT_ORDERS,
    LAT_WIDTH,
    LON_ORDERS,
    LON_WIDTH,
    _overflow_message,
    check_finite,
    check_lat_scalars,
    check_lon_scalars,
    check_order,
    check_positive,
    check_speed,
    lat_terms,
    lon_terms,
)
from .constraints import _TOL, CONSTRAINTS, ConstraintReport, Violation, _heading_peak
from .params import Limits
from .polynomial import (
    Polynomial,
    derivative_stack,
    solve_boundary_value,
    vandermonde,
)
from .timing import lane_change_distance

FloatArray = NDArray[np.float64]


@dataclasses.dataclass(frozen=True, slots=True, eq=False)  # arrays: compared by identity
class TrajectorySamples:
    """Kinematics of a trajectory at times ``t``; every field is an array of the same shape."""

    t: FloatArray  # [s]
    x: FloatArray  # [m] along the road
    y: FloatArray  # [m] to the left
    vx: FloatArray  # [m/s]
    vy: FloatArray  # [m/s]
    ax: FloatArray  # [m/s^2] longitudinal acceleration x''
    ay: FloatArray  # [m/s^2] lateral acceleration y''
    jx: FloatArray  # [m/s^3] longitudinal jerk x'''
    jy: FloatArray  # [m/s^3] lateral jerk y'''

    @property
    def speed(self) -> FloatArray:
        """[m/s] magnitude of the velocity."""
        return np.hypot(self.vx, self.vy)

    @property
    def heading(self) -> FloatArray:
        """[rad] direction of motion, counter-clockwise from the road's +x axis."""
        return np.arctan2(self.vy, self.vx)

    @property
    def angle_deg(self) -> FloatArray:
        """[deg] SUMO's navigational angle (0 = north, clockwise) for a road along +x."""
        return np.mod(90.0 - np.degrees(self.heading), 360.0)

    @property
    def curvature(self) -> FloatArray:
        """[1/m] signed curvature of the path, positive to the left."""
        v2 = self.vx**2 + self.vy**2
        return (self.vx * self.ay - self.vy * self.ax) / np.maximum(v2, 1e-12) ** 1.5

    @property
    def fa(self) -> FloatArray:
        """[m/s^2] combined acceleration, eq. 11 corrected: sqrt(x''^2 + y''^2)."""
        return np.hypot(self.ax, self.ay)


class LaneChangeTrajectory:
    """x(t) and y(t) of one manoeuvre over ``[0, duration]``.

    Parameters
    ----------
    lon, lat
        Longitudinal and lateral polynomials of time since the start of the manoeuvre [m].
    duration
        T [s], the end of the manoeuvre; beyond it the motion continues straight at x'(T).
    """

    __slots__ = ("_lon", "_lat", "_sizes", "_packed", "duration", "_table")
    _lon: Polynomial | None
    _lat: Polynomial | None

    def __init__(self, lon: Polynomial, lat: Polynomial, duration: float) -> None:
        if not (isinstance(duration, int | float) and 0 < duration < math.inf):
            check_positive("duration", duration, "s")
        if lon.coeffs.size > WIDTH or lat.coeffs.size > WIDTH:
            raise ValueError(f"polynomial orders above {WIDTH - 1} are not supported")
        packed = np.zeros(2 * WIDTH)
        packed[: lon.coeffs.size] = lon.coeffs
        packed[WIDTH : WIDTH + lat.coeffs.size] = lat.coeffs
        self._init(packed, (lon.coeffs.size, lat.coeffs.size), float(duration))
        self._lon, self._lat = lon, lat

    def _init(self, packed: FloatArray, sizes: tuple[int, int], duration: float) -> None:
        self._packed = packed  # [x coefficients, padded to WIDTH | y coefficients, padded]
        self._sizes = sizes
        self.duration = duration
        self._table: FloatArray | None = None
        self._lon: Polynomial | None = None
        self._lat: Polynomial | None = None

    @classmethod
    def from_coefficients(
        cls, lon: list[float], lat: list[float], duration: float
    ) -> LaneChangeTrajectory:
        """A trajectory from plain coefficient lists (ascending powers), without building the
        polynomial objects until they are asked for: the cheap path of one closed-form plan."""
        nx, ny = len(lon), len(lat)
        if nx > WIDTH or ny > WIDTH:
            raise ValueError(f"polynomial orders above {WIDTH - 1} are not supported")
        if not (isinstance(duration, int | float) and 0 < duration < math.inf):
            check_positive("duration", duration, "s")
        # a finite plain-Python sum has only finite terms (inf and NaN propagate) and costs a
        # tenth of NumPy's check; only a sum of finite terms that overflows needs them one by one
        if not (math.isfinite(sum(lon) + sum(lat)) or all(map(math.isfinite, [*lon, *lat]))):
            raise ValueError("coefficients must be finite")
        packed = np.array([*lon, *_ZEROS[: WIDTH - nx], *lat, *_ZEROS[: WIDTH - ny]], float)
        self = cls.__new__(cls)
        self._init(packed, (nx, ny), float(duration))
        return self

    @property
    def lon(self) -> Polynomial:
        """x(t) [m], the longitudinal polynomial."""
        if self._lon is None:
            self._lon = Polynomial(self._packed[: self._sizes[0]])
        return self._lon

    @property
    def lat(self) -> Polynomial:
        """y(t) [m], the lateral polynomial."""
        if self._lat is None:
            self._lat = Polynomial(self._packed[WIDTH : WIDTH + self._sizes[1]])
        return self._lat

    @property
    def table(self) -> FloatArray:
        """(WIDTH, 8): coefficients of x, y, x', y', x'', y'', x''', y''' as columns."""
        if self._table is None:
            c = self._packed.reshape(2, WIDTH).T
            # (4, W, 2) -> (W, 4, 2) -> (W, 8)
            self._table = (derivative_stack(WIDTH) @ c).transpose(1, 0, 2).reshape(WIDTH, 8)
        return self._table

    def evaluate(self, t: ArrayLike) -> TrajectorySamples:
        """Kinematics at times ``t`` [s] (scalar or 1-D array, all >= 0)."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        if tt.ndim != 1 or not np.all(np.isfinite(tt) & (tt >= 0)):
            raise ValueError("t must be finite times >= 0 s")
        T = self.duration
        v = vandermonde(np.minimum(tt, T), WIDTH) @ self.table
        beyond = tt > T
        if beyond.any():
            # straight continuation at the final speed, zero acceleration and jerk
            end = (T**_POWERS) @ self.table
            dt = tt[beyond] - T
            v[beyond] = 0.0
            v[beyond, 0] = end[0] + end[2] * dt
            v[beyond, 1] = end[1] + end[3] * dt
            v[beyond, 2] = end[2]
            v[beyond, 3] = end[3]
        return _samples(tt, v)

    def state_at(self, t: float) -> tuple[float, ...]:
        """Kinematics at one time ``t`` [s] >= 0 as plain floats:
        ``(x, y, vx, vy, ax, ay, jx, jy)``, with the straight continuation past T.

        The per-step path of a controller: a few microseconds, where :meth:`evaluate` spends
        tens on array handling.
        """
        if not (t >= 0.0 and t < math.inf):
            raise ValueError(f"t = {t!r}: must be a finite time >= 0 s")
        T = self.duration
        tc = t if t < T else T
        v = (np.array([tc**j for j in range(WIDTH)]) @ self.table).tolist()
        if t > T:
            dt = t - T
            return (v[0] + v[2] * dt, v[1] + v[3] * dt, v[2], v[3], 0.0, 0.0, 0.0, 0.0)
        return tuple(v)

    def sample(self, dt: float) -> TrajectorySamples:
        """Kinematics at 0, dt, 2 dt, ... and at T itself."""
        t, powers = _sample_grid(self.duration, dt)
        v = np.vstack((powers @ self.table, (self.duration**_POWERS) @ self.table))
        return _samples(np.append(t, self.duration), v)

    def check(self, limits: Limits, dt: float = 0.05) -> ConstraintReport:
        """Check the paper's constraints (a_min <= x'', f_a <= a_max, x' > min_speed) and the
        comfort limits set in ``limits``, sampled every ``dt`` over [0, T] (T included)."""
        # Few NumPy calls on purpose (each costs microseconds): one product gives the rows of
        # every checked quantity, one more their samples, one row-wise reduction every extreme.
        T = self.duration
        powers_t = _sample_grid_t(T, dt)
        rows = (self._packed @ _CHECK_MAP).reshape(len(_CHECK_COLS), WIDTH)
        v = rows @ powers_t  # one row per checked quantity: contiguous, cheap to reduce
        end = rows @ (T**_POWERS)
        peak = v.max(axis=1)
        m = np.maximum(peak, end).tolist()
        neg_vx, ax_hi, ax_lo, ay_hi, ay_lo, jx_hi, jx_lo, jy_hi, jy_lo, vy_hi, vy_lo = m
        # every constraint but f_a, from the extremes (in CONSTRAINTS order, f_a left out)
        flags = (
            -ax_lo < limits.a_min - _TOL,
            -neg_vx <= limits.min_speed,
            _over(max(ay_hi, ay_lo), limits.lat_acc_max),
            _over(max(jy_hi, jy_lo), limits.lat_jerk_max),
            _over(max(jx_hi, jx_lo), limits.lon_jerk_max),
            _heading_over(v, end, max(vy_hi, vy_lo), -neg_vx, limits.max_heading),
        )
        fa = None
        if max(ax_hi, ax_lo) ** 2 + max(ay_hi, ay_lo) ** 2 > (limits.a_max + _TOL) ** 2:
            if any(flags):
                # already infeasible: whether f_a is broken too is worked out when asked
                return ConstraintReport._deferred(flags, v, peak, end, None, T, dt, limits)
            # the bound max|x''|^2 + max|y''|^2 is not enough: compute f_a where it peaks
            fa = np.hypot(v[1], v[3])
            if max(float(fa.max()), math.hypot(end[1], end[3])) > limits.a_max + _TOL:
                return ConstraintReport._deferred(flags, v, peak, end, fa, T, dt, limits)
        if not any(flags):
            return _ALL_MET
        return ConstraintReport._deferred(flags, v, peak, end, fa, T, dt, limits)

    def __repr__(self) -> str:
        return f"LaneChangeTrajectory(lon={self.lon!r}, lat={self.lat!r}, duration={self.duration})"


_POWERS = np.arange(WIDTH, dtype=float)
_ZEROS = (0.0,) * WIDTH
_ALL_MET = ConstraintReport(())
# (axis, derivative, sign) of each quantity the fast check reduces with one max: -vx, +ax, -ax,
# +ay, -ay, +jx, -jx, +jy, -jy
_CHECK_COLS = (
    (0, 1, -1),
    (0, 2, 1),
    (0, 2, -1),
    (1, 2, 1),
    (1, 2, -1),
    (0, 3, 1),
    (0, 3, -1),
    (1, 3, 1),
    (1, 3, -1),
    (1, 1, 1),
    (1, 1, -1),
)


def _check_map() -> FloatArray:
    """(2 W, 9 W): stacked [lon, lat] coefficients to the rows of ``_CHECK_COLS`` (flattened)."""
    d = derivative_stack(WIDTH)
    out = np.zeros((2 * WIDTH, len(_CHECK_COLS), WIDTH))
    for row, (axis, k, sign) in enumerate(_CHECK_COLS):
        out[axis * WIDTH : (axis + 1) * WIDTH, row, :] = sign * d[k].T
    flat = out.reshape(2 * WIDTH, len(_CHECK_COLS) * WIDTH)
    flat.setflags(write=False)
    return flat


_CHECK_MAP = _check_map()


def _over(value: float, bound: float | None) -> bool:
    return bound is not None and value > bound + _TOL


def _heading_over(
    v: FloatArray, end: FloatArray, vy_max: float, vx_min: float, bound: float | None
) -> bool:
    """Whether the path's heading atan(|y'| / x') exceeds ``bound`` at a sample of the check's
    rows ``v`` (row 0: -x', rows 9 and 10: +-y') or at T (``end``); cheap where the bound
    max|y'| / min x' already keeps it."""
    if bound is None:
        return False
    if vx_min > 0.0 and vy_max <= math.tan(bound) * vx_min:
        return False
    return _heading_peak(v, end)[0] > bound + _TOL


def _samples(t: FloatArray, v: FloatArray) -> TrajectorySamples:
    return TrajectorySamples(
        t, v[:, 0], v[:, 1], v[:, 2], v[:, 3], v[:, 4], v[:, 5], v[:, 6], v[:, 7]
    )


@lru_cache(maxsize=256)
def _grid_powers(n: int, dt: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Times k dt for k < n, their powers as rows (n, W), and the same transposed (W, n)."""
    t = np.arange(n, dtype=np.float64) * dt
    p = vandermonde(t, WIDTH)
    p_t = np.ascontiguousarray(p.T)
    for a in (t, p, p_t):
        a.setflags(write=False)
    return t, p, p_t


def _sample_grid(T: float, dt: float) -> tuple[FloatArray, FloatArray]:
    """Times 0, dt, ... strictly before T (T itself is added by the callers), with their
    powers t**j as rows; cached by the number of samples."""
    if not (isinstance(dt, int | float) and 0 < dt < math.inf):
        check_positive("dt", dt, "s")
    n = max(int(math.ceil(T / dt - 1e-9)), 1)
    return _grid_powers(n, float(dt))[:2]


def _sample_grid_t(T: float, dt: float) -> FloatArray:
    """The powers of :func:`_sample_grid`, transposed: (W, n)."""
    if not (isinstance(dt, int | float) and 0 < dt < math.inf):
        check_positive("dt", dt, "s")
    return _grid_powers(max(int(math.ceil(T / dt - 1e-9)), 1), float(dt))[2]


def sample_times(T: float, dt: float) -> FloatArray:
    """0, dt, 2 dt, ... < T, then T."""
    return np.append(_sample_grid(T, dt)[0], T)


def plan_lane_change(
    vi: float,
    vt: float,
    T: float,
    w: float = 3.6,
    lon_order: int = 6,
    lat_order: int = 5,
    a6: float = 0.01,
    d: float | None = None,
) -> LaneChangeTrajectory:
    """The paper's lane change: closed-form x(t) of ``lon_order`` and y(t) of ``lat_order``.

    Parameters
    ----------
    vi, vt
        [m/s] initial and target speed.
    T
        [s] duration.
    w
        [m] lateral displacement (positive: to the left).
    lon_order, lat_order
        4, 5 or 6; 5 or 7.
    a6
        [m/s^6] the sextic's free coefficient (ignored for other orders).
    d
        [m] distance of the quintic and sextic; default eq. 10.
    """
    check_order("lon_order", lon_order, LON_ORDERS)  # before it selects a formula below
    check_order("lat_order", lat_order, LAT_ORDERS)
    if lon_order == 5 and d is None:
        d = float(lane_change_distance(T, vi, vt))
    if lon_order != 6:
        a6 = 0.0
    # the closed forms' own checks and formulas, without building Polynomial objects
    check_lon_scalars(lon_order, vi, vt, T, a6, d)
    check_lat_scalars(w, T)
    try:
        x = lon_terms(lon_order, vi, vt, T, a6, d)
        y = lat_terms(lat_order, w, T)
        return LaneChangeTrajectory.from_coefficients(x, y, T)
    except (ArithmeticError, ValueError):
        raise ValueError(_overflow_message(T)) from None


# --- replanning from an arbitrary state -------------------------------------------------------


def replan(
    vx: float,
    ax: float,
    y: float,
    vy: float,
    ay: float,
    y_target: float,
    vt: float,
    T: float,
    lon_order: int = 4,
    lat_order: int = 5,
    a6: float = 0.0,
    jy: float = 0.0,
    d: float | None = None,
) -> LaneChangeTrajectory:
    """A trajectory from the current state to the centre ``y_target`` at speed ``vt`` in T.

    The longitudinal part starts at x = 0 with speed ``vx`` and acceleration ``ax`` and ends at
    ``vt`` with zero acceleration; the quintic and the sextic also end at ``d`` (default: the
    quartic's own distance from the same conditions). The lateral part starts at ``y, vy, ay`` (and
    ``jy`` for the septic) and ends at rest at ``y_target``. This is what an abort needs: a new
    trajectory from half-way through a change back to the lane it left.

    Parameters
    ----------
    vx, ax
        [m/s], [m/s^2] current longitudinal speed and acceleration.
    y, vy, ay, jy
        [m], [m/s], [m/s^2], [m/s^3] current lateral state, in the frame of ``y_target``.
    y_target
        [m] lateral position to end at.
    vt
        [m/s] final speed.
    T
        [s] duration.
    """
    check_order("lon_order", lon_order, LON_ORDERS)
    check_order("lat_order", lat_order, LAT_ORDERS)
    check_speed("vx", vx)
    check_speed("vt", vt)
    check_positive("T", T, "s")
    for name, value in (
        ("ax", ax),
        ("y", y),
        ("vy", vy),
        ("ay", ay),
        ("jy", jy),
        ("y_target", y_target),
        ("a6", a6),
    ):
        check_finite(name, value, "")
    start = [0.0, vx, ax]
    quartic = solve_boundary_value(4, T, start, [None, vt, 0.0])
    if lon_order == 4:
        lon = quartic
    else:
        dist = float(quartic(T)) if d is None else d
        check_positive("d", dist, "m")
        fixed = {6: a6} if lon_order == 6 else None
        lon = solve_boundary_value(lon_order, T, start, [dist, vt, 0.0], fixed)
    if lat_order == 5:
        lat = solve_boundary_value(5, T, [y, vy, ay], [y_target, 0.0, 0.0])
    else:
        lat = solve_boundary_value(7, T, [y, vy, ay, jy], [y_target, 0.0, 0.0, 0.0])
    return LaneChangeTrajectory(lon, lat, T)


__all__ = [
    "CONSTRAINTS",
    "CandidateBatch",
    "ConstraintReport",
    "LAT_WIDTH",
    "LON_WIDTH",
    "LaneChangeTrajectory",
    "TrajectorySamples",
    "Violation",
    "evaluate_candidates",
    "excess_between_samples",
    "plan_lane_change",
    "replan",
    "sample_times",
]
