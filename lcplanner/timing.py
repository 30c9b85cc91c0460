"""Duration and distance of the lane change (paper, eq. 9 and eq. 10)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .errors import InfeasibleManeuver


def lane_change_duration(Dr: float, Ds: float, vi: float, vt: float, vB: float) -> float:
    """Eq. 9: T = 2 (Dr - Ds) / (vt + vi - 2 vB).

    The ego's mean speed over a profile from vi to vt with zero end accelerations is (vi + vt) / 2,
    so T is the time in which it closes the gap to the lead car B from Dr to Ds.

    Parameters
    ----------
    Dr
        [m] gap to B at the start, bumper to bumper.
    Ds
        [m] safety distance, >= 0.
    vi, vt
        [m/s] initial and target speed of the ego.
    vB
        [m/s] speed of B, held constant; 0 (a stopped B) is allowed.

    Raises
    ------
    InfeasibleManeuver
        If ``Dr <= Ds`` (already too close: no positive duration) or ``vt + vi <= 2 vB`` (the ego
        never closes on B, so the formula has no positive finite answer).
    ValueError
        If an input is not finite, vi or vt is outside (0, 100] m/s, vB outside [0, 100] m/s,
        or ``Ds < 0``.
    """
    for name, v in (("vi", vi), ("vt", vt)):
        if not (np.isfinite(v) and 0 < v <= 100):
            raise ValueError(f"{name} = {v!r}: must be a speed in (0, 100] m/s")
    if not (np.isfinite(vB) and 0 <= vB <= 100):
        raise ValueError(f"vB = {vB!r}: must be a speed in [0, 100] m/s")
    if not (np.isfinite(Dr) and np.isfinite(Ds)):
        raise ValueError(f"Dr = {Dr!r}, Ds = {Ds!r}: must be finite distances in m")
    if Ds < 0:
        raise ValueError(f"Ds = {Ds!r}: must be a distance >= 0 m")
    if Dr <= Ds:
        raise InfeasibleManeuver(
            f"eq. 9 has no answer: gap Dr = {Dr:g} m is not larger than Ds = {Ds:g} m"
        )
    closing = vt + vi - 2 * vB
    if closing <= 0:
        raise InfeasibleManeuver(
            f"eq. 9 has no answer: vt + vi - 2 vB = {closing:g} m/s <= 0 "
            "(the ego does not close on the lead car)"
        )
    return 2 * (Dr - Ds) / closing


def lane_change_distance(T: ArrayLike, vi: ArrayLike, vt: ArrayLike) -> np.ndarray | float:
    """Eq. 10: d = T (vt + vi) / 2, the distance covered in T at the mean of vi and vt.

    Raises ``ValueError`` for a non-positive or non-finite T or a speed outside (0, 100] m/s.
    """
    if (
        isinstance(T, float | int)
        and isinstance(vi, float | int)
        and isinstance(vt, float | int)
        and 0 < T < math.inf
        and 0 < vi <= 100
        and 0 < vt <= 100
    ):
        return float(T * (vt + vi) / 2)  # valid scalars: plain Python, no array round trip
    T_ = np.asarray(T, dtype=float)
    if not np.all(np.isfinite(T_) & (T_ > 0)):
        raise ValueError(f"T = {T!r}: must be a finite duration > 0 s")
    for name, v in (("vi", vi), ("vt", vt)):
        a = np.asarray(v, dtype=float)
        if not np.all((a > 0) & (a <= 100)):
            raise ValueError(f"{name} = {v!r}: must be a speed in (0, 100] m/s")
    d = T_ * (np.asarray(vt, float) + np.asarray(vi, float)) / 2
    return float(d) if d.ndim == 0 else d
