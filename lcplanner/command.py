"""The longitudinal command of the ego outside a manoeuvre, as a value (issue 27).

:class:`LonCommand` (x'' from its value at the decision towards a target at a jerk, then held;
its state at any later time) and :class:`LonMode` (what it does) are data of the plan
(:class:`lcplanner.observation.Plan`), made by :mod:`lcplanner.longitudinal` and read by the
fail-safe check and the runner. Apart from the controller so that the plan's types need no
module that uses them (no import cycle, tests/test_imports.py).
"""

from __future__ import annotations

import dataclasses
import enum
import math

from .kinematics import quadratic_roots as _quadratic_roots
from .kinematics import ramp_hold_at as _profile


class LonMode(enum.Enum):
    """What the longitudinal command does (decisions are data: the text is derived)."""

    CRUISE = "cruise"  # no vehicle ahead that matters: towards the desired speed
    FOLLOW = "follow"  # a vehicle ahead binds (IDM's interaction or the braking-leader term)
    STOP = "stop"  # standing, or coming to a stand, behind a standing vehicle
    EASE = "ease"  # x'' brought to 0 so that a lane change may start
    EMERGENCY = "emergency"  # harder than a_min: nothing within a_min avoids contact


@dataclasses.dataclass(frozen=True, slots=True)
class LonCommand:
    """x'' from ``a0`` towards ``a_target`` at ``jerk``, then held, from the state at ``t0``.

    The ego stops at v = 0 and stays there (x'' = 0) for the rest of the command.
    """

    t0: float  # [s] time of the decision
    x0: float  # [m] front bumper at t0
    v0: float  # [m/s]
    a0: float  # [m/s^2] x'' at t0
    a_target: float  # [m/s^2]
    jerk: float  # [m/s^3] > 0, the |x'''| used to reach a_target
    mode: LonMode
    leader: str = ""  # id of the vehicle that binds ('' for none)
    a_wanted: float = 0.0  # [m/s^2] the desired x'' before the jerk limit (for the text)

    @property
    def emergency(self) -> bool:
        """Braking harder than a_min, because nothing within a_min avoids contact."""
        return self.mode is LonMode.EMERGENCY

    def state_at(self, time: float) -> tuple[float, float, float]:
        """``(x, v, a)`` at simulation time ``time`` (>= t0): [m], [m/s], [m/s^2].

        Braking (not in an emergency) releases the brake at the jerk limit from the instant
        when v = x''^2 / (2 jerk), so that the ego stands still with x'' = 0.
        """
        tau = max(time - self.t0, 0.0)
        v0, a0, at, j = self.v0, self.a0, self.a_target, self.jerk
        # the release comes where v <= x''^2 / (2 j); x''^2 is at most max(a0^2, at^2) and v
        # falls at most at max(-a0, -at), so not before the bound below (1 % and 1e-9 m/s to
        # spare for rounding): most calls look one step ahead of a moving ego and need not
        # find the release time
        decel = max(-a0, -at, 0.0)
        if tau * decel < 0.99 * (v0 - max(a0 * a0, at * at) / (2.0 * j)) - 1e-9:
            t_rel = math.inf
        else:
            t_rel = math.inf if self.emergency else self._release_time()
        if tau <= t_rel:
            s, v, a = _profile(v0, a0, at, j, tau)
            return self.x0 + s, v, a
        s1, v1, a1 = _profile(v0, a0, at, j, t_rel)
        s2, v2, a2 = _profile(v1, a1, 0.0, j, tau - t_rel)
        return self.x0 + s1 + s2, v2, a2

    def _release_time(self) -> float:
        """[s] from t0, the first instant with x'' < 0 and v <= x''^2 / (2 jerk) (inf: none)."""
        v0, a0, at, j = self.v0, self.a0, self.a_target, self.jerk
        if min(a0, at) >= 0.0 or (v0 <= 0.0 and a0 <= 0.0):
            return math.inf  # not braking, or standing (then it stays: _ramp_hold)
        if a0 < 0.0 and v0 <= a0 * a0 / (2.0 * j):
            return 0.0
        t_r = abs(at - a0) / j
        if at < a0:  # x'' falls at j: v - x''^2 / (2 j) = v0 - a0^2 / (2 j) + 2 a0 t - j t^2
            roots = _quadratic_roots(-j, 2.0 * a0, v0 - a0 * a0 / (2.0 * j))
            hits = [t for t in roots if 0.0 <= t <= t_r and a0 - j * t < 0.0]
            if hits:
                return min(hits)
        v_r = v0 + a0 * t_r + 0.5 * math.copysign(1.0, at - a0) * j * t_r * t_r
        if at < 0.0 and v_r > at * at / (2.0 * j):
            return t_r + (v_r - at * at / (2.0 * j)) / -at
        return math.inf if at >= 0.0 else t_r

    def text(self) -> str:
        """One line for people, e.g. ``follow 'bg0.3': x'' -0.40 -> -0.62 m/s^2``."""
        who = f" {self.leader!r}" if self.leader else ""
        return f"{self.mode.value}{who}: x'' {self.a0:.2f} -> {self.a_target:.2f} m/s^2" + (
            f" (wanted {self.a_wanted:.2f})" if self.a_wanted != self.a_target else ""
        )


__all__ = ["LonCommand", "LonMode"]
