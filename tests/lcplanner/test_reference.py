"""The reference drivers (lcplanner.reference): physical statements about CCHDM and FSM."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lcplanner.observation import EgoState, Observation, Road, VehicleState
from lcplanner.reference import (
    REFERENCE_DRIVERS,
    CCHDMParams,
    FSMParams,
    braking_demand,
    cfs,
    new_driver,
    pfs,
)
from lcplanner.reference.cchdm import closing_distance

ROAD = Road(lane_width=3.5, n_lanes=2, right_center=0.0)
L, W = 4.3, 1.9
DT = 0.05


@dataclasses.dataclass
class Car:
    """A scripted vehicle: front bumper x, centre y, constant speeds unless told."""

    id: str
    x: float
    y: float
    speed: float
    lat_speed: float = 0.0
    decel: float = 0.0
    y_end: float | None = None

    def state(self) -> VehicleState:
        acc = -self.decel if self.speed > 0.0 else 0.0
        return VehicleState(self.id, self.x, self.y, self.speed, acc, L, W, ROAD.lane_at(self.y),
                            lat_speed=self.lat_speed)  # fmt: skip

    def advance(self, dt: float) -> None:
        self.speed = max(self.speed - self.decel * dt, 0.0)
        self.x += self.speed * dt
        y = self.y + self.lat_speed * dt
        if self.y_end is not None and (self.y_end - y) * self.lat_speed <= 0.0:
            y, self.lat_speed = self.y_end, 0.0
        self.y = y


def obs_at(t: float, x: float, speed: float, acc: float, cars: list[Car]) -> Observation:
    ego = EgoState(x, 0.0, speed, acc, 0.0, 0.0, 0.0, L, W, 0)
    return Observation(time=t, ego=ego, neighbours=tuple(c.state() for c in cars), road=ROAD)


def drive(name: str, speed: float, cars: list[Car], duration: float, params=None):
    """Closed loop: the driver's command integrated (v += a dt, x += v dt). Returns the records
    and the smallest bumper gap to any car overlapping the ego laterally (< 0: contact)."""
    drv = new_driver(name, params)
    x, acc, t = 0.0, 0.0, 0.0
    records, speeds = [], []
    min_gap = math.inf
    for _ in range(int(round(duration / DT))):
        for c in cars:
            if abs(c.y) < W and c.x > x - L:
                min_gap = min(min_gap, c.x - L - x)
        cmd = drv.step(obs_at(t, x, speed, acc, cars), DT)
        records.append(drv.last)
        new = speed + cmd * DT
        assert new >= -1e-12, "the driver took the speed below 0"
        acc, speed = cmd, max(new, 0.0)
        speeds.append(speed)
        x += speed * DT
        for c in cars:
            c.advance(DT)
        t += DT
    return records, np.array(speeds), min_gap


def test_the_factory_names_both_drivers_and_refuses_others():
    assert REFERENCE_DRIVERS == ("cchdm", "fsm")
    for name in REFERENCE_DRIVERS:
        assert new_driver(name).name == name
    with pytest.raises(ValueError, match="cchdm, fsm"):
        new_driver("rss")


@pytest.mark.parametrize("name", REFERENCE_DRIVERS)
def test_free_road_keeps_its_speed(name):
    records, speeds, _ = drive(name, 30.0, [], 5.0)
    assert np.all(speeds == 30.0)
    assert not any(r.perceived or r.braking for r in records)


@pytest.mark.parametrize("name", REFERENCE_DRIVERS)
@pytest.mark.parametrize("speed", [15.0, 27.8, 36.1])
def test_a_standing_obstacle_far_enough_is_avoided(name, speed):
    # far enough: the reaction time at speed plus a stop at 4 m/s^2, plus 10 m
    far = speed * 0.75 + speed**2 / (2 * 4.0) + 10.0
    records, speeds, min_gap = drive(name, speed, [Car("stop", far + L, 0.0, 0.0)], 20.0)
    assert speeds[-1] == 0.0  # it stopped
    assert min_gap > 0.0  # behind the obstacle, no contact
    assert any(r.braking for r in records)


@pytest.mark.parametrize("name", REFERENCE_DRIVERS)
def test_no_braking_before_the_reaction_time(name):
    # a vehicle standing 40 m ahead at 25 m/s: a hazard (TTC 1.6 s; PFS 1) from the first step
    records, _, _ = drive(name, 25.0, [Car("stop", 40.0 + L, 0.0, 0.0)], 2.0)
    first = records[0]
    assert first.perceived and first.perceived_at == 0.0
    tau = 0.75
    lift = CCHDMParams().lift_off_deceleration if name == "cchdm" else 0.0
    for r in records:
        if r.time < tau - 1e-9:
            assert not r.braking and r.acc >= -lift - 1e-12
            assert r.reacting
    braking = [r.time for r in records if r.braking]
    assert braking and braking[0] == pytest.approx(tau, abs=DT / 2 + 1e-9)


@pytest.mark.parametrize("name", REFERENCE_DRIVERS)
@pytest.mark.parametrize("gap", [20.0, 60.0])
def test_jerk_and_deceleration_caps_hold(name, gap):
    params = CCHDMParams() if name == "cchdm" else FSMParams()
    records, _, _ = drive(name, 33.0, [Car("lead", gap + L, 0.0, 33.0, decel=9.0)], 12.0)
    decel = np.array([r.deceleration for r in records])
    assert decel.max() <= params.max_deceleration + 1e-12
    assert decel.max() > 0.0
    rise = np.diff(decel)
    lift = params.lift_off_deceleration if name == "cchdm" else 0.0
    # the brake builds at the jerk at most; the lift-off's step (0 -> 0.4 m/s^2) is the one jump
    assert np.all(rise <= max(params.jerk * DT, lift) + 1e-9)
    if name == "fsm":
        assert decel.max() <= params.max_braking + 1e-12  # the surfaces ask for b_max at most


def test_the_speed_never_goes_below_zero():
    drv = new_driver("cchdm")
    stop = Car("stop", 1.0 + L, 0.0, 0.0)
    for k in range(40):  # braking at a standstill-to-be
        acc = drv.step(obs_at(k * DT, 0.0, 0.1, 0.0, [stop]), DT)
        assert 0.1 + acc * DT >= -1e-12


@pytest.mark.parametrize("offset, seen", [(0.30, False), (0.36, False), (0.40, True), (0.6, True)])
def test_a_cut_in_inside_the_wandering_zone_is_not_perceived(offset, seen):
    # a slow vehicle 15 m ahead in the next lane (centre 3.5 m), drifting towards the ego's lane
    car = Car("cut", 15.0 + L, 3.5 - offset, 10.0, lat_speed=-0.5)
    drv = new_driver("cchdm")
    acc = drv.step(obs_at(0.0, 0.0, 25.0, 0.0, [car]), DT)
    assert drv.last.perceived is seen
    assert (drv.last.target == "cut") is seen
    if not seen:
        assert acc == 0.0


def test_a_vehicle_moving_away_is_no_cut_in():
    car = Car("out", 15.0 + L, 3.5 - 0.8, 10.0, lat_speed=+0.5)  # deviated, but leaving
    drv = new_driver("cchdm")
    drv.step(obs_at(0.0, 0.0, 25.0, 0.0, [car]), DT)
    assert not drv.last.perceived


@pytest.mark.parametrize("name", REFERENCE_DRIVERS)
def test_a_close_cut_in_ends_in_contact_and_a_distant_one_is_avoided(name):
    # 100 km/h against 60 km/h, 1.6 m between the sides, 2 m/s into the ego's lane
    def run(gap: float) -> float:
        car = Car("cut", gap + L, W + 1.6, 60 / 3.6, lat_speed=-2.0, y_end=0.0)
        return drive(name, 100 / 3.6, [car], 15.0)[2]

    # 8 m: its side meets the ego's after 0.8 s, when the ego's front is 0.9 m past its rear,
    # and no braking starts within the 0.75 s reaction time
    assert run(8.0) < 0.0
    assert run(60.0) > 0.0


@pytest.mark.parametrize("name", REFERENCE_DRIVERS)
def test_a_cut_out_revealing_a_standing_vehicle_is_handled(name):
    # following at 2 s headway, 25 m/s; 60 m ahead of the lead a vehicle stands; the lead leaves
    speed = 25.0
    lead = Car("lead", 2 * speed + L, 0.0, speed, lat_speed=1.5, y_end=3.5)
    stop = Car("stop", lead.x + 60.0 + L, 0.0, 0.0)
    records, speeds, min_gap = drive(name, speed, [lead, stop], 20.0)
    assert speeds[-1] == 0.0 and min_gap > 0.0
    # it did not react to the standing vehicle while the lead hid it
    hidden = [r for r in records if r.time < 0.375 / 1.5 - 1e-9]
    assert all(r.target in ("", "lead") for r in hidden)


def test_the_cchdm_judges_a_cut_in_by_the_critical_ttc():
    # perceived at once (0.5 m out of its lane centre); 25 m ahead, closing 10 m/s: TTC 2.5 s
    def decided(gap: float) -> bool:
        car = Car("cut", gap + L, 3.5 - 0.5, 15.0, lat_speed=-1.0)
        drv = new_driver("cchdm")
        drv.step(obs_at(0.0, 0.0, 25.0, 0.0, [car]), DT)
        return not math.isnan(drv.last.decided_at)

    assert decided(19.0)  # TTC 1.9 s
    assert not decided(25.0)  # TTC 2.5 s: no danger yet


def test_the_closing_distance_is_the_simulated_one():
    p = CCHDMParams()
    for closing in (0.2, 3.0, 10.0, 30.0):
        w, d, dec, t = closing, 0.0, 0.0, 0.0
        dt = 1e-4
        while w > 0.0:
            dec = (
                p.lift_off_deceleration
                if t < p.reaction_time
                else min(max(dec, p.lift_off_deceleration) + p.jerk * dt, p.max_deceleration)
            )
            d += w * dt
            w -= dec * dt
            t += dt
        assert closing_distance(closing, p) == pytest.approx(d, rel=2e-3, abs=2e-3)


# --- the FSM's surfaces (01 series 3.4.2.2; Mattas et al. 2020) at their defining points ----

P = FSMParams()


def test_pfs_at_its_safe_and_unsafe_distances():
    u = 20.0  # both at 20 m/s
    d_safe = u * 0.75 + u**2 / 8 - u**2 / 14 + 2.0  # 38.43 m
    d_unsafe = u * 0.75 + u**2 / 12 - u**2 / 14  # 19.76 m
    d1 = 2.0
    assert pfs(d1 + d_safe + 0.01, u, u, P) == 0.0
    assert pfs(d1 + d_safe, u, u, P) == pytest.approx(0.0)
    assert pfs(d1 + d_unsafe, u, u, P) == pytest.approx(1.0)
    assert pfs(d1 + d_unsafe - 0.01, u, u, P) == 1.0
    assert pfs(d1 + 0.5 * (d_safe + d_unsafe), u, u, P) == pytest.approx(0.5)
    assert pfs(1.0, u, u, P) == 1.0  # inside d1
    # vectorised: the same values elementwise
    got = pfs(np.array([d1 + d_safe, d1 + d_unsafe]), np.full(2, u), np.full(2, u), P)
    assert got == pytest.approx([0.0, 1.0])


def test_cfs_at_its_safe_and_unsafe_distances():
    # 20 against 10 m/s, not accelerating: d_new 7.5 m; safe 7.5 + 100/8, unsafe 7.5 + 100/12
    assert cfs(20.0, 20.0, 10.0, 0.0, P) == 0.0
    assert cfs(7.5 + 100 / 12, 20.0, 10.0, 0.0, P) == pytest.approx(1.0)
    assert cfs(0.5 * (20.0 + 7.5 + 100 / 12), 20.0, 10.0, 0.0, P) == pytest.approx(0.5)
    # braking harder than b_comf counts as b_comf: a' = -4, u_next 17, d_new 6.375, safe 12.5
    assert cfs(12.5, 20.0, 10.0, -6.0, P) == pytest.approx(0.0)
    assert cfs(12.4, 20.0, 10.0, -6.0, P) > 0.0
    # reaching the other's speed within tau: safe = unsafe = (12 - 10)^2 / (2 * 4) = 0.5 m
    assert cfs(0.6, 12.0, 10.0, -4.0, P) == 0.0
    assert cfs(0.4, 12.0, 10.0, -4.0, P) == 1.0
    assert cfs(1.0, 10.0, 12.0, 0.0, P) == 0.0  # not closing


def test_the_braking_demand_spans_comfortable_to_maximum():
    assert braking_demand(0.5, 0.0, P) == pytest.approx(2.0)
    assert braking_demand(1.0, 0.0, P) == pytest.approx(4.0)
    assert braking_demand(1.0, 0.5, P) == pytest.approx(5.0)
    assert braking_demand(1.0, 1.0, P) == pytest.approx(6.0)


def test_the_fsm_records_its_surfaces():
    drv = new_driver("fsm")
    drv.step(obs_at(0.0, 0.0, 20.0, 0.0, [Car("lead", 15.0 + L, 0.0, 10.0)]), DT)
    r = drv.last
    assert r.pfs == pytest.approx(float(pfs(15.0, 20.0, 10.0, P)))
    assert r.cfs == pytest.approx(float(cfs(15.0, 20.0, 10.0, 0.0, P)))
    assert r.demand == pytest.approx(braking_demand(r.pfs, r.cfs, P))
    assert r.perceived and r.reacting and not r.braking


@pytest.mark.parametrize("name", REFERENCE_DRIVERS)
def test_reset_forgets_the_reaction(name):
    drv = new_driver(name)
    stop = Car("stop", 30.0 + L, 0.0, 0.0)
    for k in range(30):
        drv.step(obs_at(k * DT, 0.0, 20.0, 0.0, [stop]), DT)
    assert drv.last.braking
    drv.reset()
    drv.step(obs_at(0.0, 0.0, 20.0, 0.0, [stop]), DT)
    assert drv.last.reacting and not drv.last.braking


def test_the_cchdm_reacts_at_once_to_a_lead_braking_past_the_threshold():
    # 3.4.3: the risk perception starts when the leader brakes harder than 5 m/s^2 (THW 2 s)
    def decided_at(decel: float) -> float:
        records, _, min_gap = drive("cchdm", 25.0, [Car("lead", 50.0 + L, 0.0, 25.0, decel=decel)],
                                    15.0)  # fmt: skip
        assert min_gap > 0.0  # and it stops behind it either way
        return min(r.decided_at for r in records if not math.isnan(r.decided_at))

    assert decided_at(6.0) == 0.0
    assert decided_at(3.0) > 0.5  # milder braking: it brakes when the room runs out, not at once


@pytest.mark.parametrize("speed, lead", [(36.1, 2.8), (36.1, 11.1), (25.0, 0.0)])
def test_the_cchdm_brakes_in_time_for_a_slow_leader_no_rule_covers(speed, lead):
    # a slower vehicle far ahead: no cut-in, no cut-out, not braking; TTC above 2 s at first
    gap = 160.0
    assert gap / (speed - lead) > 2.0
    records, speeds, min_gap = drive("cchdm", speed, [Car("lead", gap + L, 0.0, lead)], 25.0)
    assert 0.0 < min_gap
    assert speeds[-1] <= lead + 1e-9
    # not at once: it brakes when braking after the reaction time is still just enough
    decided = [r.decided_at for r in records if not math.isnan(r.decided_at)]
    assert decided and decided[0] > 1.0
