"""The alternatives of the re-check while a manoeuvre is driven (docs/planner.md, rule 6) and how
they are ranked: an :class:`Option` with its ranking keys, the safe one of mildest braking
(:func:`_best`), the best of each kind. The rules are told in :mod:`lcplanner.braking`, which
builds the options and re-exports these names.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

from .observation import Manoeuvre
from .params import PlannerParams

BRAKING_STEP = 0.5  # [m/s^2] safe candidates whose braking differs by less than this tie
SPEED_STEP = 0.5  # [m/s] safe slow-downs whose end speeds differ by less than this tie
_CLEAR_STEP = 0.05  # [m] clearances within this tie (the current plan wins ties)


@dataclasses.dataclass(frozen=True, slots=True)
class Option:
    """One alternative of the re-check, with its ranking keys."""

    manoeuvre: Manoeuvre | None  # None: the current manoeuvre, unchanged
    abort: bool  # heads back to the lane being left
    slowed: bool  # a slow-down replaced the planned speed profile
    emergency: bool
    contact: float  # [s] first predicted body contact with a vehicle ahead now (inf: none)
    clearance: float  # [m] to the safety-critical areas
    braking: float  # [m/s^2] >= 0, the hardest deceleration it commands (its tail included)
    rear_contact: float = math.inf  # [s] ... with a vehicle behind now (it drives into the ego)
    end_gap_ok: bool = True  # it ends at least the required gap behind the destination's lead
    brake_gap: float = math.inf  # [m] least body separation from the braking vehicles ahead
    end_speed: float = math.nan  # [m/s] x' where the manoeuvre ends (its tail not counted)

    @property
    def key(self) -> tuple[float, float, float]:
        """Ranking where nothing is safe (larger is better): the ego running into a vehicle
        ahead is worse than one behind (predicted at its speed, as if it never braked) reaching
        the ego, which is worse than entering an area."""
        c = self.clearance
        binned = c if math.isinf(c) else math.floor(c / _CLEAR_STEP)
        return (self.contact, self.rear_contact, binned)

    @property
    def safe(self) -> bool:
        """No predicted body contact and outside every safety-critical area."""
        return (
            math.isinf(self.contact)
            and math.isinf(self.rear_contact)
            and self.clearance > 0.0
            and self.end_gap_ok
        )

    def describe(self) -> str:
        """A few words for the reason: what it does and how it was rated."""
        what = "abort" if self.abort else "continue"
        how = (
            f"emergency braking (down to {-self.braking:.1f} m/s^2)"
            if self.emergency
            else f"a slow-down (braking {self.braking:.1f} m/s^2)"
            if self.slowed
            else "the planned speed"
        )
        contact = ""
        if not math.isinf(self.contact):
            contact = f", body contact predicted at +{self.contact:.1f} s"
        if not math.isinf(self.rear_contact):
            contact += f", reached from behind at +{self.rear_contact:.1f} s"
        clear = "nobody near" if math.isinf(self.clearance) else f"{self.clearance:.1f} m"
        return f"{what} with {how} (clearance {clear}{contact})"


def _clear_ahead(o: Option, params: PlannerParams) -> bool:
    """No body contact with the vehicles ahead, and at least ``lateral_margin`` between the
    bodies of those that brake and the ego's."""
    return math.isinf(o.contact) and o.brake_gap > params.lateral_margin


def _best(
    options: list[Option], comfortable: float, passes: Callable[[Option], bool] | None = None
) -> Option | None:
    """The option to drive: among the safe ones the mildest braking, where every braking up to
    ``comfortable`` [m/s^2] (follow_decel) ties (so a safe change that goes on with a gentle
    slow-down is not given up for an abort that needs none), then continue before abort, the
    planned speed before a slow-down, among slow-downs the one that keeps the most speed at
    its end (in steps of ``SPEED_STEP``), then the larger clearance. Every safe option keeps
    clear of every safety-critical area; ranking the slow-downs by clearance instead took the
    hardest one within ``comfortable``: 1.5 m/s^2 held to the change's end, 27.8 -> 21 m/s for
    a B braking for a moment, in 30 of 200 runs at flow 1500, most of which then never got
    ahead of B. With ``passes`` (the fail-safe invariant), the first safe option in that order
    that passes it, else the first safe one."""
    if not options:
        return None
    safe = [o for o in options if o.safe]
    if safe:

        def level(o: Option) -> int:
            if o.braking <= comfortable + 1e-9:
                return 0
            return math.floor(o.braking / BRAKING_STEP + 1e-9)

        def kept(o: Option) -> float:
            return -math.floor(o.end_speed / SPEED_STEP) if o.slowed else 0.0

        ranked = sorted(safe, key=lambda o: (level(o), o.abort, o.slowed, kept(o), -o.clearance))
        if passes is not None:
            for o in ranked:
                if passes(o):
                    return o
        return ranked[0]
    # none safe: by Option.key; the current plan (listed first) wins ties
    return max(options, key=lambda o: o.key)


def _best_of_kinds(options: list[Option]) -> list[Option]:
    kinds: dict[tuple[bool, bool, bool], Option] = {}
    for o in options:
        k = (o.abort, o.slowed, o.emergency)
        cur = kinds.get(k)
        if cur is None or o.key > cur.key:
            kinds[k] = o
    return list(kinds.values())


__all__ = ["BRAKING_STEP", "SPEED_STEP", "Option"]
