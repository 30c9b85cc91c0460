"""The project's own safety measurement of a run, every step: gaps, time to collision, overlaps.

SUMO's collision check misses a vehicle moved with ``moveToXY`` while it straddles the lane line
(it belongs to one lane only; see docs/sumo-probes.md), so every step the ego's footprint, an
oriented rectangle from its position, heading, length and width, is tested against every nearby
vehicle's with the separating axis theorem. It is the run's collision check: SUMO's own is off
by default (it is half of SUMO's step and finds nothing this one does not); where SUMO's check
is on (``run_variant(sc, Variant(collision_check=True))``) its records are merged in.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable

import numpy as np

from lcplanner.geometry import sat_separation, vehicle_center
from lcplanner.neighbours import LaneNeighbours, along_road
from lcplanner.observation import VehicleState


@dataclasses.dataclass(frozen=True, slots=True)
class CollisionEvent:
    """The first step at which the ego and another vehicle were in contact."""

    time: float  # [s] since the start of the run
    other: str
    overlap_m: float  # [m] penetration along the best separating axis (own check), or 0
    by_sumo: bool  # SUMO reported it
    by_geometry: bool  # the project's overlap check found it
    kind: str = ""  # 'ego_front', 'ego_rear' or 'side' (see contact_kind)


#: [m] a gap along one axis above this is a gap whatever the rounding of the separating-axis
#: test, which computes it again with NumPy's cos and sin (a few ulps of the road's metres)
_APART = 1e-6

#: collision kinds of the summary's ``collision_kind`` (shared/CONTRACT.md)
COLLISION_KINDS = ("ego_front", "ego_rear", "side")


def _axis_gaps(ego: VehicleState, other: VehicleState) -> tuple[float, float, float]:
    """Gaps [m] between the two bodies along the ego's own axes (< 0: the projections overlap)
    and the other's centre ahead of the ego's centre along the ego's heading [m].

    Both footprints are projected on the ego's longitudinal axis u and lateral axis n: the
    ego's on [-L/2, L/2] and [-W/2, W/2], the other's from its four corners.
    """
    ch, sh = math.cos(ego.heading), math.sin(ego.heading)
    ecx, ecy = ego.x - 0.5 * ego.length * ch, ego.y - 0.5 * ego.length * sh
    oh = other.heading
    oc, os_ = math.cos(oh), math.sin(oh)
    ocx, ocy = other.x - 0.5 * other.length * oc, other.y - 0.5 * other.length * os_
    dx, dy = ocx - ecx, ocy - ecy
    du = dx * ch + dy * sh  # the other's centre in the ego's frame
    dn = -dx * sh + dy * ch
    rel = oh - ego.heading
    cr, sr = abs(math.cos(rel)), abs(math.sin(rel))
    hl, hw = 0.5 * other.length, 0.5 * other.width
    half_u = hl * cr + hw * sr  # half extent of the other's projection on u
    half_n = hl * sr + hw * cr
    gap_u = abs(du) - half_u - 0.5 * ego.length
    gap_n = abs(dn) - half_n - 0.5 * ego.width
    return gap_u, gap_n, du


def contact_kind(
    ego: VehicleState,
    other: VehicleState,
    ego_before: VehicleState | None = None,
    other_before: VehicleState | None = None,
) -> str:
    """Which parts of the two bodies touch at a first contact: ``'ego_front'`` (the ego's front
    runs into the other), ``'ego_rear'`` (the other strikes the ego's rear) or ``'side'``.

    Two rectangles touch once their projections overlap on both of the ego's axes; the contact
    is through the faces of the axis whose projections came to overlap *last*. That axis is
    found from the states one step ``before`` the contact (its gap then was positive and closed
    latest, the gaps taken to close linearly over the step); without them, it is the axis of the
    smaller overlap now. Along the ego's length axis the contact is the ego's front if the other
    is ahead of it, else its rear; along the width axis it is a side contact.
    """
    gap_u, gap_n, du = _axis_gaps(ego, other)
    if ego_before is not None and other_before is not None:
        pu, pn, _ = _axis_gaps(ego_before, other_before)

        def entered(before: float, now: float) -> float:
            # fraction of the step at which this axis's projections began to overlap
            if before < 0.0:
                return -math.inf  # they overlapped already before the step
            return before / max(before - now, 1e-12)

        fu, fn = entered(pu, gap_u), entered(pn, gap_n)
        # a tie (both overlapped before: rotated bodies the separating axes kept apart)
        # falls back to the smaller penetration now
        longitudinal = fu > fn if fu != fn else gap_u >= gap_n
    else:
        longitudinal = gap_u >= gap_n  # the smaller penetration is the face just crossed
    if not longitudinal:
        return "side"
    return "ego_front" if du > 0.0 else "ego_rear"


class SafetyMonitor:
    """Accumulates the minimum gap and time to collision of the ego and its collisions.

    The gap and the TTC are measured to the lead and the lag *in the ego's path*: the vehicles
    whose lateral extent overlaps the lateral extent of the ego's footprint (so both lanes count
    while the ego straddles the line), split by bumpers along the road as the planner splits a
    lane (:func:`lcplanner.neighbours.along_road`), the ego's bumpers being its footprint's
    extent along the road. Where the planner asks about a lane (a lane index, its sensing
    range), the monitor asks about the space the ego's body sweeps: a car straddling the line
    beside a neighbour is in that neighbour's path, whatever lane its centre is in.
    """

    def __init__(self, ego_id: str, sumo_checks: bool = False) -> None:
        self.ego_id = ego_id
        #: whether SUMO's collision check ran (its records are given to :meth:`update`)
        self.sumo_checks = sumo_checks
        self.min_gap = math.nan  # [m]
        self.min_ttc = math.nan  # [s]
        self.events: dict[str, CollisionEvent] = {}
        #: the lead and lag in the ego's path at the last update (gaps bumper to bumper)
        self.path: LaneNeighbours | None = None
        # the previous step's states (for the kind of a first contact)
        self._before_ego: VehicleState | None = None
        self._before_list: tuple[VehicleState, ...] = ()

    @property
    def collided(self) -> bool:
        """Whether any collision was seen."""
        return bool(self.events)

    @property
    def collision_count(self) -> int:
        """Number of vehicles the ego touched."""
        return len(self.events)

    @property
    def first(self) -> CollisionEvent | None:
        """The earliest collision (``None`` if none)."""
        return min(self.events.values(), key=lambda ev: ev.time, default=None)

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
        missed = "; SUMO did not report it" if self.sumo_checks and not e.by_sumo else ""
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
        neighbours = tuple(neighbours)
        ch, sh = math.cos(ego.heading), math.sin(ego.heading)
        hl, hw = 0.5 * ego.length, 0.5 * ego.width
        cx, cy = ego.x - hl * ch, ego.y - hl * sh
        ext_y = hl * abs(sh) + hw * abs(ch)  # half of the footprint's lateral extent
        ext_x = hl * abs(ch) + hw * abs(sh)
        ego_lo, ego_hi = cy - ext_y, cy + ext_y
        ego_front, ego_rear = cx + ext_x, cx - ext_x
        v_ego = ego.speed * ch
        near: list[VehicleState] = []  # not apart for sure: for the separating-axis test
        in_path: list[VehicleState] = []
        r_ego = math.hypot(hl, hw)
        ego_id = self.ego_id
        for n in neighbours:
            if n.id == ego_id:
                continue
            nx, ny, nl, nw = n.x, n.y, n.length, n.width
            half = 0.5 * nw
            if ny + half > ego_lo and ny - half < ego_hi:
                in_path.append(n)  # the lateral extents overlap
            # a vehicle whose front is farther along x than r_ego + nl + nw is beyond the
            # circumscribed circles for sure (its centre is within nl / 2 of its front, its
            # circle's radius below (nl + nw) / 2)
            if abs(nx - cx) > r_ego + nl + nw:
                continue
            # the separating-axis test's gaps along the ego's own two axes, in plain floats:
            # where either is positive (beyond the rounding of a few ulps) the rectangles are
            # apart, and the test's largest gap is positive too (the common case: a car
            # alongside in the other lane, or ahead in this one)
            nh = n.heading
            if nh == 0.0:
                nc, ns = 1.0, 0.0
            else:
                nc, ns = math.cos(nh), math.sin(nh)
            dx, dy = nx - 0.5 * nl * nc - cx, ny - 0.5 * nl * ns - cy
            cos_rel, sin_rel = abs(ch * nc + sh * ns), abs(ch * ns - sh * nc)
            gap_u = abs(dx * ch + dy * sh) - hl - 0.5 * (nl * cos_rel + nw * sin_rel)
            gap_n = abs(dy * ch - dx * sh) - hw - 0.5 * (nl * sin_rel + nw * cos_rel)
            if gap_u > _APART or gap_n > _APART:
                continue
            near.append(n)
        # the planner's split by bumpers (lcplanner.neighbours), over the ego's path; a vehicle
        # alongside or in contact has no gap: the overlap check below handles it
        self.path = path = along_road(ego_front, ego_rear, in_path)
        measured = []  # (gap [m], closing speed [m/s])
        if path.lead is not None:
            measured.append((path.lead_gap, v_ego - path.lead.speed))
        if path.lag is not None:
            measured.append((path.lag_gap, path.lag.speed - v_ego))
        min_gap, min_ttc = self.min_gap, self.min_ttc
        for gap, closing in measured:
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
                if s < 0.0 and n.id not in self.events:
                    self._hit(time, n.id, -float(s), geometry=True, kind=self._kind(ego, n))
                elif s < 0.0:
                    self._hit(time, n.id, -float(s), geometry=True)
        for a, b in sumo_collisions:
            if self.ego_id in (a, b):
                other = b if a == self.ego_id else a
                state = next((n for n in neighbours if n.id == other), None)
                if state is not None:
                    # the kind comes from the geometry, as for the own check's contacts: SUMO
                    # places the moveToXY ego in one lane and checks along it only, so its
                    # collider and victim say nothing of a contact through the side
                    kind = self._kind(ego, state)
                else:  # not seen: SUMO's collisions are within one lane, the collider follows
                    kind = "ego_front" if a == self.ego_id else "ego_rear"
                self._hit(time, other, 0.0, sumo=True, kind=kind)
        self._before_ego, self._before_list = ego, neighbours

    def _kind(self, ego: VehicleState, other: VehicleState) -> str:
        before = next((n for n in self._before_list if n.id == other.id), None)
        return contact_kind(ego, other, self._before_ego, before)

    def _hit(
        self,
        time: float,
        other: str,
        depth: float,
        *,
        geometry: bool = False,
        sumo: bool = False,
        kind: str = "",
    ) -> None:
        old = self.events.get(other)
        if old is None:
            self.events[other] = CollisionEvent(time, other, depth, sumo, geometry, kind)
        else:
            self.events[other] = dataclasses.replace(
                old, by_sumo=old.by_sumo or sumo, by_geometry=old.by_geometry or geometry,
                overlap_m=max(old.overlap_m, depth),
            )  # fmt: skip
