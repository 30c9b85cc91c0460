"""A symbolic derivation (sympy) of every closed form from its boundary conditions, compared with
the code's own coefficient formulas, and the paper's printed coefficients checked the same way."""

from __future__ import annotations

import pytest
import sympy as sp

from lcplanner.closed_forms import lat_terms, lon_terms

t, T, vi, vt, d, w, a6, lam = sp.symbols("t T v_i v_t d w a6 lambda", positive=True)


def solve_poly(order: int, start: list, end: list, fixed: dict | None = None) -> list:
    """Coefficients of the degree-``order`` polynomial in t meeting derivative conditions."""
    fixed = fixed or {}
    c = [fixed.get(j, sp.Symbol(f"c{j}")) for j in range(order + 1)]
    x = sum(cj * t**j for j, cj in enumerate(c))
    eqs = [sp.diff(x, t, k).subs(t, 0) - v for k, v in enumerate(start) if v is not None]
    eqs += [sp.diff(x, t, k).subs(t, T) - v for k, v in enumerate(end) if v is not None]
    unknowns = [cj for j, cj in enumerate(c) if j not in fixed]
    assert len(eqs) == len(unknowns)
    sol = sp.solve(eqs, unknowns, dict=True)
    assert len(sol) == 1  # unique
    return [sp.simplify(cj.subs(sol[0])) for cj in c]


def code(terms: list) -> list:
    """The library's formulas applied to symbols; its float constants made exact."""
    return [sp.nsimplify(sp.sympify(c), rational=True) for c in terms]


def assert_equal(derived: list, coded: list) -> None:
    assert len(derived) == len(coded)
    for j, (a, b) in enumerate(zip(derived, coded, strict=True)):
        assert sp.simplify(a - b) == 0, f"coefficient {j}: derived {a}, code {b}"


EQ10 = T * (vi + vt) / 2
LON_START = [0, vi, 0]


def test_quartic_is_derived_from_its_five_conditions():
    derived = solve_poly(4, LON_START, [None, vt, 0])
    assert_equal(derived, code(lon_terms(4, vi, vt, T, 0, None)))
    assert sp.simplify(sum(c * T**j for j, c in enumerate(derived)) - EQ10) == 0


def test_quintic_is_derived_from_its_six_conditions():
    assert_equal(solve_poly(5, LON_START, [d, vt, 0]), code(lon_terms(5, vi, vt, T, 0, d)))
    assert_equal(solve_poly(5, LON_START, [EQ10, vt, 0]), code(lon_terms(5, vi, vt, T, 0, None)))


def test_sextic_is_derived_with_a6_free():
    for dist, arg in ((d, d), (EQ10, None)):
        derived = solve_poly(6, LON_START, [dist, vt, 0], fixed={6: a6})
        assert_equal(derived, code(lon_terms(6, vi, vt, T, a6, arg)))


def test_sextic_family_is_the_quintic_plus_a6_t3_t_minus_T_cubed():
    x = lambda cs: sum(c * t**j for j, c in enumerate(cs))  # noqa: E731
    sextic = x(solve_poly(6, LON_START, [d, vt, 0], fixed={6: a6}))
    quintic = x(solve_poly(5, LON_START, [d, vt, 0]))
    assert sp.factor(sp.simplify(sextic - quintic)) == sp.factor(a6 * t**3 * (t - T) ** 3)
    # with eq. 10's d the quintic part is the quartic (its a5 vanishes)
    quartic = x(solve_poly(4, LON_START, [None, vt, 0]))
    assert sp.simplify(x(solve_poly(5, LON_START, [EQ10, vt, 0])) - quartic) == 0


@pytest.mark.parametrize("order", [5, 7])
def test_lateral_steps_are_derived_from_their_conditions(order):
    k = (order + 1) // 2
    derived = solve_poly(order, [0] * k, [w] + [0] * (k - 1))
    assert_equal(derived, code(lat_terms(order, w, T)))


# --- the paper's printed coefficients, symbolically -------------------------------------------


def residuals(cs: list, start: list, end: list, end_from: int = 0) -> list:
    """Condition residuals: derivatives 0.. at 0, and ``end_from``.. at T."""
    x = sum(c * t**j for j, c in enumerate(cs))
    out = [sp.diff(x, t, k).subs(t, 0) - v for k, v in enumerate(start)]
    out += [sp.diff(x, t, k).subs(t, T) - v for k, v in enumerate(end, start=end_from)]
    return [sp.factor(sp.simplify(r)) for r in out]


def test_paper_quintic_holds_only_for_equal_speeds():
    D = d - T * vi
    printed = [0, vi, 0, 10 * D / T**3, -15 * D / T**4, 6 * D / T**5]
    res = residuals(printed, LON_START, [d, vt, 0])
    assert res == [0, 0, 0, 0, vi - vt, 0]  # only x'(T) = vt fails, by vi - vt


def test_paper_quartic_a4_and_lateral_b3_have_a_power_of_T_off():
    quartic = [0, vi, 0, (vt - vi) / T**2, (vi - vt) / (2 * T**2)]
    res = residuals(quartic, LON_START, [vt, 0], end_from=1)  # x'(T) = vt, x''(T) = 0
    assert res[:3] == [0, 0, 0]
    # both end conditions fail unless T = 1 s (or vt = vi): a dimensional error, T^2 for T^3
    assert sp.simplify(res[3] - 2 * (vt - vi) * (1 - T)) == 0
    assert sp.simplify(res[4] - 6 * (vt - vi) * (1 - T) / T) == 0
    assert not homogeneous(quartic[4], 4)
    lateral = [0, 0, 0, 10 * w / T**4, -15 * w / T**4, 6 * w / T**5]
    assert sp.simplify(residuals(lateral, [0, 0, 0], [w, 0, 0])[3] - w * (10 / T - 10)) == 0


def test_paper_septic_b4_misses_the_lane():
    printed = [0, 0, 0, 0, 10 * w / T**4, -84 * w / T**5, 70 * w / T**6, -20 * w / T**7]
    assert residuals(printed, [0, 0, 0, 0], [w, 0, 0, 0])[4] == -25 * w


def homogeneous(expr, j: int) -> bool:
    """Dimensional check by time scaling: with t, T -> lambda t, lambda T, speeds -> v / lambda
    and a6 [m/s^6] -> a6 / lambda^6 (d, w in m unchanged), a coefficient of t^j [m/s^j] must
    scale as lambda^-j."""
    scaled = expr.subs({T: lam * T, vi: vi / lam, vt: vt / lam, a6: a6 / lam**6}, simultaneous=True)
    return sp.simplify(scaled - expr / lam**j) == 0


def test_paper_sextic_a4_a5_are_dimensionally_inconsistent_its_a3_is_consistent_and_right():
    a3 = -(vi - vt + a6 * T**5) / T**2
    a4 = ((vt - vi) / T**2 + 3 * a6 * T**5) / T**3
    a5 = -3 * a6 * T**5
    assert homogeneous(a3, 3)
    assert not homogeneous(a4, 4) and not homogeneous(a5, 5)
    correct = code(lon_terms(6, vi, vt, T, a6, None))
    assert all(homogeneous(c, j) for j, c in enumerate(correct))
    assert sp.simplify(a3 - correct[3]) == 0
    assert sp.simplify(correct[4] - (-(vt - vi) / (2 * T**3) + 3 * a6 * T**2)) == 0
    assert sp.simplify(correct[5] - (-3 * a6 * T)) == 0
