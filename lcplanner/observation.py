"""What the planner sees at one instant, and what it decides: frozen snapshots in, a value out.

Road frame: x along the road [m], y to the left [m], lanes numbered from the right (0) with
centres at :meth:`Road.center`. A vehicle's ``x`` is its front bumper; ``rear`` is ``x - length``.
"""

from __future__ import annotations

import dataclasses
import enum
import math

import numpy as np

from .trajectory import LaneChangeTrajectory, TrajectorySamples


@dataclasses.dataclass(frozen=True, slots=True)
class Road:
    """A straight road of parallel lanes."""

    lane_width: float = 3.6  # [m]
    n_lanes: int = 2
    right_center: float = -1.8  # [m] y of the centre of lane 0

    def center(self, lane: int) -> float:
        """[m] y of the centre of ``lane``."""
        return self.right_center + lane * self.lane_width

    def lane_at(self, y: float) -> int:
        """The lane whose centre is nearest to ``y``, clipped to the road."""
        lane = int(round((y - self.right_center) / self.lane_width))
        return min(max(lane, 0), self.n_lanes - 1)


@dataclasses.dataclass(frozen=True, slots=True)
class VehicleState:
    """One vehicle at one instant."""

    id: str
    x: float  # [m] front bumper, along the road
    y: float  # [m] lateral position of the vehicle's centre line
    speed: float  # [m/s]
    acc: float  # [m/s^2] longitudinal acceleration
    length: float  # [m]
    width: float  # [m]
    lane: int  # lane index of the vehicle's centre, 0 = right
    heading: float = 0.0  # [rad] counter-clockwise from the road's +x axis

    @property
    def rear(self) -> float:
        """[m] x of the rear bumper (heading taken as along the road)."""
        return self.x - self.length


@dataclasses.dataclass(frozen=True, slots=True)
class EgoState:
    """The ego at one instant, with the lateral state a replanned trajectory must start from."""

    x: float  # [m] front bumper
    y: float  # [m] centre line
    speed: float  # [m/s] longitudinal speed x'
    acc: float  # [m/s^2] x''
    lat_speed: float  # [m/s] y'
    lat_acc: float  # [m/s^2] y''
    lat_jerk: float  # [m/s^3] y'''
    length: float  # [m]
    width: float  # [m]
    lane: int  # lane of the ego's centre

    @property
    def rear(self) -> float:
        """[m] x of the rear bumper."""
        return self.x - self.length


@dataclasses.dataclass(frozen=True, slots=True)
class Observation:
    """Everything the behaviour planner may use at time ``time``."""

    time: float  # [s] simulation time
    ego: EgoState
    neighbours: tuple[VehicleState, ...]  # every vehicle within sensing range, any lane
    road: Road = Road()
    target_speed: float = 36.111  # [m/s] v_t, the speed the ego wants to drive
    home_lane: int = 0  # the lane the ego started in and returns to

    def leader(self, lane: int) -> VehicleState | None:
        """Nearest vehicle in ``lane`` whose rear is ahead of the ego's front."""
        ahead = [v for v in self.neighbours if v.lane == lane and v.rear >= self.ego.x]
        return min(ahead, key=lambda v: v.rear, default=None)

    def follower(self, lane: int) -> VehicleState | None:
        """Nearest vehicle in ``lane`` whose front is behind the ego's rear."""
        behind = [v for v in self.neighbours if v.lane == lane and v.x <= self.ego.rear]
        return max(behind, key=lambda v: v.x, default=None)

    def alongside(self, lane: int) -> tuple[VehicleState, ...]:
        """Vehicles in ``lane`` overlapping the ego longitudinally."""
        return tuple(
            v
            for v in self.neighbours
            if v.lane == lane and v.rear < self.ego.x and v.x > self.ego.rear
        )


class Phase(enum.Enum):
    """The behaviour planner's states (trace column ``phase``)."""

    KEEP_LANE = "keep_lane"  # following in the home lane, looking for a gap
    CHANGE = "change"  # phase 1: changing into the passing lane
    PASS = "pass"  # phase 2: driving straight in the passing lane past B
    CHANGE_BACK = "change_back"  # phase 3: returning to the home lane
    ABORT = "abort"  # a change given up: back to the lane it left
    DONE = "done"  # overtake completed, back in the home lane


@dataclasses.dataclass(frozen=True, slots=True)
class Manoeuvre:
    """A trajectory anchored in the world: started at ``t0`` from ``(x0, y0)``.

    The trajectory's own x(t) and y(t) are displacements from that start.
    """

    trajectory: LaneChangeTrajectory
    t0: float  # [s] simulation time of the start
    x0: float  # [m] front bumper x at the start
    y0: float  # [m] centre-line y at the start
    from_lane: int
    to_lane: int
    fallback: str = ""  # how T was chosen when eq. 9 was not used ('' when it was)
    # derived samples a planner keeps with the manoeuvre (it is fixed once made, and re-checked
    # every step of its life); not part of its value
    memo: dict = dataclasses.field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def t_end(self) -> float:
        """[s] simulation time at which the manoeuvre ends."""
        return self.t0 + self.trajectory.duration

    def state_at(self, time: float) -> tuple[float, ...]:
        """World-frame ``(x, y, vx, vy, ax, ay, jx, jy)`` at one simulation time (>= t0)."""
        x, y, *rest = self.trajectory.state_at(time - self.t0)
        return (x + self.x0, y + self.y0, *rest)

    def at(self, time: float | np.ndarray) -> TrajectorySamples:
        """World-frame kinematics at simulation time(s) ``time`` (>= t0)."""
        s = self.trajectory.evaluate(np.asarray(time, dtype=float) - self.t0)
        return dataclasses.replace(s, t=s.t + self.t0, x=s.x + self.x0, y=s.y + self.y0)


@dataclasses.dataclass(frozen=True, slots=True)
class PlannerState:
    """What the planner remembers between steps (returned in every :class:`Plan`)."""

    phase: Phase = Phase.KEEP_LANE
    manoeuvre: Manoeuvre | None = None
    changes: int = 0  # lane changes started
    aborts: int = 0
    completed: int = 0  # lane changes completed (the change out and the change back count one each)
    overtaken: str = ""  # id of B, the vehicle the current overtake passes ('' before the first)
    hold_until: float = -math.inf  # [s] no new trajectory is built before this time
    last_refusal: str = ""  # why the latest step that could have started a change did not
    last_abort: str = ""  # why the latest abort was decided
    infeasible: bool = False  # the latest search found no trajectory meeting the limits at all


@dataclasses.dataclass(frozen=True, slots=True)
class Plan:
    """The planner's answer for one step.

    ``state.manoeuvre`` is the trajectory to follow now (``None``: drive by car-following in the
    current lane); ``reason`` says in words why this decision was taken (for the trace and for a
    run's ``message``). ``emergency`` is True while the command of this step is emergency
    braking: harder than ``a_min`` allows (down to ``a_emergency``), decided because nothing
    within ``a_min`` avoids contact. Consecutive emergency steps are one episode (the summary's
    ``emergency_brakes`` counts episodes from this flag, never from the text).
    """

    state: PlannerState
    reason: str = ""
    emergency: bool = False
