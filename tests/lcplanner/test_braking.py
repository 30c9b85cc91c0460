"""The re-check's braking alternatives (lcplanner.braking) on hand-built observations (no SUMO).

The start of bench_adversarial seed 9, draw 182: a change has just started (B 38 m ahead at
17.3 m/s, the passing lane's lag 56 m behind at 30.4 m/s, accelerating) when B brakes hard. The
real-SUMO runs of that draw and of draw 288 are tests/runner/test_adversarial_sumo.py.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_behaviour import ROAD, car, ego_at, manoeuvre_ego, obs_at

from lcplanner.behaviour import plan
from lcplanner.clearance import Traffic
from lcplanner.observation import DecisionKind, Phase, PlannerState
from lcplanner.params import PlannerParams
from lcplanner.replans import abort_candidate

P = PlannerParams()
V_EGO, V_T = 26.16, 39.73


def _change_then_b_brakes(b_acc: float):
    """A change just started (B 38 m ahead at 17.3 m/s, a lag 56 m behind at 30.4 m/s); one
    step later B brakes at ``b_acc``. Returns the observation then and the state."""
    b = car("B", 43.0, 0, 17.29)
    lag = car("G", -5.0 - 55.9, 1, 30.36)
    ahead = car("L", 35.0, 1, 29.0)
    p = plan(
        obs_at(0.0, ego_at(0.0, ROAD.center(0), V_EGO), [b, lag, ahead], V_T), PlannerState(), P
    )
    assert p.state.phase is Phase.CHANGE, p.reason
    t = 0.05
    e = manoeuvre_ego(p.state.manoeuvre, t)
    moved = [
        dataclasses.replace(b, x=b.x + b.speed * t, acc=b_acc),
        dataclasses.replace(lag, x=lag.x + lag.speed * t, acc=2.9),
        dataclasses.replace(ahead, x=ahead.x + ahead.speed * t),
    ]
    return obs_at(t, e, moved, V_T), p.state


def _stop_x(man):
    """[m] where the ego stands if it holds the manoeuvre's end x'' (<= 0) after it ends."""
    end = man.at(man.t_end)
    x, v, a = float(end.x[0]), float(end.vx[0]), min(float(end.ax[0]), 0.0)
    return x + (v * v / (-2.0 * a) if a < -1e-9 else np.inf)


def test_b_braking_to_a_stop_beside_a_closing_lag_is_answered_by_emergency_braking_behind_it():
    obs, state = _change_then_b_brakes(-7.0)
    p = plan(obs, state, P)
    man = p.state.manoeuvre
    assert p.emergency and man.decision.kind is DecisionKind.EMERGENCY, p.reason
    # back to (still at) the home lane, braking harder than a_min and no harder than a_emergency
    assert p.state.phase is Phase.ABORT and man.to_lane == 0
    tau = np.linspace(man.t0, man.t_end, 200)
    ax = man.at(tau).ax
    assert ax.min() < P.a_min and ax.min() >= P.a_emergency - 1e-9
    # it stands at least D_s behind where B stops (B at 7 m/s^2 from 17.3 m/s)
    b = next(v for v in obs.neighbours if v.id == "B")
    b_stop = b.rear + b.speed**2 / 14.0
    assert _stop_x(man) <= b_stop - P.safety_distance


@pytest.mark.parametrize("b_acc", [0.0, -1.0])
def test_no_emergency_braking_where_b_keeps_its_speed_or_brakes_gently(b_acc):
    # the same start: within a_min there is a safe way on (or back)
    obs, state = _change_then_b_brakes(b_acc)
    p = plan(obs, state, P)
    assert not p.emergency, p.reason
    assert p.state.manoeuvre.decision.kind is not DecisionKind.EMERGENCY


def test_a_change_on_its_first_step_can_be_aborted_quickly():
    # one step into the change the ego is still at its lane centre: the abort exists (y(t)
    # brings the lateral speed back to 0), and the quickest abort back is offered beside it
    obs, state = _change_then_b_brakes(-7.0)
    man = state.manoeuvre
    assert abs(obs.ego.y - ROAD.center(0)) < 1e-3
    alt = abort_candidate(obs, man, 0, Traffic.of(obs, P), P)
    assert alt.manoeuvre is not None, alt.reason
    for m in (alt.manoeuvre, *alt.others):
        end = m.at(m.t_end)
        assert float(end.y[0]) == pytest.approx(ROAD.center(0), abs=1e-9)
        assert float(end.vy[0]) == pytest.approx(0.0, abs=1e-9)
    shortest = min(m.trajectory.duration for m in (alt.manoeuvre, *alt.others))
    assert shortest <= P.abort_t_min + P.t_step + 1e-9
