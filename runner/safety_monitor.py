"""The project's own safety measurement of a run, every step: gaps, time to collision, overlaps.

SUMO's collision check misses a vehicle moved with ``moveToXY`` while it straddles the lane line
(it belongs to one lane only; see docs/sumo-probes.md), so every step the ego's footprint, an
oriented rectangle from its position, heading, length and width, is tested against every nearby
vehicle's with the separating axis theorem. SUMO's own collision records are merged in.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable

import numpy as np

from lcplanner.geometry import sat_separation, vehicle_center
from lcplanner.observation import VehicleState


@dataclasses.dataclass(frozen=True, slots=True)
class CollisionEvent:
    """The first step at which the ego and another vehicle were in contact."""

    time: float  # [s] since the start of the run
    other: str
    overlap_m: float  # [m] penetration along the best separating axis (own check), or 0
    by_sumo: bool  # SUMO reported it
    by_geometry: bool  # the project's overlap check found it


class SafetyMonitor:
    """Accumulates the minimum gap and time to collision of the ego and its collisions.

    The gap and the TTC are measured to vehicles *in the ego's path*: those whose lateral extent
    overlaps the lateral extent of the ego's footprint (so both lanes count while the ego
    straddles the line), bumper to bumper along the road.
    """

    def __init__(self, ego_id: str) -> None:
        self.ego_id = ego_id
        self.min_gap = math.nan  # [m]
        self.min_ttc = math.nan  # [s]
        self.events: dict[str, CollisionEvent] = {}

    @property
    def collided(self) -> bool:
        """Whether any collision was seen."""
        return bool(self.events)

    @property
    def collision_count(self) -> int:
        """Number of vehicles the ego touched."""
        return len(self.events)

    def describe(self) -> str:
        """One line about the first collision."""
        if not self.events:
            return ""
        e = min(self.events.values(), key=lambda ev: ev.time)
        found = []
        if e.by_geometry:
            found.append(f"own overlap check ({e.overlap_m:.2f} m)")
        if e.by_sumo:
            found.append("SUMO")
        missed = "" if e.by_sumo else "; SUMO did not report it"
        return (
            f"collision with {e.other} at t = {e.time:.2f} s, found by {' and '.join(found)}"
            f"{missed}"
        )

    def update(
        self,
        time: float,
        ego: VehicleState,
        neighbours: Iterable[VehicleState],
        sumo_collisions: Iterable[tuple[str, str]] = (),
    ) -> None:
        """Take one step's states (after the step) into account."""
        ch, sh = math.cos(ego.heading), math.sin(ego.heading)
        hl, hw = 0.5 * ego.length, 0.5 * ego.width
        cx, cy = ego.x - hl * ch, ego.y - hl * sh
        ext_y = hl * abs(sh) + hw * abs(ch)  # half of the footprint's lateral extent
        ext_x = hl * abs(ch) + hw * abs(sh)
        ego_lo, ego_hi = cy - ext_y, cy + ext_y
        ego_front, ego_rear = cx + ext_x, cx - ext_x
        v_ego = ego.speed * ch
        near: list[VehicleState] = []
        r_ego = math.hypot(hl, hw)
        min_gap, min_ttc = self.min_gap, self.min_ttc
        for n in neighbours:
            nx, ny, nl, nw, nh = n.x, n.y, n.length, n.width, n.heading
            # the separating-axis test only where the circumscribed circles meet
            if nh == 0.0:
                ncx, ncy = nx - 0.5 * nl, ny
            else:
                ncx, ncy = nx - 0.5 * nl * math.cos(nh), ny - 0.5 * nl * math.sin(nh)
            reach = r_ego + 0.5 * math.hypot(nl, nw)
            if (ncx - cx) ** 2 + (ncy - cy) ** 2 < reach * reach and n.id != self.ego_id:
                near.append(n)
            if not (ny + 0.5 * nw > ego_lo and ny - 0.5 * nw < ego_hi) or n.id == self.ego_id:
                continue  # not in the ego's path: the lateral extents do not overlap
            if ncx >= cx:  # ahead
                gap = (nx - nl) - ego_front
                closing = v_ego - n.speed
            else:
                gap = ego_rear - nx
                closing = n.speed - v_ego
            if gap < 0.0:
                continue  # alongside or in contact: the overlap check below handles it
            if not gap >= min_gap:
                min_gap = gap
            if closing > 1e-9 and not gap / closing >= min_ttc:
                min_ttc = gap / closing
        self.min_gap, self.min_ttc = min_gap, min_ttc
        if near:
            sep = sat_separation(
                (cx, cy), ego.heading, ego.length, ego.width,
                vehicle_center([n.x for n in near], [n.y for n in near],
                               [n.heading for n in near], [n.length for n in near]),
                np.array([n.heading for n in near]), np.array([n.length for n in near]),
                np.array([n.width for n in near]),
            )  # fmt: skip
            for n, s in zip(near, np.atleast_1d(sep), strict=True):
                if s < 0.0:
                    self._hit(time, n.id, -float(s), geometry=True)
        for a, b in sumo_collisions:
            if self.ego_id in (a, b):
                self._hit(time, b if a == self.ego_id else a, 0.0, sumo=True)

    def _hit(
        self, time: float, other: str, depth: float, *, geometry: bool = False, sumo: bool = False
    ) -> None:
        old = self.events.get(other)
        if old is None:
            self.events[other] = CollisionEvent(time, other, depth, sumo, geometry)
        else:
            self.events[other] = dataclasses.replace(
                old, by_sumo=old.by_sumo or sumo, by_geometry=old.by_geometry or geometry,
                overlap_m=max(old.overlap_m, depth),
            )  # fmt: skip
