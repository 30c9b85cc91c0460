"""The careful and competent human driver of UN R157 Annex 4 Appendix 3 (performance model 1).

Perception: a vehicle cutting in is perceived once its centre leaves the wandering zone of its
lane towards the ego's lane (Table 1; or, ``cut_in_perception="overlap"``, once the bodies overlap
sideways, as the JRC's comparison runs); the leader when it becomes the leader (at the start, or
revealed when the vehicle before it cuts out). Decision, ``risk_evaluation_time`` after the
perception and at every step after: a danger when the time to collision is below the critical
TTC (3.4.1), when the leader brakes harder than ``lead_braking_threshold`` within the critical
time headway (3.4.3), or when it was revealed by a cut-out of a vehicle followed within that
headway and the ego closes on it (3.4.2); and, where the regulation has no rule (a slower
leader that was no critical cut-in, a leader braking below the threshold), when braking after
the reaction time would only just stop the ego ``stop_margin`` behind it (lcsim's addition,
:func:`room_needed`). Reaction: the foot leaves the accelerator (``lift_off_deceleration``) for
``reaction_time``; then the brake builds at ``jerk`` up to ``max_deceleration`` while the ego
closes on the vehicle ahead or that vehicle brakes, and is released (the ego keeps its speed)
otherwise. The driver stays in its lane.
"""

from __future__ import annotations

import math

from ..observation import Observation
from .params import CCHDM_PARAMS, CCHDMParams
from .record import DriverRecord
from .scene import Other, Scene

_EPS = 1e-9


class CCHDM:
    """A stateful CCHDM driver: ``step(obs, dt)`` returns the ego's longitudinal acceleration."""

    name = "cchdm"

    def __init__(self, params: CCHDMParams = CCHDM_PARAMS) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Forget every perception: a fresh driver."""
        self._perceived: dict[str, float] = {}  # vehicle id -> its risk perception point [s]
        self._revealed_thw: dict[str, float] = {}  # id -> THW to the vehicle that cut out [s]
        self._leader_id: str | None = None
        self._decided_at: float | None = None
        self._perceived_at = math.nan
        self._decel = 0.0
        self.last: DriverRecord | None = None

    def step(self, obs: Observation, dt: float) -> float:
        """The acceleration [m/s^2] for the next ``dt`` [s]; it never takes the speed below 0."""
        p = self.params
        t = obs.time
        scene = Scene.of(obs, p.wandering_zone)
        hazards = self._perceive(scene, obs)
        for other, is_leader in hazards:
            seen = self._perceived[other.vehicle.id]
            if t + _EPS < seen + p.risk_evaluation_time:
                continue
            if self._decided_at is None and self._dangerous(other, is_leader, obs.ego.speed, dt):
                self._decided_at = t
                self._perceived_at = seen

        # once decided, the driver brakes for whatever it closes on in its path (a new leader
        # gets no reaction time of its own), until nothing is ahead of it any more
        target = min((o for o, _ in hazards), key=lambda o: o.gap) if hazards else None
        reacting = braking = False
        if self._decided_at is not None and t + _EPS < self._decided_at + p.reaction_time:
            reacting = True
            self._decel = p.lift_off_deceleration
        elif self._decided_at is not None and target is None:
            self._decided_at, self._perceived_at, self._decel = None, math.nan, 0.0
        elif (
            self._decided_at is not None
            and target is not None
            and (target.closing > 0.0 or target.vehicle.acc < 0.0)
        ):
            braking = True
            self._decel = min(self._decel + p.jerk * dt, p.max_deceleration)
        else:
            self._decel = 0.0
        acc = -self._decel
        if dt > 0.0:
            acc = max(acc, -obs.ego.speed / dt)
        self.last = DriverRecord(
            time=t,
            acc=acc,
            perceived=bool(hazards),
            reacting=reacting,
            braking=braking,
            target=target.vehicle.id if target else "",
            gap=target.gap if target else math.inf,
            ttc=target.ttc if target else math.inf,
            demand=p.max_deceleration if (braking or reacting) else 0.0,
            deceleration=self._decel,
            perceived_at=self._perceived_at,
            decided_at=self._decided_at if self._decided_at is not None else math.nan,
        )
        return acc

    def _perceive(self, scene: Scene, obs: Observation) -> list[tuple[Other, bool]]:
        """The hazards perceived now, each with whether it is the leader; records the risk
        perception point of each new one."""
        p = self.params
        t = obs.time
        hazards: list[tuple[Other, bool]] = []
        leader = scene.leader
        if leader is not None:
            vid = leader.vehicle.id
            if vid != self._leader_id:
                gone = next((o for o in scene.leaving if o.vehicle.id == self._leader_id), None)
                if gone is not None and obs.ego.speed > 0.0:
                    self._revealed_thw[vid] = gone.gap / obs.ego.speed
                self._perceived.setdefault(vid, t)
            hazards.append((leader, True))
        self._leader_id = leader.vehicle.id if leader is not None else None
        if p.cut_in_perception == "wandering_zone":
            for other in scene.cut_ins:
                if other.deviation > p.wandering_zone:
                    self._perceived.setdefault(other.vehicle.id, t)
                    hazards.append((other, False))
        return hazards

    def _dangerous(self, other: Other, is_leader: bool, ego_speed: float, dt: float) -> bool:
        p = self.params
        if other.closing > 0.0 and other.gap < p.critical_ttc * other.closing:
            return True  # 3.4.1: TTC below the critical TTC
        if not is_leader:
            return False
        v = other.vehicle
        # the decision falls on a step and the braking starts on one: two steps of closing more
        late = 2.0 * dt * max(other.closing, 0.0)
        if other.gap <= room_needed(ego_speed, v.speed, v.acc, p) + late + p.stop_margin:
            return True  # lcsim: braking now, after the reaction time, only just avoids contact
        thw = other.gap / ego_speed if ego_speed > 0.0 else math.inf
        if other.vehicle.acc < -p.lead_braking_threshold and thw <= p.critical_thw + _EPS:
            return True  # 3.4.3: the leader brakes within the critical headway
        revealed = self._revealed_thw.get(other.vehicle.id, math.inf)
        return other.closing > 0.0 and revealed <= p.critical_thw + _EPS  # 3.4.2: a cut-out


def closing_distance(closing: float, p: CCHDMParams, lead_decel: float = 0.0) -> float:
    """[m] How far the ego closes on a vehicle ahead, ``closing`` [m/s] slower than the ego and
    braking at ``lead_decel`` [m/s^2] (0: at a constant speed), if the ego decides to brake now:
    the reaction time at the lift-off deceleration, the brake built at the jerk, then held at the
    maximum deceleration, until the speeds match (inf if they never do: the other brakes harder
    than the ego can)."""
    a0, a1, j, tau = p.lift_off_deceleration, p.max_deceleration, p.jerk, p.reaction_time
    r0, r1 = a0 - lead_decel, a1 - lead_decel  # relative decelerations
    if r1 <= 0.0:
        return math.inf
    if r0 > 0.0 and closing <= r0 * tau:
        return closing**2 / (2.0 * r0)
    w = closing - r0 * tau
    dist = closing * tau - 0.5 * r0 * tau**2
    ramp = max(a1 - a0, 0.0) / j
    lost = r0 * ramp + 0.5 * j * ramp**2  # relative speed the ramp takes off
    if w <= lost:  # the speeds match during the ramp: solve w = r0 t + j t^2 / 2
        t = (-r0 + math.sqrt(r0**2 + 2.0 * j * w)) / j
        return dist + w * t - 0.5 * r0 * t**2 - j * t**3 / 6.0
    dist += w * ramp - 0.5 * r0 * ramp**2 - j * ramp**3 / 6.0
    return dist + (w - lost) ** 2 / (2.0 * r1)


def room_needed(ego_speed: float, other_speed: float, other_acc: float, p: CCHDMParams) -> float:
    """[m] The bumper gap the ego needs to a vehicle ahead (speed [m/s], acceleration [m/s^2]) if
    it decides to brake now and the other keeps braking to a stop (or keeps its speed): the
    closing until the speeds match, and, where the other brakes, the ego's stopping distance less
    the other's (both stopped). The larger; the first overstates the closing where the other
    stops first, which only makes the driver brake earlier."""
    decel = max(-other_acc, 0.0)
    need = -math.inf
    if decel > 0.0:
        need = closing_distance(ego_speed, p) - other_speed**2 / (2.0 * decel)
    if ego_speed > other_speed:
        rel = closing_distance(ego_speed - other_speed, p, decel)
        if not math.isinf(rel):
            need = max(need, rel)
    return need
