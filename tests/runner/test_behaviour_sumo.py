"""The behaviour planner closed-loop in the real SUMO (issue 4): what must hold physically.

Short runs without background traffic (``traffic.flow=0``) unless the case needs it; each run
starts and closes its own simulation (libsumo allows one at a time).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lcplanner.behaviour import manoeuvre_limits
from lcplanner.observation import DecisionKind, Eq9Failure
from lcplanner.safety import required_gap
from runner.config import load_scenario
from runner.road import VEHICLE_LENGTH
from runner.sim.network import lane_center_y
from runner.sim.simulation import run_scenario

pytestmark = pytest.mark.sumo

LON_TOL = 0.05  # [m/s^2] SUMO's lon_acc is a speed difference per step
LAT_TOL = 0.05  # [m/s^2] lat_acc is a second difference of the executed y: O(dt^2) from y''


def run(*overrides: str):
    sc = load_scenario(None, ["traffic.flow=0", "scenario.duration=25", *overrides])
    return sc, run_scenario(sc)


def time_offset(r) -> float:
    """SUMO time of the trace's time 0 (manoeuvres carry SUMO times, the trace run times)."""
    first = next((m for ph, m in r.manoeuvres if ph == "change"), None)
    return 0.0 if first is None else first.t0 - r.summary["planned_lc_start_s"]


def assert_constraints_met(sc, r) -> None:
    """Every planned manoeuvre meets its limits, and so does the executed trace while it runs."""
    tr = r.trace
    off = time_offset(r)
    t = np.asarray(tr["time"], float)
    planned = ~np.isnan(tr["planned_x"])
    assert r.manoeuvres
    ends = [m.t0 for _, m in r.manoeuvres[1:]] + [math.inf]
    for (phase, m), cut in zip(r.manoeuvres, ends, strict=True):
        lim = manoeuvre_limits(m, sc.planner)
        report = m.trajectory.check(lim)
        assert report.ok, f"{phase} at {m.t0 - off:.2f} s: {report}"
        # the rows it drove: until it ended or the next manoeuvre (an abort) replaced it
        end = min(m.t_end, cut) - off
        rows = planned & (t > m.t0 - off + 1e-6) & (t <= end + 1e-6)
        assert rows.sum() > 10
        lon = tr["lon_acc"][rows]
        assert lon.min() >= lim.a_min - LON_TOL
        assert lon.max() <= lim.a_max + LON_TOL
        if lim.lat_acc_max is not None:
            assert np.abs(tr["lat_acc"][rows]).max() <= lim.lat_acc_max + LAT_TOL


def start_rows(r, phase: str) -> list[int]:
    """Trace rows holding the state at which a manoeuvre of ``phase`` was decided."""
    t = np.asarray(r.trace["time"], float)
    off = time_offset(r)
    return [int(np.argmin(np.abs(t - (m.t0 - off)))) for ph, m in r.manoeuvres if ph == phase]


@pytest.mark.parametrize("lat_order", [5, 7])
@pytest.mark.parametrize("lon_order", [4, 5, 6])
def test_free_target_lane_overtake_completes_within_every_limit(lon_order, lat_order):
    sc, r = run(f"planner.lon_order={lon_order}", f"planner.lat_order={lat_order}")
    s = r.summary
    assert s["status"] == "completed", s["message"]
    assert s["collisions"] == 0
    phases = [ph for ph, _ in r.manoeuvres]
    assert phases == ["change", "change_back"]
    tr = r.trace
    lanes = np.asarray(tr["lane"])
    assert lanes.max() == 1 and lanes[-1] == 0  # out, then back
    assert abs(tr["lat_offset"][-1]) < 0.05
    # past B: the change back started with the ego's rear ahead of B's front
    assert s["time_to_pass_s"] <= start_rows(r, "change_back")[0] * sc.scenario.step_length + 0.1
    assert_constraints_met(sc, r)


@pytest.mark.parametrize("lag_speed", [30.0, 34.0])
def test_no_change_starts_while_the_lag_gap_is_unsafe(lag_speed):
    # 30 m/s: the lag stays 5 to 12 m behind the ego, which follows B at 30.6 m/s, for the whole
    # run; 34 m/s: it passes the ego, which may then change behind it
    sc, r = run("target.lag_gap=5", f"target.lag_speed={lag_speed}")
    s = r.summary
    assert s["collisions"] == 0
    tr = r.trace
    lag = r.actor_paths["target_lag"]
    dt = sc.scenario.step_length
    for i in start_rows(r, "change"):
        gap = tr["gap_target_lag"][i]
        if math.isnan(gap) or math.isnan(lag[i, 0]):
            continue  # no lag vehicle in the target lane
        v_lag = (lag[i, 0] - lag[i - 1, 0]) / dt
        v = tr["speed"][i]
        need, _ = required_gap(v_lag, v, sc.planner, lag=True, v_ego=v)
        assert gap >= need - 0.1, f"change at {tr['time'][i]:.2f} s: lag gap {gap:.1f} < {need:.1f}"
    # while the lag was close behind the ego or alongside it (then neither lead nor lag: the
    # bodies overlap along the road), the ego kept its lane
    lag_x, x = lag[:, 0], np.asarray(tr["x"], float)
    alongside = np.abs(lag_x - x) < VEHICLE_LENGTH  # NaN (lag out of range) compares False
    close = (np.asarray(tr["gap_target_lag"]) < 20.0) | alongside
    assert close.sum() > 20
    assert np.all(np.asarray(tr["lane"])[close] == 0)
    if lag_speed == 30.0:
        assert s["status"] == "no_change"
        assert "lag gap to 'target_lag'" in s["message"]
    else:
        assert s["status"] in ("changed", "completed"), s["message"]
        # the decision's reason is on the row after the state it was decided on
        assert "no lag vehicle" in tr["reason"][start_rows(r, "change")[0] + 1]


@pytest.mark.parametrize("lag_gap", [32.0, 40.0])
def test_lag_accelerating_into_the_gap_aborts_back_to_the_lane_centre(lag_gap):
    sc, r = run(f"target.lag_gap={lag_gap}", "target.lag_speed=28", "target.lag_accel=5")
    s = r.summary
    assert s["collisions"] == 0
    # the abort gets back fast: the ego's centre stays in its home lane (y < 0) and the lag never
    # comes critically close (with a 5.25 s comfortable abort at 40 m: y up to +0.07, TTC 0.51 s)
    assert s["min_ttc_s"] >= sc.planner.min_ttc
    aborting = np.asarray(r.trace["phase"]) == "abort"
    assert aborting.sum() > 10
    assert r.trace["y"][aborting].max() < 0.0
    assert s["aborts"] >= 1
    phases = [ph for ph, _ in r.manoeuvres]
    assert phases[:2] == ["change", "abort"]
    abort = next(m for ph, m in r.manoeuvres if ph == "abort")
    tr = r.trace
    t = np.asarray(tr["time"], float)
    i = int(np.argmin(np.abs(t - (abort.t_end - time_offset(r)))))
    assert tr["lane"][i] == 0
    assert abs(tr["lat_offset"][i]) < 0.05
    assert abs(tr["y"][i] - lane_center_y(0)) < 0.05
    assert_constraints_met(sc, r)


def test_eq9_infeasible_uses_the_named_fallback():
    # v_t + v_i = 55 <= 2 v_B = 56: eq. 9 has no answer
    # passing B at 2 m/s more than its speed takes a while: 50 s
    sc, r = run("ego.speed=25", "ego.target_speed=30", "lead.speed=28", "scenario.duration=50")
    s = r.summary
    assert s["collisions"] == 0
    first = r.manoeuvres[0][1]
    assert first.decision.eq9 is Eq9Failure.INFEASIBLE
    assert s["fallback"] == first.fallback  # the summary says it in words
    assert any(first.fallback in reason for reason in r.trace["reason"])
    assert s["status"] == "completed", s["message"]
    assert_constraints_met(sc, r)


# (1500, 21) and (1500, 26): of seeds 1-60 at flow 1500, the changes that end at the shortest
# time headway behind their new leader on the pre-run's road (seventh session: 1.27 and 1.29 s;
# seed 42 at 1200: 1.31 s). Seed 6 at 1500: a change replanned to a new lead's speed
@pytest.mark.parametrize("flow, seed", [(1200, 42), (1500, 21), (1500, 26), (1500, 6)])
def test_changes_end_with_a_safe_lead_gap_and_no_hard_braking_after(flow, seed):
    # in these runs a change ended 18 to 22 m behind a slower leader, closing at 2 to 6 m/s,
    # and SUMO's car following braked at 4.8 to 9 m/s^2 right after; the end gap is now checked
    # at the end speeds, the end speed is the leader's where it is near, and a change is
    # replanned to the speed of a car that cuts in ahead during it
    sc = load_scenario(None, [f"traffic.flow={flow}", f"scenario.seed={seed}"])
    r = run_scenario(sc)
    assert r.summary["collisions"] == 0
    tr = r.trace
    t = np.asarray(tr["time"], float)
    off = time_offset(r)
    p = sc.planner
    # the changes that ran to their end (not replaced by a replan or an abort)
    nxt = [m.t0 for _, m in r.manoeuvres[1:]] + [math.inf]
    changes = [
        m
        for (ph, m), t_next in zip(r.manoeuvres, nxt, strict=True)
        if ph in ("change", "change_back") and m.t_end <= t_next + 1e-9
    ]
    assert changes
    for m in changes:
        if m.decision.kind is DecisionKind.REPLAN:
            continue  # after a cut-in: the best end reachable from there, maybe short of it
        i = int(np.argmin(np.abs(t - (m.t_end - off))))
        gap = tr["gap_lead"][i]
        if not math.isnan(gap):
            assert gap >= p.safety_distance + p.min_time_gap * tr["speed"][i] - 0.5
    assert np.asarray(tr["lon_acc"]).min() >= p.a_min - LON_TOL
