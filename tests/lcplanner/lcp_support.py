"""Shared strategies and tolerances of the lcplanner tests.

Tolerances are relative to the scale of the quantity compared. A polynomial evaluated at
t in [0, T] carries a rounding error of a few ulps of ``sum_j |c_j| t^j`` (Horner's scheme, or
the matrix products), so the k-th derivative is compared within ``REL`` of

    scale_k = sum_j j!/(j-k)! |c_j| T^(j-k)

and coefficients are compared in normalised time, ``q_j = c_j T^j`` (the coefficient of
``(t/T)^j``, all in metres), relative to ``max_j |q_j|``. For big T and a6 (a6 T^6 = 7e7 m at
T = 30 s, a6 = 0.1) this scale is much larger than the boundary values themselves: that is the
real precision of a monomial polynomial there, and the test must not pretend otherwise.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import settings
from hypothesis import strategies as st

# the settings of every property here (not a global profile: other packages' tests share the run)
prop = settings(max_examples=60, deadline=None)

# 64-bit rounding is ~1e-16 per operation; polynomials of <= 8 terms and a 8x8 solve lose at
# most a few hundred ulps, so 1e-11 of the scale is a safe bound that still catches any wrong
# formula (a wrong coefficient is off by O(1) of the scale).
REL = 1e-11

# The realistic input range of the issue.
speeds = st.floats(5.0, 50.0)
durations = st.floats(1.0, 30.0)
widths = st.floats(2.5, 4.5)
signed_widths = st.builds(lambda w, s: w * s, widths, st.sampled_from((1.0, -1.0)))
a6s = st.floats(-0.1, 0.1)
# a distance covered in T at a mean speed in the realistic range
mean_speeds = st.floats(5.0, 50.0)


def deriv_scale(coeffs: np.ndarray, T: float, k: int) -> float:
    """``sum_j j!/(j-k)! |c_j| T^(j-k)``: size of the terms summed for the k-th derivative."""
    c = np.asarray(coeffs, float)
    return float(sum(math.perm(j, k) * abs(c[j]) * T ** (j - k) for j in range(k, c.size)))


def assert_deriv(poly, t: float, k: int, expected: float, T: float, rel: float = REL) -> None:
    """``poly(t, k) == expected`` within ``rel`` of the derivative's scale over [0, T]."""
    got = poly(t, k)
    tol = rel * max(deriv_scale(poly.coeffs, T, k), abs(expected), 1e-300)
    assert abs(got - expected) <= tol, (
        f"derivative {k} at t = {t}: {got!r} != {expected!r} (tol {tol:.3g})"
    )


def normalised(coeffs: np.ndarray, T: float, width: int | None = None) -> np.ndarray:
    """Coefficients of powers of t/T, ``c_j T^j``, zero-padded to ``width``."""
    c = np.asarray(coeffs, float)
    q = c * T ** np.arange(c.size)
    if width is not None and width > q.size:
        q = np.concatenate([q, np.zeros(width - q.size)])
    return q


def assert_same_poly(a: np.ndarray, b: np.ndarray, T: float, rel: float) -> None:
    """Two coefficient vectors agree in normalised time, relative to the largest term."""
    n = max(len(a), len(b))
    qa, qb = normalised(a, T, n), normalised(b, T, n)
    scale = max(np.max(np.abs(qa)), np.max(np.abs(qb)), 1e-300)
    err = np.max(np.abs(qa - qb)) / scale
    assert err <= rel, f"coefficients differ by {err:.3g} relative (> {rel:g}):\n{qa}\n{qb}"
