"""The longitudinal controller (lcplanner.longitudinal) in closed loop without SUMO: the ego
executes its own commands step by step behind a scripted leader; what must hold physically."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lcplanner.longitudinal import (
    EMERGENCY_JERK,
    LonMode,
    braking_profile,
    longitudinal_command,
)
from lcplanner.observation import EgoState, Observation, VehicleState
from lcplanner.params import PlannerParams

P = PlannerParams()
A_EMERGENCY = -8.0
DT = 0.05
LENGTH = 5.0
Y = -1.8  # the ego's lane centre
FOLLOW_30 = P.safety_distance + 30.0 * P.follow_time_gap  # [m] following at 30 m/s


@dataclasses.dataclass
class Run:
    t: np.ndarray
    v: np.ndarray
    a: np.ndarray
    gap: np.ndarray  # bumper to bumper, to the leader
    modes: list[LonMode]


def closed_loop(leader, v0, gap0, duration, v_des=36.0, params=P, a0=0.0, lead_y=Y) -> Run:
    """The ego driven by its commands behind ``leader(t) -> (rear x, speed, acc)``, whose rear is
    ``gap0`` ahead of the ego's front at t = 0."""
    x, v, a = 0.0, v0, a0
    ts, vs, accs, gaps, modes = [], [], [], [], []
    for k in range(int(round(duration / DT))):
        t = k * DT
        rear, vl, al = leader(t)
        ego = EgoState(x, Y, v, a, 0.0, 0.0, 0.0, LENGTH, 1.8, 0)
        lead = VehicleState("B", gap0 + rear + LENGTH, lead_y, vl, al, LENGTH, 1.8, 0)
        obs = Observation(t, ego, (lead,))
        cmd = longitudinal_command(obs, params, v_des, a_emergency=A_EMERGENCY)
        ts.append(t), vs.append(v), accs.append(a), gaps.append(gap0 + rear - x)
        modes.append(cmd.mode)
        x, v, a = cmd.state_at(t + DT)
    return Run(np.array(ts), np.array(vs), np.array(accs), np.array(gaps), modes)


def constant(v_l: float, a_l: float = 0.0, t_brake: float = 0.0):
    """A leader at ``v_l`` that from ``t_brake`` on accelerates at ``a_l`` (stopping at 0)."""

    def leader(t: float):
        if t < t_brake or a_l == 0.0:
            return v_l * t, v_l, 0.0
        tau = t - t_brake
        t_stop = v_l / -a_l if a_l < 0 else math.inf
        te = min(tau, t_stop)
        v = v_l + a_l * te
        return v_l * t_brake + v_l * te + 0.5 * a_l * te * te, v, (a_l if tau < t_stop else 0.0)

    return leader


def jerk_steps_ok(run: Run, params=P) -> bool:
    """x'' changes by at most lon_jerk_max * dt from step to step, emergency steps excepted."""
    da = np.abs(np.diff(run.a))
    normal = np.array([m is not LonMode.EMERGENCY for m in run.modes[:-1]])
    return bool(np.all(da[normal] <= params.lon_jerk_max * DT + 1e-9))


def test_follows_a_slower_leader_at_the_time_gap():
    run = closed_loop(constant(25.0), v0=30.0, gap0=80.0, duration=90.0)
    # settled: the leader's speed at IDM's equilibrium gap (s0 + v T) / sqrt(1 - (v / v0)^4)
    assert run.v[-1] == pytest.approx(25.0, abs=0.05)
    want = (P.safety_distance + 25.0 * P.follow_time_gap) / math.sqrt(1.0 - (25.0 / 36.0) ** 4)
    assert run.gap[-1] == pytest.approx(want, rel=0.02)
    assert run.gap.min() > P.safety_distance
    assert jerk_steps_ok(run)
    assert LonMode.EMERGENCY not in run.modes
    assert run.a.min() >= P.a_min - 1e-9 and run.a.max() <= P.a_max + 1e-9


def test_cruises_up_to_the_desired_speed_with_nobody_ahead():
    run = closed_loop(lambda t: (1e4, 30.0, 0.0), v0=20.0, gap0=1e4, duration=60.0, v_des=30.0)
    assert run.v[-1] == pytest.approx(30.0, abs=0.2)
    assert np.all(np.diff(run.v) >= -1e-9)  # no braking on a free road below v_des
    assert jerk_steps_ok(run)
    assert run.a.max() <= P.a_max + 1e-9


def test_stops_behind_a_stopped_car_with_x_dd_zero_at_standstill():
    # seen within sensing range (150 m) at 25 m/s: about 115 m needed within a_min
    run = closed_loop(constant(0.0), v0=25.0, gap0=140.0, duration=40.0)
    assert run.v[-1] == 0.0
    assert run.a[-1] == 0.0
    # stops s0 behind it (less the few cm that releasing the brake at the jerk limit rolls on)
    assert run.gap[-1] == pytest.approx(P.safety_distance, abs=0.3)
    assert run.gap.min() >= P.safety_distance - 0.3
    assert jerk_steps_ok(run)
    assert LonMode.EMERGENCY not in run.modes  # 140 m are enough within a_min
    assert run.a.min() >= P.a_min - 1e-9
    assert run.modes[-1] is LonMode.STOP


def test_leader_braking_at_6_to_a_stop_the_ego_brakes_in_an_emergency_without_contact():
    # following at the time gap, the leader brakes at 6 m/s^2 to a stop: within a_min the
    # ego would need about 160 m, it has 33 + 75 m: the emergency brake is needed and named
    lead = constant(30.0, -6.0, t_brake=1.0)
    run = closed_loop(lead, v0=30.0, gap0=FOLLOW_30, duration=20.0)
    assert run.gap.min() > 0.0
    assert run.v[-1] == 0.0
    emergency = [m is LonMode.EMERGENCY for m in run.modes]
    assert any(emergency)
    assert run.a.min() >= A_EMERGENCY - 1e-9
    # harder than a_min only while flagged
    flagged = np.array(emergency)
    assert np.all(run.a[1:][~flagged[:-1]] >= np.minimum(run.a[:-1][~flagged[:-1]], P.a_min) - 1e-9)
    assert jerk_steps_ok(run)
    # the emergency brake builds up at EMERGENCY_JERK at most
    assert np.abs(np.diff(run.a)).max() <= EMERGENCY_JERK * DT + 1e-9


def test_a_far_leader_dawdling_does_not_hold_the_ego_back():
    # SUMO's background (Krauss, sigma 0.5) brakes lightly now and then: a leader 100 m ahead
    # at 25 m/s braking at 0.5 m/s^2 must not keep an ego at 21 m/s from accelerating
    ego = EgoState(0.0, Y, 21.0, 0.0, 0.0, 0.0, 0.0, LENGTH, 1.8, 0)
    lead = VehicleState("B", 100.0 + LENGTH, Y, 25.0, -0.5, LENGTH, 1.8, 0)
    cmd = longitudinal_command(Observation(0.0, ego, (lead,)), P, 36.0, a_emergency=A_EMERGENCY)
    assert cmd.a_target > 0.8 * P.a_max * (1.0 - (21.0 / 36.0) ** 4)


def test_leader_braking_gently_needs_no_emergency():
    lead = constant(30.0, -2.0, t_brake=1.0)
    run = closed_loop(lead, v0=30.0, gap0=FOLLOW_30, duration=25.0)
    assert run.gap.min() >= P.safety_distance - 0.5
    assert LonMode.EMERGENCY not in run.modes
    assert run.a.min() >= P.a_min - 1e-9
    assert jerk_steps_ok(run)


def test_emergency_only_where_braking_within_a_min_touches():
    # a stopped car 60 m ahead at 30 m/s: within a_min the ego needs about 160 m
    run = closed_loop(constant(0.0), v0=30.0, gap0=60.0, duration=15.0)
    assert run.modes[0] is LonMode.EMERGENCY
    tau = np.arange(0.0, 20.0, 0.01)
    s, _ = braking_profile(30.0, 0.0, P.a_min, P.lon_jerk_max, tau)
    assert s.max() > 60.0  # braking within a_min cannot stop in time
    assert run.gap.min() > 0.0  # at -8 m/s^2 it can (about 57 m)
    # far enough ahead there is no emergency: see the stop test


def test_a_vehicle_cutting_in_is_followed_before_its_centre_crosses_the_line():
    # a slow car 30 m ahead, its centre 1.6 m from the ego's (changing lanes): it binds
    ego = EgoState(0.0, Y, 30.0, 0.0, 0.0, 0.0, 0.0, LENGTH, 1.8, 0)
    near = VehicleState("c", 35.0, Y + 1.6, 20.0, 0.0, LENGTH, 1.8, 1)
    far = dataclasses.replace(near, y=Y + 3.6)  # in the next lane, at its centre: it does not
    cmd = longitudinal_command(Observation(0.0, ego, (near,)), P, 36.0, a_emergency=A_EMERGENCY)
    free = longitudinal_command(Observation(0.0, ego, (far,)), P, 36.0, a_emergency=A_EMERGENCY)
    assert cmd.leader == "c" and cmd.a_target < 0.0
    assert free.leader == "" and free.a_target > 0.0


def test_ease_brings_x_dd_to_exactly_zero_at_the_jerk_limit():
    ego = EgoState(0.0, Y, 25.0, 1.2, 0.0, 0.0, 0.0, LENGTH, 1.8, 0)
    t, a, steps = 0.0, 1.2, 0
    x, v = 0.0, 25.0
    while a != 0.0:
        ego = dataclasses.replace(ego, x=x, speed=v, acc=a)
        cmd = longitudinal_command(
            Observation(t, ego, ()), P, 36.0, a_emergency=A_EMERGENCY, ease=True
        )
        assert cmd.mode is LonMode.EASE
        x, v, a_next = cmd.state_at(t + DT)
        assert abs(a_next - a) <= P.lon_jerk_max * DT + 1e-12
        a, t, steps = a_next, t + DT, steps + 1
    assert steps == math.ceil(1.2 / (P.lon_jerk_max * DT) - 1e-9)


@settings(max_examples=100, deadline=None)
@given(
    st.floats(0.0, 40.0),
    st.floats(-8.0, 2.0),
    st.floats(-8.0, 2.0),
    st.floats(1.0, 50.0),
)
def test_command_profile_is_consistent_and_never_runs_backwards(v0, a0, a_target, jerk):
    from lcplanner.longitudinal import LonCommand

    cmd = LonCommand(0.0, 0.0, v0, a0, a_target, jerk, LonMode.FOLLOW)
    t = np.linspace(0.0, 20.0, 1001)
    xva = np.array([cmd.state_at(float(ti)) for ti in t])
    x, v, a = xva.T
    h = t[1] - t[0]
    assert np.all(v >= 0.0)
    assert np.all(np.diff(x) >= -1e-12)  # never backwards
    # x' = v and v' = a (finite differences of the exact profile) where it moves
    moving = (v[1:] > 0.0) & (v[:-1] > 0.0)
    np.testing.assert_allclose(
        (np.diff(x) / h)[moving], 0.5 * (v[1:] + v[:-1])[moving], atol=jerk * h * h + 1e-6
    )
    np.testing.assert_allclose(
        (np.diff(v) / h)[moving], 0.5 * (a[1:] + a[:-1])[moving], atol=jerk * h + 1e-6
    )
    # x'' changes at the given jerk at most, and also where it stops: braking is released in time
    # (v = x''^2 / (2 jerk)) unless it was already too late at the start
    da = np.abs(np.diff(a))
    if not (a0 < 0.0 and v0 < a0 * a0 / (2.0 * jerk)):
        assert np.all(da <= jerk * h + 1e-9)
    else:
        assert np.all(da[moving] <= jerk * h + 1e-9)


@settings(max_examples=400, deadline=None)
@given(
    st.one_of(st.floats(0.0, 40.0), st.floats(0.0, 1e-6)),
    st.floats(-8.0, 2.0),
    st.floats(-8.0, 2.0),
    st.floats(1.0, 50.0),
    st.one_of(st.floats(0.0, 0.2), st.floats(0.0, 20.0)),
)
def test_a_state_one_step_ahead_skips_the_stop_and_release_times_exactly(
    v0, a0, a_target, jerk, tau
):
    # the profile and the command skip finding the stop and release times where neither can
    # come by tau (bounds); the values are bit for bit those found with them
    from lcplanner.longitudinal import LonCommand, _profile, _stop_time

    t_stop = _stop_time(v0, a0, a_target, jerk)
    assert _profile(v0, a0, a_target, jerk, tau) == _profile(v0, a0, a_target, jerk, tau, t_stop)
    cmd = LonCommand(0.0, 0.0, v0, a0, a_target, jerk, LonMode.FOLLOW)
    t_rel = cmd._release_time()
    if tau <= t_rel:
        want = _profile(v0, a0, a_target, jerk, tau)
    else:
        s1, v1, a1 = _profile(v0, a0, a_target, jerk, t_rel)
        s2, v2, a2 = _profile(v1, a1, 0.0, jerk, tau - t_rel)
        want = (s1 + s2, v2, a2)
    assert cmd.state_at(tau) == want


def test_the_behaviour_planner_carries_the_command_in_every_phase_without_a_manoeuvre():
    from lcplanner.behaviour import plan
    from lcplanner.observation import Phase, PlannerState

    ego = EgoState(0.0, Y, 30.0, 0.0, 0.0, 0.0, 0.0, LENGTH, 1.8, 0)
    stopped = VehicleState("B", 45.0, Y, 0.0, 0.0, LENGTH, 1.8, 0)  # 40 m ahead: emergency
    for phase in (Phase.KEEP_LANE, Phase.PASS, Phase.DONE):
        out = plan(Observation(0.0, ego, (stopped,)), PlannerState(phase=phase), P)
        assert out.state.manoeuvre is None
        assert out.longitudinal is not None and out.longitudinal.mode is LonMode.EMERGENCY
        assert out.emergency  # flagged as data ...
        assert "emergency brake" in out.reason  # ... and named
        assert out.longitudinal.a_target == P.a_emergency
    free = plan(Observation(0.0, ego, ()), PlannerState(), P)
    assert not free.emergency and free.longitudinal.mode is LonMode.CRUISE


def test_a_change_starts_only_at_x_dd_zero_after_easing_at_the_jerk_limit():
    from lcplanner.behaviour import plan
    from lcplanner.observation import Phase, PlannerState

    # B at 27 m/s 40 m ahead, slower than v_t, the passing lane free: a change is wanted
    # while x'' = 0.8 m/s^2
    b = VehicleState("B", 40.0 + LENGTH, Y, 27.0, 0.0, LENGTH, 1.8, 0)
    x, v, a, t = 0.0, 27.0, 0.8, 0.0
    state = PlannerState()
    for _ in range(20):
        ego = EgoState(x, Y, v, a, 0.0, 0.0, 0.0, LENGTH, 1.8, 0)
        bt = dataclasses.replace(b, x=b.x + 27.0 * t)
        out = plan(Observation(t, ego, (bt,)), state, P)
        state = out.state
        if state.phase is Phase.CHANGE:
            break
        assert out.longitudinal.mode is LonMode.EASE
        x, v, a_next = out.longitudinal.state_at(t + DT)
        assert abs(a_next - a) <= P.lon_jerk_max * DT + 1e-12
        a, t = a_next, t + DT
    assert state.phase is Phase.CHANGE
    assert a == 0.0  # the change (x''(0) = 0) starts without a jump
    assert state.manoeuvre.trajectory.lon(0.0, 2) == 0.0


@settings(max_examples=300, deadline=None)
@given(
    st.floats(0.0, 60.0),  # gap
    st.floats(0.0, 40.0),  # ego speed
    st.floats(-6.0, 2.0),  # ego x''
    st.floats(0.0, 40.0),  # leader speed
    st.floats(-9.0, 2.0),  # leader x''
)
def test_emergency_test_is_the_exact_minimum_of_the_gap(gap, v0, a0, v_l, a_l):
    """The closed-form contact test against the gap sampled every millisecond."""
    from lcplanner.longitudinal import _stop_time, _touches

    t_se = _stop_time(v0, a0, P.a_min, P.lon_jerk_max)
    tau = np.append(np.arange(0.0, t_se, 1e-3), t_se)
    s_e, _ = braking_profile(v0, a0, P.a_min, P.lon_jerk_max, tau)
    a = min(a_l, 0.0)
    te = np.minimum(tau, v_l / -a if a < 0 else np.inf)
    g = gap + v_l * te + 0.5 * a * te * te - s_e
    touches = _touches(gap, v0, a0, P.a_min, P.lon_jerk_max, v_l, a_l, t_se)
    # sampling misses the true minimum by at most |relative x''| (1 ms)^2 / 8
    if g.min() < -1e-4:
        assert touches
    if touches:
        assert g.min() < 1e-4


@settings(max_examples=300, deadline=None)
@given(
    st.floats(0.0, 160.0),  # gap
    st.floats(0.0, 40.0),  # ego speed
    st.floats(-6.0, 2.0),  # ego x''
    st.floats(0.0, 40.0),  # leader speed
    st.floats(-9.0, 2.0),  # leader x''
)
def test_emergency_decision_is_the_exact_test_the_bound_only_saves_time(gap, v0, a0, v_l, a_l):
    from lcplanner.longitudinal import _contact_within_a_min, _stop_time, _touches, brakes_in_time

    ego = EgoState(0.0, Y, v0, a0, 0.0, 0.0, 0.0, LENGTH, 1.8, 0)
    lead = VehicleState("B", gap + LENGTH, Y, v_l, a_l, LENGTH, 1.8, 0)
    t_se = _stop_time(v0, a0, P.a_min, P.lon_jerk_max)
    gap = lead.rear - ego.x  # as the controller sees it (rounded)
    exact = _touches(gap, v0, a0, P.a_min, P.lon_jerk_max, v_l, a_l, t_se)
    found = _contact_within_a_min(Observation(0.0, ego, (lead,)), [lead], P)
    assert (found is not None) == exact
    # brakes_in_time asks the same question of the same bound first
    assert brakes_in_time(gap, v0, a0, v_l, a_l, P) == (gap > 0.0 and not exact)


@settings(max_examples=200, deadline=None)
@given(
    st.floats(0.1, 80.0),  # gap
    st.floats(0.0, 40.0),  # ego speed
    st.floats(-3.0, 0.0),  # ego x'' (a plan's end: within a_min)
    st.floats(0.0, 40.0),  # leader speed
    st.floats(-9.0, 0.0),  # leader x''
)
def test_brakes_in_time_is_braking_within_a_min_at_the_jerk_limit_sampled(gap, v0, a0, v_l, a_l):
    """The hand-over test of the re-check: braking within a_min (x'' ramping to a_min at the jerk
    limit, held until standing) against the leader braking to a stop, sampled every
    millisecond."""
    from lcplanner.longitudinal import _stop_time, brakes_in_time

    t_se = _stop_time(v0, a0, P.a_min, P.lon_jerk_max)
    tau = np.append(np.arange(0.0, t_se, 1e-3), t_se)
    s_e, _ = braking_profile(v0, a0, P.a_min, P.lon_jerk_max, tau)
    te = np.minimum(tau, v_l / -a_l if a_l < 0 else np.inf)
    g = gap + v_l * te + 0.5 * a_l * te * te - s_e
    ok = brakes_in_time(gap, v0, a0, v_l, a_l, P)
    if g.min() < -1e-4:
        assert not ok
    if not ok:
        assert g.min() < 1e-4


def test_brakes_in_time_accepts_a_need_above_follow_decel_within_a_min():
    # a plan ending at 33 m/s 40 m behind a car at 28 m/s that decelerates at 2.2 m/s^2 (a
    # Krauss car's momentary braking, predicted held to a stop): 2.5 m/s^2 of constant braking
    # is needed, above follow_decel (2) but within a_min (3) with the jerk ramp
    from lcplanner.longitudinal import brakes_in_time
    from lcplanner.safety import braking_to_avoid

    gap = 40.0 - P.safety_distance
    need = braking_to_avoid(gap, 33.0, 28.0, -2.2)
    assert P.follow_decel < need < -P.a_min
    assert brakes_in_time(gap, 33.0, 0.0, 28.0, -2.2, P)
    # the same car braking at 4 m/s^2 cannot be avoided within a_min
    assert braking_to_avoid(gap, 33.0, 28.0, -4.0) > -P.a_min
    assert not brakes_in_time(gap, 33.0, 0.0, 28.0, -4.0, P)


def test_a_standing_car_is_followed_to_a_stand_with_room_to_pull_out():
    # the behaviour planner's standstill gap behind a standing vehicle (PULL_OUT_GAP): seen 60 m
    # ahead at 10 m/s, the ego stops with that room, and a leader that moves is followed at s0
    from lcplanner.longitudinal import PULL_OUT_GAP

    x, v, a = 0.0, 10.0, 0.0
    for k in range(int(30.0 / DT)):
        t = k * DT
        ego = EgoState(x, Y, v, a, 0.0, 0.0, 0.0, LENGTH, 1.8, 0)
        lead = VehicleState("B", 60.0 + LENGTH, Y, 0.0, 0.0, LENGTH, 1.8, 0)
        cmd = longitudinal_command(
            Observation(t, ego, (lead,)), P, 36.0, a_emergency=A_EMERGENCY,
            standing_gap=PULL_OUT_GAP,
        )  # fmt: skip
        x, v, a = cmd.state_at(t + DT)
    assert v == 0.0 and a == 0.0
    assert 60.0 - x == pytest.approx(PULL_OUT_GAP, abs=0.3)
    assert cmd.mode is LonMode.STOP
