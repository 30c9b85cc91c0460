"""The order study's scan (README, "What the higher orders buy"): where the quintic's end position d
and the sextic's a6 change one lane change's outcome against the quartic.

Run by hand (pure planner, no SUMO; about a minute)::

    python bench/order_scan.py            # prints the README's table (markdown)

One change (``planner.behaviour = "change"``) from 27.78 m/s towards v_t = 36.11 m/s, the ego's
front at x = 0 in the right lane, with one other vehicle (5 m long, driving straight at constant
speed): B ahead in the ego's lane, a lead ahead in the target lane, or a lag behind in the target
lane; each at 20, 21, ..., 39 m/s and 5, 10, ..., 115 m away bumper to bumper (460
configurations per kind of vehicle). The planner is asked once (``lcplanner.behaviour.plan`` at
t = 0), with ``lon_order`` 4, 5 and 6 and the lateral order 5, in ``mode`` paper and min_time.
Each configuration of the quintic and of the sextic is counted in one column against the quartic's:

- *changes where the quartic cannot*: it starts a change, the quartic none;
- *refused*: the quartic starts a change, it none;
- *higher end speed*: both change, its x'(T) is higher (by more than 1 mm/s);
- *shorter T*: both change at the same end speed, its T is shorter (by more than 1 ms);
- *same T and end speed*: both change, neither differs by more than that;
- *other*: both change, at a lower end speed or a longer T;
- *no change (both)*.
"""

from __future__ import annotations

import collections
import dataclasses

from lcplanner.behaviour import plan
from lcplanner.observation import EgoState, Observation, PlannerState, Road, VehicleState
from lcplanner.params import PlannerParams

ROAD = Road()
VI, VT = 27.778, 36.111
LENGTH, WIDTH = 5.0, 1.8
SPEEDS = tuple(float(v) for v in range(20, 40))  # [m/s]
GAPS = tuple(float(d) for d in range(5, 120, 5))  # [m] bumper to bumper
KINDS = ("B ahead", "target-lane lead", "target-lane lag")
COLUMNS = ("changes where the quartic cannot", "refused", "higher end speed", "shorter T",
           "same T and end speed", "other", "no change (both)")  # fmt: skip
SPEED_TOL, TIME_TOL = 1e-3, 1e-3


def other_vehicle(kind: str, speed: float, gap: float) -> VehicleState:
    """The one other vehicle (its front bumper's x; the ego's front is at 0)."""
    if kind == "B ahead":
        return VehicleState("B", gap + LENGTH, ROAD.center(0), speed, 0.0, LENGTH, WIDTH, 0)
    if kind == "target-lane lead":
        return VehicleState("T", gap + LENGTH, ROAD.center(1), speed, 0.0, LENGTH, WIDTH, 1)
    return VehicleState("G", -LENGTH - gap, ROAD.center(1), speed, 0.0, LENGTH, WIDTH, 1)


def outcome(car: VehicleState, lon_order: int, mode: str) -> tuple[float, float] | None:
    """``(T, x'(T))`` of the change the planner starts, or None."""
    ego = EgoState(0.0, ROAD.center(0), VI, 0.0, 0.0, 0.0, 0.0, LENGTH, WIDTH, 0)
    params = dataclasses.replace(PlannerParams(), lon_order=lon_order, lat_order=5,
                                 mode=mode, behaviour="change")  # fmt: skip
    obs = Observation(0.0, ego, (car,), ROAD, VT, 0)
    m = plan(obs, PlannerState(), params).state.manoeuvre
    if m is None:
        return None
    T = m.trajectory.duration
    return T, float(m.trajectory.lon(T, deriv=1))


def column(base: tuple[float, float] | None, other: tuple[float, float] | None) -> str:
    if base is None:
        return COLUMNS[6] if other is None else COLUMNS[0]
    if other is None:
        return COLUMNS[1]
    (t0, v0), (t1, v1) = base, other
    if v1 > v0 + SPEED_TOL:
        return COLUMNS[2]
    if v1 < v0 - SPEED_TOL:
        return COLUMNS[5]
    if t1 < t0 - TIME_TOL:
        return COLUMNS[3]
    if t1 > t0 + TIME_TOL:
        return COLUMNS[5]
    return COLUMNS[4]


def scan() -> dict[tuple[str, str, str], collections.Counter]:
    """Counts per (kind of vehicle, mode, order name) and column."""
    out: dict[tuple[str, str, str], collections.Counter] = {}
    for mode in ("paper", "min_time"):
        for kind in KINDS:
            counts = {"quintic": collections.Counter(), "sextic": collections.Counter()}
            for v in SPEEDS:
                for d in GAPS:
                    car = other_vehicle(kind, v, d)
                    base = outcome(car, 4, mode)
                    counts["quintic"][column(base, outcome(car, 5, mode))] += 1
                    counts["sextic"][column(base, outcome(car, 6, mode))] += 1
            for order, c in counts.items():
                out[(kind, mode, order)] = c
    return out


def main() -> None:
    result = scan()
    print("| vehicle | mode | order | " + " | ".join(COLUMNS) + " |")
    print("| --- | --- | --- | " + " | ".join("---:" for _ in COLUMNS) + " |")
    for (kind, mode, order), c in result.items():
        cells = " | ".join(str(c[col]) for col in COLUMNS)
        print(f"| {kind} | {mode} | {order} | {cells} |")


if __name__ == "__main__":
    main()
