"""SUMO's readings as the planner's values: pure conversions, no SUMO.

:class:`runner.sim.sumo_adapter.SumoAdapter` reads each vehicle's position, speed,
acceleration, angle and lane index from SUMO, as one tuple (:data:`Reading`); this module turns
such tuples into ``lcplanner.observation.VehicleState`` values (checked in
``tests/runner/test_sumo_adapter.py`` and ``docs/sumo-probes.md``):

- ``x, y`` is SUMO's vehicle position, the centre of the **front bumper**; the rear bumper
  centre is ``length`` behind it along the heading (:func:`rear_point`).
- ``heading`` is the direction of travel in radians from +x, counterclockwise (to the left is
  positive); SUMO's own angle is navigational degrees (0 = north, clockwise).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Iterable
from typing import Any

from lcplanner.observation import VehicleState, builder

#: one vehicle's reading: ``((x, y) [m] of the front bumper centre, speed [m/s], acceleration
#: [m/s^2], SUMO's angle [deg, navigational: 0 = north, clockwise], lane index)``
Reading = tuple[tuple[float, float], float, float, float, int]

LAT_SPEED_MAX = 4.0  # [m/s] faster sideways is a jump (SUMO's lane changes move at 1.2 m/s)
_DEG = math.pi / 180.0
_new_state = builder(VehicleState)  # some ten a step: the fast constructor
_X = operator.attrgetter("x")


def rear_point(state: VehicleState) -> tuple[float, float]:
    """[m] ``(x, y)`` of the rear bumper centre, ``length`` behind the front along the heading."""
    return (
        state.x - state.length * math.cos(state.heading),
        state.y - state.length * math.sin(state.heading),
    )


def state_of(veh_id: str, reading: Reading, size: tuple[float, float]) -> VehicleState:
    """The state of a vehicle from its reading and its ``(length, width)`` [m], without a
    lateral speed."""
    (x, y), speed, acc, angle, lane = reading
    return _new_state(veh_id, x, y, speed, acc, size[0], size[1], lane, (90.0 - angle) * _DEG)


def sumo_angle(heading: float) -> float:
    """[deg] SUMO's angle (navigational: 0 = north, clockwise) of the ``heading`` [rad]."""
    return 90.0 - math.degrees(heading)


def min_ttc(text: str) -> float:
    """[s] an SSM device's ``minTTC`` parameter as a number: ``math.inf`` for SUMO's ``""``
    before the first conflict."""
    try:
        return float(text)
    except ValueError:
        return math.inf


class ContextStates:
    """The states of the vehicles around an ego (SUMO's context subscription), step after step.

    The lateral speed of each comes from its y at the last two step times, one step apart (a
    ``--lanechange.duration`` change moves a car sideways at 1.2 m/s; its angle shows only part
    of that). SUMO's own VAR_SPEED_LAT reports the same speed: reading it would be simpler, but
    rounds differently, so it would change results.
    """

    def __init__(self) -> None:
        # (time [s], y [m] by id) at the last two step times
        self._y_now: tuple[float, dict[str, float]] = (math.nan, {})
        self._y_before: tuple[float, dict[str, float]] = (math.nan, {})

    def states(
        self,
        now: float,
        ego_id: str,
        readings: Iterable[tuple[str, Reading]],
        sizes: dict[str, tuple[float, float]],
        size_of: Callable[[str], tuple[float, float]],
    ) -> tuple[VehicleState | None, tuple[VehicleState, ...]]:
        """The ego's state (None if it is not on a lane) and the others' sorted by x, from the
        readings at time ``now`` [s]; a vehicle's size is ``sizes[id]``, else ``size_of(id)``.
        """
        if now != self._y_now[0]:
            self._y_before, self._y_now = self._y_now, (now, {})
        t_before, y_before = self._y_before
        y_now = self._y_now[1]
        dt = now - t_before  # NaN before the second step: no lateral speed yet
        moved = dt > 0.0
        new = _new_state
        ego = None
        found: list[Any] = []
        for vid, ((x, y), speed, acc, angle, lane) in readings:
            y_now[vid] = y
            lat = 0.0
            if moved:
                y0 = y_before.get(vid)
                if y0 is not None:
                    lat = (y - y0) / dt
                    if not -LAT_SPEED_MAX <= lat <= LAT_SPEED_MAX:
                        lat = 0.0  # a jump (insertion, a moved vehicle), not a lane change
            length, width = sizes.get(vid) or size_of(vid)
            # as state_of, inline: some ten a step
            state = new(vid, x, y, speed, acc, length, width, lane, (90.0 - angle) * _DEG, lat)
            if vid == ego_id:
                ego = state if lane >= 0 else None
            else:
                found.append(state)
        found.sort(key=_X)
        return ego, tuple(found)
