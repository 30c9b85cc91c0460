"""Polynomial evaluation, PolynomialBatch and the general boundary-value solver."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy
from hypothesis import given
from hypothesis import strategies as st
from lcp_support import REL, assert_deriv, deriv_scale, durations, prop

from lcplanner import BoundaryValueError, Polynomial, PolynomialBatch, solve_boundary_value
from lcplanner.polynomial import derivative_matrix


@st.composite
def polynomials(draw, max_order: int = 7):
    """(Polynomial, T): coefficients of size ~1 in normalised time t/T, T in [1, 30] s."""
    T = draw(durations)
    n = draw(st.integers(1, max_order + 1))
    q = draw(st.lists(st.floats(-1e3, 1e3), min_size=n, max_size=n))
    return Polynomial([qj / T**j for j, qj in enumerate(q)]), T


# --- evaluation -------------------------------------------------------------------------------


@prop
@given(polynomials(), st.floats(0.0, 1.0), st.integers(0, 4))
def test_call_is_the_power_sum_and_its_term_by_term_derivative(pt, s, k):
    p, T = pt
    t = s * T
    expected = sum(math.perm(j, k) * c * t ** (j - k) for j, c in enumerate(p.coeffs) if j >= k)
    assert_deriv(p, t, k, expected, T)
    assert isinstance(p(t, k), float)


@prop
@given(polynomials(), st.floats(0.05, 0.95), st.integers(1, 4))
def test_derivatives_match_central_finite_differences(pt, s, k):
    p, T = pt
    t, h = s * T, 1e-4 * T
    fd = (p(t + h, k - 1) - p(t - h, k - 1)) / (2 * h)
    # truncation: (h/T)^2 / 6 ~ 2e-9 of the k-th derivative's scale; rounding: eps / h ~ 2e-12 / T
    # of the (k-1)-th derivative's scale
    tol = 1e-7 * deriv_scale(p.coeffs, T, k) + 1e-10 * deriv_scale(p.coeffs, T, k - 1) / T
    assert abs(p(t, k) - fd) <= tol


@prop
@given(polynomials(), st.integers(0, 9))
def test_derivative_polynomial_equals_evaluated_derivative(pt, k):
    p, T = pt
    t = np.linspace(0.0, T, 7)
    dk = p.derivative(k)
    np.testing.assert_allclose(dk(t), p(t, k), rtol=0, atol=REL * deriv_scale(p.coeffs, T, k))
    assert dk.order == max(p.order - k, 0)


def test_array_evaluation_keeps_shape_and_beyond_order_is_zero():
    p = Polynomial([1.0, 2.0, 3.0])
    t = np.array([[0.0, 1.0], [2.0, 3.0]])
    np.testing.assert_array_equal(p(t), 1 + 2 * t + 3 * t**2)
    np.testing.assert_array_equal(p(t, 2), np.full_like(t, 6.0))
    np.testing.assert_array_equal(p(t, 3), np.zeros_like(t))
    assert p(2.0, 5) == 0.0 and isinstance(p(2.0, 5), float)
    assert p.derivative(3).coeffs.tolist() == [0.0]


def test_coefficients_are_read_only_floats():
    p = Polynomial((1, 2, 3))
    assert p.coeffs.dtype == np.float64
    with pytest.raises(ValueError):
        p.coeffs[0] = 5.0


@pytest.mark.parametrize(
    "coeffs", [[], [[1.0, 2.0]], [1.0, math.nan], (math.inf,), np.array([0.0, np.nan])]
)
def test_bad_coefficients_are_refused(coeffs):
    with pytest.raises(ValueError, match="coeffs"):
        Polynomial(coeffs)


@pytest.mark.parametrize("k", [-1, -3])
def test_negative_derivative_order_is_refused(k):
    p = Polynomial([1.0, 2.0])
    with pytest.raises(ValueError, match="non-negative"):
        p(1.0, k)
    with pytest.raises(ValueError, match="non-negative"):
        p.derivative(k)


# --- batches ----------------------------------------------------------------------------------


@prop
@given(
    st.integers(1, 6),
    st.integers(1, 8),
    st.integers(0, 4),
    st.integers(0, 2**32 - 1),
)
def test_batch_equals_one_polynomial_at_a_time(n, width, k, seed):
    rng = np.random.default_rng(seed)
    T = rng.uniform(1.0, 30.0)
    coeffs = rng.uniform(-1e3, 1e3, (n, width)) / T ** np.arange(width)
    batch = PolynomialBatch(coeffs)
    assert len(batch) == n
    t = np.sort(rng.uniform(0.0, T, 9))
    per_t = rng.uniform(0.0, T, (n, 5))
    common, individual = batch(t, k), batch(per_t, k)
    assert common.shape == (n, t.size) and individual.shape == (n, 5)
    for i in range(n):
        p = batch[i]
        np.testing.assert_array_equal(p.coeffs, coeffs[i])
        tol = 1e-12 * deriv_scale(coeffs[i], T, k) + 1e-300
        np.testing.assert_allclose(common[i], p(t, k), rtol=0, atol=tol)
        np.testing.assert_allclose(individual[i], p(per_t[i], k), rtol=0, atol=tol)


def test_batch_refuses_bad_shapes():
    with pytest.raises(ValueError, match="shape"):
        PolynomialBatch([1.0, 2.0])
    with pytest.raises(ValueError, match="one row per polynomial"):
        PolynomialBatch(np.ones((3, 4)))(np.ones((2, 5)))


def test_derivative_matrix_maps_coefficients_to_derivative_coefficients():
    c = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    for k in range(6):
        d = derivative_matrix(5, k) @ c
        expected = Polynomial(c).derivative(k).coeffs
        np.testing.assert_array_equal(d[: expected.size], expected)
        assert not d[expected.size :].any()


# --- the boundary-value solver ----------------------------------------------------------------


@st.composite
def hermite_problems(draw):
    """A degree, T, derivative conditions 0..k0-1 at 0 and 0..k1-1 at T, maybe fixed top
    coefficients; values of realistic size in normalised time. Such problems always have a
    unique answer (Hermite interpolation)."""
    order = draw(st.integers(0, 7))
    T = draw(durations)
    n_fixed = draw(st.integers(0, order))
    n_cond = order + 1 - n_fixed
    k0 = draw(st.integers(0, n_cond))
    size = draw(st.floats(1.0, 1e3))
    vals = st.floats(-1.0, 1.0)
    start = [draw(vals) * size / T**k for k in range(k0)]
    end = [draw(vals) * size / T**k for k in range(n_cond - k0)]
    fixed = {j: draw(vals) * size / T**j for j in range(order + 1 - n_fixed, order + 1)}
    return order, T, start, end, fixed


@prop
@given(hermite_problems())
def test_solver_meets_every_condition_and_keeps_fixed_coefficients(problem):
    order, T, start, end, fixed = problem
    p = solve_boundary_value(order, T, start, end, fixed)
    assert p.order == order
    for k, value in enumerate(start):
        assert_deriv(p, 0.0, k, value, T)
    for k, value in enumerate(end):
        assert_deriv(p, T, k, value, T)
    for j, value in fixed.items():
        assert p.coeffs[j] == pytest.approx(value, rel=1e-15, abs=0)


@pytest.mark.parametrize("T", [1.0, 10.0, 30.0])
@pytest.mark.parametrize("order", [5, 7])
def test_solver_is_accurate_to_high_order_and_long_durations(T, order):
    """Against the exact rational solution: in normalised time the system is small integers.

    The same system written in t (a Vandermonde-like matrix) has a condition number far beyond
    1e12 at T = 30 s, which is why the solver normalises."""
    rng = np.random.default_rng(order)
    k0 = (order + 1) // 2
    start = [float(v) / T**k for k, v in enumerate(rng.uniform(-100, 100, k0))]
    end = [float(v) / T**k for k, v in enumerate(rng.uniform(-100, 100, order + 1 - k0))]
    p = solve_boundary_value(order, T, start, end)

    s = sympy.Symbol("s")
    q = sympy.symbols(f"q0:{order + 1}")
    poly = sum(qj * s**j for j, qj in enumerate(q))
    Tr = sympy.Rational(T)
    eqs = [
        sympy.diff(poly, s, k).subs(s, 0) - sympy.Rational(v) * Tr**k for k, v in enumerate(start)
    ]
    eqs += [
        sympy.diff(poly, s, k).subs(s, 1) - sympy.Rational(v) * Tr**k for k, v in enumerate(end)
    ]
    exact = sympy.solve(eqs, q, dict=True)[0]
    q_exact = np.array([float(exact[qj]) for qj in q])
    q_got = p.coeffs * T ** np.arange(order + 1)
    assert np.max(np.abs(q_got - q_exact)) <= 1e-12 * np.max(np.abs(q_exact))

    if T == 30.0 and order == 7:
        # rows d^k/dt^k t^j at t = 0 and t = T, against the same rows in s = t / T
        def system(length: float) -> np.ndarray:
            at_0 = [[float(math.factorial(k) * (j == k)) for j in range(8)] for k in range(4)]
            at_1 = [[math.perm(j, k) * length ** (j - k) for j in range(8)] for k in range(4)]
            return np.array(at_0 + at_1)

        assert np.linalg.cond(system(T)) > 1e10
        assert np.linalg.cond(system(1.0)) < 1e5


@pytest.mark.parametrize(
    ("order", "start", "end", "fixed", "match"),
    [
        (5, [0.0, 1.0, 0.0], [1.0, 0.0], None, "under-determined: 5 conditions for 6"),
        (3, [0.0, 1.0, 0.0], [1.0, 0.0], None, "over-determined: 5 conditions for 4"),
        (6, [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], None, "under-determined"),
        (6, [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], {6: 0.1, 5: 0.0}, "over-determined"),
        # both conditions on the slope of a line: as many as unknowns, but not independent
        (1, [None, 1.0], [None, 2.0], None, "singular"),
        # a condition on a derivative above the degree is a zero row
        (1, [0.0, None, 1.0], [], None, "singular"),
        (4, [0.0, 1.0], [1.0, 0.0, 0.0], {7: 1.0}, "power 7 outside 0..4"),
        (4, [0.0, 1.0, 0.0], [1.0, 0.0], {4: math.nan}, "power 4 is not finite"),
        (4, [0.0, math.nan, 0.0], [1.0, 0.0], None, "derivative 1 is not finite"),
        (4, [0.0, 1.0, 0.0], [1.0, math.inf], None, "derivative 1 is not finite"),
    ],
)
def test_solver_refuses_systems_without_a_unique_answer(order, start, end, fixed, match):
    with pytest.raises(BoundaryValueError, match=match):
        solve_boundary_value(order, 5.0, start, end, fixed)


@pytest.mark.parametrize("order", [-1, 21, 2.0, True, "5"])
def test_solver_refuses_bad_orders(order):
    with pytest.raises(ValueError, match=r"order = .*: must be an integer in \[0, 20\]"):
        solve_boundary_value(order, 5.0, [0.0], [1.0])


@pytest.mark.parametrize("T", [0.0, -1.0, math.nan, math.inf])
def test_solver_refuses_bad_durations(T):
    with pytest.raises(ValueError, match=r"duration = .*: must be a finite number > 0"):
        solve_boundary_value(1, T, [0.0], [1.0])


def test_boundary_value_error_is_a_value_error():
    assert issubclass(BoundaryValueError, ValueError)


def test_fully_fixed_polynomial_needs_no_conditions():
    p = solve_boundary_value(2, 3.0, [], [], {0: 1.0, 1: 2.0, 2: 3.0})
    assert p.coeffs.tolist() == [1.0, 2.0, 3.0]


@given(
    st.lists(st.floats(-10, 10), min_size=1, max_size=8),
    st.integers(0, 3),
    st.floats(0.0, 5.0),
    st.floats(0.01, 5.0),
)
def test_peak_abs_is_the_dense_maximum(coeffs, deriv, t0, span):
    """peak_abs finds the maximum |p^(k)| on [t0, t1] exactly: never below a dense sampling of
    it, and attained (within rounding) at a point of the interval."""
    p = Polynomial(coeffs)
    t1 = t0 + span
    peak = p.peak_abs(deriv, t0, t1)
    dense = np.abs(p(np.linspace(t0, t1, 20001), deriv))
    scale = 1.0 + float(dense.max())
    assert peak >= dense.max() - 1e-9 * scale
    # between samples a polynomial of degree <= 7 on this grid cannot rise by more than this
    assert peak <= dense.max() + 1e-3 * scale
