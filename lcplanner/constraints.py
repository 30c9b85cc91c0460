"""The constraints a lane change is checked against, and the report of a check: which are broken,
where, and by how much.

:meth:`lcplanner.trajectory.LaneChangeTrajectory.check` decides; a :class:`ConstraintReport` works
out its details from the check's own samples when first asked for.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .params import Limits

FloatArray = NDArray[np.float64]
_TOL = 1e-9  # numerical slack on bounds met with equality at a boundary condition


@dataclasses.dataclass(frozen=True, slots=True)
class Violation:
    """The worst breach of one constraint over a trajectory."""

    constraint: str  # 'a_min', 'f_a', 'forward', 'lat_acc', 'lat_jerk' or 'lon_jerk'
    time: float  # [s] where the breach is largest
    value: float  # the offending value there
    limit: float  # the bound it breaks
    excess: float  # how far beyond the bound, >= 0, in the value's unit

    def __str__(self) -> str:
        op = "<" if self.constraint in ("a_min", "forward") else ">"
        name = _QUANTITY[self.constraint]
        return (
            f"{name} = {self.value:.3g} {op} {self.limit:.3g} at t = {self.time:.2f} s "
            f"(by {self.excess:.3g})"
        )


_QUANTITY = {
    "a_min": "x'' [m/s^2]",
    "f_a": "f_a [m/s^2]",
    "forward": "x' [m/s]",
    "lat_acc": "|y''| [m/s^2]",
    "lat_jerk": "|y'''| [m/s^3]",
    "lon_jerk": "|x'''| [m/s^3]",
    "heading": "atan(|y'| / x') [rad]",
}
CONSTRAINTS = tuple(_QUANTITY)


class ConstraintReport:
    """Outcome of checking a trajectory against :class:`~lcplanner.params.Limits`.

    ``ok`` is decided by the check itself. ``broken`` (the names of the broken constraints) and
    ``violations`` (where and by how much each one is broken) are worked out from the check's own
    samples when first asked for: a planner screening candidates mostly needs only ``ok``.
    """

    __slots__ = ("_ok", "_broken", "_violations", "_pending")

    def __init__(self, violations: tuple[Violation, ...] = ()) -> None:
        self._violations: tuple[Violation, ...] | None = tuple(violations)
        self._broken: tuple[str, ...] | None = tuple(v.constraint for v in violations)
        self._ok = not self._broken
        # the check's own samples, until the report's details are worked out from them
        self._pending: tuple[Any, ...] | None = None

    @classmethod
    def _deferred(cls, *pending: object) -> ConstraintReport:
        """A failed check whose details are worked out later from ``pending``: (flags of the
        constraints other than f_a, the rows, their grid maxima, the end values, f_a on the
        grid or None if not computed, T, dt, limits)."""
        report = cls.__new__(cls)
        report._ok = False
        report._broken = None
        report._violations = None
        report._pending = pending
        return report

    @property
    def ok(self) -> bool:
        """True when no constraint is broken."""
        return self._ok

    @property
    def broken(self) -> tuple[str, ...]:
        """Names of the broken constraints, in the order of ``CONSTRAINTS``."""
        if self._broken is None:
            pending = self._pending
            assert pending is not None  # set by _deferred whenever _broken is None
            flags, v, _, end, fa, _, _, limits = pending
            if fa is None:
                fa = np.hypot(v[1], v[3])
                self._pending = (*pending[:4], fa, *pending[5:])
            fa_broken = max(float(fa.max()), math.hypot(end[1], end[3])) > limits.a_max + _TOL
            hits = (flags[0], fa_broken, *flags[1:])
            self._broken = tuple(n for n, hit in zip(CONSTRAINTS, hits, strict=True) if hit)
        return self._broken

    @property
    def violations(self) -> tuple[Violation, ...]:
        """The worst breach of each broken constraint: where, and by how much."""
        if self._violations is None:
            names = list(self.broken)
            pending = self._pending
            assert pending is not None  # set by _deferred whenever _violations is None
            _, v, peak, end, fa, T, dt, limits = pending
            rows = _Rows(v, peak.tolist(), end.tolist(), fa)
            self._violations = _violations(rows, T, dt, limits, names)
            self._pending = None
        return self._violations

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ConstraintReport):
            return NotImplemented
        return self.violations == other.violations

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"ConstraintReport({self.violations!r})"

    def __str__(self) -> str:
        if self.ok:
            return "all constraints met"
        return "; ".join(str(v) for v in self.violations)


@dataclasses.dataclass(frozen=True, slots=True)
class _Rows:
    """What :meth:`~lcplanner.trajectory.LaneChangeTrajectory.check` has computed: the rows of
    its ``_CHECK_COLS`` at the grid times k dt, their maxima over the grid, the same quantities
    at T, and f_a on the grid where it was needed."""

    v: FloatArray
    peak: list[float]
    end: list[float]
    fa: FloatArray | None


def _violations(
    rows: _Rows, T: float, dt: float, limits: Limits, names: list[str]
) -> tuple[Violation, ...]:
    """Worst excess of each constraint in ``names``, from the rows
    :meth:`~lcplanner.trajectory.LaneChangeTrajectory.check` computed:
    one row-wise argmax locates every peak; f_a, not a row, from the screen's samples."""
    v, peak, end = rows.v, rows.peak, rows.end
    where = v.argmax(axis=1).tolist()

    def worst_of(*rs: int) -> tuple[float, float]:
        """(largest value, its time) over the given rows, the end sample last."""
        value, time = max((peak[r], where[r] * dt) for r in rs)
        e = max(end[r] for r in rs)
        return (e, T) if e > value else (value, time)

    out = []
    bound: float | None
    for name in names:
        if name == "f_a":
            fa = rows.fa if rows.fa is not None else np.hypot(v[1], v[3])
            i = int(fa.argmax())
            value, time = float(fa[i]), i * dt
            e = math.hypot(end[1], end[3])
            if e > value:
                value, time = e, T
            bound, excess = limits.a_max, value - limits.a_max
        elif name == "a_min":  # the peak of -x''
            neg, time = worst_of(2)
            value, bound = -neg, limits.a_min
            excess = bound - value
        elif name == "forward":  # the peak of -x'
            neg, time = worst_of(0)
            value, bound = -neg, limits.min_speed
            excess = bound - value
        elif name == "heading":
            value, i = _heading_peak(v, np.asarray(end))
            time = T if i >= v.shape[1] else i * dt
            bound = limits.max_heading
            assert bound is not None  # only a limit that is set can be broken
            excess = value - bound
        else:
            rs, bound = {
                "lat_acc": ((3, 4), limits.lat_acc_max),
                "lat_jerk": ((7, 8), limits.lat_jerk_max),
                "lon_jerk": ((5, 6), limits.lon_jerk_max),
            }[name]
            assert bound is not None  # only a limit that is set can be broken
            value, time = worst_of(*rs)
            excess = value - bound
        # motion must be strictly forward, so x' equal to its bound is a breach as well
        if (excess >= 0) if name == "forward" else (excess > _TOL):
            out.append(Violation(name, time, value, bound, max(excess, 0.0)))
    return tuple(out)


def _heading_peak(v: FloatArray, end: FloatArray) -> tuple[float, int]:
    """The largest heading [rad] over the check's samples and T, and its sample's index (the
    number of grid samples for T)."""
    h = np.arctan2(np.maximum(v[9], v[10]), -v[0])
    i = int(h.argmax())
    h_end = math.atan2(max(float(end[9]), float(end[10])), -float(end[0]))
    return (h_end, h.size) if h_end > h[i] else (float(h[i]), i)


__all__ = ["CONSTRAINTS", "ConstraintReport", "Violation"]
