"""Eq. 9 (duration) and eq. 10 (distance), with every branch that has no physical answer."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from lcp_support import a6s, durations, prop, speeds

from lcplanner import (
    InfeasibleManeuver,
    lane_change_distance,
    lane_change_duration,
    longitudinal_quartic,
    longitudinal_quintic,
    longitudinal_sextic,
)

gaps = st.floats(0.5, 200.0)
safety = st.floats(0.0, 20.0)


def test_paper_scenario():
    """v_i = 27.778, v_B = 30.558, D_s = 3 m; with the contract's v_t = 36.111 and D_r = 40 m."""
    T = lane_change_duration(40.0, 3.0, 27.778, 36.111, 30.558)
    assert T == pytest.approx(2 * 37.0 / (36.111 + 27.778 - 2 * 30.558), rel=1e-15)
    assert T == pytest.approx(26.69, abs=0.01)
    assert lane_change_distance(T, 27.778, 36.111) == pytest.approx(T * 31.9445, rel=1e-12)


@prop
@given(gaps, safety, speeds, speeds, speeds)
def test_eq9_closes_the_gap_to_the_safety_distance_at_the_mean_speed(Dr, Ds, vi, vt, vB):
    """In T, B covers vB T and the ego eq. 10's d: the gap Dr + vB T - d is Ds."""
    assume(Dr > Ds and vt + vi - 2 * vB > 1e-3)
    T = lane_change_duration(Dr, Ds, vi, vt, vB)
    assert T > 0 and math.isfinite(T)
    d = lane_change_distance(T, vi, vt)
    assert Dr + vB * T - d == pytest.approx(Ds, abs=1e-9 * (Dr + vB * T))


@prop
@given(gaps, safety, speeds, speeds, speeds, a6s)
def test_mean_speed_is_exact_for_quartic_and_sextic_with_eq10_distance(Dr, Ds, vi, vt, vB, a6):
    """Eq. 9 assumes the ego's mean speed (vi + vt) / 2: exact for the quartic and for the
    sextic with eq. 10's d whatever a6 (a6 t^3 (t - T)^3 vanishes at T)."""
    assume(Dr > Ds and vt + vi - 2 * vB > 1e-3)
    T = lane_change_duration(Dr, Ds, vi, vt, vB)
    assume(T <= 30.0)
    for p in (longitudinal_quartic(vi, vt, T), longitudinal_sextic(vi, vt, T, a6)):
        scale = abs(p.coeffs) @ T ** np.arange(p.coeffs.size)
        assert Dr + vB * T - p(T) == pytest.approx(Ds, abs=1e-11 * scale)


@prop
@given(speeds, speeds, durations, st.floats(0.5, 20.0))
def test_mean_speed_is_not_that_of_a_quintic_with_another_distance(vi, vt, T, extra):
    """A quintic through another d ends elsewhere, so eq. 9's gap would be missed by the same."""
    d = lane_change_distance(T, vi, vt) + extra
    assert longitudinal_quintic(vi, vt, T, d)(T) - lane_change_distance(T, vi, vt) == (
        pytest.approx(extra, rel=1e-9)
    )


@pytest.mark.parametrize(("Dr", "Ds"), [(3.0, 3.0), (2.0, 3.0), (0.0, 0.0)])
def test_eq9_infeasible_when_already_within_the_safety_distance(Dr, Ds):
    with pytest.raises(InfeasibleManeuver, match=r"Dr = .* is not larger than Ds"):
        lane_change_duration(Dr, Ds, 27.778, 36.111, 30.558)


@pytest.mark.parametrize(
    ("vi", "vt", "vB"),
    [(30.0, 30.0, 30.0), (27.778, 33.338, 30.558), (20.0, 25.0, 30.0), (27.778, 27.778, 30.558)],
)
def test_eq9_infeasible_when_the_ego_does_not_close_on_the_lead(vi, vt, vB):
    """vt + vi <= 2 vB (equality included: T would be infinite, then negative)."""
    assert vt + vi - 2 * vB <= 1e-12
    with pytest.raises(InfeasibleManeuver, match=r"vt \+ vi - 2 vB = .* <= 0"):
        lane_change_duration(40.0, 3.0, vi, vt, vB)


def test_infeasible_maneuver_is_a_value_error():
    assert issubclass(InfeasibleManeuver, ValueError)


_BAD = [0.0, -1.0, 100.5, math.nan, math.inf]


@pytest.mark.parametrize(
    ("which", "v"),
    [("vi", v) for v in _BAD] + [("vt", v) for v in _BAD] + [("vB", v) for v in _BAD[1:]],
)
def test_eq9_refuses_bad_speeds_with_a_plain_value_error(which, v):
    kw = {"vi": 27.778, "vt": 36.111, "vB": 30.558, which: v}
    lo = r"\[" if which == "vB" else r"\("  # vB = 0, a stopped B, is valid
    match = rf"^{which} = .*: must be a speed in {lo}0, 100\] m/s"
    with pytest.raises(ValueError, match=match) as e:
        lane_change_duration(40.0, 3.0, **kw)
    assert not isinstance(e.value, InfeasibleManeuver)  # bad input, not an impossible manoeuvre


def test_eq9_with_a_stopped_b():
    """A stopped B (lead.speed = 0 is a valid scenario) is closed on at the mean speed."""
    T = lane_change_duration(40.0, 3.0, 20.0, 30.0, 0.0)
    assert T == pytest.approx(2 * 37.0 / 50.0)


@pytest.mark.parametrize(
    ("Dr", "Ds", "match"),
    [
        (math.nan, 3.0, "must be finite distances"),
        (40.0, math.inf, "must be finite distances"),
        (40.0, -1.0, r"^Ds = -1.0: must be a distance >= 0 m"),
    ],
)
def test_eq9_refuses_bad_distances(Dr, Ds, match):
    with pytest.raises(ValueError, match=match) as e:
        lane_change_duration(Dr, Ds, 27.778, 36.111, 30.558)
    assert not isinstance(e.value, InfeasibleManeuver)


def test_eq10_vectorised_and_scalar():
    T = np.array([2.0, 5.0])
    np.testing.assert_allclose(lane_change_distance(T, 20.0, 30.0), [50.0, 125.0])
    assert isinstance(lane_change_distance(4.0, 20.0, 30.0), float)


@pytest.mark.parametrize(
    ("T", "vi", "vt", "match"),
    [
        (0.0, 20.0, 30.0, r"^T = 0.0: must be a finite duration > 0 s"),
        (-1.0, 20.0, 30.0, r"^T = "),
        (math.nan, 20.0, 30.0, r"^T = "),
        (np.array([1.0, math.inf]), 20.0, 30.0, r"^T = "),
        (5.0, 0.0, 30.0, r"^vi = 0.0: must be a speed in \(0, 100\] m/s"),
        (5.0, 20.0, math.nan, r"^vt = nan: must be a speed"),
        (5.0, 20.0, 101.0, r"^vt = 101.0: must be a speed"),
    ],
)
def test_eq10_refuses_bad_input(T, vi, vt, match):
    with pytest.raises(ValueError, match=match):
        lane_change_distance(T, vi, vt)
