"""The scenario's named vehicles: their ids, where they are placed, and how they are scripted.

The ego, B (``lead``), the target-lane pair, the cut-in vehicle and the obstacle a cut-out reveals
are the *actors*; everyone else is background. :func:`placement` says, from the scenario alone,
which stretches of road are cleared of background and where each actor is inserted (a value the
start consumes: :mod:`runner.sim.setup`); :class:`ActorScript` drives their scripted motion each
step (B's and the target-lane pair's accelerations, the scripted lateral moves).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from runner.config import Scenario
from runner.road import CLEAR_AHEAD, N_LANES, SCRIPTED_MAX_SPEED, VEHICLE_LENGTH
from runner.sim.network import lane_center_y
from runner.sim.traffic import ACTOR_TYPE, EGO_TYPE, LEAD_TYPE

EGO_ID = "ego"
LEAD_ID = "lead"
TARGET_LEAD_ID = "target_lead"
TARGET_LAG_ID = "target_lag"
CUT_IN_ID = "cut_in"  # [cut_in]'s vehicle
OBSTACLE_ID = "obstacle"  # the vehicle [cut_out] reveals ahead of B
ACTOR_IDS = (LEAD_ID, TARGET_LEAD_ID, TARGET_LAG_ID)  # in every RunResult.actor_paths
R157_ACTOR_IDS = (CUT_IN_ID, OBSTACLE_ID)  # in actor_paths where the scenario has them
CLEAR_BEHIND = 60.0  # [m] the ego's lane is cleared this far behind its rear at the start
# (and CLEAR_AHEAD, from runner.road, beyond B's front and the target-lane pair's)
ALONGSIDE = 15.0  # [m] target-lane background within this distance of the ego is cleared
_LANE_CENTER = tuple(lane_center_y(lane) for lane in range(N_LANES))  # [m] y of each lane's centre


@dataclasses.dataclass(frozen=True, slots=True)
class Actor:
    """One named vehicle as it is inserted at the start."""

    id: str
    type: str  # its SUMO vehicle type
    lane: int
    front: float  # [m] x of its front bumper
    speed: float  # [m/s]
    held: bool  # held at that speed by SUMO (the ego is not: its driver drives it)


@dataclasses.dataclass(frozen=True, slots=True)
class Placement:
    """Where the actors go (:func:`placement`): the background removed first, lane by lane, as
    ``(lane, from x, to x)`` [m]; the actors, the ego first; and the stretch of the ego's lane
    where a background car that starts changing into it in the insertion step is removed too."""

    clear: tuple[tuple[int, float, float], ...]
    actors: tuple[Actor, ...]
    recheck: tuple[int, float, float]

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(a.id for a in self.actors)


def placement(sc: Scenario, x0: float) -> Placement:
    """The actors' places with the ego's front at ``x0`` [m], and the road cleared for them.

    The ego's lane holds no one else from behind the ego to beyond B (and the obstacle a
    cut-out reveals ahead of it): B is its leader. The other lane is cleared alongside the ego,
    and to beyond the target-lane lead, the cut-in vehicle and B where B cuts out into it. Every
    actor is forced in at its exact place (SUMO's checks would delay some scenario gaps forever).
    """
    length = VEHICLE_LENGTH
    own, other = sc.ego.lane, 1 - sc.ego.lane
    b_front = x0 + sc.lead.gap + length
    t, ci, co = sc.target, sc.cut_in, sc.cut_out
    lead_front = x0 + t.lead_gap + length if t.lead_gap is not None else None
    lag_front = x0 - length - t.lag_gap if t.lag_gap is not None else None
    cut_in_front = x0 + ci.gap + length if ci.gap is not None else None
    obstacle_front = b_front + co.obstacle_gap + length if co.obstacle_gap is not None else None
    own_end = (obstacle_front if obstacle_front is not None else b_front) + CLEAR_AHEAD
    clear = [(own, x0 - length - CLEAR_BEHIND, own_end)]
    other_ahead = [x for x in (lead_front, cut_in_front) if x is not None]
    if co.present:
        other_ahead.append(b_front)
    if other_ahead or lag_front is not None:
        lo = (lag_front - length - CLEAR_AHEAD) if lag_front is not None else x0 - ALONGSIDE
        hi = max(other_ahead, default=x0) + CLEAR_AHEAD
        clear.append((other, min(lo, x0 - ALONGSIDE), hi))
    else:
        clear.append((other, x0 - length - ALONGSIDE, x0 + ALONGSIDE))
    actors = [
        Actor(EGO_ID, EGO_TYPE, own, x0, sc.ego.speed, False),
        Actor(LEAD_ID, LEAD_TYPE, own, b_front, sc.lead.speed, True),
    ]
    if lead_front is not None and t.lead_speed is not None:  # (gap, speed) come in pairs
        actors.append(Actor(TARGET_LEAD_ID, ACTOR_TYPE, other, lead_front, t.lead_speed, True))
    if lag_front is not None and t.lag_speed is not None:
        actors.append(Actor(TARGET_LAG_ID, ACTOR_TYPE, other, lag_front, t.lag_speed, True))
    if cut_in_front is not None and ci.speed is not None:
        actors.append(Actor(CUT_IN_ID, ACTOR_TYPE, other, cut_in_front, ci.speed, True))
    if obstacle_front is not None and co.obstacle_speed is not None:
        actors.append(Actor(OBSTACLE_ID, ACTOR_TYPE, own, obstacle_front, co.obstacle_speed, True))
    return Placement(tuple(clear), tuple(actors), (own, x0 - length - CLEAR_BEHIND, own_end))


def path_ids(sc: Scenario) -> tuple[str, ...]:
    """The named actors whose paths a run keeps (``RunResult.actor_paths``): the three of every
    run, and the cut-in vehicle and the obstacle where the scenario has them."""
    present = {CUT_IN_ID: sc.cut_in.present, OBSTACLE_ID: sc.cut_out.has_obstacle}
    return ACTOR_IDS + tuple(v for v in R157_ACTOR_IDS if present[v])


@dataclasses.dataclass(frozen=True, slots=True)
class Sideways:
    """A scripted lateral move: the vehicle ``vid`` moves from the centre of ``from_lane`` to
    the centre of ``to_lane`` at ``lateral_speed`` [m/s] from run time ``start`` [s], at its
    scripted speed ``speed`` [m/s] (B's: its own script, ``lead.*``)."""

    vid: str
    start: float
    lateral_speed: float
    from_lane: int
    to_lane: int
    speed: float


def sideways_moves(sc: Scenario) -> list[Sideways]:
    """The scenario's scripted lateral moves: the cut-in vehicle into the ego's lane, and B out
    of it (a cut-out)."""
    own, other = sc.ego.lane, 1 - sc.ego.lane
    ci, co = sc.cut_in, sc.cut_out
    moves = []
    if ci.lateral_speed is not None and ci.speed is not None:
        start_lane = other if ci.lane is None else ci.lane
        moves.append(Sideways(CUT_IN_ID, ci.start, ci.lateral_speed, start_lane, own, ci.speed))
    if co.lateral_speed is not None:
        moves.append(Sideways(LEAD_ID, co.start, co.lateral_speed, own, other, sc.lead.speed))
    return moves


def is_scripted(sc: Scenario) -> bool:
    """Whether any actor has scripted motion (else a step needs no scripting at all)."""
    t = sc.target
    return (
        sc.lead.accel != 0.0
        or (t.lag_speed is not None and t.lag_accel != 0.0)
        or (t.lead_speed is not None and t.lead_accel != 0.0)
        or sc.cut_in.present
        or sc.cut_out.present
    )


class ActorScript:
    """The actors' scripted motion, one step at a time (:meth:`apply` before each step).

    B's acceleration (``lead.accel``) and the target-lane pair's (``target.*_accel``) begin at
    their ``accel_start``, or at the ego's first lane change when that is not given; scripted
    braking beyond the type's decel is applied as asked. The lateral moves (:class:`Sideways`)
    place the vehicle each step at its lateral position; when it is centred in its new lane,
    SUMO's car following takes over again, held at its speed.
    """

    def __init__(self, sim: Any, sc: Scenario, t_start: float, actor_ids: tuple[str, ...]):
        self.sim, self.sc, self.t_start, self.actor_ids = sim, sc, t_start, actor_ids
        self.dt = sc.scenario.step_length
        self.hard_braking: set[str] = set()  # scripted actors allowed to brake beyond decel
        self.sideways = sideways_moves(sc)  # not yet finished
        self.lead_sideways = any(m.vid == LEAD_ID for m in self.sideways)  # B driven by it
        self.handed_back: list[tuple[str, float]] = []  # (id, speed) of moves just ended

    def apply(self, now: float, t_next: float, lag_start: float | None) -> None:
        """Script every actor for the step from ``now`` to ``t_next`` [s]; ``lag_start`` is the
        start of the ego's first lane change (None before it)."""
        if self.handed_back:
            self._hand_back()
        self._target_pair(t_next, lag_start)
        if not self.lead_sideways:
            self._lead(t_next, lag_start)
        if self.sideways:
            self._sideways(now, t_next, lag_start)
            self.lead_sideways = any(m.vid == LEAD_ID for m in self.sideways)

    def lead_speed(self, t: float, lag_start: float | None) -> float:
        """[m/s] B's scripted speed at time ``t`` [s] (``lead.speed``, ``lead.accel``)."""
        lead = self.sc.lead
        start = lag_start if lead.accel_start is None else self.t_start + lead.accel_start
        if lead.accel == 0.0 or start is None or t <= start:
            return lead.speed
        return min(max(lead.speed + lead.accel * (t - start), 0.0), SCRIPTED_MAX_SPEED)

    def _lead(self, t_next: float, lag_start: float | None) -> None:
        lead = self.sc.lead
        if lead.accel == 0.0:
            return
        start = lag_start if lead.accel_start is None else self.t_start + lead.accel_start
        if start is None or t_next <= start:
            return
        v = self.lead_speed(t_next, lag_start)
        self.sim.set_max_speed(LEAD_ID, max(v, 1.0))  # its maximum was its initial speed
        if lead.accel < 0.0 and LEAD_ID not in self.hard_braking:
            self.sim.allow_hard_braking(LEAD_ID)  # beyond the type's decel, as scripted
            self.hard_braking.add(LEAD_ID)
        self.sim.hold_speed(LEAD_ID, v)

    def _sideways(self, now: float, t_next: float, lag_start: float | None) -> None:
        """Each move from its run time ``start`` on: the vehicle placed at its lateral position
        for ``t_next`` (constant lateral speed, until its centre is on the other lane's centre),
        its x advanced by its scripted speed, which SUMO is given as its speed too (so that it
        reports it). B, in a cut-out, is driven at exactly its scripted speed from the start:
        SUMO's safe speed would brake it for the obstacle it is about to leave the lane for."""
        sim = self.sim
        for move in list(self.sideways):
            begin = self.t_start + move.start
            v = self.lead_speed(t_next, lag_start) if move.vid == LEAD_ID else move.speed
            if move.vid not in self.actor_ids or not sim.has_vehicle(move.vid):
                self.sideways.remove(move)  # it left the road before its move ended
                continue
            if now < begin - 1e-9:
                if move.vid == LEAD_ID:
                    sim.drive_at(LEAD_ID, v)
                continue
            y0, y1 = _LANE_CENTER[move.from_lane], _LANE_CENTER[move.to_lane]
            sign = 1.0 if y1 > y0 else -1.0
            y = y0 + sign * move.lateral_speed * (t_next - begin)
            done = sign * (y - y1) >= -1e-9
            x = sim.front_x(move.vid) + v * self.dt
            heading = 0.0 if done else math.atan2(sign * move.lateral_speed, max(v, 1e-6))
            sim.drive_to(move.vid, x, y1 if done else y, heading, v)
            if done:
                self.sideways.remove(move)
                self.handed_back.append((move.vid, v))

    def _hand_back(self) -> None:
        """After the step that centred them: the actors whose lateral move ended go back to
        SUMO's car following, held at their speed (B's script, ``lead.accel``, goes on)."""
        for vid, v in self.handed_back:
            self.sim.release(vid)
            self.sim.hold_speed(vid, v)
            self.hard_braking.discard(vid)  # release restored the default speed mode
        self.handed_back.clear()

    def _target_pair(self, t_next: float, lag_start: float | None) -> None:
        tgt = self.sc.target
        start = lag_start if tgt.accel_start is None else self.t_start + tgt.accel_start
        if start is None or t_next <= start:
            return
        for vid, v0, acc in (
            (TARGET_LAG_ID, tgt.lag_speed, tgt.lag_accel),
            (TARGET_LEAD_ID, tgt.lead_speed, tgt.lead_accel),
        ):
            if v0 is None or acc == 0.0:
                continue
            v = min(max(v0 + acc * (t_next - start), 0.0), 60.0)
            self.sim.set_max_speed(vid, max(v, 1.0))  # its maximum was its initial speed
            if acc < 0.0 and vid not in self.hard_braking:
                # scripted braking beyond the type's decel (4.5 m/s^2) is applied as asked
                self.sim.allow_hard_braking(vid)
                self.hard_braking.add(vid)
            self.sim.hold_speed(vid, v)
