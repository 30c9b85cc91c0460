"""The scenario file's tables: one frozen dataclass per table, each key declared once with its
default, its allowed range and its meaning (:func:`lcplanner.fields.param`).

``[scenario]``, ``[ego]``, ``[lead]``, ``[target]``, ``[cut_in]``, ``[cut_out]`` and
``[traffic]`` are here; ``[planner]`` is :class:`lcplanner.params.PlannerParams` itself. Reading
and validating a file into a :class:`runner.config.Scenario` of these is :mod:`runner.config`'s
work; a table that breaks a rule between its keys raises :class:`PairError`, which the
validation turns into its one-line error.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from lcplanner.fields import param
from runner.road import CONTROLLED_MAX_SPEED

# [m/s] the controlled vehicle types' maxSpeed caps every speed a scenario may set: SUMO refuses
# to insert a vehicle faster than its type (runner.road.CONTROLLED_MAX_SPEED)
_SPEED = {"lo": 0.0, "hi": CONTROLLED_MAX_SPEED, "lo_open": True}  # a moving vehicle
_HELD_SPEED = {"lo": 0.0, "hi": CONTROLLED_MAX_SPEED}  # held at this speed; 0 = standing
_GAP = {"lo": 0.0, "hi": 1000.0, "lo_open": True}  # [m] bumper to bumper
_LATERAL_SPEED = {"lo": 0.0, "hi": 3.0, "lo_open": True}  # [m/s] a scripted lateral move
_ACCEL = {"lo": -10.0, "hi": 5.0}  # [m/s^2] a scripted acceleration
_RUN_TIME = {"lo": 0.0, "hi": 3600.0}  # [s] a time in the run (the longest duration)
#: ``ego.driver``: the planner, the reference drivers of UN R157 (lcplanner.reference), SUMO's
#: own lane-change models (runner.sim.simulation runs each)
DRIVERS = ("planner", "cchdm", "fsm", "lc2013", "sl2015")
REFERENCE_DRIVERS = ("cchdm", "fsm")  # ``scenario.reference``


@dataclasses.dataclass(frozen=True, slots=True)
class ScenarioSection:
    """``[scenario]``: randomness and time."""

    seed: int = param(
        42, "one seed fixes SUMO's and Python's randomness", lo=0, hi=2**31 - 1, integer=True
    )
    duration: float = param(
        60.0,
        "[s] simulated time; refused beyond what keeps the run on the road (docs/traffic-start.md)",
        **_RUN_TIME,
        lo_open=True,
    )
    step_length: float = param(0.05, "[s] SUMO's step", lo=0.001, hi=1.0)
    reference: str = param(
        "cchdm",
        "the reference driver that judges a collision (summary's preventable): "
        "UN R157's careful and competent human driver or the Fuzzy Safety Model",
        choices=REFERENCE_DRIVERS,
    )


@dataclasses.dataclass(frozen=True, slots=True)
class EgoSection:
    """``[ego]``: the vehicle E driven by the planner."""

    speed: float = param(27.778, "[m/s] v_i, initial speed", **_SPEED)
    target_speed: float = param(36.111, "[m/s] v_t, speed at the end of the change", **_SPEED)
    lane: int = param(0, "start lane: 0 = right, 1 = left", choices=(0, 1))
    driver: str = param(
        "planner",
        "who drives the ego: this planner, a reference driver of UN R157 (cchdm, fsm: they brake "
        "and never change lane) or SUMO's own lane-change model (lc2013, sl2015)",
        choices=DRIVERS,
    )


@dataclasses.dataclass(frozen=True, slots=True)
class LeadSection:
    """``[lead]``: vehicle B, ahead of the ego in its lane, held at its speed."""

    speed: float = param(30.558, "[m/s] v_B", **_HELD_SPEED)
    gap: float = param(40.0, "[m] D_r, bumper to bumper at the start", **_GAP)
    accel: float = param(
        0.0,
        "[m/s^2] B's acceleration from lead.accel_start on (< 0: brakes, at most to a stop)",
        **_ACCEL,
    )
    accel_start: float | None = param(
        None,
        "[s] run time at which B's acceleration begins; none: at the ego's first lane change, "
        "like the target-lane pair's",
        **_RUN_TIME,
    )


@dataclasses.dataclass(frozen=True, slots=True)
class TargetSection:
    """``[target]``: the nearest vehicles in the target lane, as optional (gap, speed) pairs.

    A pair left out means no such vehicle; by default the target lane holds only background traffic.
    """

    lead_gap: float | None = param(None, "[m] ahead of the ego's front, bumper to bumper", **_GAP)
    lead_speed: float | None = param(None, "[m/s] speed of the target-lane lead", **_HELD_SPEED)
    lag_gap: float | None = param(None, "[m] behind the ego's rear, bumper to bumper", **_GAP)
    lag_speed: float | None = param(None, "[m/s] speed of the target-lane lag", **_HELD_SPEED)
    lead_accel: float = param(
        0.0,
        "[m/s^2] the lead's acceleration from the ego's first lane change on (< 0: brakes)",
        **_ACCEL,
    )
    lag_accel: float = param(
        0.0, "[m/s^2] the lag's acceleration from the ego's first lane change on", **_ACCEL
    )
    accel_start: float | None = param(
        None,
        "[s] run time at which the pair's accelerations begin; none: at the ego's first lane "
        "change",
        **_RUN_TIME,
    )

    def __post_init__(self) -> None:
        for gap, speed in (("lead_gap", "lead_speed"), ("lag_gap", "lag_speed")):
            has_gap = getattr(self, gap) is not None
            if has_gap != (getattr(self, speed) is not None):
                given, missing = (gap, speed) if has_gap else (speed, gap)
                raise PairError(given, missing)

    @property
    def has_lead(self) -> bool:
        """Whether there is a lead vehicle in the target lane."""
        return self.lead_gap is not None

    @property
    def has_lag(self) -> bool:
        """Whether there is a lag vehicle in the target lane."""
        return self.lag_gap is not None


@dataclasses.dataclass(frozen=True, slots=True)
class CutInSection:
    """``[cut_in]``: a vehicle in the lane beside the ego that moves into the ego's lane ahead of
    it (UN R157's cut-in). Left out, or without ``gap``: no such vehicle.

    It is held at ``speed`` (SUMO's safe speed still slows it behind a slower leader) and, from
    run time ``start``, moved sideways at the constant ``lateral_speed`` until its centre is on
    the centre of the other lane.
    """

    lane: int | None = param(
        None, "the lane it starts in: 0 = right, 1 = left; none: the lane beside the ego",
        choices=(0, 1),
    )  # fmt: skip
    gap: float | None = param(
        None, "[m] its rear bumper ahead of the ego's front bumper at the start", **_GAP
    )
    speed: float | None = param(None, "[m/s] its speed, held", **_HELD_SPEED)
    lateral_speed: float | None = param(
        None, "[m/s] its lateral speed towards the other lane while it changes", **_LATERAL_SPEED
    )
    start: float = param(0.0, "[s] run time at which its lateral move begins", **_RUN_TIME)

    def __post_init__(self) -> None:
        _all_or_none("cut_in", self, ("gap", "speed", "lateral_speed"))

    @property
    def present(self) -> bool:
        """Whether the scenario has a cut-in vehicle."""
        return self.gap is not None


@dataclasses.dataclass(frozen=True, slots=True)
class CutOutSection:
    """``[cut_out]``: B leaves the ego's lane for the other one (UN R157's cut-out), and may
    reveal a vehicle ahead of it. Left out, or without ``lateral_speed``: B stays in its lane.

    From run time ``start`` B moves sideways at the constant ``lateral_speed`` until its centre
    is on the centre of the other lane; its speed is B's (``lead.*``) all along. The revealed
    vehicle (the obstacle) is held at ``obstacle_speed`` in the ego's lane.
    """

    start: float = param(0.0, "[s] run time at which B's lateral move begins", **_RUN_TIME)
    lateral_speed: float | None = param(
        None, "[m/s] B's lateral speed towards the other lane", **_LATERAL_SPEED
    )
    obstacle_gap: float | None = param(
        None, "[m] the revealed vehicle's rear bumper ahead of B's front bumper at the start",
        **_GAP,
    )  # fmt: skip
    obstacle_speed: float | None = param(
        None, "[m/s] the revealed vehicle's speed, held; 0 = standing", **_HELD_SPEED
    )

    def __post_init__(self) -> None:
        _all_or_none("cut_out", self, ("obstacle_gap", "obstacle_speed"))
        if self.obstacle_gap is not None and self.lateral_speed is None:
            raise PairError(
                "obstacle_gap", "lateral_speed", "cut_out",
                "an obstacle is revealed only by B's cut-out",
            )  # fmt: skip

    @property
    def present(self) -> bool:
        """Whether B cuts out."""
        return self.lateral_speed is not None

    @property
    def has_obstacle(self) -> bool:
        """Whether a vehicle ahead of B is revealed."""
        return self.obstacle_gap is not None


def _all_or_none(table: str, obj: Any, names: tuple[str, ...]) -> None:
    """A group of keys that make sense only together: all given or none (else PairError)."""
    given = [n for n in names if getattr(obj, n) is not None]
    if given and len(given) < len(names):
        missing = next(n for n in names if getattr(obj, n) is None)
        raise PairError(given[0], missing, table, f"give {', '.join(names)} or none of them")


class PairError(ValueError):
    def __init__(
        self, given: str, missing: str, table: str = "target", rule: str = "give both or neither"
    ) -> None:
        self.given, self.missing, self.table, self.rule = given, missing, table, rule
        super().__init__(self.text)

    @property
    def text(self) -> str:
        t = self.table
        return f"{t}.{self.given} is given without {t}.{self.missing}: {self.rule}"


@dataclasses.dataclass(frozen=True, slots=True)
class TrafficSection:
    """``[traffic]``: background traffic besides E, B and the target-lane pair."""

    flow: float = param(1200.0, "[veh/h/lane] 0 for none", lo=0.0, hi=3000.0)
    speed_mean: float = param(30.0, "[m/s] mean desired speed of the background", **_SPEED)
    speed_dev: float = param(
        0.1, "relative standard deviation of the desired speed", lo=0.0, hi=0.5
    )
