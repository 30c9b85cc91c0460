"""The free parameters of the quintic (d) and the sextic (a6): feasible intervals and the f_a
minimax, each against a brute-force search with the trajectory's own constraint check."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from lcp_support import prop

from lcplanner import Limits, PlannerParams, lane_change_distance, plan_lane_change
from lcplanner.freedom import (
    family,
    feasible_interval,
    minimax_fa,
    peak_fa,
    shortest_duration,
)
from lcplanner.observation import DecisionKind, Freedom

VI, VT, W = 27.778, 36.111, 3.6  # the paper's scenario (v_t: the project's default)
DT = 0.1
LIMITS = PlannerParams().limits  # f_a <= 2, a_min = -3, comfort limits of UN R79, |x'''| <= 5
FA_ONLY = Limits(lat_acc_max=None, lat_jerk_max=None, lon_jerk_max=None)


def _ok(order, u, T, lat_order=5, limits=LIMITS, vi=VI, vt=VT, w=W):
    """The trajectory's own check at parameter u (a6, or d - d10 for the quintic)."""
    if order == 6:
        traj = plan_lane_change(vi, vt, T, w, 6, lat_order, a6=float(u))
    else:
        d = lane_change_distance(T, vi, vt) + float(u)
        traj = plan_lane_change(vi, vt, T, w, 5, lat_order, d=d)
    return traj.check(limits, dt=DT).ok


def _interval(order, T, lat_order=5, limits=LIMITS, vi=VI, vt=VT, w=W, fa=True):
    x4, b, y = family(order, vi, vt, np.array([T]), w, lat_order)
    lo, hi = feasible_interval(x4, b, y, np.array([T]), limits, DT, fa=fa)
    return float(lo[0]), float(hi[0])


@pytest.mark.parametrize(
    ("order", "T", "lat_order", "span"),
    [
        (6, 5.5, 5, 0.01),  # shorter than the quartic can: only a band of negative a6 works
        (6, 6.25, 7, 0.01),
        (6, 8.0, 5, 0.01),
        (5, 6.5, 5, 30.0),  # d - d10 [m]
        (5, 9.0, 7, 60.0),
    ],
)
def test_feasible_interval_is_the_brute_force_set(order, T, lat_order, span):
    lo, hi = _interval(order, T, lat_order)
    assert lo < hi
    grid = np.linspace(-span, span, 4001)
    ok = np.array([_ok(order, u, T, lat_order) for u in grid])
    assert ok.any(), "the brute force finds feasible values"
    step = grid[1] - grid[0]
    # every value the check accepts is inside, every value inside is accepted
    assert grid[ok].min() >= lo - 1e-12 and grid[ok].max() <= hi + 1e-12
    inside = (grid > lo) & (grid < hi)
    assert np.array_equal(ok[inside], np.ones(inside.sum(), bool))
    # the brute force's extreme values are within a grid step of the ends
    assert grid[ok].min() - lo < step and hi - grid[ok].max() < step
    # the ends themselves pass the check, and a little beyond them fails
    scale = max(abs(lo), abs(hi))
    assert _ok(order, lo, T, lat_order) and _ok(order, hi, T, lat_order)
    assert not _ok(order, lo - 1e-6 * scale, T, lat_order)
    assert not _ok(order, hi + 1e-6 * scale, T, lat_order)


def test_interval_is_empty_where_no_value_works():
    # 4 s is too short for the sextic (its shortest is about 5.3 s): no a6 in a wide range works
    lo, hi = _interval(6, 4.0)
    assert lo > hi
    assert not any(_ok(6, u, 4.0) for u in np.linspace(-0.05, 0.05, 1001))
    # and a lateral limit no a6 can change: |y''| of a 3 s septic step is 1.45 m/s^2 > 1
    lo, hi = _interval(6, 3.0, lat_order=7)
    assert lo > hi


@pytest.mark.parametrize(
    ("order", "T", "lat_order", "span"),
    [(6, 5.5, 5, 0.004), (6, 7.0, 7, 0.004), (5, 6.5, 5, 40.0)],
)
def test_minimax_fa_is_the_brute_force_minimum(order, T, lat_order, span):
    x4, b, y = family(order, VI, VT, np.array([T]), W, lat_order)
    u, peak = minimax_fa(x4, b, y, np.array([T]), dt=DT)
    grid = np.linspace(-span, span, 20001)
    peaks = np.array(
        [
            plan_lane_change(VI, VT, T, W, 6, lat_order, a6=float(a)).sample(DT).fa.max()
            if order == 6
            else plan_lane_change(
                VI, VT, T, W, 5, lat_order, d=lane_change_distance(T, VI, VT) + float(a)
            )
            .sample(DT)
            .fa.max()
            for a in grid
        ]
    )
    # nothing on the grid is lower, and the grid's best is within a step of the minimiser
    assert peak[0] <= peaks.min() + 1e-9
    assert abs(grid[int(np.argmin(peaks))] - u[0]) <= 2 * (grid[1] - grid[0])
    assert peak_fa(x4, b, y, np.array([T]), u, DT)[0] == pytest.approx(peak[0], rel=1e-12)


def test_minimax_within_an_interval_is_the_clipped_minimiser():
    T = 6.0
    x4, b, y = family(6, VI, VT, np.array([T]), W, 5)
    u_free, _ = minimax_fa(x4, b, y, np.array([T]), dt=DT)
    lo = u_free[0] + 1e-4  # the free minimiser is outside: the best is the near end (convexity)
    u, peak = minimax_fa(x4, b, y, np.array([T]), lo, lo + 1e-3, dt=DT)
    assert u[0] == pytest.approx(lo, abs=1e-15)
    grid = np.linspace(lo, lo + 1e-3, 201)
    xs, bs, ys = family(6, VI, VT, np.repeat(T, grid.size), W, 5)
    assert peak[0] <= peak_fa(xs, bs, ys, np.repeat(T, grid.size), grid, DT).min() + 1e-12


def test_shortest_duration_per_order_on_the_paper_scenario():
    """The order study's numbers: the quartic needs T = 1.5 (v_t - v_i) / a_max = 6.25 s (its
    peak x'' = 1.5 dv / T at T / 2, where y'' = 0); the quintic's d buys nothing here (its step's
    x'' is odd about T / 2, the quartic's even); the sextic's a6 < 0 flattens x'' and goes
    below it."""
    t4, _ = shortest_duration(4, VI, VT, W, 5, FA_ONLY, 3.0, 10.0, dt=0.01)
    t5, d5 = shortest_duration(5, VI, VT, W, 5, FA_ONLY, 3.0, 10.0, dt=0.01)
    t6, a6 = shortest_duration(6, VI, VT, W, 5, FA_ONLY, 3.0, 10.0, dt=0.01)
    dv = VT - VI
    assert t4 == pytest.approx(1.5 * dv / 2.0, abs=2e-3)
    assert t5 == pytest.approx(t4, abs=2e-3)
    assert d5 == pytest.approx(lane_change_distance(t5, VI, VT), abs=0.05)
    assert t6 < t4 - 0.5
    assert -0.003 < a6 < 0
    # brute force: nothing shorter than t6 - 0.01 works with any a6 of a fine grid
    grid = np.linspace(-0.005, 0.005, 2001)
    assert not any(_ok(6, a, t6 - 0.01, 5, FA_ONLY) for a in grid)
    assert _ok(6, a6, t6, 5, FA_ONLY)


@prop
@given(
    st.floats(15.0, 35.0),
    st.floats(0.5, 12.0),
    st.floats(4.0, 10.0),
    st.sampled_from((5, 7)),
    st.sampled_from((5, 6)),
)
def test_interval_ends_pass_the_check_and_beyond_fails(vi, dv, T, lat_order, order):
    vt = vi + dv
    lo, hi = _interval(order, T, lat_order, vi=vi, vt=vt)
    if not lo <= hi:
        x4, b, y = family(order, vi, vt, np.array([T]), W, lat_order)
        u, _ = minimax_fa(x4, b, y, np.array([T]), dt=DT)
        lo_o, hi_o = _interval(order, T, lat_order, vi=vi, vt=vt, fa=False)
        u0 = float(np.clip(u[0], lo_o, hi_o)) if lo_o <= hi_o else float(u[0])
        assert not _ok(order, u0, T, lat_order, vi=vi, vt=vt)
        return
    scale = max(abs(lo), abs(hi), 1e-6)
    for u in (lo, 0.5 * (lo + hi), hi):
        assert _ok(order, u, T, lat_order, vi=vi, vt=vt)
    for u in (lo - 1e-5 * scale, hi + 1e-5 * scale):
        assert not _ok(order, u, T, lat_order, vi=vi, vt=vt) or math.isinf(u)


# --- in the change search ---------------------------------------------------------------------


def _plan_from_rest(params, cars, vt=VT):
    from lcplanner.behaviour import plan
    from lcplanner.observation import EgoState, Observation, PlannerState, Road, VehicleState

    road = Road()
    ego = EgoState(0.0, road.center(0), VI, 0.0, 0.0, 0.0, 0.0, 5.0, 1.8, 0)
    vs = tuple(VehicleState(i, x, road.center(lane), v, 0.0, 5.0, 1.8, lane)
               for i, x, lane, v in cars)  # fmt: skip
    return plan(Observation(0.0, ego, vs, road, vt, 0), PlannerState(), params)


def test_paper_mode_sextic_uses_the_feasible_a6_nearest_the_given_one():
    # B 26 m ahead at 22 m/s, the passing lane empty: the change keeps the current speed (v_t
    # and B's speed collide) in the shortest T, 4.75 s; there a6 = 0.01 breaks the longitudinal
    # jerk bound and the feasible a6 nearest it is used
    params = PlannerParams()
    p = _plan_from_rest(params, [("B", 5.0 + 26.0, 0, 22.0)])
    man = p.state.manoeuvre
    T, a6 = man.trajectory.duration, float(man.trajectory.lon.coeffs[6])
    vt = float(man.trajectory.lon(T, deriv=1))
    grid = np.linspace(-0.01, 0.01, 2001)
    # the brute force with the trajectory's own check every 5 ms (nearly continuous)
    ok = np.array([plan_lane_change(VI, vt, T, W, 6, 5, a6=float(a)).check(params.limits, 0.005).ok
                   for a in grid])  # fmt: skip
    assert ok.any() and not ok[-1]  # the given 0.01 breaks a limit at this T
    nearest_bf, width = grid[ok].max(), grid[ok].max() - grid[ok].min()
    # the chosen a6 is the brute force's nearest, kept a little inside (the margin that keeps
    # every limit between the planner's samples 0.1 s apart): within 5 % of the width
    assert nearest_bf - 0.05 * width <= a6 <= nearest_bf + (grid[1] - grid[0])
    assert man.trajectory.check(params.limits, dt=0.001).ok
    dec = man.decision
    assert dec.freedom is Freedom.NEAREST_GIVEN and dec.given == 0.01 and dec.a6 == a6
    assert dec.feasible[0] <= a6 <= dec.feasible[1] < 0.01


def test_quintic_end_position_keeps_the_target_speed_behind_a_lead_brute_force():
    # a target-lane lead 95 m ahead at 33 m/s: ending at v_t = 36.1 m/s behind it needs the
    # headway at the end. The quartic (d from eq. 10) gets there only at T = 8 s; the quintic
    # ends shorter of eq. 10's d and does it sooner, still at v_t
    from lcplanner.candidates import end_gaps
    from lcplanner.observation import EgoState, VehicleState

    lead = ("L", 5.0 + 95.0 + 5.0, 1, 33.0)
    p4 = _plan_from_rest(PlannerParams(lon_order=4, behaviour="change"), [lead])
    params = PlannerParams(lon_order=5, behaviour="change")
    p5 = _plan_from_rest(params, [lead])
    m4, m5 = p4.state.manoeuvre, p5.state.manoeuvre
    T4, T5 = m4.trajectory.duration, m5.trajectory.duration
    assert m5.trajectory.lon(T5, deriv=1) == pytest.approx(VT)
    assert m4.trajectory.lon(T4, deriv=1) == pytest.approx(VT)
    assert T5 < T4
    d5 = float(m5.trajectory.lon(T5))
    d10 = lane_change_distance(T5, VI, VT)
    # brute force at T5: the d meeting every limit and both end gaps nearest eq. 10's
    ego = EgoState(0.0, -1.8, VI, 0.0, 0.0, 0.0, 0.0, 5.0, 1.8, 0)
    lv = VehicleState("L", lead[1], 1.8, 33.0, 0.0, 5.0, 1.8, 1)
    grid = d10 + np.linspace(-20.0, 5.0, 2501)
    gaps_ok = end_gaps(ego, lv, None, VT, np.full(grid.size, T5), grid, params)[0]
    ok = gaps_ok & np.array([_ok(5, d - d10, T5) for d in grid])
    assert not (gaps_ok[grid == d10].any() if (grid == d10).any() else False)
    best = grid[ok][np.argmin(np.abs(grid[ok] - d10))]
    assert d5 == pytest.approx(best, abs=0.05)
    assert best < d10
    assert m5.trajectory.check(params.limits, dt=0.001).ok
    dec = m5.decision
    assert dec.freedom is Freedom.NEAREST_GIVEN and dec.given == pytest.approx(d10)
    assert dec.d == pytest.approx(d5) and dec.feasible[0] <= d5 <= dec.feasible[1] + 1e-9


def test_min_time_sextic_is_shorter_than_the_quartic_on_a_free_road():
    # change mode, nobody near: the shortest feasible T of each order, both ending at v_t
    out = {}
    for order in (4, 5, 6):
        params = PlannerParams(lon_order=order, behaviour="change", mode="min_time")
        man = _plan_from_rest(params, []).state.manoeuvre
        T = man.trajectory.duration
        assert man.trajectory.lon(T, deriv=1) == pytest.approx(VT)
        assert man.trajectory.check(params.limits, dt=0.001).ok
        out[order] = (T, man)
    T4, T5, T6 = out[4][0], out[5][0], out[6][0]
    assert T4 == pytest.approx(6.25, abs=0.01)  # 1.5 dv / a_max
    assert T5 == pytest.approx(T4, abs=0.01)  # d buys nothing on a free road
    assert T6 < T4 - 0.5
    # the sextic's a6 is the f_a minimax there: no a6 of a fine grid has a lower peak f_a
    a6 = float(out[6][1].trajectory.lon.coeffs[6])
    peak = out[6][1].trajectory.sample(DT).fa.max()
    grid = np.linspace(-0.004, 0.002, 1201)
    peaks = [plan_lane_change(VI, VT, T6, W, 6, 5, a6=float(a)).sample(DT).fa.max() for a in grid]
    assert peak <= min(peaks) + 1e-3
    assert -0.003 < a6 < -0.001
    dec = out[6][1].decision
    assert dec.kind is DecisionKind.MIN_TIME and dec.freedom is Freedom.MINIMAX_FA
    assert dec.a6 == a6 and out[4][1].decision.freedom is None


def test_sextic_changes_out_ahead_of_a_close_slow_b_where_the_quartic_cannot():
    # the paper's purpose of a6: B 26 m ahead at 22 m/s. Every quartic reaches B's safety area;
    # a6 > 0 holds the sextic back early in the change (x lower by up to a6 T^6 / 64)
    b = [("B", 5.0 + 26.0, 0, 22.0)]
    p4 = _plan_from_rest(PlannerParams(lon_order=4), b)
    p6 = _plan_from_rest(PlannerParams(lon_order=6), b)
    assert p4.state.manoeuvre is None and "collides" in p4.reason
    man = p6.state.manoeuvre
    assert man is not None and man.trajectory.lon.coeffs[6] > 0
    assert man.trajectory.check(PlannerParams().limits, dt=0.001).ok
