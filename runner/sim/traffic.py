"""The per-run SUMO route file: vehicle types, the one route and the background traffic.

The ego, the lead car B and the target-lane actors are not in this file: the adapter adds them
with ``SumoAdapter.add_vehicle`` at exact positions once the background is in steady state. Their
types are here so that the route file is the one place where vehicle dimensions and dynamics are
written.

Background vehicles arrive as a Poisson process on each lane (one ``<flow>`` per lane with
``period="exp(rate)"``), depart at the start of the edge at their desired speed, and draw their
desired speed from a normal distribution clipped at two standard deviations (``speedFactor`` of
the lane limit). :func:`steady_background` models the vehicles such a flow has on the road after
a long time (Newell's car following, the lanes drawn by speed: ``start="model"``); the default
start takes them from SUMO's own pre-run instead (:mod:`runner.sim.prerun`); either way a run starts
on a road that is already full (``docs/traffic-start.md``).
"""

from __future__ import annotations

import dataclasses
import math
import os
import random
from collections.abc import Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from runner.road import CONTROLLED_MAX_SPEED, N_LANES, SPEED_LIMIT, VEHICLE_LENGTH, VEHICLE_WIDTH
from runner.sim.network import EDGE_ID, ROUTE_ID

EGO_TYPE = "ego"
LEAD_TYPE = "lead"
ACTOR_TYPE = "actor"
BACKGROUND_TYPE = "background"
PREFILL_PREFIX = "fill"  # ids of the vehicles already on the road at t = 0: fill0, fill1, ...
QUEUED_PREFIX = "queue"  # ... and of those waiting at the entry at t = 0

CONTROLLED_SPEED_FACTOR = 2.0
MIN_SPEED_FACTOR = 0.1  # lower clip of the background's speedFactor distribution


# SUMO's own values for the background's type (passenger class, Krauss), which the route file
# leaves at their defaults; steady_background models the traffic with them, and
# tests/runner/test_traffic_start.py checks them against the type SUMO loads.
BACKGROUND_MIN_GAP = 2.5  # [m] standstill gap, bumper to bumper
BACKGROUND_TAU = 1.0  # [s] Krauss's reaction time, the time gap it keeps to its leader
BACKGROUND_DECEL = 4.5  # [m/s^2] Krauss's braking, assumed of the leader too
BACKGROUND_MAX_SPEED = 200.0 / 3.6  # [m/s] the passenger class's top speed


def _num(x: float) -> str:
    """Fixed text for a float: the same number always gives the same characters."""
    text = f"{float(x):.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("", "-0") else text


def _vtype(type_id: str, params: dict[str, str] | None = None, /, **attrs: str) -> str:
    body = " ".join(f"{k}={quoteattr(v)}" for k, v in attrs.items())
    if not params:
        return f'    <vType id="{type_id}" {body}/>'
    inner = "".join(
        f"\n        <param key={quoteattr(k)} value={quoteattr(v)}/>" for k, v in params.items()
    )
    return f'    <vType id="{type_id}" {body}>{inner}\n    </vType>'


def speed_factor_params(speed_mean: float, speed_dev: float) -> tuple[float, float, float, float]:
    """``(mean, dev, lo, hi)`` of the background's speedFactor, as written in the route file.

    Parameters
    ----------
    speed_mean
        [m/s] mean desired speed of the background traffic.
    speed_dev
        [-] standard deviation of the desired speed relative to ``speed_mean``.

    Returns
    -------
    tuple
        Mean and deviation of a normal distribution of the factor on the lane limit, and the
        bounds it is clipped at (two standard deviations), each rounded as in the file.
    """
    if speed_mean <= 0.0:
        raise ValueError(f"speed_mean must be > 0 m/s, got {speed_mean}")
    if not 0.0 <= speed_dev < 1.0:
        raise ValueError(f"speed_dev must be in [0, 1), got {speed_dev}")
    mean = speed_mean / SPEED_LIMIT
    dev = speed_dev * mean
    lo = max(MIN_SPEED_FACTOR, mean - 2.0 * dev)
    hi = mean + 2.0 * dev
    mean, dev, lo, hi = (float(_num(x)) for x in (mean, dev, lo, hi))
    return mean, dev, lo, hi


def background_speed_factor(speed_mean: float, speed_dev: float) -> str:
    """SUMO distribution text of the background's speedFactor: ``normc(mean, dev, lo, hi)`` of
    the factor on the lane limit, clipped at two standard deviations, from
    :func:`speed_factor_params` (which says what ``speed_mean`` and ``speed_dev`` are)."""
    return "normc({},{},{},{})".format(*map(_num, speed_factor_params(speed_mean, speed_dev)))


def write_routes(
    path: str | os.PathLike[str],
    *,
    flow_per_lane: float | Sequence[float],
    speed_mean: float = 30.0,
    speed_dev: float = 0.1,
    end_time: float,
    begin_time: float = 0.0,
    sigma: float = 0.5,
    ego_accel: float = 2.6,
    ego_decel: float = 4.5,
    ego_lc_model: str = "LC2013",
    prefill: Sequence[BackgroundVehicle] = (),
) -> Path:
    """Write the route file of one run.

    Parameters
    ----------
    path
        File to write (overwritten).
    flow_per_lane
        [veh/h] background demand per lane: one number for every lane, or one per lane
        (index 0 = right lane). 0 writes no flow for that lane.
    speed_mean
        [m/s] mean desired speed of the background.
    speed_dev
        [-] standard deviation of the background's desired speed relative to ``speed_mean``.
    end_time
        [s] the flows stop departing at this simulation time.
    begin_time
        [s] the flows start departing at this simulation time.
    sigma
        [-] Krauss driver imperfection of the background (0 = perfect driver).
    ego_accel, ego_decel
        [m/s^2] the ego's acceleration and comfortable deceleration when SUMO drives it (the
        planner's a_max and -a_min, so that car following keeps the same limits).
    ego_lc_model
        SUMO's lane-change model of the ego: ``"LC2013"`` or ``"SL2015"`` (the latter needs
        SUMO's sublane model, ``--lateral-resolution``).
    prefill
        Background vehicles already on the road at t = 0 (:func:`runner.sim.prerun.sumo_background`
        or :func:`steady_background`), inserted at their positions and speeds with their own
        speed factors.

    Returns
    -------
    Path
        ``path``. The text depends only on the arguments.
    """
    flows = _flows(flow_per_lane)
    if end_time <= begin_time:
        raise ValueError(f"end_time ({end_time}) must be after begin_time ({begin_time})")
    if not 0.0 <= sigma <= 1.0:
        raise ValueError(f"sigma must be in [0, 1], got {sigma}")
    if ego_lc_model not in ("LC2013", "SL2015"):
        raise ValueError(f"ego_lc_model must be 'LC2013' or 'SL2015', got {ego_lc_model!r}")
    if ego_accel <= 0.0 or ego_decel <= 0.0:
        raise ValueError(f"ego_accel and ego_decel must be > 0, got {ego_accel}, {ego_decel}")

    size = {"length": _num(VEHICLE_LENGTH), "width": _num(VEHICLE_WIDTH)}
    controlled = {
        **size,
        "vClass": "passenger",
        "maxSpeed": _num(CONTROLLED_MAX_SPEED),
        "speedFactor": _num(CONTROLLED_SPEED_FACTOR),
        "sigma": "0",
    }
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        "<!-- written by runner.sim.traffic.write_routes -->",
        '<routes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
        'xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/routes_file.xsd">',
        # IDM: its acceleration is continuous in the state, so the hand-over from a trajectory
        # back to car following does not jump in acceleration (Krauss switches to full accel).
        # The SSM device comes with the type: libsumo keeps --device.ssm.explicit of the first
        # simulation of a process for every later one (docs/sumo-probes.md).
        _vtype(
            EGO_TYPE,
            {"has.ssm.device": "true"},
            **controlled,
            carFollowModel="IDM",
            accel=_num(ego_accel),
            decel=_num(ego_decel),
            laneChangeModel=ego_lc_model,
        ),
        _vtype(LEAD_TYPE, **controlled),
        # scripted target-lane actors may accelerate as hard as the scenario asks (up to the
        # 5 m/s^2 that target.lag_accel allows); SUMO's default 2.6 m/s^2 would cap them
        _vtype(ACTOR_TYPE, **controlled, accel="5"),
        _vtype(
            BACKGROUND_TYPE,
            **size,
            vClass="passenger",
            speedFactor=background_speed_factor(speed_mean, speed_dev),
            sigma=_num(sigma),
        ),
        f'    <route id="{ROUTE_ID}" edges="{EDGE_ID}"/>',
    ]
    # on the road first (SUMO inserts in this order and stops at the first that waits), then the
    # entry's queue, which enters like the flows
    for k, veh in enumerate(v for v in prefill if not v.waiting):
        lines.append(
            f'    <vehicle id="{PREFILL_PREFIX}{k}" type="{BACKGROUND_TYPE}" route="{ROUTE_ID}" '
            f'depart="0" departLane="{veh.lane}" departPos="{_num(veh.x)}" '
            f'departSpeed="{_num(veh.speed)}" speedFactor="{_num(veh.speed_factor)}"/>'
        )
    for k, veh in enumerate(v for v in prefill if v.waiting):
        lines.append(
            f'    <vehicle id="{QUEUED_PREFIX}{k}" type="{BACKGROUND_TYPE}" route="{ROUTE_ID}" '
            f'depart="0" departLane="{veh.lane}" departPos="base" departSpeed="desired" '
            f'speedFactor="{_num(veh.speed_factor)}"/>'
        )
    for lane, rate in enumerate(flows):
        if rate == 0.0:
            continue
        lines.append(
            f'    <flow id="bg{lane}" type="{BACKGROUND_TYPE}" route="{ROUTE_ID}" '
            f'begin="{_num(begin_time)}" end="{_num(end_time)}" '
            f'period="exp({_num(rate / 3600.0)})" departLane="{lane}" departPos="base" '
            f'departSpeed="desired"/>'
        )
    lines.append("</routes>")
    out = Path(path)
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return out


@dataclasses.dataclass(frozen=True, slots=True)
class BackgroundVehicle:
    """One background vehicle of a pre-filled road, as it is inserted at t = 0."""

    lane: int  # 0 = right lane
    x: float  # [m] front bumper
    speed: float  # [m/s]
    speed_factor: float  # [-] its desired speed over the lane limit (its draw of the flow's)
    waiting: bool = False  # queued for insertion at the entry, not on the road (x, speed unused)


# Margins of the car following modelled in steady_background over Krauss's exact equilibrium
# (time gap tau, gap minGap at standstill). None since the fourth session: with margins of x 1.1
# and + 1 m the platoons of slow dense traffic were looser than after the warm-up; the speeds,
# lowered to _SAFE_SPEED_MARGIN of the safe speed, keep every vehicle insertable.
_TIME_GAP_MARGIN = 1.0  # [-] on BACKGROUND_TAU
_GAP_MARGIN = 0.0  # [m] on BACKGROUND_MIN_GAP
_SAFE_SPEED_MARGIN = 0.97  # [-] on Krauss's safe speed behind the leader
_SUMO_STEP = 0.05  # [s] the default step length: SUMO tries a delayed insertion every step
_EXTRA_HISTORY = 60.0  # [s] the flow is emulated this much longer than its slowest car needs
# Downstream of the entry, a vehicle drives in the left lane with probability
# LEFT_SHARE_MAX / (1 + exp(-LEFT_SLOPE (z - LEFT_Z0))), z the standard score of its speed factor
# (_lane_of): fitted to the lanes of the speed factors after the long warm-up
LEFT_SHARE_MAX = 0.66  # [-]
LEFT_Z0 = -0.5  # [-]
LEFT_SLOPE = 3.0  # [-]


def steady_background(
    seed: int | str,
    *,
    flow_per_lane: float | Sequence[float],
    speed_mean: float,
    speed_dev: float,
    x_to: float,
    upstream: float = 0.0,
) -> list[BackgroundVehicle]:
    """The background vehicles on ``[0, x_to]`` after the flows have run for a long time.

    Each lane's flow is emulated as :func:`write_routes` writes it: Poisson arrivals at the rate
    of the lane's flow and desired speeds drawn from the same ``normc`` speed factor. A vehicle
    enters at x = 0 (its rear, as ``departPos="base"``) when it arrives, or later: as SUMO
    inserts it, only once its desired speed is safe behind its leader (Krauss's safe speed; in
    dense traffic this caps the flow that enters below the demand). Then it takes the lane it
    drives in downstream, drawn from its speed factor as LC2013 sorts the lanes (the slower
    vehicles on the right, most of the faster ones on the left: :func:`_lane_of`). In its lane it
    drives at its desired speed until it catches up with a slower vehicle, and follows that one
    at Krauss's time gap from then on: Newell's simplified car following,
    ``x_i(t) = min(free, x_{i-1}(t - tau) - delta)``, solved in closed form at the instant the
    road is filled. There are no further lane changes; last, each follower's speed is lowered
    where needed to below what Krauss calls safe behind its leader, so that SUMO inserts every
    vehicle. The few seconds SUMO then drives them before the actors are placed bring the lane
    changes and the drivers' imperfection (``sigma``) to their own steady state
    (``docs/traffic-start.md``; ``tests/runner/test_traffic_start.py`` compares the result with
    a road filled by the flows themselves).

    Parameters
    ----------
    seed
        Seeds one Python random generator per flow (``random.Random(f"{seed}:{lane}")``), so
        the same seed gives the same vehicles, and a longer ``x_to`` only adds vehicles farther
        down the road.
    flow_per_lane
        [veh/h] one number for every lane or one per lane, as for :func:`write_routes`.
    speed_mean, speed_dev
        [m/s], [-] the flows' desired speeds, as for :func:`write_routes`.
    x_to
        [m] the road is filled from x = 0 to here (front bumpers).
    upstream
        [m] the flows are emulated from an entry this far before x = 0, so that the traffic at
        x is as old as SUMO's at ``x + upstream``; vehicles still before x = 0 are left out
        (SUMO's own flows enter behind them). 0: the entry is x = 0, and the vehicles waiting
        there are returned as waiting.

    Returns
    -------
    list[BackgroundVehicle]
        Ordered from the farthest down the road backwards (the order SUMO inserts them in),
        then those still waiting at the entry, which are part of the flow's steady state too.
    """
    flows = _flows(flow_per_lane)
    mean, dev, lo, hi = speed_factor_params(speed_mean, speed_dev)
    v_floor = min(lo * SPEED_LIMIT, BACKGROUND_MAX_SPEED)
    if upstream < 0.0:
        raise ValueError(f"upstream must be >= 0 m, got {upstream}")
    # [s] long enough to reach x_to
    history = (max(x_to, 0.0) + upstream) / v_floor + _EXTRA_HISTORY
    tau = BACKGROUND_TAU * _TIME_GAP_MARGIN
    delta = VEHICLE_LENGTH + BACKGROUND_MIN_GAP + _GAP_MARGIN  # [m] front to front, standing
    # (entry time, speed factor, lane drawn) of every vehicle of every lane's flow
    entered: list[tuple[float, float, int]] = []
    for lane, rate in enumerate(flows):
        if rate <= 0.0:
            continue
        rng = random.Random(f"{seed}:{lane}")
        # arrivals drawn backwards in time from the filling instant t = 0: the vehicles nearest
        # the entry come first, whatever the length filled
        arrivals, factors, draws = [], [], []
        t = 0.0
        while True:
            t -= rng.expovariate(rate / 3600.0)
            factor = _normc(rng, mean, dev, lo, hi)
            if t < -history:
                break
            arrivals.append(t)
            factors.append(factor)
            draws.append(rng.random())
        arrivals.reverse()  # earliest (farthest down the road) first
        factors.reverse()
        draws.reverse()
        departs = _entry_times(arrivals, factors, tau, delta)
        for depart, factor, u in zip(departs, factors, draws, strict=True):
            entered.append((depart, factor, _lane_of(lane, u, factor, mean, dev)))
    entered.sort()
    out: list[BackgroundVehicle] = []
    for lane in range(len(flows)):
        mine = [(d, f) for d, f, k in entered if k == lane]
        if mine:
            out.extend(_newell_snapshot(lane, mine, tau, delta, x_to, upstream))
    out.sort(key=lambda v: (v.waiting, -v.x, v.lane))
    return out


def _flows(flow_per_lane: float | Sequence[float]) -> list[float]:
    if isinstance(flow_per_lane, int | float):
        flows = [float(flow_per_lane)] * N_LANES
    else:
        flows = [float(f) for f in flow_per_lane]
    if len(flows) != N_LANES:
        raise ValueError(f"flow_per_lane needs {N_LANES} values, got {len(flows)}")
    if any(not f >= 0.0 for f in flows):
        raise ValueError(f"flow_per_lane must be >= 0 veh/h, got {flows}")
    return flows


def _normc(rng: random.Random, mean: float, dev: float, lo: float, hi: float) -> float:
    """A normal draw, drawn again until it lies in [lo, hi] (SUMO's ``normc``)."""
    for _ in range(1000):
        x = rng.gauss(mean, dev)
        if lo <= x <= hi:
            return x
    return min(max(mean, lo), hi)


def _insertion_time(
    t: float,
    v: float,
    speeds: np.ndarray,
    departs: np.ndarray,
    tau: float,
    delta: float,
) -> float:
    """The first instant from ``t``, on SUMO's step grid, at which SUMO inserts a vehicle at its
    desired speed ``v`` at the entry behind its leader (the last of ``speeds``/``departs``).

    ``departSpeed="desired"`` inserts a vehicle only where that speed is safe behind the leader
    (Krauss's safe speed, the test SUMO's insertion makes), so a fast vehicle behind a slow one
    waits at the entry longer than Newell's car following alone would make it: the entry's
    capacity, which in dense traffic is below the demand. The leader's front is the lower
    envelope of Newell's lines, moving at the speed of the line that binds.
    """
    m = speeds.size
    k = np.arange(m - 1, -1, -1)
    b = BACKGROUND_DECEL * BACKGROUND_TAU
    for _ in range(20):
        x = VEHICLE_LENGTH + speeds * (t - k * tau - departs) - k * delta
        j = int(np.argmin(x))
        x_lead, v_lead = float(x[j]), float(speeds[j])
        gap = x_lead - 2.0 * VEHICLE_LENGTH - BACKGROUND_MIN_GAP
        # safe speed >= v  <=>  gap >= need
        need = (v * v + 2.0 * b * v - v_lead * v_lead) / (2.0 * BACKGROUND_DECEL)
        if gap >= need - 1e-9:
            return t
        steps = math.ceil((need - gap) / max(v_lead, 0.1) / _SUMO_STEP - 1e-9)
        t += max(steps, 1) * _SUMO_STEP
    return t


def _lane_of(lane: int, u: float, factor: float, mean: float, dev: float) -> int:
    """The lane a vehicle that entered on ``lane`` drives in downstream, from its speed factor
    and its uniform draw ``u``: the left lane with probability
    ``LEFT_SHARE_MAX / (1 + exp(-LEFT_SLOPE (z - LEFT_Z0)))``, ``z`` the factor's standard score.

    LC2013 moves a vehicle to the left lane where it can drive faster there (speed gain) and back
    to the right where it can drive its desired speed there (keep right), so downstream of the
    entry the slower vehicles drive on the right and most of the faster ones on the left; some
    fast ones stay on the right, held up with no gap to change into. The curve is fitted to the
    lanes of the speed factors after the long warm-up (docs/traffic-start.md). Without a spread
    of desired speeds there is nothing to sort: every vehicle keeps the lane it entered on.
    """
    if dev <= 0.0 or N_LANES != 2:
        return lane
    z = (factor - mean) / dev
    p_left = LEFT_SHARE_MAX / (1.0 + math.exp(-LEFT_SLOPE * (z - LEFT_Z0)))
    return 1 if u < p_left else 0


def _entry_times(
    arrivals: list[float], factors: list[float], tau: float, delta: float
) -> list[float]:
    """[s] when each of one lane's vehicles (earliest arrival first) enters at x = 0."""
    n = len(arrivals)
    speed = np.minimum(np.asarray(factors) * SPEED_LIMIT, BACKGROUND_MAX_SPEED)
    headway = tau + delta / speed  # [s] behind a vehicle j driving freely, per vehicle between
    depart = np.asarray(arrivals, dtype=float)
    for i in range(1, n):
        # enter when every vehicle j ahead is far enough: x_j(t - (i - j) tau) - (i - j) delta
        # reaches the entry
        k = np.arange(i, 0, -1)
        depart[i] = max(depart[i], float(np.max(depart[:i] + k * headway[:i])))
        depart[i] = _insertion_time(depart[i], speed[i], speed[:i], depart[:i], tau, delta)
    return [float(d) for d in depart]


def _newell_snapshot(
    lane: int,
    vehicles: list[tuple[float, float]],
    tau: float,
    delta: float,
    x_to: float,
    upstream: float,
) -> list[BackgroundVehicle]:
    """Positions and speeds at t = 0 of one lane's vehicles ``(entry time, speed factor)``,
    earliest entry first."""
    n = len(vehicles)
    depart = np.array([d for d, _ in vehicles])
    factors = [f for _, f in vehicles]
    speed = np.minimum(np.asarray(factors) * SPEED_LIMIT, BACKGROUND_MAX_SPEED)
    xs, vs = np.empty(n), np.empty(n)
    for i in range(n):
        k = np.arange(i, -1, -1)
        x = VEHICLE_LENGTH + speed[: i + 1] * (-k * tau - depart[: i + 1]) - k * delta
        j = int(np.argmin(x))
        # the lanes are drawn after the entry, so a leader may be faster: no one drives faster
        # than its own desired speed
        xs[i], vs[i] = x[j], min(speed[j], speed[i])
    out = []
    for i in range(n):
        if i > 0:
            vs[i] = min(vs[i], _insertion_speed(xs[i - 1], xs[i], vs[i - 1]))
        x = xs[i] - upstream
        if depart[i] > 0.0 or xs[i] < VEHICLE_LENGTH:  # arrived, but the entry is not clear yet
            if upstream == 0.0:
                out.append(BackgroundVehicle(lane, 0.0, float(speed[i]), factors[i], waiting=True))
        elif VEHICLE_LENGTH <= x <= x_to:
            out.append(BackgroundVehicle(lane, float(x), float(vs[i]), factors[i]))
    return out


def _insertion_speed(lead_x: float, x: float, lead_speed: float) -> float:
    """[m/s] the highest speed at which SUMO inserts a background vehicle with its front at
    ``x`` behind a leader's front at ``lead_x`` driving ``lead_speed``:
    :data:`_SAFE_SPEED_MARGIN` of Krauss's safe speed (the test SUMO's insertion makes)."""
    gap = max(lead_x - VEHICLE_LENGTH - x - BACKGROUND_MIN_GAP, 0.0)
    b = BACKGROUND_DECEL * BACKGROUND_TAU
    safe = -b + math.sqrt(b * b + lead_speed**2 + 2.0 * BACKGROUND_DECEL * gap)
    return _SAFE_SPEED_MARGIN * safe


def insertable(vehicles: Sequence[BackgroundVehicle]) -> list[BackgroundVehicle]:
    """``vehicles`` (ordered from the farthest down the road backwards), each follower's speed
    lowered where needed to what SUMO's insertion takes as safe behind its leader in its lane
    (:func:`_insertion_speed`), so that SUMO inserts every one at its exact place.

    A follower nearer its leader than SUMO's standstill gap (``BACKGROUND_MIN_GAP``, bumper to
    bumper) is left out: it drove beside it in the lane (the sublane model of an SL2015 run puts
    two cars side by side in one lane), and inserted on the lane's centre it would overlap it.
    SUMO would refuse it, and with it, as it inserts in order, every vehicle behind it in the
    lane. A pre-run without the sublane model had none in 100 random traffics (5,906 vehicles;
    ``bench/archive/prerun_gaps.py``)."""
    leaders: dict[int, BackgroundVehicle] = {}
    out = []
    for veh in vehicles:
        lead = leaders.get(veh.lane)
        if lead is not None:
            if lead.x - VEHICLE_LENGTH - veh.x < BACKGROUND_MIN_GAP:
                continue
            speed = min(veh.speed, _insertion_speed(lead.x, veh.x, lead.speed))
            if speed != veh.speed:
                veh = dataclasses.replace(veh, speed=speed)
        leaders[veh.lane] = veh
        out.append(veh)
    return out
