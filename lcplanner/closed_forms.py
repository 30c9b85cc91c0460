"""Closed-form lane-change polynomials (paper, section III-C, as corrected in docs/errata.md).

Longitudinal boundary conditions: x(0) = 0, x'(0) = vi, x''(0) = 0, x'(T) = vt, x''(T) = 0, and for
the quintic and the sextic also x(T) = d. Lateral: y(0) = y'(0) = y''(0) = 0, y(T) = w,
y'(T) = y''(T) = 0, and for the septic also y'''(0) = y'''(T) = 0.

Each scalar function has an array twin (``*_coeffs``) that takes NumPy arrays of inputs and returns
one row of padded coefficients per candidate, for batches.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .polynomial import Polynomial

MAX_SPEED = 100.0  # [m/s] upper bound accepted for any speed argument
LON_ORDERS = (4, 5, 6)
LAT_ORDERS = (5, 7)
LON_WIDTH = 7  # padded coefficient count of longitudinal polynomials (order <= 6)
LAT_WIDTH = 8  # padded coefficient count of lateral polynomials (order <= 7)


def check_speed(name: str, v: ArrayLike) -> None:
    """Raise ``ValueError`` unless every speed is in (0, 100] m/s."""
    a = np.asarray(v, dtype=float)
    if not np.all((a > 0) & (a <= MAX_SPEED)):
        raise ValueError(f"{name} = {_show(v)}: must be a speed in (0, {MAX_SPEED:g}] m/s")


def check_positive(name: str, x: ArrayLike, unit: str) -> None:
    """Raise ``ValueError`` unless every value is finite and > 0."""
    a = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(a) & (a > 0)):
        raise ValueError(f"{name} = {_show(x)}: must be a finite number > 0 {unit}")


def check_finite(name: str, x: ArrayLike, unit: str) -> None:
    """Raise ``ValueError`` unless every value is finite."""
    if not np.all(np.isfinite(np.asarray(x, dtype=float))):
        raise ValueError(f"{name} = {_show(x)}: must be a finite number {unit}")


def check_order(name: str, order: int, allowed: tuple[int, ...]) -> None:
    """Raise ``ValueError`` unless ``order`` is one of ``allowed``."""
    if isinstance(order, bool) or order not in allowed:
        raise ValueError(f"{name} = {order!r}: must be one of {', '.join(map(str, allowed))}")


def _show(x: ArrayLike) -> str:
    a = np.asarray(x)
    if a.ndim == 0:
        return repr(a.item())
    bad = a.reshape(-1)
    return f"array with values in [{np.nanmin(bad):g}, {np.nanmax(bad):g}]"


def _closed_form(terms: Callable[..., list[Any]], T: float, *args: Any) -> Polynomial:
    """``Polynomial(terms(*args))`` for valid inputs, with a ValueError naming T where a power
    of T overflows or underflows (Python floats raise, or a coefficient is inf)."""
    try:
        return Polynomial(terms(*args))
    except (ArithmeticError, ValueError):
        raise ValueError(_overflow_message(T)) from None


def _check_finite_coeffs(out: NDArray[np.float64], T: ArrayLike) -> None:
    """Array twin of :func:`_closed_form`'s check. NumPy does not raise where Python does: a T**7
    that overflows to inf turns w / T**7 into a silent 0, so the powers are checked as well."""
    with np.errstate(over="ignore", divide="ignore"):
        t7 = np.asarray(T, dtype=float) ** 7
        powers_ok = np.all((t7 > 0) & (t7 < np.inf) & (1.0 / t7 < np.inf))
    if not (powers_ok and np.isfinite(out).all()):
        raise ValueError(_overflow_message(_show(T)))


def _overflow_message(T: object) -> str:
    shown = T if isinstance(T, str) else repr(T)
    return (
        f"T = {shown}: the closed-form coefficients overflow at this duration "
        "(powers of T up to T**7 must be normal floats); T must be a realistic duration > 0 s"
    )


# --- longitudinal -----------------------------------------------------------------------------


def longitudinal_quartic(vi: float, vt: float, T: float) -> Polynomial:
    """x(t) of degree 4 from vi to vt in T, zero acceleration at both ends.

    a3 = (vt - vi) / T^2 and a4 = (vi - vt) / (2 T^3) (the paper prints T^2 in a4). Its distance
    x(T) = T (vi + vt) / 2 is eq. 10's.
    """
    check_lon_scalars(4, vi, vt, T, 0.0, None)
    return _closed_form(lon_terms, T, 4, vi, vt, T, 0.0, None)


def longitudinal_quintic(vi: float, vt: float, T: float, d: float) -> Polynomial:
    """x(t) of degree 5 that also covers the distance d [m] in T.

    With D = d - vi T and V = (vt - vi) T: a3 = (10 D - 4 V) / T^3, a4 = (-15 D + 7 V) / T^4,
    a5 = (6 D - 3 V) / T^5. The paper's coefficients are the special case vt = vi (V = 0).
    """
    check_lon_scalars(5, vi, vt, T, 0.0, d)
    return _closed_form(lon_terms, T, 5, vi, vt, T, 0.0, d)


def longitudinal_sextic(
    vi: float, vt: float, T: float, a6: float, d: float | None = None
) -> Polynomial:
    """x(t) of degree 6: the quintic through the same conditions plus ``a6 t^3 (t - T)^3``.

    ``t^3 (t - T)^3`` vanishes with its first two derivatives at both ends, so a6 [m/s^6] moves the
    trajectory without touching any boundary condition. ``d`` defaults to eq. 10's distance, for
    which the quintic part reduces to the quartic.
    """
    check_lon_scalars(6, vi, vt, T, a6, d)
    return _closed_form(lon_terms, T, 6, vi, vt, T, a6, d)


def check_lon_scalars(
    order: int, vi: float, vt: float, T: float, a6: float, d: float | None
) -> None:
    """Scalar twin of the array checks, in plain Python: cheap enough for one trajectory."""
    check_order("lon_order", order, LON_ORDERS)
    for name, v in (("vi", vi), ("vt", vt)):
        if not (isinstance(v, int | float) and 0 < v <= MAX_SPEED):
            check_speed(name, v)
    if not (isinstance(T, int | float) and 0 < T < math.inf):
        check_positive("T", T, "s")
    if not (isinstance(a6, int | float) and math.isfinite(a6)):
        check_finite("a6", a6, "m/s^6")
    if d is not None and not (isinstance(d, int | float) and 0 < d < math.inf):
        check_positive("d", d, "m")


def lon_terms(order: int, vi: Any, vt: Any, T: Any, a6: Any, d: Any) -> list[Any]:
    """Coefficients [a0, ..., a_order] as plain arithmetic on floats or on NumPy arrays.

    ``d=None`` takes eq. 10's distance. Inputs are assumed valid (see the public functions).
    """
    dv = vt - vi
    if order == 4:
        return [0.0 * vi, vi, 0.0 * vi, dv / T**2, -dv / (2 * T**3)]
    big_d = dv * T / 2 if d is None else d - vi * T  # eq. 10: d - vi T = (vt - vi) T / 2
    big_v = dv * T
    a3 = (10 * big_d - 4 * big_v) / T**3
    a4 = (-15 * big_d + 7 * big_v) / T**4
    a5 = (6 * big_d - 3 * big_v) / T**5
    if order == 5:
        return [0.0 * vi, vi, 0.0 * vi, a3, a4, a5]
    # a6 t^3 (t - T)^3 = a6 (t^6 - 3 T t^5 + 3 T^2 t^4 - T^3 t^3)
    return [0.0 * vi, vi, 0.0 * vi, a3 - a6 * T**3, a4 + 3 * a6 * T**2, a5 - 3 * a6 * T, a6]


def longitudinal_coeffs(
    order: int,
    vi: ArrayLike,
    vt: ArrayLike,
    T: ArrayLike,
    a6: ArrayLike = 0.0,
    d: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Coefficients of longitudinal polynomials for arrays of inputs (broadcast together).

    Returns
    -------
    ndarray
        Shape ``(n, 7)``: ascending powers, zero-padded beyond ``order``.
    """
    check_order("lon_order", order, LON_ORDERS)
    check_speed("vi", vi)
    check_speed("vt", vt)
    check_positive("T", T, "s")
    check_finite("a6", a6, "m/s^6")
    if d is not None:
        check_positive("d", d, "m")
    args = [np.atleast_1d(np.asarray(a, dtype=float)) for a in (vi, vt, T, a6)]
    if d is not None:
        args.append(np.atleast_1d(np.asarray(d, dtype=float)))
    vi_, vt_, T_, a6_, *d_ = np.broadcast_arrays(*args)
    out = np.zeros((vi_.size, LON_WIDTH))
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        for j, c in enumerate(lon_terms(order, vi_, vt_, T_, a6_, d_[0] if d_ else None)):
            out[:, j] = c
    _check_finite_coeffs(out, T)
    return out


# --- lateral ----------------------------------------------------------------------------------


def lateral_quintic(w: float, T: float) -> Polynomial:
    """y(t) of degree 5 from 0 to w in T, at rest laterally at both ends.

    b3 = 10 w / T^3, b4 = -15 w / T^4, b5 = 6 w / T^5 (the paper prints T^4 in b3).
    """
    check_lat_scalars(w, T)
    return _closed_form(lat_terms, T, 5, w, T)


def lateral_septic(w: float, T: float) -> Polynomial:
    """y(t) of degree 7 with zero lateral jerk at both ends as well.

    b4 = 35 w / T^4, b5 = -84 w / T^5, b6 = 70 w / T^6, b7 = -20 w / T^7 (the paper prints
    10 w / T^4 for b4, which breaks y(T) = w).
    """
    check_lat_scalars(w, T)
    return _closed_form(lat_terms, T, 7, w, T)


def check_lat_scalars(w: float, T: float) -> None:
    if not (isinstance(T, int | float) and 0 < T < math.inf):
        check_positive("T", T, "s")
    if not (isinstance(w, int | float) and 0 < abs(w) < math.inf):
        check_positive("|w|", abs(w) if isinstance(w, int | float) else w, "m")


def lat_terms(order: int, w: Any, T: Any) -> list[Any]:
    """Coefficients [b0, ..., b_order] as plain arithmetic on floats or NumPy arrays."""
    k_of_power = _LATERAL[order]
    out = [0.0 * w] * (max(k_of_power) + 1)  # not order + 1: an order of 5.0 is accepted
    for power, k in k_of_power.items():
        out[power] = k * w / T**power
    return out


def lateral_coeffs(order: int, w: ArrayLike, T: ArrayLike) -> NDArray[np.float64]:
    """Coefficients of lateral polynomials for arrays of inputs; shape ``(n, 8)``, zero-padded.

    ``w`` may be negative here (a change to the right, or back), but not zero.
    """
    check_order("lat_order", order, LAT_ORDERS)
    check_positive("T", T, "s")
    check_positive("|w|", np.abs(np.asarray(w, dtype=float)), "m")
    w_, T_ = np.broadcast_arrays(
        np.atleast_1d(np.asarray(w, float)), np.atleast_1d(np.asarray(T, float))
    )
    out = np.zeros((w_.size, LAT_WIDTH))
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        for j, c in enumerate(lat_terms(order, w_, T_)):
            out[:, j] = c
    _check_finite_coeffs(out, T)
    return out


# y = w * sum k_j (t/T)^j: minimum-jerk (quintic) and minimum-snap-like (septic) smooth steps
_LATERAL = {
    5: {3: 10.0, 4: -15.0, 5: 6.0},
    7: {4: 35.0, 5: -84.0, 6: 70.0, 7: -20.0},
}


@cache
def lateral_peak_factors(order: int) -> tuple[float, float]:
    """(max |y''| T^2 / w, max |y'''| T^3 / w) of the smooth step of ``order``.

    Used to find the shortest T meeting lateral limits without sampling.
    """
    check_order("lat_order", order, LAT_ORDERS)
    s = np.linspace(0.0, 1.0, 20001)
    k = _LATERAL[order]
    acc = sum(c * math.perm(j, 2) * s ** (j - 2) for j, c in k.items())
    jerk = sum(c * math.perm(j, 3) * s ** (j - 3) for j, c in k.items())
    return float(np.max(np.abs(acc))), float(np.max(np.abs(jerk)))
