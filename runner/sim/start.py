"""How a run starts: the background in steady state, where the ego starts, how long a run fits.

Three starts (``docs/traffic-start.md``):

- ``"prefill"`` (the default): the background a long-running flow has on the road is inserted
  along it at t = 0, SUMO drives it for :data:`SETTLE_TIME`, and the actors are placed with the
  ego at :func:`runner.road.ego_start_x`, near the road's start. The background is taken from a
  coarse SUMO pre-run of the flows (:func:`runner.sim.prerun.sumo_background`, 0.5 s steps).
- ``"model"``: the same, with the background from the Newell model of the flows instead
  (:func:`runner.sim.traffic.steady_background`; the default until the seventh session, kept to
  compare with: it has no lane changes, and in widely spread traffic is denser than SUMO's).
- ``"warmup"``: the older start, kept to compare with: the flows fill an empty road from x = 0
  for :func:`warmup_time`, and the ego starts at :data:`WARMUP_EGO_X`.

The road is finite: :func:`runner.road.longest_duration` is the longest run that never leaves
it, checked when a scenario is validated.

During the run, background vehicles that can no longer come within the ego's sensing range
before the run ends are removed (:func:`prune_bounds`): SUMO's step costs per vehicle, and its
collision check, with the continuous lane change, per pair of vehicles on a lane.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

from runner.road import (
    LENGTH,
    SCRIPTED_MAX_SPEED,
    SPEED_LIMIT,
    VEHICLE_LENGTH,
    WARMUP_EGO_X,
    _check_start,
    ego_start_x,
    fastest_ego,
    sensing_range,
)
from runner.sim.traffic import BACKGROUND_MAX_SPEED, speed_factor_params

if TYPE_CHECKING:
    from runner.config import Scenario

SETTLE_TIME = 7.0  # [s] SUMO drives the pre-filled background this long before the actors come
# [m] the Newell model's road (start="model") is emulated from an entry this far before the
# road's start, so that the ego at EGO_MIN_X sees traffic as old as the warm-up's at
# EGO_MIN_X + EMULATED_UPSTREAM (the pre-run's road is shifted by runner.sim.prerun.PRERUN_OFFSET)
EMULATED_UPSTREAM = 300.0
AHEAD_MARGIN = 150.0  # [m] steady background reaches this far beyond what the ego can see
PRUNE_INTERVAL = 1.0  # [s] how often the background out of reach is removed during a run
# [m] what is removed behind stays this much farther back than what could still reach the ego's
# window: more than a background follower's safe gap at its top speed to a standing vehicle
# (36 m/s: 144 m braking, 36 m at its 1 s time gap), the farthest a follower acts on the lane
# changes of a vehicle ahead of it
BEHIND_MARGIN = 200.0
# [s] the warm-up lengthened by this much is the steady state ahead of the ego (sixth session:
# the benchmarks' reference, ``warmup_extra``); the pre-run drives its flows as much longer
STEADY_EXTRA = 120.0


def settle_time(sc: Scenario, start: str = "prefill", warmup_extra: float = 0.0) -> float:
    """[s] simulated time from SUMO's start until the actors are placed.

    ``warmup_extra`` [s] lengthens the warm-up (``start="warmup"`` only): the benchmarks'
    reference in steady state (:func:`warmup_time`).
    """
    _check_start(start)
    if not (math.isfinite(warmup_extra) and warmup_extra >= 0.0):
        raise ValueError(f"warmup_extra = {warmup_extra!r}: must be a number >= 0 [s]")
    if start == "warmup":
        return warmup_time(sc, warmup_extra)
    if warmup_extra:
        raise ValueError("warmup_extra lengthens the warm-up: it needs start='warmup'")
    return SETTLE_TIME if sc.traffic.flow > 0 else 0.0


def slow_common_speed(sc: Scenario) -> float:
    """[m/s] the slowest common background speed, which sets how long the flows take to fill a
    stretch: the mean desired speed less two deviations, and at least half the mean."""
    return sc.traffic.speed_mean * max(1.0 - 2.0 * sc.traffic.speed_dev, 0.5)


def slowest_background(sc: Scenario) -> float:
    """[m/s] the lowest desired speed of the background (its speed factor's lower clip)."""
    _, _, lo, _ = speed_factor_params(sc.traffic.speed_mean, sc.traffic.speed_dev)
    return lo * SPEED_LIMIT


def prefill_end(sc: Scenario) -> float:
    """[m] the road is pre-filled from x = 0 to here.

    Far enough that, all through the run, the stretch from the ego to :data:`AHEAD_MARGIN`
    beyond its sensing range (and beyond the actors ahead) holds only vehicles that were
    pre-filled or entered at x = 0: a vehicle there at time t was at that place minus its
    distance driven at time 0, and the slowest background drive at
    :func:`slowest_background`.
    """
    x0 = ego_start_x(sc)
    t = sc.target
    ahead = max(
        sensing_range(sc),
        sc.lead.gap + VEHICLE_LENGTH,
        ((t.lead_gap or 0.0) + VEHICLE_LENGTH) if t.has_lead else 0.0,
        *_r157_fronts(sc),
    )
    slow = slowest_background(sc)
    settle = settle_time(sc)
    run = sc.scenario.duration
    end = x0 + ahead + AHEAD_MARGIN - slow * settle + max(0.0, (fastest_ego(sc) - slow) * run)
    return min(LENGTH, end)


def _r157_fronts(sc: Scenario) -> list[float]:
    """[m] the fronts of the cut-in vehicle and of the obstacle [cut_out] reveals, ahead of the
    ego's front at the start (none where the scenario has no such vehicle)."""
    fronts = []
    ci, co = getattr(sc, "cut_in", None), getattr(sc, "cut_out", None)
    if ci is not None and ci.gap is not None:
        fronts.append(ci.gap + VEHICLE_LENGTH)
    if co is not None and co.obstacle_gap is not None:
        fronts.append(sc.lead.gap + VEHICLE_LENGTH + co.obstacle_gap + VEHICLE_LENGTH)
    return fronts


def fastest_background(sc: Scenario) -> float:
    """[m/s] the highest desired speed of the background (its speed factor's upper clip)."""
    _, _, _, hi = speed_factor_params(sc.traffic.speed_mean, sc.traffic.speed_dev)
    return min(hi * SPEED_LIMIT, BACKGROUND_MAX_SPEED)


def prune_bounds(
    sc: Scenario, ego_x: float, actors_x: Sequence[float], time_left: float
) -> tuple[float, float]:
    """[m] ``(behind, ahead)``: background whose front bumper is behind ``behind`` or beyond
    ``ahead`` can be removed, ``time_left`` [s] before the end of the run with the ego's front
    at ``ego_x`` and the actors' fronts at ``actors_x``.

    - **Behind**, exactly: the ego never drives backwards, so its sensing window never begins
      behind ``ego_x - sensing range``; no background vehicle drives faster than
      :func:`fastest_background`, so one behind ``behind`` can never reach the window before
      the run ends, and neither can any vehicle behind it, nor one that enters the road at
      x = 0 later. :data:`BEHIND_MARGIN` more keeps the lane-change decisions of the vehicles
      that can still reach it as they were (a follower acts on those within its safe gap).
      Removing followers never changes what their leaders do in car following.
    - **Ahead**, by the rule that chose the pre-filled stretch (:func:`prefill_end`): the ego
      (or an actor) catches up with background ahead of it at most at its highest speed minus
      the slowest background's, so background beyond that reach plus :data:`AHEAD_MARGIN`,
      ahead of every actor, is the traffic the start does not fill either.
    """
    behind = ego_x - sensing_range(sc) - BEHIND_MARGIN - fastest_background(sc) * time_left
    t, b = sc.target, sc.lead
    fastest = fastest_ego(sc)
    scripted = ((b.speed, getattr(b, "accel", 0.0)), (t.lead_speed, t.lead_accel),
                (t.lag_speed, t.lag_accel))  # fmt: skip
    ci, co = getattr(sc, "cut_in", None), getattr(sc, "cut_out", None)
    held = (ci.speed if ci is not None else None, co.obstacle_speed if co is not None else None)
    for speed, acc in (*scripted, *((v, 0.0) for v in held)):
        if speed is not None:
            fastest = max(fastest, SCRIPTED_MAX_SPEED if acc > 0.0 else speed)
    front = max([ego_x + sensing_range(sc), *actors_x])
    ahead = front + AHEAD_MARGIN + max(0.0, (fastest - slowest_background(sc)) * time_left)
    return behind, ahead


def warmup_time(sc: Scenario, extra: float = 0.0) -> float:
    """[s] the older start's warm-up of an empty road before the actors are placed.

    The flows enter at x = 0. Traffic must have reached, in steady state, the whole stretch the
    ego will drive: from the start point to where the ego can be after the run at its highest
    speed. The slowest common background vehicles (mean minus two deviations) set the pace; the
    ego moves on during the run, so the front of the traffic only has to be ahead of it at every
    instant. At least 60 s, for the flows' headways to settle. No traffic: no warm-up.

    This warm-up is not yet the steady state of the road ahead of the ego: lengthened by
    ``extra`` = 60, 120 and 240 s, the runs with emergency braking among the adversarial
    benchmark's 400 draws of seed 9 rose from 116 to 129, 135 and 137 (docs/traffic-start.md,
    "Is the warm-up in steady state?"). The benchmarks compare against it lengthened by 120 s.
    No traffic: no warm-up, whatever ``extra``.
    """
    if sc.traffic.flow == 0:
        return 0.0
    slow = slow_common_speed(sc)
    fast = max(sc.ego.speed, sc.ego.target_speed, sc.lead.speed)
    reach = WARMUP_EGO_X + 300.0 + fast * sc.scenario.duration
    needed = reach / slow - sc.scenario.duration
    step = sc.scenario.step_length
    return math.ceil((max(60.0, needed, WARMUP_EGO_X / slow + 30.0) + extra) / step) * step
