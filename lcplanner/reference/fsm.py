"""The Fuzzy Safety Model (R157 01 series Annex 3 paragraph 3.4; Mattas et al. 2020).

Lateral safety check (3.4.2.1): a vehicle cutting in is a potential risk if it is ahead of the
ego (its centre ahead of the ego's), it moves towards the ego, the ego is faster, and it reaches
the ego's side before the ego has passed it (its lateral gap over its lateral speed is below the
time the ego needs to pass it, plus 0.1 s); the leader (or a vehicle already overlapping the
ego's body laterally) goes to the longitudinal check directly. Longitudinal safety check
(3.4.2.2): the PFS and CFS of each such vehicle; a risk while either is above 0. Reaction
(3.4.2.3): nothing during the reaction time from the first risk; then the deceleration rises at
``jerk`` towards the demand of the surfaces (and falls to it at once), and is 0 (the ego keeps
its speed) without a risk.
"""

from __future__ import annotations

import math

from ..observation import Observation
from .params import FSM_PARAMS, FSMParams
from .record import DriverRecord
from .scene import Other, Scene
from .surfaces import braking_demand, cfs, pfs

_EPS = 1e-9


class FSM:
    """A stateful FSM driver: ``step(obs, dt)`` returns the ego's longitudinal acceleration."""

    name = "fsm"

    def __init__(self, params: FSMParams = FSM_PARAMS) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Forget every risk seen: a fresh driver."""
        self._risk_since: float | None = None  # the risk perception point [s]
        self._decel = 0.0
        self.last: DriverRecord | None = None

    def lateral_risk(self, other: Other, ego_length: float) -> bool:
        """3.4.2.1: can ``other`` (in the next lane) reach the ego's path before the ego is past?

        Condition (a), the other ahead, is the scene's: its centre ahead of the ego's (the JRC's
        reading). With the text's "rear ahead of the front" the driver would stop braking as its
        front passes the other's rear, and the other would drive into its side.
        """
        if other.toward_speed <= 0.0 or other.closing <= 0.0:
            return False
        to_reach = other.lat_gap / other.toward_speed
        to_pass = (other.gap + ego_length + other.vehicle.length) / other.closing
        return to_reach < to_pass + self.params.lateral_margin

    def step(self, obs: Observation, dt: float) -> float:
        """The acceleration [m/s^2] for the next ``dt`` [s]; it never takes the speed below 0."""
        p = self.params
        t = obs.time
        ego = obs.ego
        scene = Scene.of(obs, p.wandering_zone)
        checked = [scene.leader] if scene.leader is not None else []
        checked += [o for o in scene.cut_ins if self.lateral_risk(o, ego.length)]
        best: tuple[float, float, float, Other] | None = None  # demand, pfs, cfs, vehicle
        for other in checked:
            v = other.vehicle
            pf = float(pfs(other.gap, ego.speed, v.speed, p))
            cf = float(cfs(other.gap, ego.speed, v.speed, ego.acc, p))
            if pf <= _EPS and cf <= _EPS:
                continue  # no risk (a surface of 1e-16 at its safe distance is rounding)
            demand = braking_demand(pf, cf, p)
            if best is None or demand > best[0]:
                best = (demand, pf, cf, other)
        risk = best is not None
        if risk and self._risk_since is None:
            self._risk_since = t
        reacting = braking = False
        demand = best[0] if best is not None else 0.0
        if not risk:
            self._decel = 0.0
        elif self._risk_since is not None and t + _EPS < self._risk_since + p.reaction_time:
            reacting = True
            self._decel = 0.0
        else:
            braking = True
            self._decel = min(self._decel + p.jerk * dt, p.max_deceleration, demand)
        acc = -self._decel
        if dt > 0.0:
            acc = max(acc, -ego.speed / dt)
        shown = best[3] if best is not None else scene.leader
        self.last = DriverRecord(
            time=t,
            acc=acc,
            perceived=risk,
            reacting=reacting,
            braking=braking,
            target=shown.vehicle.id if shown else "",
            gap=shown.gap if shown else math.inf,
            ttc=shown.ttc if shown else math.inf,
            pfs=best[1] if best is not None else 0.0,
            cfs=best[2] if best is not None else 0.0,
            demand=demand,
            deceleration=self._decel,
            perceived_at=self._risk_since if self._risk_since is not None else math.nan,
            decided_at=self._risk_since if self._risk_since is not None else math.nan,
        )
        return acc
