"""The pre-filled start (issue 13) and the road's length (issue 12, item 3).

A run starts on a road filled at t = 0 with the background a long-running flow has, settled for
a few seconds in SUMO. The background comes from a coarse SUMO pre-run of the flows
(:func:`runner.sim.prerun.sumo_background`, ``start="prefill"``, the default); the Newell model
(:func:`runner.sim.traffic.steady_background`, ``start="model"``) is kept to compare with. What must
hold: SUMO takes every pre-filled vehicle exactly where it was put; the background in the ego's
window when the actors are placed is the same traffic as after the long warm-up of an empty road
(the older start, kept as ``start="warmup"``, lengthened by ``STEADY_EXTRA``: the steady state);
and every valid duration runs to its end, the rest is refused at validation.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from runner.config import ConfigError, load_scenario
from runner.results import TRACE_COLUMNS, write_columns
from runner.road import LENGTH, VEHICLE_LENGTH, ego_start_x, longest_duration, sensing_range
from runner.sim.prerun import (
    MEMO_SIZE,
    PRERUN_OFFSET,
    PRERUN_STEP,
    clear_memo,
    prerun_road,
    prerun_time,
    sumo_background,
)
from runner.sim.setup import SUMO_DRIVER_ARGS, plan_start, start_traffic
from runner.sim.simulation import run_scenario
from runner.sim.start import (
    SETTLE_TIME,
    STEADY_EXTRA,
    prefill_end,
    settle_time,
    slow_common_speed,
    warmup_time,
)
from runner.sim.sumo_adapter import SumoAdapter
from runner.sim.traffic import (
    BACKGROUND_DECEL,
    BACKGROUND_MAX_SPEED,
    BACKGROUND_MIN_GAP,
    BACKGROUND_TAU,
    BACKGROUND_TYPE,
    PREFILL_PREFIX,
    insertable,
    speed_factor_params,
    steady_background,
    write_routes,
)
from sumo_net import NET_FILE

# --- the Newell model (start="model"), without SUMO ----------------------------------------------


def fill(seed=1, flow=1200.0, mean=30.0, dev=0.1, x_to=2000.0):
    return steady_background(seed, flow_per_lane=flow, speed_mean=mean, speed_dev=dev, x_to=x_to)


def test_same_seed_same_vehicles_and_a_longer_road_only_adds_vehicles_beyond():
    a, b, other = fill(7), fill(7), fill(8)
    assert a == b
    assert a != other
    short = fill(7, x_to=1000.0)
    assert [v for v in a if v.waiting or v.x <= 1000.0] == short


@pytest.mark.parametrize(
    ("flow", "mean", "dev"), [(1200, 30, 0.1), (3000, 20, 0.5), (300, 80, 0.3)]
)
def test_filled_road_keeps_the_flows_order_gaps_and_speed_range(flow, mean, dev):
    vehicles = fill(3, flow, mean, dev, x_to=3000.0)
    _, _, lo, hi = speed_factor_params(mean, dev)
    assert vehicles
    for lane in (0, 1):
        on = [v for v in vehicles if v.lane == lane and not v.waiting]
        xs = np.array([v.x for v in on])
        assert np.all(np.diff(xs) < 0)  # front to back
        assert xs.min() >= VEHICLE_LENGTH and xs.max() <= 3000.0
        gaps = -np.diff(xs) - VEHICLE_LENGTH
        assert gaps.min() > BACKGROUND_MIN_GAP  # nobody overlaps or stands closer than SUMO's
        for v in on:
            assert lo - 1e-12 <= v.speed_factor <= hi + 1e-12
            assert 0.0 < v.speed <= min(v.speed_factor * 36.11, BACKGROUND_MAX_SPEED) + 1e-9


def test_filled_road_carries_the_flow_in_free_traffic():
    # light traffic of equal desired speeds: hardly anyone catches up, so the vehicles per metre
    # are the flow over the speed, q / v (within 3 standard errors of a Poisson count)
    flow, v = 300.0, 30.0
    n = [
        sum(1 for x in fill(seed, flow, v, 0.0, x_to=5000.0) if not x.waiting and x.x >= 1000)
        for seed in range(20)
    ]
    expected = flow / 3600.0 / v * 4000.0 * 2  # two lanes, 4 km
    assert np.mean(n) == pytest.approx(expected, abs=3.0 * math.sqrt(expected / len(n)))


def test_lanes_are_sorted_by_desired_speed_and_not_without_a_spread():
    # the faster vehicles drive on the left (LC2013's sorting, docs/traffic-start.md): the left
    # lane's mean speed factor is above the right's by more than half the factor's deviation
    _, dev, _, _ = speed_factor_params(22.17, 0.24)
    for seed in range(3, 6):
        on = [v for v in fill(seed, 1730, 22.17, 0.24, x_to=3000.0) if not v.waiting]
        right, left = ([v.speed_factor for v in on if v.lane == k] for k in (0, 1))
        assert np.mean(left) - np.mean(right) > 0.5 * dev
    # one desired speed: nothing to sort, every vehicle stays in its flow's lane
    assert {v.lane for v in fill(3, [1200.0, 0.0], 30.0, 0.0, x_to=3000.0)} == {0}


def test_an_entry_emulated_upstream_fills_the_road_from_its_start_without_a_queue():
    for seed in range(1, 6):
        vehicles = steady_background(
            seed, flow_per_lane=1200, speed_mean=30, speed_dev=0.1, x_to=2000.0, upstream=300.0
        )
        assert not any(v.waiting for v in vehicles)  # SUMO's own flows enter behind them
        assert min(v.x for v in vehicles) >= VEHICLE_LENGTH
        assert max(v.x for v in vehicles) <= 2000.0
    with pytest.raises(ValueError, match="upstream"):
        steady_background(1, flow_per_lane=1200, speed_mean=30, speed_dev=0.1, x_to=10, upstream=-1)


# --- SUMO takes the filled road as it is ------------------------------------------------------


@pytest.mark.sumo
def test_background_type_has_the_values_the_model_assumes(tmp_path):
    routes = write_routes(tmp_path / "r.rou.xml", flow_per_lane=600, end_time=10.0)
    with SumoAdapter() as sim:
        sim.start(NET_FILE, routes, step_length=0.05, seed=1)
        vt = sim._s.vehicletype
        assert vt.getMinGap(BACKGROUND_TYPE) == pytest.approx(BACKGROUND_MIN_GAP)
        assert vt.getTau(BACKGROUND_TYPE) == pytest.approx(BACKGROUND_TAU)
        assert vt.getDecel(BACKGROUND_TYPE) == pytest.approx(BACKGROUND_DECEL)
        assert vt.getMaxSpeed(BACKGROUND_TYPE) == pytest.approx(BACKGROUND_MAX_SPEED)
        assert vt.getLength(BACKGROUND_TYPE) == pytest.approx(VEHICLE_LENGTH)


@pytest.mark.sumo
@pytest.mark.parametrize(
    ("flow", "mean", "dev"), [(1200, 30, 0.1), (3000, 30, 0.5), (3000, 10, 0.1), (600, 100, 0.2)]
)
def test_sumo_inserts_every_prefilled_vehicle_exactly_where_it_was_put(tmp_path, flow, mean, dev):
    assert_sumo_inserts_them(tmp_path, fill(5, flow, mean, dev, x_to=4000.0), flow, mean, dev)


def assert_sumo_inserts_them(tmp_path, vehicles, flow, mean, dev, sumo_args=()) -> None:
    """SUMO (with ``sumo_args``) inserts every one of ``vehicles`` that is on the road in the
    first step, at its exact lane, place, speed and speed factor, and drives 5 s on without a
    collision."""
    on_road = [v for v in vehicles if not v.waiting]
    routes = write_routes(
        tmp_path / "r.rou.xml", flow_per_lane=flow, speed_mean=mean, speed_dev=dev,
        end_time=100.0, prefill=vehicles,
    )  # fmt: skip
    with SumoAdapter() as sim:
        sim.start(
            NET_FILE, routes, step_length=0.05, seed=5, collision_check=True, extra_args=sumo_args
        )
        sim.step()
        assert [v for v in sim.pending() if v.startswith(PREFILL_PREFIX)] == []
        for k, v in enumerate(on_road):
            st = sim.state(f"{PREFILL_PREFIX}{k}")
            assert (st.lane, st.x) == (v.lane, pytest.approx(v.x, abs=1e-5))
            assert st.speed == pytest.approx(v.speed, abs=1e-5)
            assert sim._s.vehicle.getSpeedFactor(f"{PREFILL_PREFIX}{k}") == pytest.approx(
                v.speed_factor, abs=1e-6
            )
        for _ in range(100):  # and drives on without a collision
            sim.step()
            assert sim.collisions() == []


# --- the pre-run's road (start="prefill") --------------------------------------------------------


def prerun(tmp_path, seed=1, *sets, driver="planner"):
    """The scenario and its pre-run's road, from SUMO (not a road this process kept)."""
    sc = load_scenario(None, [f"scenario.seed={seed}", *sets])
    clear_memo()
    return sc, sumo_background(sc, tmp_path, sumo_args=SUMO_DRIVER_ARGS[driver])


@pytest.mark.sumo
def test_prerun_road_is_a_function_of_the_seed_and_the_traffic(tmp_path):
    sc, a = prerun(tmp_path, 7)
    assert a == prerun(tmp_path, 7)[1]
    assert a != prerun(tmp_path, 8)[1]
    assert a != prerun(tmp_path, 7, "traffic.flow=1500")[1]
    # the flows ran on the empty road until their slowest common cars (the default's mean
    # desired speed less two deviations, 24 m/s) were past the stretch filled, shifted by 500 m,
    # and STEADY_EXTRA longer, on the pre-run's grid
    slow = 0.8 * sc.traffic.speed_mean
    assert slow_common_speed(sc) == pytest.approx(slow) and PRERUN_OFFSET == 500.0
    t = prerun_time(sc)
    assert t >= (prefill_end(sc) + 500.0) / slow + STEADY_EXTRA - 1e-9
    assert t < (prefill_end(sc) + 500.0) / slow + STEADY_EXTRA + PRERUN_STEP
    assert t / PRERUN_STEP == pytest.approx(round(t / PRERUN_STEP))


@pytest.mark.sumo
def test_a_kept_prerun_road_is_the_road_sumo_gives_and_the_run_is_the_same(tmp_path, monkeypatch):
    # the second run of a seed and traffic takes the road this process kept, with no pre-run
    starts = []

    class Counted(SumoAdapter):
        def start(self, *args, **kwargs):
            starts.append(kwargs["step_length"])
            return super().start(*args, **kwargs)

    monkeypatch.setattr("runner.sim.prerun.SumoAdapter", Counted)

    def road_of(sc, driver="planner"):
        return prerun_road(sc, tmp_path, sumo_args=SUMO_DRIVER_ARGS[driver])

    sc, road = prerun(tmp_path, 5)
    clear_memo()
    fresh = run_scenario(sc)  # runs the pre-run
    assert starts == [PRERUN_STEP, PRERUN_STEP]  # prerun()'s and the run's
    kept = road_of(sc)
    again = run_scenario(sc)
    assert len(starts) == 2 and insertable(kept) == road  # both took the road kept
    assert {**fresh.summary, "wall_s": 0} == {**again.summary, "wall_s": 0}
    trace_csv = [
        write_columns(tmp_path / f"{i}.csv", {c: r.trace[c] for c in TRACE_COLUMNS}).read_bytes()
        for i, r in enumerate((fresh, again))
    ]
    assert trace_csv[0] == trace_csv[1]
    # what another seed, traffic, length or lane-change model gives with sc's road kept is
    # that scenario's own road, as SUMO gives it after the memo is cleared
    for sets, driver in [
        (("scenario.seed=6",), "planner"),
        (("traffic.flow=1500",), "planner"),
        (("traffic.speed_mean=27",), "planner"),
        (("traffic.speed_dev=0.15",), "planner"),
        (("scenario.duration=45",), "planner"),  # another stretch to fill and pre-run length
        ((), "sl2015"),  # the sublane model's pre-run
    ]:
        other = load_scenario(None, ["scenario.seed=5", *sets])
        road_of(sc)
        n = len(starts)
        got = road_of(other, driver)
        assert len(starts) == n + 1, sets  # not taken for sc's
        clear_memo()
        assert got == road_of(other, driver) != kept, sets
    # no more than MEMO_SIZE roads are kept: the least recently used is run again
    assert MEMO_SIZE >= 64
    monkeypatch.setattr("runner.sim.prerun.MEMO_SIZE", 3)
    for seed in (5, 100, 101, 5):  # 5 the newest of three
        road_of(load_scenario(None, [f"scenario.seed={seed}"]))
    n = len(starts)
    assert road_of(sc) == kept and len(starts) == n
    for seed in (102, 103, 104):
        road_of(load_scenario(None, [f"scenario.seed={seed}"]))
    assert road_of(sc) == kept and len(starts) == n + 4


@pytest.mark.sumo
@pytest.mark.parametrize(
    ("sets", "driver"),
    [((), "planner"),
     (("traffic.flow=1730", "traffic.speed_mean=22.17", "traffic.speed_dev=0.24"), "planner"),
     (("traffic.flow=2800", "traffic.speed_mean=38", "traffic.speed_dev=0.3"), "planner"),
     (("traffic.flow=1000", "traffic.speed_mean=22", "traffic.speed_dev=0.0"), "planner"),
     # the sublane model's pre-run has cars side by side in a lane (seeds 1 and 2 of this dense
     # traffic had 57 and 72 of about 128 refused, with every car behind them, before those
     # beside their leader were left out)
     (("traffic.flow=1730", "traffic.speed_mean=22.17", "traffic.speed_dev=0.24"), "sl2015")],
)  # fmt: skip
def test_sumo_inserts_every_prerun_vehicle_exactly_where_it_was_put(tmp_path, sets, driver):
    sc, vehicles = prerun(tmp_path, 1, *sets, driver=driver)
    tr = sc.traffic
    _, _, lo, hi = speed_factor_params(tr.speed_mean, tr.speed_dev)
    x_to = prefill_end(sc)
    assert len(vehicles) > 0.004 * x_to  # at least 4 vehicles a km on the road filled
    for lane in (0, 1):
        xs = np.array([v.x for v in vehicles if v.lane == lane])
        assert np.all(np.diff(xs) < 0)  # front to back, as SUMO inserts them
        assert xs.min() >= VEHICLE_LENGTH and xs.max() <= x_to
        assert (-np.diff(xs) - VEHICLE_LENGTH).min() >= BACKGROUND_MIN_GAP  # nor stands closer
    for v in vehicles:
        assert not v.waiting
        assert lo - 1e-4 <= v.speed_factor <= hi + 1e-4
        assert 0.0 <= v.speed <= min(v.speed_factor * 36.11, BACKGROUND_MAX_SPEED) + 0.01
    args = SUMO_DRIVER_ARGS[driver]
    assert_sumo_inserts_them(tmp_path, vehicles, tr.flow, tr.speed_mean, tr.speed_dev, args)


# --- the same traffic as after the long warm-up ------------------------------------------------

SEEDS = range(1, 201)


#: the starts compared: the pre-filled road against the steady-state warm-up (docs/traffic-start.md,
#: "Is the warm-up in steady state?")
STARTS = (("warmup", STEADY_EXTRA), ("prefill", 0.0))


def _window(sc, start: str, extra: float, tmp_path) -> tuple[int, float, int, np.ndarray]:
    """(vehicles, sum of speeds, vehicles in the right lane, speeds) within the ego's sensing
    range of its start point, at the instant the actors are placed."""
    half = sensing_range(sc)
    x0 = ego_start_x(sc, start)
    sim = start_traffic(sc, tmp_path, plan_start(sc, tmp_path, start=start, warmup_extra=extra))
    try:
        road = sim.road_state()
    finally:
        sim.close()
    seen = [(lane, v) for lane, x, v, _ in road if abs(x - x0) <= half]
    speeds = np.array([v for _, v in seen])
    right = sum(1 for lane, _ in seen if lane == 0)
    return len(speeds), float(speeds.sum()), right, speeds


@pytest.mark.sumo
def test_prefilled_start_is_the_same_traffic_as_the_long_warm_up(tmp_path):
    """Density, flow, lane shares and speeds in the ego's window (its sensing range, +-150 m
    around its start point) when the actors are placed, over 200 seeds of the default scenario
    (1200 veh/h/lane): ``prefill`` (ego at x = 500 m after 7 s) against ``warmup`` lengthened
    to the steady state (x = 1000 m after 84.45 + 120 s). About 60 s of CPU.

    Tolerances. Each run gives one window, and the windows of different seeds are independent,
    so the per-run means of the two starts are compared with the standard error of their
    difference, ``se = sqrt(s_a^2 / n_a + s_b^2 / n_b)``: a difference within 3 se is what two
    samples of the same traffic show 99.7 % of the time. A window holds only about 7 vehicles,
    so that bound is wide; it must still be narrow enough to mean something, and is asserted:
    3 se below 12 % of the density and of the flow and below 0.06 of the right lane's share (a
    noisier measurement fails instead of passing anything). Speeds are pooled over all windows
    (about 1,400 vehicles for each start) and compared as distributions: the two-sample
    Kolmogorov-Smirnov distance stays below its 1 % critical value 1.63 sqrt((n + m) / (n m)),
    and the means within 0.5 m/s (about 3 standard errors of the pooled speeds, which spread by
    2.2 m/s, counting the vehicles of a platoon as independent). The flow itself is the
    scenario's, 2 x 1200 veh/h, within 10 %. docs/traffic-start.md has the measured values,
    and those of a window 7 times longer, which resolves differences of 3 %.
    """
    runs = {}
    for start, extra in STARTS:
        per_run, speeds = [], []
        for seed in SEEDS:
            sc = load_scenario(None, [f"scenario.seed={seed}"])
            n, vsum, right, v = _window(sc, start, extra, tmp_path)
            km = 2.0 * sensing_range(sc) / 1000.0
            # density [veh/km] and flow [veh/h], both lanes; Edie's definitions at one instant
            per_run.append((n / km, vsum / km * 3.6, right / n if n else math.nan))
            speeds.append(v)
        runs[start] = (np.array(per_run), np.concatenate(speeds))
    (a, va), (b, vb) = runs["warmup"], runs["prefill"]
    for col, name, resolution in ((0, "density", 0.12), (1, "flow", 0.12), (2, "share", None)):
        x, y = a[:, col], b[:, col]
        x, y = x[~np.isnan(x)], y[~np.isnan(y)]
        se = math.sqrt(x.var(ddof=1) / x.size + y.var(ddof=1) / y.size)
        assert abs(y.mean() - x.mean()) <= 3.0 * se, (name, x.mean(), y.mean(), se)
        bound = resolution * x.mean() if resolution is not None else 0.06
        assert 3.0 * se <= bound, (name, "too noisy to tell", se)
    assert abs(va.mean() - vb.mean()) <= 0.5, (va.mean(), vb.mean())
    grid = np.sort(np.concatenate([va, vb]))
    cdf_a = np.searchsorted(np.sort(va), grid, side="right") / va.size
    cdf_b = np.searchsorted(np.sort(vb), grid, side="right") / vb.size
    ks = float(np.max(np.abs(cdf_a - cdf_b)))
    assert ks <= 1.63 * math.sqrt((va.size + vb.size) / (va.size * vb.size)), ks
    assert b[:, 1].mean() == pytest.approx(2400.0, rel=0.10)


DENSE = ("traffic.flow=1730", "traffic.speed_mean=22.17", "traffic.speed_dev=0.24")
#: adversarial draw 23's traffic: widely spread desired speeds, where the Newell model's platoons
#: made the road near the ego denser and slower than SUMO's (docs/traffic-start.md)
SPREAD = ("traffic.flow=1082", "traffic.speed_mean=28.3", "traffic.speed_dev=0.29")
DENSE_SEEDS = range(1, 31)
SPREAD_SEEDS = range(1, 61)
LANE_HALF = 400.0  # [m] the per-lane window: +-400 m around the ego's start point


def _lanes(sc, start: str, extra: float, tmp_path) -> list[tuple[int, float, float]]:
    """Per lane (right, left): vehicles, mean speed [m/s] and share of bumper gaps under 20 m
    within LANE_HALF of the ego's start point, at the instant the actors are placed."""
    x0 = ego_start_x(sc, start)
    sim = start_traffic(sc, tmp_path, plan_start(sc, tmp_path, start=start, warmup_extra=extra))
    try:
        rows = [(lane, x, v) for lane, x, v, _ in sim.road_state()]
    finally:
        sim.close()
    out = []
    for lane in (0, 1):
        w = sorted((x, v) for k, x, v in rows if k == lane and abs(x - x0) <= LANE_HALF)
        gaps = np.diff([x for x, _ in w]) - VEHICLE_LENGTH
        speed = float(np.mean([v for _, v in w])) if w else math.nan
        out.append((len(w), speed, float(np.mean(gaps < 20.0)) if gaps.size else math.nan))
    return out


def per_lane(traffic, seeds, start: str, extra: float, tmp_path) -> np.ndarray:
    """One row per seed: :func:`_lanes` of the right, then the left lane, then the vehicles of
    both lanes."""
    rows = []
    for seed in seeds:
        sc = load_scenario(None, [f"scenario.seed={seed}", *traffic])
        lanes = _lanes(sc, start, extra, tmp_path)
        rows.append([m for lane in lanes for m in lane] + [lanes[0][0] + lanes[1][0]])
    return np.array(rows, dtype=float)


#: what per_lane's columns hold, and the largest 3 se that still tells a difference: 20 % of the
#: warm-up's vehicles, 2 m/s of speed, 0.25 of the gap share
PER_LANE = (
    ("right lane", "vehicles"), ("right lane", "speed"), ("right lane", "short gaps"),
    ("left lane", "vehicles"), ("left lane", "speed"), ("left lane", "short gaps"),
    ("both lanes", "vehicles"),
)  # fmt: skip
RESOLUTION = {
    "vehicles": lambda mean: 0.2 * mean,
    "speed": lambda _: 2.0,
    "short gaps": lambda _: 0.25,
}


def per_lane_offsets(a: np.ndarray, b: np.ndarray) -> list[tuple[str, str, float, float, float]]:
    """Per column of :func:`per_lane`: (where, what, mean of a, mean of b, se of the difference)."""
    out = []
    for col, (where, what) in enumerate(PER_LANE):
        x, y = a[:, col], b[:, col]
        x, y = x[~np.isnan(x)], y[~np.isnan(y)]
        se = math.sqrt(x.var(ddof=1) / x.size + y.var(ddof=1) / y.size)
        out.append((where, what, float(x.mean()), float(y.mean()), se))
    return out


@pytest.mark.sumo
@pytest.mark.parametrize(
    ("traffic", "seeds"), [(DENSE, DENSE_SEEDS), (SPREAD, SPREAD_SEEDS)], ids=["dense", "spread"]
)
def test_prefilled_start_is_the_same_traffic_per_lane_in_spread_traffic(tmp_path, traffic, seeds):
    """Each lane apart, 30 seeds (60 in the sparser spread traffic): vehicles, mean speed and
    the share of gaps under 20 m in +-400 m around the ego's start point when the actors are
    placed, and the vehicles of both lanes, ``prefill`` against the steady-state ``warmup``.
    Two adversarial draws' traffic: dense, slow and widely spread (1730 veh/h/lane, mean desired
    speed 22.17 m/s, deviation 0.24), where SUMO's entry carries less than the demand (a vehicle
    is inserted only where its desired speed is safe) and LC2013 sorts the lanes by speed (the
    left lane faster); and very widely spread (draw 23's: 1082 veh/h/lane, 28.3 m/s, 0.29),
    where fast cars pass slow ones. About 40 s of CPU each (the steady warm-up of the dense
    traffic is 361 s).

    Tolerances as in the test above: the per-run means within 3 standard errors of their
    difference, and 3 se itself below 20 % of the warm-up's vehicles, 2 m/s of speed and 0.25
    of the gap share, so that the test can fail. It fails for the Newell model of the road
    (``start="model"``), which has no lane changes: its platoons behind slow cars make the road
    too dense and slow here, 4.5 se over in both lanes' vehicles and 5.3 se under in the left
    lane's speed in the spread traffic, 3.6 se under in that speed in the dense
    (docs/traffic-start.md).
    """
    a = per_lane(traffic, seeds, "warmup", STEADY_EXTRA, tmp_path)
    b = per_lane(traffic, seeds, "prefill", 0.0, tmp_path)
    for where, what, x, y, se in per_lane_offsets(a, b):
        assert abs(y - x) <= 3.0 * se, (where, what, x, y, se)
        assert 3.0 * se <= RESOLUTION[what](x), ("too noisy to tell", where, what, x, y, se)
    # the sorting itself: the left lane is the faster one after either start
    assert b[:, 4].mean() > b[:, 1].mean() + 2.0 and a[:, 4].mean() > a[:, 1].mean() + 2.0


def test_a_longer_warm_up_is_asked_of_the_warm_up_start_only():
    sc = load_scenario(None, [])
    assert settle_time(sc, "warmup", 120.0) == pytest.approx(warmup_time(sc) + 120.0)
    assert settle_time(sc, "warmup") == warmup_time(sc) >= 60.0
    with pytest.raises(ValueError, match="needs start='warmup'"):
        settle_time(sc, "prefill", 10.0)
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="warmup_extra"):
            settle_time(sc, "warmup", bad)


@pytest.mark.sumo
def test_a_longer_warm_up_places_the_actors_that_much_later(tmp_path):
    sc = load_scenario(None, ["traffic.flow=600", "scenario.duration=5"])
    placed = {}
    for extra in (0.0, 20.0):
        sim = start_traffic(
            sc, tmp_path, plan_start(sc, tmp_path, start="warmup", warmup_extra=extra)
        )
        try:
            placed[extra] = (sim.time, max(sim._s.vehicle.getPosition(v)[0]
                                           for v in sim._s.vehicle.getIDList()))  # fmt: skip
        finally:
            sim.close()
    assert placed[0.0][0] == pytest.approx(warmup_time(sc), abs=1e-6)
    assert placed[20.0][0] == pytest.approx(warmup_time(sc) + 20.0, abs=1e-6)
    # the traffic's front drove on for those 20 s, at no less than the slowest desired speed
    assert placed[20.0][1] - placed[0.0][1] > 20.0 * 0.5 * sc.traffic.speed_mean


def test_prefilled_road_reaches_beyond_what_the_ego_can_reach():
    sc = load_scenario(None)
    x0 = ego_start_x(sc)
    reach = x0 + sc.ego.target_speed * sc.scenario.duration + sensing_range(sc)
    slow = 0.8 * sc.traffic.speed_mean  # the slowest background: two deviations below the mean
    # a slowest vehicle from the end of the filled stretch is still ahead of the ego's window at
    # the end of the run, so the ego never reaches the end of the steady traffic
    assert prefill_end(sc) + slow * (SETTLE_TIME + sc.scenario.duration) >= reach - 1e-6


# --- the road is long enough, or the duration is refused ----------------------------------------


def test_longest_duration_follows_from_the_road_the_start_and_the_speed():
    sc = load_scenario(None)
    longest, why = longest_duration(sc)
    v = max(sc.ego.speed, sc.ego.target_speed)
    assert longest == pytest.approx((LENGTH - ego_start_x(sc) - sensing_range(sc)) / v)
    assert "sensing range" in why
    fast = load_scenario(None, ["ego.speed=70", "ego.target_speed=70"])
    assert longest_duration(fast)[0] == pytest.approx(
        (LENGTH - ego_start_x(fast) - sensing_range(fast)) / 70.0
    )
    # a target-lane lead scripted to accelerate sets its own, shorter bound
    scripted = load_scenario(
        None, ["target.lead_gap=900", "target.lead_speed=40", "target.lead_accel=5"]
    )
    assert longest_duration(scripted)[0] < longest_duration(sc)[0]
    assert "the target-lane lead" in longest_duration(scripted)[1]


def test_a_duration_beyond_the_road_is_refused_naming_the_key_and_the_range():
    longest = longest_duration(load_scenario(None))[0]
    bound = math.floor(longest * 10.0) / 10.0
    assert load_scenario(None, [f"scenario.duration={bound}"]).scenario.duration == bound
    with pytest.raises(ConfigError) as err:
        load_scenario(None, [f"scenario.duration={bound + 1.0}"])
    assert err.value.key == "scenario.duration"
    assert f"(0, {bound:g}]" in str(err.value)


def test_cli_refuses_a_duration_beyond_the_road_with_one_line_and_exit_2(tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "runner.cli", "run", "--set", "scenario.duration=3600",
         "--out", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lcsim: error: --set: scenario.duration = 3600")
    assert "Traceback" not in p.stderr
    assert not (tmp_path / "out" / "summary.csv").exists()


@pytest.mark.sumo
def test_the_longest_allowed_run_at_full_speed_drives_to_its_end_on_the_road():
    # the ego cruising at v_t from the first instant (nothing to overtake: B is faster), for the
    # longest duration the validation allows
    base = ["traffic.flow=0", "ego.speed=50", "ego.target_speed=50", "lead.speed=60"]
    longest = longest_duration(load_scenario(None, base))[0]
    duration = math.floor(longest * 10.0) / 10.0
    sc = load_scenario(None, [*base, f"scenario.duration={duration}"])
    r = run_scenario(sc)
    assert r.summary["status"] != "error"
    t = r.trace["time"]
    assert t[-1] == pytest.approx(duration, abs=sc.scenario.step_length + 1e-9)
    x_end = float(r.trace["x"][-1])
    assert x_end == pytest.approx(ego_start_x(sc) + 50.0 * duration, rel=0.01)
    assert x_end + sensing_range(sc) <= LENGTH
