"""What the planner sees at one instant, and what it decides: frozen snapshots in, a value out.

Road frame: x along the road [m], y to the left [m], lanes numbered from the right (0) with
centres at :meth:`Road.center`. A vehicle's ``x`` is its front bumper; ``rear`` is ``x - length``.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import operator
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from .command import LonCommand
from .params import COMFORT_LIMITS, Limits
from .trajectory import LaneChangeTrajectory, TrajectorySamples

_T = TypeVar("_T")
FloatArray = NDArray[np.float64]


def builder(cls: type[_T]) -> Callable[..., _T]:
    """A constructor of the frozen slots dataclass ``cls`` for the per-step paths, about three
    times as fast as ``cls(...)``; the same arguments (defaults, keywords), an equal instance.

    A frozen dataclass's ``__init__`` sets every field through ``object.__setattr__`` (past its
    own ``__setattr__``, which refuses), a slow call per field. The builder is a plain slots
    twin of ``cls``, a mutable dataclass with the same fields, whose ``__init__`` assigns them
    directly and then (its ``__post_init__``) makes the instance a ``cls`` (CPython allows the
    ``__class__`` assignment: the twin has the same slots). Not for a class with
    ``__post_init__`` or ``init=False`` fields.
    """
    fields = dataclasses.fields(cls)  # type: ignore[arg-type]
    names = tuple(f.name for f in fields)
    if getattr(cls, "__slots__", None) != names or hasattr(cls, "__post_init__"):
        raise TypeError(f"{cls.__name__}: a frozen slots dataclass without __post_init__ needed")
    spec = []
    for f in fields:
        if not f.init:
            raise TypeError(f"{cls.__name__}.{f.name}: init=False fields are not supported")
        kept = dataclasses.field(default=f.default, default_factory=f.default_factory)
        spec.append((f.name, Any, kept))

    def become(obj: Any) -> None:
        obj.__class__ = cls

    twin = dataclasses.make_dataclass(
        f"_{cls.__name__}Init", spec, slots=True, eq=False, namespace={"__post_init__": become}
    )
    return twin  # calling it returns a cls


def replacer(cls: type[_T]) -> Callable[..., _T]:
    """``dataclasses.replace`` for instances of ``cls`` (:func:`builder`'s kind of class), about
    three times as fast: ``replace(obj, **changes)``."""
    build = builder(cls)
    values = operator.attrgetter(*(f.name for f in dataclasses.fields(cls)))  # type: ignore[arg-type]

    def replace(obj: _T, /, **changes: Any) -> _T:
        new = build(*values(obj))
        for name, value in changes.items():
            object.__setattr__(new, name, value)
        return new

    return replace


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
    # [m/s] y', positive to the left: a lane change under way (SUMO's reported angle shows
    # little of it: 0.02 rad at 10.7 m/s while the car moved sideways at 1.2 m/s)
    lat_speed: float = 0.0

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


class Phase(enum.Enum):
    """The behaviour planner's states (trace column ``phase``)."""

    KEEP_LANE = "keep_lane"  # following in the home lane, looking for a gap
    CHANGE = "change"  # phase 1: changing into the passing lane
    PASS = "pass"  # phase 2: driving straight in the passing lane past B
    CHANGE_BACK = "change_back"  # phase 3: returning to the home lane
    ABORT = "abort"  # a change given up: back to the lane it left
    DONE = "done"  # overtake completed, back in the home lane


class DecisionKind(enum.Enum):
    """What chose a manoeuvre (:attr:`Decision.kind`).

    Adding a kind is one line here: its value heads the sentence of :meth:`Decision.text`
    (``"value: detail"``) unless :meth:`Decision.text` gives it a sentence of its own.
    """

    EQ9 = "eq9"  # T from eq. 9, d from eq. 10 (the paper)
    FALLBACK = "fallback"  # eq. 9 not used (see Decision.eq9): the shortest feasible T of the grid
    OPTIMAL = "optimal"  # T x a6 minimising the cost J (mode = "optimal")
    ABORT = "abort"  # a replan from the current state back to the lane being left
    REPLAN = "replan"  # the rest of a change replanned to end at a new lead's speed
    SLOW_DOWN = "slow_down"  # the re-check's slow-down: lateral profile kept, x'' >= a_min
    RESUME = "resume"  # a slow-down's rest back up to a higher end speed, clear again
    EMERGENCY = "emergency"  # emergency braking: x'' down to a_emergency (lcplanner.braking)
    MIN_TIME = "min_time"  # the shortest feasible T, the free parameter chosen for it
    RETURN = "return"  # a change back from the current state, the passing lane slower (rule 7)


class Freedom(enum.Enum):
    """How the order's free parameter (the sextic's a6, the quintic's d) was chosen within the
    interval of values meeting every limit (:attr:`Decision.freedom`; lcplanner.freedom)."""

    AS_GIVEN = "as given"  # planner.a6 itself, or eq. 10's d: it meets every limit
    NEAREST_GIVEN = "the given value breaks a limit: the feasible value nearest it"
    MIN_COST = "the minimiser of J"  # optimal mode (J is quadratic in the parameter)
    MINIMAX_FA = "the f_a minimax"  # min_time mode: the smallest peak f_a
    MAX_CLEARANCE = "the largest clearance to the safety areas"  # the preferred value collided


class Eq9Failure(enum.Enum):
    """Why eq. 9 did not give a change's T (:attr:`Decision.eq9` of a FALLBACK)."""

    UNDEFINED = "eq9_undefined"  # no vehicle B ahead
    INFEASIBLE = "eq9_infeasible"  # no physical answer (vt + vi <= 2 vB or Dr <= Ds)
    OUT_OF_RANGE = "eq9_out_of_range"  # its T is outside [t_min, t_max]
    VIOLATES = "eq9_violates"  # its trajectory breaks a limit
    END_GAP = "eq9_end_gap"  # it ends too close to the destination lane's lead or lag
    COLLIDES = "eq9_collides"  # it enters a safety-critical area
    NOT_APPLICABLE = "change back"  # a change back: there is no B to close on


@dataclasses.dataclass(frozen=True, slots=True)
class Decision:
    """How a manoeuvre was chosen, as data (code reads these fields, never :meth:`text`)."""

    kind: DecisionKind = DecisionKind.EQ9
    eq9: Eq9Failure | None = None  # why eq. 9 was not used (FALLBACK)
    relaxed: frozenset[str] = frozenset()  # Limits fields not required (e.g. COMFORT_LIMITS)
    a6: float | None = None  # [m/s^6] the sextic's a6 used; None for other orders
    d: float | None = None  # [m] the distance x(T) of the manoeuvre
    end_speed: float | None = None  # [m/s] the planned speed at the end
    end_speed_lowered: bool = False  # the preferred end speed had no safe candidate
    freedom: Freedom | None = None  # how a6 (sextic) or d (quintic) was chosen; None: order 4
    given: float | None = None  # the value preferred before the limits: planner.a6, eq. 10's d
    feasible: tuple[float, float] | None = None  # the parameter's interval meeting every limit
    detail: str = ""  # words for people completing the kind's sentence (never parsed)
    notes: tuple[str, ...] = ()  # further words for people: what else was tried
    # the limits it was planned to meet where they are not params.limits less ``relaxed`` (a
    # slow-down or emergency braking, lcplanner.braking); None: those
    limits: Limits | None = None

    @property
    def label(self) -> str:
        """A short name: the eq. 9 failure's value for a FALLBACK, else the kind's value."""
        return self.eq9.value if self.eq9 is not None else self.kind.value

    def text(self) -> str:
        """The decision in one line, for people (a trace's ``reason``, the summary's
        ``fallback``)."""
        kind = self.kind
        if kind is DecisionKind.EQ9:
            head = "T from eq. 9, d from eq. 10"
        elif kind is DecisionKind.FALLBACK:
            head = f"{self.label}: {self.detail}; shortest feasible T"
        elif kind is DecisionKind.ABORT:
            head = f"abort: replan from the current state, {self.detail}"
        elif kind is DecisionKind.REPLAN:
            head = (
                f"replan from the current state to end at the new lead's speed "
                f"{self.end_speed:.1f} m/s ({self.detail})"
            )
        elif kind is DecisionKind.MIN_TIME:
            head = f"min_time: shortest feasible T{'; ' + self.detail if self.detail else ''}"
        else:
            head = f"{kind.value}: {self.detail}" if self.detail else kind.value
        parts = [head, *self.notes]
        if self.freedom is not None:
            parts.append(self.freedom_text())
        if self.end_speed_lowered and self.end_speed is not None:
            parts.append(f"end speed {self.end_speed:.1f} m/s")
        if self.relaxed:
            what = (
                "comfort limits"
                if self.relaxed == COMFORT_LIMITS
                else ", ".join(sorted(self.relaxed))
            )
            why = " (to get back sooner)" if kind is DecisionKind.ABORT else ""
            parts.append(f"{what} relaxed{why}")
        return "; ".join(parts)

    def freedom_text(self) -> str:
        """The free parameter, its value, how it was chosen and its feasible interval."""
        sextic = self.a6 is not None
        name = f"a6 = {self.a6:.4g}" if sextic else f"d = {self.d:.1f} m"
        what = self.freedom.value if self.freedom is not None else ""
        if self.freedom is Freedom.NEAREST_GIVEN and self.given is not None:
            given = f"a6 = {self.given:g}" if sextic else f"eq. 10's d = {self.given:.1f} m"
            what = f"the given {given} breaks a limit: the feasible value nearest it"
        if self.feasible is not None:
            lo, hi = self.feasible
            what += (
                f", within [{lo:.4g}, {hi:.4g}]" if sextic else f", within [{lo:.1f}, {hi:.1f}] m"
            )
        return f"{name} ({what})"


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
    decision: Decision = Decision()  # how it was chosen (default: eq. 9, as the paper)

    @property
    def fallback(self) -> str:
        """How T was chosen when eq. 9 was not used (``""`` when it was), in words: the
        summary's ``fallback`` column. Code reads :attr:`decision` instead."""
        if self.decision.kind is DecisionKind.EQ9:
            return ""
        return self.decision.text()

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


@dataclasses.dataclass(frozen=True, slots=True, eq=False)
class Profile:
    """A manoeuvre sampled once at ``t0 + k dt`` and at its end (simulation times).

    Derived from ``manoeuvre`` alone: the planner makes it once per manoeuvre and keeps it in
    ``PlannerState.profile`` for the re-check of every step the manoeuvre is driven. Compared by
    identity (its fields are arrays).
    """

    manoeuvre: Manoeuvre  # the manoeuvre sampled
    dt: float  # [s] the sampling step
    t: FloatArray
    x: FloatArray
    y: FloatArray
    vx: FloatArray
    vy: FloatArray
    # plain floats for the per-step bound (nobody_near): the sample times, and the max and min
    # of vx [m/s] over samples k.. (suffix extremes)
    times: tuple[float, ...]
    vx_max: tuple[float, ...]
    vx_min: tuple[float, ...]
    # the state at the end, as plain floats for the per-step checks: x [m], x' [m/s] (the last
    # samples) and x'' [m/s^2]
    x_end: float
    v_end: float
    a_end: float


@dataclasses.dataclass(frozen=True, slots=True)
class PlannerState:
    """What the planner remembers between steps (returned in every :class:`Plan`)."""

    phase: Phase = Phase.KEEP_LANE
    manoeuvre: Manoeuvre | None = None
    changes: int = 0  # lane changes started
    aborts: int = 0  # manoeuvres abandoned (an abort of an abort counts once)
    # manoeuvre reversals: every abort started, aborts of aborts included (summary column)
    reversals: int = 0
    reversed_at: float = -math.inf  # [s] when the latest abort started
    completed: int = 0  # lane changes completed (the change out and the change back count one each)
    given_up: int = 0  # overtakes given up: back in the home lane behind B (rule 7)
    overtaken: str = ""  # id of B, the vehicle the current overtake passes ('' before the first)
    hold_until: float = -math.inf  # [s] no new trajectory is built before this time
    last_refusal: str = ""  # why the latest step that could have started a change did not
    last_abort: str = ""  # why the latest abort was decided
    infeasible: bool = False  # the latest search found no trajectory meeting the limits at all
    resume_at: float = -math.inf  # [s] next try to take back the speed a slow-down gave up
    # the re-check's samples of ``manoeuvre``: derived from it, made once when it is chosen and
    # kept here (the manoeuvre is fixed, its re-check runs every step it is driven); not part of
    # the state's value
    profile: Profile | None = dataclasses.field(default=None, compare=False, repr=False)


@dataclasses.dataclass(frozen=True, slots=True)
class FailSafe:
    """Whether a fail-safe continuation exists from one state, and what binds it."""

    ok: bool
    lane: int  # the end lane of the clear continuation (or of the last one tried)
    binding: str = ""  # id of the vehicle that voids it, or binds it most ('' none)
    stop_gap: float = math.inf  # [m] least gap to ``binding`` along the road (negative: contact)
    stop_time: float = 0.0  # [s] until the ego stands on the continuation

    def text(self) -> str:
        """One line for people, derived from the fields."""
        if self.ok:
            who = f", {self.stop_gap:.1f} m behind {self.binding!r}" if self.binding else ""
            return f"fail-safe: stops in lane {self.lane} in {self.stop_time:.1f} s{who}"
        return f"no fail-safe continuation: {self.binding!r} in lane {self.lane}'s way"


@dataclasses.dataclass(frozen=True, slots=True)
class Plan:
    """The planner's answer for one step.

    ``state.manoeuvre`` is the trajectory to follow now (``None``: drive by car-following in the
    current lane); ``reason`` says in words why this decision was taken (for the trace and for a
    run's ``message``). ``emergency`` is True while the command of this step is emergency
    braking: harder than ``a_min`` allows (down to ``a_emergency``), decided because nothing
    within ``a_min`` avoids contact. Consecutive emergency steps are one episode (the summary's
    ``emergency_brakes`` counts episodes from this flag, never from the text).
    ``longitudinal`` is the ego's longitudinal command where no manoeuvre drives it (phases
    KEEP_LANE, PASS, DONE: :mod:`lcplanner.longitudinal`); ``None`` while a manoeuvre does (or
    from a planner that leaves it to the simulator's car following).
    """

    state: PlannerState
    reason: str = ""
    emergency: bool = False
    longitudinal: LonCommand | None = None
    # the fail-safe invariant of what this plan drives (lcplanner.failsafe): data, for tests
    # and the trace; None from a planner that does not check it
    fail_safe: FailSafe | None = None
