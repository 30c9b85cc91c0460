"""The measures of a run: the trace's gaps each step, and the summary row of a finished run.

Everything here reads what the loop recorded (:mod:`runner.sim.simulation`); nothing talks to
SUMO. The summary's metrics are measured the same way for every driver, from the trace; the
planner's own plan is in the ``planned_*`` columns. ``start_unavoidable`` is the coarse label
of a start that braking alone cannot survive; the verdict on a collision is ``preventable``
(:func:`runner.sim.simulation.judge`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from lcplanner.behaviour import run_message, run_status
from lcplanner.kinematics import ramp_hold, stop_time
from lcplanner.longitudinal import EMERGENCY_JERK
from lcplanner.neighbours import lane_neighbours
from lcplanner.observation import Manoeuvre, PlannerState, VehicleState
from lcplanner.params import PlannerParams
from lcplanner.safety import braking_to_avoid
from runner.config import Scenario
from runner.results import SUMMARY_COLUMNS
from runner.road import N_LANES, VEHICLE_LENGTH
from runner.sim.actors import LEAD_ID
from runner.sim.network import lane_center_y

_STATUS_TEXT = {
    "completed": "overtook B and returned to the home lane",
    "changed": "changed lane; no return within the duration",
    "no_change": "no acceptable gap within the duration",
    "aborted": "every lane change started was abandoned",
    "infeasible": "no trajectory met the constraints",
}


def summary_row(loop: Any) -> dict[str, Any]:
    """The summary row of a finished run, from the loop's records (``_Loop`` of
    :mod:`runner.sim.simulation`: its trace, monitor, manoeuvres and counters)."""
    tr = loop.trace()
    dt = loop.dt
    lon_acc = np.asarray(tr["lon_acc"], float)
    lat_acc = np.asarray(tr["lat_acc"], float)
    lon_jerk = np.abs(np.diff(lon_acc)) / dt if lon_acc.size > 1 else np.zeros(1)
    lat_jerk = np.abs(np.diff(lat_acc[2:])) / dt if lat_acc.size > 3 else np.zeros(1)
    # Every driver's lane change and lateral peaks are measured the same way, from the trace;
    # the planner's own plan (its first change's T, its polynomials' exact peaks) is in the
    # planned_* columns, empty for a driver without a plan (issue 25 item 10)
    lc = first_change_in_trace(tr, loop.home)
    planned_lat: tuple[float | None, ...] = (None, None)
    if loop.driver == "planner":
        planned_lat = planned_lateral_peaks(loop.manoeuvres, loop.now)
    m = loop.first_change
    monitor = loop.monitor
    first = monitor.first
    status, message = run_outcome(loop)
    p = loop.params
    a6 = end_speed = None
    planned_lc: tuple[float | None, ...] = (None, None, None)
    if m is not None:
        planned_lc = (
            round(m.t0 - loop.t_start, 6),
            m.trajectory.duration,
            float(m.trajectory.lon(m.trajectory.duration)),
        )
        end_speed = float(m.trajectory.lon(m.trajectory.duration, deriv=1))
        if p.lon_order == 6:  # the coefficient of t^6 itself (0.0 when a6 = 0 was used)
            c = m.trajectory.lon.coeffs
            a6 = float(c[6]) if c.size > 6 else 0.0
    lead_unavoidable = lead_path_unavoidable(
        loop.actor_paths().get(LEAD_ID), tr, loop.ego_start, p.a_emergency
    )
    row = {
        "run_id": 0,
        "seed": loop.sc.scenario.seed,
        "status": status,
        "message": message,
        "lc_start_s": lc[0],
        "lc_duration_s": lc[1],
        "lc_distance_m": lc[2],
        "lon_order": p.lon_order,
        "lat_order": p.lat_order,
        "a6": a6,
        "lc_end_speed": end_speed,
        "max_lon_acc": float(lon_acc.max(initial=0.0)),
        "min_lon_acc": float(lon_acc.min(initial=0.0)),
        "max_lat_acc": float(np.abs(lat_acc).max(initial=0.0)),
        "max_lon_jerk": float(lon_jerk.max(initial=0.0)),
        "max_lat_jerk": float(lat_jerk.max(initial=0.0)),
        "planned_lc_start_s": planned_lc[0],
        "planned_lc_duration_s": planned_lc[1],
        "planned_lc_distance_m": planned_lc[2],
        "planned_max_lat_acc": planned_lat[0],
        "planned_max_lat_jerk": planned_lat[1],
        "max_fa": float(np.hypot(lon_acc, lat_acc).max(initial=0.0)),
        "min_gap_m": monitor.min_gap,
        "min_ttc_s": monitor.min_ttc,
        "ssm_min_ttc_s": loop.ssm_ttc if math.isfinite(loop.ssm_ttc) else math.nan,
        "collisions": monitor.collision_count,
        "emergency_brakes": loop.emergency_brakes,
        "collision_with": first.other if first is not None else "",
        "collision_kind": first.kind if first is not None else "",
        "start_unavoidable": loop.start_unavoidable or lead_unavoidable,
        "preventable": None,  # run_scenario's verdict (judge)
        "reference": loop.sc.scenario.reference,
        "fallback": loop.fallbacks[0] if loop.fallbacks else "",
        "aborts": loop.state.aborts,
        "reversals": loop.state.reversals,
        "time_to_pass_s": loop.passed_at,
        "mean_speed": float(np.mean(tr["speed"])) if len(tr["speed"]) else math.nan,
        "wall_s": math.nan,
    }
    return {k: row[k] for k in ("run_id", "seed", *SUMMARY_COLUMNS)}


def judge(
    sc: Scenario,
    summary: dict[str, Any],
    driver: str,
    run_reference: Callable[[str], dict[str, Any]],
) -> None:
    """Write the verdict on a run into its ``summary``: ``preventable`` and ``reference``.

    For a run that ended in a collision, the reference driver ``scenario.reference`` (UN R157's
    CCHDM or FSM) drives the same concrete scenario, same seed and the same background traffic:
    ``preventable`` is True where it avoids a collision, False where it collides too; empty
    without a collision. A reference driver's own collision is not preventable by itself
    (no second run). Where the reference run fails, ``preventable`` stays empty and the
    message says why.

    Parameters
    ----------
    sc
        The scenario run.
    summary
        Its summary row, changed in place.
    driver
        Who drove the ego in it.
    run_reference
        ``run_reference(name) -> summary`` of the same scenario driven by the reference ``name``.
    """
    ref = sc.scenario.reference
    summary["reference"] = ref
    summary["preventable"] = None
    if summary.get("status") != "collision":
        return
    if driver == ref:
        summary["preventable"] = False
        return
    try:
        other = run_reference(ref)
    except Exception as e:  # the verdict is missing; the run itself stands
        summary["message"] = (
            f"{summary['message']}; the {ref} run that judges it failed: "
            + " ".join(f"{type(e).__name__}: {e}".split())
        )
        return
    summary["preventable"] = other.get("status") != "collision"


def run_outcome(loop: Any) -> tuple[str, str]:
    """``(status, message)`` of a finished run (the summary's, the console's first line)."""
    if loop.monitor.collided:
        return "collision", loop.monitor.describe()
    if loop.reference is not None:
        return "no_change", f"the reference driver {loop.driver} kept its lane"
    if loop.driver != "planner":
        return sumo_driver_status(loop.rows, loop.home)
    return planner_status(loop.state, loop.params, loop.rows[-1][4] if loop.rows else None)


def planner_status(state: PlannerState, params: PlannerParams, lane: int | None) -> tuple[str, str]:
    """The planner's run status from its final state and the ego's lane (by its centre) at the
    end: the decisions are data (:func:`lcplanner.outcome.run_status`)."""
    behaviour = params.behaviour
    status = run_status(state, behaviour, lane)
    return status, run_message(state, behaviour, lane) or _STATUS_TEXT[status]


def lead_path_unavoidable(
    b: np.ndarray | None, tr: dict[str, Any], ego: VehicleState | None, a_emergency: float
) -> bool:
    """Whether braking at once from t = 0 could not have avoided B as B actually drove (the
    second half of ``start_unavoidable``): :func:`unavoidable_behind_path` with B's recorded
    path ``b`` (front bumper x, y per trace row) and the ego at run time 0."""
    if b is None or ego is None or not len(b):
        return False
    rear = b[:, 0] - VEHICLE_LENGTH  # B's rear bumper (every actor has the same length)
    t = np.asarray(tr["time"], float)
    return unavoidable_behind_path(t, rear, ego.x, ego.speed, a_emergency)


def planned_lateral_peaks(
    manoeuvres: list[tuple[str, Manoeuvre]], end: float
) -> tuple[float, float]:
    """Exact peaks of |y''| and |y'''| [m/s^2, m/s^3] over what the planner executed: each
    manoeuvre from its start until the next one replaced it, its end, or ``end`` (the run's)."""
    cuts = [m.t0 for _, m in manoeuvres[1:]] + [end] if manoeuvres else []
    acc = jerk = 0.0
    for (_, m), cut in zip(manoeuvres, cuts, strict=True):
        t1 = min(cut, m.t_end, end) - m.t0
        if t1 <= 0.0:
            continue
        lat = m.trajectory.lat
        acc = max(acc, lat.peak_abs(2, 0.0, t1))
        jerk = max(jerk, lat.peak_abs(3, 0.0, t1))
    return acc, jerk


def start_unavoidable(
    ego: VehicleState, neighbours: tuple[VehicleState, ...], params: PlannerParams
) -> bool:
    """Whether at t = 0 braking cannot avoid a vehicle ahead in the ego's lane, even at
    ``params.a_emergency`` (the summary's ``start_unavoidable``).

    Kinematics: each vehicle ahead in the ego's lane keeps its speed (B is held at its
    scripted speed; scripted accelerations begin later), and the ego must stay behind the
    bodies of the vehicles between it and that one (B cannot drive through its own leader, so a
    slower car just ahead of B counts with B's length taken off its gap). The ego brakes at
    once, its x'' falling from 0 at :data:`lcplanner.longitudinal.EMERGENCY_JERK` to
    ``a_emergency`` (the planner's emergency braking cannot jump either), then held.
    Unavoidable where the bodies touch during the ramp, or the braking needed from its end on
    (:func:`lcplanner.safety.braking_to_avoid`) exceeds ``-a_emergency``. No reaction time: a
    lower bound of what any braking needs. A lane change might still avoid it.
    """
    b = -params.a_emergency
    t_r = b / EMERGENCY_JERK
    v = ego.speed
    ahead = sorted(
        (n for n in neighbours if n.lane == ego.lane and n.x - n.length >= ego.x),
        key=lambda n: n.x,
    )
    between = 0.0  # [m] the bodies of the vehicles ahead of the ego and behind n
    for n in ahead:
        # the ego cannot come nearer n than the bodies between them: B cannot pass its leader
        gap = n.x - n.length - ego.x - between
        between += n.length
        # the ramp: the ego's speed falls by b t_r / 2 and it travels v t_r - J t_r^3 / 6
        v1 = max(v - 0.5 * b * t_r, 0.0)
        gap1 = gap - (v * t_r - EMERGENCY_JERK * t_r**3 / 6.0 - n.speed * t_r)
        if gap1 <= 0.0 or braking_to_avoid(gap1, v1, n.speed) > b:
            return True
    return False


def unavoidable_behind_path(
    t: np.ndarray, rear: np.ndarray, x0: float, v0: float, a_emergency: float
) -> bool:
    """Whether an ego braking at once from run time 0 (front bumper at ``x0`` [m], speed ``v0``
    [m/s]), its x'' ramped from 0 to ``a_emergency`` at
    :data:`lcplanner.longitudinal.EMERGENCY_JERK` and then held until it stands, reaches the
    rear bumper ``rear`` [m] of a vehicle ahead that drove as recorded at the run times ``t``
    [s] (NaN where it was not seen), and after the last sample keeps its last speed.

    The run-time half of ``start_unavoidable``: :func:`start_unavoidable` holds every vehicle
    ahead at its initial speed, but a B that its own slower leader forces to brake from t = 0
    (SUMO's safe speed, up to its type's decel) can need more than ``a_emergency`` from the very
    start. This asks the question of the definition (can braking at once avoid it?) of the
    vehicle's real motion. Keeping the last speed after the last sample is the weaker
    assumption: the vehicle ahead may only have braked harder.
    """
    seen = ~np.isnan(rear)
    if not seen.any():
        return False
    t, rear = np.asarray(t, float)[seen], np.asarray(rear, float)[seen]
    jerk = EMERGENCY_JERK
    if len(t) > 1 and t[-1] > t[-2]:
        v_last = max((rear[-1] - rear[-2]) / (t[-1] - t[-2]), 0.0)
    else:
        v_last = 0.0
    t_stop = stop_time(v0, 0.0, a_emergency, jerk)

    def ego_x(tau: np.ndarray) -> np.ndarray:  # lcplanner.kinematics: ramp, hold, stand
        return x0 + ramp_hold(v0, 0.0, a_emergency, jerk, tau)[0]

    if np.any(rear - ego_x(t) <= 0.0):
        return True
    tail = np.arange(t[-1], max(t_stop, t[-1]) + 0.01, 0.01)  # after the record, to the stand
    return bool(np.any(rear[-1] + v_last * (tail - t[-1]) - ego_x(tail) <= 0.0))


def first_change_in_trace(tr: dict, home: int, tol: float = 0.05) -> tuple[float, ...]:
    """(start [s], duration [s], distance [m]) of the first lane change seen in the trace: from
    leaving the home lane's centre by more than ``tol`` to reaching the other centre within it.
    NaN where there is none (no departure; no arrival: the duration and distance). The same
    measure for every driver, the planner's included."""
    y = np.asarray(tr["y"], float)
    t = np.asarray(tr["time"], float)
    x = np.asarray(tr["x"], float)
    start = np.flatnonzero(np.abs(y - lane_center_y(home)) > tol)
    if start.size == 0:
        return (math.nan, math.nan, math.nan)
    i = max(int(start[0]) - 1, 0)
    other = lane_center_y(1 - home)
    end = np.flatnonzero(np.abs(y[i:] - other) <= tol)
    if end.size == 0:
        return (float(t[i]), math.nan, math.nan)
    j = i + int(end[0])
    return (float(t[i]), round(float(t[j] - t[i]), 6), float(x[j] - x[i]))


def sumo_driver_status(rows: list[tuple], home: int) -> tuple[str, str]:
    lanes = [r[4] for r in rows]
    if not lanes or all(lane == home for lane in lanes):
        return "no_change", "SUMO's model did not change lane"
    if lanes[-1] == home:
        return "completed", "SUMO's model changed lane and returned"
    return "changed", "SUMO's model changed lane and did not return"


def trace_gaps(
    ego: VehicleState, neighbours: tuple[VehicleState, ...], lane: int, sensing_range: float
) -> tuple[float, float, float]:
    """Bumper-to-bumper gaps to the lead in the ego's lane and to the lead and lag of the other
    lane, as the planner sees them (:func:`lcplanner.neighbours.lane_neighbours`); NaN where
    there is none within range. A vehicle alongside is neither lead nor lag, but one of the
    ego's lane that the ego's front has run into makes the lead gap 0."""
    other = 1 - lane if N_LANES == 2 else lane + 1
    # lane_neighbours keeps the snapshot's split: the planner's and these calls share one
    own = lane_neighbours(ego, neighbours, lane, sensing_range)
    near = lane_neighbours(ego, neighbours, other, sensing_range)
    lead, t_lead, t_lag = own.lead_gap, near.lead_gap, near.lag_gap
    if any(v.x > ego.x for v in own.alongside):
        # a vehicle of the ego's lane whose front is ahead of the ego's and whose rear is not:
        # the ego's front is in it (a contact), not behind the next lead ahead
        lead = 0.0
    return (
        lead if math.isfinite(lead) else math.nan,
        t_lead if math.isfinite(t_lead) else math.nan,
        t_lag if math.isfinite(t_lag) else math.nan,
    )
