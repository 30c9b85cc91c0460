"""The pre-filled road's background, from SUMO itself: a coarse pre-run of the flows.

The default start (``start="prefill"``, docs/traffic-start.md) inserts at t = 0 the background a
long-running flow has on the road. That state is taken from SUMO: the scenario's flows fill an
empty road until the stretch to fill is covered, and then 120 s longer (``STEADY_EXTRA``: the
sixth session found the warm-up so lengthened to be in steady state ahead of the ego), with a
step of
:data:`PRERUN_STEP` = 0.5 s instead of the run's 0.05 s, so 10 times fewer steps; then every
vehicle's lane, position, speed and desired speed is read and the road is shifted back by
:data:`PRERUN_OFFSET`, so that the traffic at the ego's start point is as old as the warm-up's
at its start point. The run's SUMO inserts these vehicles at t = 0 and drives them
:data:`runner.sim.start.SETTLE_TIME` at its own step before the actors are placed.

Why from SUMO and not from a model: the Newell model of the road (:func:`runner.sim.traffic.
steady_background`, ``start="model"``) has no lane changes, so in traffic of widely spread
desired speeds its platoons grow behind slow cars and the road near the ego is denser and
slower than after a long warm-up (draw 23's traffic: 32.8 against 27.2 veh/km), and the
adversarial benchmark completed fewer overtakes on it (116 against 159 of 1,200 draws). SUMO's
own car following and LC2013 lane changes make the steady state here. Why 0.5 s: at SUMO's
default 1 s the 200-seed benchmark's runs kept lane more often than after the steady warm-up
(no_change 86 against 47 of 400 paired seeds, p = 0.001); at 0.5 s they do not (72 against
57, p = 0.22); the figures are in the docs. The pre-run is a pure function of the
scenario's seed, traffic and lane-change options and of the stretch to fill
(:func:`runner.sim.start.prefill_end`, which follows from the duration, the speeds, the gaps and
the sensing range), so a scenario gives the same run every time; scenarios of one seed and
traffic that fill different stretches get different draws of the same traffic (as the warm-up,
whose length follows from the duration and the speeds, did).
"""

from __future__ import annotations

import collections
import dataclasses
import hashlib
import math
from collections.abc import Hashable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from runner.road import EGO_MIN_X, VEHICLE_LENGTH, WARMUP_EGO_X
from runner.sim.start import STEADY_EXTRA, prefill_end, slow_common_speed
from runner.sim.sumo_adapter import SumoAdapter
from runner.sim.traffic import BackgroundVehicle, insertable, write_routes
from sumo_net import NET_FILE

if TYPE_CHECKING:
    from runner.config import Scenario

PRERUN_STEP = 0.5  # [s] the pre-run's step (docs/traffic-start.md: why not SUMO's default 1 s)
# [m] the pre-run's road is shifted back by this much: its traffic at WARMUP_EGO_X (where the
# warm-up's ego starts) is the pre-filled road's at EGO_MIN_X
PRERUN_OFFSET = WARMUP_EGO_X - EGO_MIN_X


#: how many pre-run roads a process keeps (:func:`prerun_road`), the least recently used
#: forgotten first: each is 32 bytes a vehicle (lane, x, speed, speed factor), 2 kB for the
#: default scenario's, so 256 take well under 1 MB. A sweep whose seeds vary fastest reuses a
#: road when a worker meets its seed again while it is kept: with more than about 256 seeds to
#: a worker nothing is reused
MEMO_SIZE = 256
_memo: collections.OrderedDict[Hashable, np.ndarray] = collections.OrderedDict()


def clear_memo() -> None:
    """Forget the pre-run roads this process keeps (the next :func:`prerun_road` runs SUMO)."""
    _memo.clear()


def prerun_time(sc: Scenario) -> float:
    """[s] how long the pre-run drives the flows on the empty road: until the slowest common
    background (:func:`runner.sim.start.slow_common_speed`) has driven :data:`PRERUN_OFFSET` beyond
    :func:`runner.sim.start.prefill_end`, and then :data:`runner.sim.start.STEADY_EXTRA` longer, as
    the steady-state warm-up; on the pre-run's step grid."""
    reach = PRERUN_OFFSET + prefill_end(sc)
    steps = math.ceil((reach / slow_common_speed(sc) + STEADY_EXTRA) / PRERUN_STEP - 1e-9)
    return steps * PRERUN_STEP


def sumo_background(
    sc: Scenario,
    folder: Path,
    *,
    sumo_args: Sequence[str] = (),
) -> list[BackgroundVehicle]:
    """The background vehicles on ``[0, prefill_end(sc)]`` after the scenario's flows have run
    for a long time, from a coarse SUMO pre-run (module docstring).

    Parameters
    ----------
    sc
        The validated scenario (its seed, traffic, and the stretch to fill).
    folder
        Where the pre-run's route file is written.
    sumo_args
        The run's lane-change options (``--lanechange.duration`` or the sublane model's
        ``--lateral-resolution``), so that the pre-run's lanes are sorted by the same model.

    The pre-run always runs in this process through libsumo, also for a run through traci
    (``lcsim run --gui``): a second SUMO process would cost a second start of about 1 s, and
    the same SUMO gives the same road either way.

    Returns
    -------
    list[BackgroundVehicle]
        Ordered from the farthest down the road backwards (the order SUMO inserts them in); every
        follower's speed at most what SUMO's insertion takes as safe behind its leader, and none
        beside its leader in the lane (:func:`runner.sim.traffic.insertable`).
    """
    return insertable(prerun_road(sc, folder, sumo_args=sumo_args))


def prerun_road(
    sc: Scenario, folder: Path, *, sumo_args: Sequence[str] = ()
) -> list[BackgroundVehicle]:
    """The pre-run's road as SUMO left it, shifted by :data:`PRERUN_OFFSET` and cut to
    ``[0, prefill_end(sc)]``, ordered as :func:`sumo_background` returns it, before
    :func:`runner.sim.traffic.insertable` (``bench/archive/prerun_gaps.py`` counts what that
    changes).

    The road is a pure function of what SUMO is given (the route file, the seed, the
    options), how long it runs and the stretch cut, so a process keeps the last
    :data:`MEMO_SIZE` roads it ran under that key and gives the next run of the same seed and
    traffic the road it kept: the same vehicles, without SUMO (a sweep of planner settings
    over seeds, the six planner drivers and LC2013 of ``lcsim compare``; the pre-run was
    44 ms of the 0.2 s of CPU of a default run in the seventh session). The network is the
    package's own (``sumo_net``), the same for every run.
    """
    tr = sc.traffic
    duration = prerun_time(sc)
    x_to = prefill_end(sc)
    routes = write_routes(
        folder / "prerun.rou.xml", flow_per_lane=tr.flow, speed_mean=tr.speed_mean,
        speed_dev=tr.speed_dev, end_time=duration + PRERUN_STEP,
    )  # fmt: skip
    # the key: everything SUMO is given (the route file, whatever it holds, the seed, the
    # options), how long it runs, and the stretch cut from its road
    key = (
        hashlib.sha256(routes.read_bytes()).digest(),
        sc.scenario.seed, tuple(sumo_args), duration, x_to,
    )  # fmt: skip
    kept = _memo.get(key)
    if kept is not None:
        _memo.move_to_end(key)
        return [BackgroundVehicle(int(lane), x, v, f) for lane, x, v, f in kept.tolist()]
    sim = SumoAdapter()
    try:
        sim.start(
            NET_FILE, routes, step_length=PRERUN_STEP, seed=sc.scenario.seed,
            extra_args=sumo_args,
        )  # fmt: skip
        for _ in range(round(duration / PRERUN_STEP)):
            sim.step()
        road = [BackgroundVehicle(lane, x, v, f) for lane, x, v, f in sim.road_state()]
    except BaseException:  # a failure or Ctrl-C, maybe within a traci message
        sim.abort()
        raise
    sim.close()
    out = [
        dataclasses.replace(veh, x=veh.x - PRERUN_OFFSET)
        for veh in road
        if VEHICLE_LENGTH <= veh.x - PRERUN_OFFSET <= x_to
    ]
    out.sort(key=lambda veh: (-veh.x, veh.lane))
    _memo[key] = np.array(
        [(veh.lane, veh.x, veh.speed, veh.speed_factor) for veh in out], dtype=np.float64
    ).reshape(-1, 4)
    while len(_memo) > MEMO_SIZE:
        _memo.popitem(last=False)
    return out
