"""The closed-form lane-change polynomials: boundary conditions, agreement with the general
solver, the paper's special cases, the paper's printed (wrong) coefficients, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from lcp_support import (
    REL,
    a6s,
    assert_deriv,
    assert_same_poly,
    deriv_scale,
    durations,
    mean_speeds,
    prop,
    signed_widths,
    speeds,
    widths,
)

from lcplanner import (
    Polynomial,
    lane_change_distance,
    lateral_coeffs,
    lateral_quintic,
    lateral_septic,
    longitudinal_coeffs,
    longitudinal_quartic,
    longitudinal_quintic,
    longitudinal_sextic,
    solve_boundary_value,
)
from lcplanner.closed_forms import lateral_peak_factors

# --- boundary conditions (section III-C as they should read) -----------------------------------


def lon_conditions(vi, vt, d=None):
    """(start, end) of a longitudinal lane change: x = 0, x' = vi, x'' = 0 at 0; x = d (if
    given), x' = vt, x'' = 0 at T."""
    return [0.0, vi, 0.0], [d, vt, 0.0]


LAT_START, LAT_END = [0.0, 0.0, 0.0], lambda w: [w, 0.0, 0.0]


def assert_meets(p: Polynomial, T: float, start, end) -> None:
    for k, v in enumerate(start):
        if v is not None:
            assert_deriv(p, 0.0, k, v, T)
    for k, v in enumerate(end):
        if v is not None:
            assert_deriv(p, T, k, v, T)


@prop
@given(speeds, speeds, durations)
def test_quartic_meets_its_five_conditions_and_covers_eq10_distance(vi, vt, T):
    p = longitudinal_quartic(vi, vt, T)
    assert p.order == 4
    assert_meets(p, T, *lon_conditions(vi, vt, d=T * (vi + vt) / 2))


@prop
@given(speeds, speeds, durations, mean_speeds)
def test_quintic_meets_its_six_conditions(vi, vt, T, v_mean):
    d = v_mean * T
    p = longitudinal_quintic(vi, vt, T, d)
    assert p.order == 5
    assert_meets(p, T, *lon_conditions(vi, vt, d))


@prop
@given(speeds, speeds, durations, a6s, st.none() | mean_speeds)
def test_sextic_meets_its_six_conditions_for_any_a6(vi, vt, T, a6, v_mean):
    d = None if v_mean is None else v_mean * T
    p = longitudinal_sextic(vi, vt, T, a6, d)
    assert p.order == 6
    assert p.coeffs[6] == a6  # a6 is the free coefficient of t^6 itself
    assert_meets(p, T, *lon_conditions(vi, vt, T * (vi + vt) / 2 if d is None else d))


@prop
@given(signed_widths, durations)
def test_lateral_quintic_moves_by_w_from_rest_to_rest(w, T):
    p = lateral_quintic(w, T)
    assert p.order == 5
    assert_meets(p, T, LAT_START, LAT_END(w))


@prop
@given(signed_widths, durations)
def test_lateral_septic_moves_by_w_with_zero_jerk_at_both_ends(w, T):
    p = lateral_septic(w, T)
    assert p.order == 7
    assert_meets(p, T, [*LAT_START, 0.0], [*LAT_END(w), 0.0])
    # the jerk is not zero everywhere: the end conditions are not met trivially
    assert abs(p(T / 2, 3)) > 1.0 * abs(w) / T**3


@prop
@given(signed_widths, durations, st.floats(0.0, 1.0))
def test_lateral_steps_stay_between_the_lanes(w, T, s):
    """Both smooth steps are monotone: y between 0 and w, lateral speed of one sign."""
    for p in (lateral_quintic(w, T), lateral_septic(w, T)):
        y, vy = p(s * T), p(s * T, 1)
        assert -REL * abs(w) <= y / math.copysign(1.0, w) <= abs(w) * (1 + REL)
        assert vy * math.copysign(1.0, w) >= -REL * abs(w) / T


# --- each closed form is the general solver's answer ------------------------------------------

SOLVER_REL = 1e-9


@prop
@given(speeds, speeds, durations, mean_speeds, a6s)
def test_longitudinal_closed_forms_equal_the_general_solver(vi, vt, T, v_mean, a6):
    d = v_mean * T
    start, end = lon_conditions(vi, vt, d)
    pairs = [
        (longitudinal_quartic(vi, vt, T), solve_boundary_value(4, T, start, [None, vt, 0.0])),
        (longitudinal_quintic(vi, vt, T, d), solve_boundary_value(5, T, start, end)),
        (longitudinal_sextic(vi, vt, T, a6, d), solve_boundary_value(6, T, start, end, {6: a6})),
        (
            longitudinal_sextic(vi, vt, T, a6),
            solve_boundary_value(6, T, start, [T * (vi + vt) / 2, vt, 0.0], {6: a6}),
        ),
    ]
    for closed, solved in pairs:
        assert_same_poly(closed.coeffs, solved.coeffs, T, SOLVER_REL)


@prop
@given(signed_widths, durations)
def test_lateral_closed_forms_equal_the_general_solver(w, T):
    assert_same_poly(
        lateral_quintic(w, T).coeffs,
        solve_boundary_value(5, T, LAT_START, LAT_END(w)).coeffs,
        T,
        SOLVER_REL,
    )
    assert_same_poly(
        lateral_septic(w, T).coeffs,
        solve_boundary_value(7, T, [*LAT_START, 0.0], [*LAT_END(w), 0.0]).coeffs,
        T,
        SOLVER_REL,
    )


@prop
@given(
    st.lists(st.tuples(speeds, speeds, durations, a6s, mean_speeds), min_size=1, max_size=6),
    st.sampled_from((4, 5, 6)),
    st.booleans(),
)
def test_longitudinal_array_twin_equals_the_scalar_forms(rows, order, with_d):
    vi, vt, T, a6, vm = (np.array(c) for c in zip(*rows, strict=True))
    d = vm * T if with_d and order > 4 else None
    arr = longitudinal_coeffs(order, vi, vt, T, a6, d)
    assert arr.shape == (len(rows), 7)
    for i in range(len(rows)):
        if order == 4:
            p = longitudinal_quartic(vi[i], vt[i], T[i])
        elif order == 5:
            dd = d[i] if d is not None else lane_change_distance(T[i], vi[i], vt[i])
            p = longitudinal_quintic(vi[i], vt[i], T[i], dd)
        else:
            p = longitudinal_sextic(vi[i], vt[i], T[i], a6[i], None if d is None else d[i])
        assert_same_poly(arr[i, : order + 1], p.coeffs, T[i], 1e-13)
        assert not arr[i, order + 1 :].any()


@prop
@given(
    st.lists(st.tuples(signed_widths, durations), min_size=1, max_size=6), st.sampled_from((5, 7))
)
def test_lateral_array_twin_equals_the_scalar_forms(rows, order):
    w, T = (np.array(c) for c in zip(*rows, strict=True))
    arr = lateral_coeffs(order, w, T)
    assert arr.shape == (len(rows), 8)
    scalar = lateral_quintic if order == 5 else lateral_septic
    for i in range(len(rows)):
        assert_same_poly(arr[i, : order + 1], scalar(w[i], T[i]).coeffs, T[i], 1e-13)
        assert not arr[i, order + 1 :].any()


def test_array_twins_broadcast_scalars_against_arrays():
    T = np.array([3.0, 5.0, 8.0])
    lon = longitudinal_coeffs(6, 27.778, 36.111, T, 0.01)
    lat = lateral_coeffs(5, 3.6, T)
    for i, Ti in enumerate(T):
        np.testing.assert_allclose(lon[i], longitudinal_sextic(27.778, 36.111, Ti, 0.01).coeffs)
        np.testing.assert_allclose(lat[i, :6], lateral_quintic(3.6, Ti).coeffs)


# --- the paper's special cases ------------------------------------------------------------------


def paper_quintic(vi, T, d):
    """The paper's printed quintic: a3, a4, a5 = (10, -15, 6) (d - T vi) / T^(3, 4, 5)."""
    D = d - T * vi
    return Polynomial([0.0, vi, 0.0, 10 * D / T**3, -15 * D / T**4, 6 * D / T**5])


@prop
@given(speeds, durations, mean_speeds)
def test_paper_quintic_is_right_when_the_speed_does_not_change(v, T, v_mean):
    d = v_mean * T
    printed = paper_quintic(v, T, d)
    assert_meets(printed, T, *lon_conditions(v, v, d))
    assert_same_poly(printed.coeffs, longitudinal_quintic(v, v, T, d).coeffs, T, 1e-12)


@prop
@given(speeds, speeds, durations, mean_speeds)
def test_paper_quintic_ends_at_the_initial_speed_not_the_target(vi, vt, T, v_mean):
    """Printed with vt != vi it still ends at x'(T) = vi: the end-speed condition fails by
    exactly vt - vi (its other five conditions hold)."""
    assume(abs(vt - vi) >= 0.5)
    d = v_mean * T
    printed = paper_quintic(vi, T, d)
    start, end = lon_conditions(vi, vt, d)
    assert_meets(printed, T, start, [d, None, 0.0])
    assert_deriv(printed, T, 1, vi, T)
    assert abs(printed(T, 1) - vt) == pytest.approx(abs(vt - vi), rel=1e-6)


@prop
@given(speeds, speeds, durations)
def test_quintic_with_eq10_distance_is_the_quartic(vi, vt, T):
    d = lane_change_distance(T, vi, vt)
    quintic = longitudinal_quintic(vi, vt, T, d)
    assert abs(quintic.coeffs[5]) * T**5 <= 1e-12 * deriv_scale(quintic.coeffs, T, 0)
    assert_same_poly(quintic.coeffs, longitudinal_quartic(vi, vt, T).coeffs, T, 1e-12)


@prop
@given(speeds, speeds, durations, mean_speeds)
def test_sextic_with_a6_zero_is_the_quintic(vi, vt, T, v_mean):
    d = v_mean * T
    assert_same_poly(
        longitudinal_sextic(vi, vt, T, 0.0, d).coeffs,
        longitudinal_quintic(vi, vt, T, d).coeffs,
        T,
        1e-14,
    )
    # and with eq. 10's default distance, the quartic
    assert_same_poly(
        longitudinal_sextic(vi, vt, T, 0.0).coeffs,
        longitudinal_quartic(vi, vt, T).coeffs,
        T,
        1e-12,
    )


@prop
@given(speeds, speeds, durations, a6s, st.floats(0.0, 1.0))
def test_sextic_a6_multiplies_t3_times_t_minus_T_cubed(vi, vt, T, a6, s):
    """x_a6(t) - x_0(t) = a6 t^3 (t - T)^3, which vanishes with x' and x'' at both ends."""
    assume(a6 != 0.0)
    t = s * T
    with_a6, without = longitudinal_sextic(vi, vt, T, a6), longitudinal_sextic(vi, vt, T, 0.0)
    diff = Polynomial(with_a6.coeffs - without.coeffs)
    bump = Polynomial(a6 * np.array([0.0, 0.0, 0.0, -(T**3), 3 * T**2, -3 * T, 1.0]))
    for k in range(4):
        # relative to the sextic's own scale: the difference is of two such evaluations
        tol = REL * deriv_scale(with_a6.coeffs, T, k)
        assert abs(diff(t, k) - bump(t, k)) <= tol
    assert bump(T / 2) == pytest.approx(-a6 * (T / 2) ** 6, rel=1e-12)


# --- the paper's printed coefficients that break a boundary condition ---------------------------

away_from_1 = st.floats(1.5, 30.0)  # at T = 1 s the wrong power of T is invisible


def relative_residual(p: Polynomial, T: float, at_end: bool, k: int, expected: float) -> float:
    t = T if at_end else 0.0
    return abs(p(t, k) - expected) / max(deriv_scale(p.coeffs, T, k), abs(expected))


@prop
@given(speeds, speeds, away_from_1)
def test_paper_quartic_a4_breaks_the_end_speed_and_acceleration(vi, vt, T):
    """Printed a4 = (vi - vt) / (2 T^2): x'(T) = vt + 2 (vt - vi)(1 - T), x''(T) = 6 (vt - vi)
    (1/T - 1) instead of vt and 0."""
    assume(abs(vt - vi) >= 0.5)
    printed = Polynomial([0.0, vi, 0.0, (vt - vi) / T**2, (vi - vt) / (2 * T**2)])
    assert printed(T, 1) == pytest.approx(vt + 2 * (vt - vi) * (1 - T), rel=1e-9)
    assert printed(T, 2) == pytest.approx(6 * (vt - vi) * (1 / T - 1), rel=1e-9)
    assert relative_residual(printed, T, True, 1, vt) > 1e-3
    assert relative_residual(printed, T, True, 2, 0.0) > 1e-3


@prop
@given(widths, away_from_1)
def test_paper_lateral_b3_breaks_the_end_position(w, T):
    """Printed b3 = 10 w / T^4: y(T) = w (10 / T - 9) instead of w."""
    printed = Polynomial([0.0, 0.0, 0.0, 10 * w / T**4, -15 * w / T**4, 6 * w / T**5])
    assert printed(T) == pytest.approx(w * (10 / T - 9), rel=1e-9)
    assert relative_residual(printed, T, True, 0, w) > 1e-3


@prop
@given(widths, durations)
def test_paper_septic_b4_breaks_the_end_position(w, T):
    """Printed b4 = 10 w / T^4: y(T) = (10 - 84 + 70 - 20) w = -24 w, for every T."""
    printed = Polynomial(
        [0.0, 0.0, 0.0, 0.0, 10 * w / T**4, -84 * w / T**5, 70 * w / T**6, -20 * w / T**7]
    )
    assert printed(T) == pytest.approx(-24 * w, rel=1e-9)
    assert relative_residual(printed, T, True, 0, w) > 0.1  # 25 w of a 184 w sum of terms


def paper_sextic(vi, vt, T, a6):
    """As printed: a3 = -(vi - vt + a6 T^5) / T^2, a4 = ((vt - vi) / T^2 + 3 a6 T^5) / T^3,
    a5 = -3 a6 T^5, a6 (printed as its value 0.01)."""
    return Polynomial(
        [
            0.0,
            vi,
            0.0,
            -(vi - vt + a6 * T**5) / T**2,
            ((vt - vi) / T**2 + 3 * a6 * T**5) / T**3,
            -3 * a6 * T**5,
            a6,
        ]
    )


@prop
@given(speeds, speeds, away_from_1, a6s)
def test_paper_sextic_a4_a5_break_the_end_conditions_but_its_a3_is_right(vi, vt, T, a6):
    assume(abs(a6) >= 1e-3)
    printed = paper_sextic(vi, vt, T, a6)
    correct = longitudinal_sextic(vi, vt, T, a6)
    # a3 = (vt - vi)/T^2 - a6 T^3 is the corrected one (with eq. 10's d)
    assert printed.coeffs[3] == pytest.approx(
        correct.coeffs[3], rel=1e-12, abs=1e-12 * abs(a6 * T**3)
    )
    # a5 should be -3 a6 T (zero quintic part with eq. 10's d), printed -3 a6 T^5
    assert printed.coeffs[5] / correct.coeffs[5] == pytest.approx(T**4, rel=1e-9)
    # Against the corrected sextic, printed a4 is off by (vt - vi) (1/T^5 + 1/(2 T^3)) and a5 by
    # -3 a6 (T^5 - T): the end position, speed and acceleration are off by exactly these sums.
    # The two parts can cancel in one of them (x''(T) for one a6 per vi, vt, T), never in all.
    da4, da5 = (vt - vi) * (1 / T**5 + 1 / (2 * T**3)), -3 * a6 * (T**5 - T)
    defects = [da4 * T**4 + da5 * T**5, 4 * da4 * T**3 + 5 * da5 * T**4,
               12 * da4 * T**2 + 20 * da5 * T**3]  # fmt: skip
    d = T * (vi + vt) / 2
    for k, (expected, defect) in enumerate(zip([d, vt, 0.0], defects, strict=True)):
        assert_deriv(printed, T, k, expected + defect, T)
    broken = [relative_residual(printed, T, True, k, v) for k, v in enumerate([d, vt, 0.0])]
    assert max(broken) > 1e-3, broken


# --- the lateral peak factors used to pick T without sampling ------------------------------------


@pytest.mark.parametrize("order", [5, 7])
def test_lateral_peak_factors_are_the_extremes_of_the_smooth_step(order):
    p = lateral_quintic(1.0, 1.0) if order == 5 else lateral_septic(1.0, 1.0)
    acc_fac, jerk_fac = lateral_peak_factors(order)
    for k, got in ((2, acc_fac), (3, jerk_fac)):
        # extremes of |y^(k)| on [0, 1]: at the ends or where y^(k+1) = 0
        roots = np.roots(p.derivative(k + 1).coeffs[::-1])
        s = [0.0, 1.0] + [r.real for r in roots if abs(r.imag) < 1e-12 and 0 <= r.real <= 1]
        exact = max(abs(p(si, k)) for si in s)
        assert got == pytest.approx(exact, rel=1e-7)
    if order == 5:
        assert acc_fac == pytest.approx(10 / math.sqrt(3), rel=1e-7)
        assert jerk_fac == 60.0


# --- bad input: a ValueError naming the argument and its range, never a silent NaN ---------------

SPEED_MSG = r"must be a speed in \(0, 100\] m/s"
BAD_SPEEDS = [0.0, -5.0, 100.5, math.nan, math.inf]
BAD_T = [0.0, -1.0, math.nan, math.inf]


@pytest.mark.parametrize("v", BAD_SPEEDS)
@pytest.mark.parametrize("which", ["vi", "vt"])
def test_bad_speeds_are_refused_by_name(which, v):
    kw = {"vi": 20.0, "vt": 25.0, which: v}
    for call in (
        lambda: longitudinal_quartic(kw["vi"], kw["vt"], 5.0),
        lambda: longitudinal_quintic(kw["vi"], kw["vt"], 5.0, 110.0),
        lambda: longitudinal_sextic(kw["vi"], kw["vt"], 5.0, 0.01),
        lambda: longitudinal_coeffs(6, np.array([20.0, kw["vi"]]), kw["vt"], 5.0),
    ):
        with pytest.raises(ValueError, match=rf"^{which} = .*: {SPEED_MSG}"):
            call()


@pytest.mark.parametrize("T", BAD_T)
def test_bad_durations_are_refused_by_name(T):
    for call in (
        lambda: longitudinal_quartic(20.0, 25.0, T),
        lambda: longitudinal_quintic(20.0, 25.0, T, 110.0),
        lambda: longitudinal_sextic(20.0, 25.0, T, 0.01),
        lambda: lateral_quintic(3.6, T),
        lambda: lateral_septic(3.6, T),
        lambda: longitudinal_coeffs(5, 20.0, 25.0, np.array([5.0, T])),
        lambda: lateral_coeffs(7, 3.6, np.array([T, 5.0])),
    ):
        with pytest.raises(ValueError, match=r"^T = .*: must be a finite number > 0 s"):
            call()


@pytest.mark.parametrize("w", [0.0, math.nan, math.inf, -math.inf])
def test_bad_widths_are_refused_by_name(w):
    for call in (
        lambda: lateral_quintic(w, 5.0),
        lambda: lateral_septic(w, 5.0),
        lambda: lateral_coeffs(5, np.array([3.6, w]), 5.0),
    ):
        with pytest.raises(ValueError, match=r"^\|w\| = .*: must be a finite number > 0 m"):
            call()


@pytest.mark.parametrize("d", [0.0, -10.0, math.nan, math.inf])
def test_bad_distances_are_refused_by_name(d):
    for call in (
        lambda: longitudinal_quintic(20.0, 25.0, 5.0, d),
        lambda: longitudinal_sextic(20.0, 25.0, 5.0, 0.01, d),
        lambda: longitudinal_coeffs(6, 20.0, 25.0, 5.0, 0.01, np.array([100.0, d])),
    ):
        with pytest.raises(ValueError, match=r"^d = .*: must be a finite number > 0 m"):
            call()


@pytest.mark.parametrize("a6", [math.nan, math.inf])
def test_bad_a6_is_refused_by_name(a6):
    with pytest.raises(ValueError, match=r"^a6 = .*: must be a finite number m/s\^6"):
        longitudinal_sextic(20.0, 25.0, 5.0, a6)
    with pytest.raises(ValueError, match=r"^a6 = .*: must be a finite number m/s\^6"):
        longitudinal_coeffs(6, 20.0, 25.0, 5.0, np.array([0.0, a6]))


@pytest.mark.parametrize("order", [3, 7, 5.5, True, "5", None])
def test_unknown_longitudinal_orders_are_refused(order):
    with pytest.raises(ValueError, match=r"^lon_order = .*: must be one of 4, 5, 6$"):
        longitudinal_coeffs(order, 20.0, 25.0, 5.0)


@pytest.mark.parametrize("order", [4, 6, 8, 5.5, True, "7"])
def test_unknown_lateral_orders_are_refused(order):
    with pytest.raises(ValueError, match=r"^lat_order = .*: must be one of 5, 7$"):
        lateral_coeffs(order, 3.6, 5.0)


def test_integral_float_orders_work_like_integers():
    """5.0 passes the order check, so it must not fail later with a TypeError."""
    np.testing.assert_array_equal(lateral_coeffs(5.0, 3.6, 5.0), lateral_coeffs(5, 3.6, 5.0))
    np.testing.assert_array_equal(
        longitudinal_coeffs(6.0, 20.0, 25.0, 5.0, 0.01),
        longitudinal_coeffs(6, 20.0, 25.0, 5.0, 0.01),
    )


@pytest.mark.parametrize("T", [1e-200, 1e200])
def test_durations_whose_coefficients_overflow_raise_a_value_error_naming_T(T):
    """Python floats raise ZeroDivisionError / OverflowError and NumPy returns inf silently; both
    must become a ValueError about T, never inf or NaN coefficients."""
    for call in (
        lambda: longitudinal_quartic(20.0, 25.0, T),
        lambda: longitudinal_sextic(20.0, 25.0, T, 0.01),
        lambda: lateral_septic(3.6, T),
        lambda: longitudinal_coeffs(6, 20.0, 25.0, np.array([5.0, T]), 0.01),
        lambda: lateral_coeffs(7, 3.6, np.array([5.0, T])),
    ):
        with pytest.raises(ValueError, match=r"^T = .*: .*coefficients"):
            call()
