"""The fast constructors of the per-step paths build the same frozen values as the classes."""

from __future__ import annotations

import dataclasses
import math
import pickle

import pytest

from lcplanner.longitudinal import LonCommand, LonMode
from lcplanner.observation import (
    EgoState,
    Observation,
    Phase,
    Plan,
    PlannerState,
    VehicleState,
    builder,
    replacer,
)

CAR = ("b", 120.0, 1.8, 27.7, -0.4, 5.0, 1.8, 1, 0.01)


def test_a_built_vehicle_state_is_the_value_the_class_makes():
    made, built = VehicleState(*CAR), builder(VehicleState)(*CAR)
    assert type(built) is VehicleState
    assert built == made and hash(built) == hash(made) and repr(built) == repr(made)
    assert [getattr(built, f.name) for f in dataclasses.fields(VehicleState)] == list(CAR)
    assert pickle.loads(pickle.dumps(built)) == made
    assert dataclasses.replace(built, x=1.0) == dataclasses.replace(made, x=1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        built.x = 0.0  # type: ignore[misc]


def test_defaults_and_keywords_are_the_classes_own():
    assert builder(VehicleState)(*CAR[:-1]).heading == 0.0
    assert builder(PlannerState)() == PlannerState()
    assert builder(PlannerState)(phase=Phase.PASS, changes=2).hold_until == -math.inf
    ego = EgoState(1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 0.0, 5.0, 1.8, 0)
    obs = builder(Observation)(time=4.0, ego=ego, neighbours=())
    assert (
        obs == Observation(4.0, ego, ())
        and obs.target_speed == Observation(4.0, ego, ()).target_speed
    )
    with pytest.raises(TypeError):
        builder(VehicleState)("too", "few")


def test_replace_is_dataclasses_replace():
    state = PlannerState(phase=Phase.PASS, changes=1, last_refusal="pass: waiting")
    fast = replacer(PlannerState)(state, last_refusal="pass: ahead of B", hold_until=3.5)
    assert type(fast) is PlannerState
    assert fast == dataclasses.replace(state, last_refusal="pass: ahead of B", hold_until=3.5)
    cmd = LonCommand(1.0, 2.0, 30.0, 0.1, -0.5, 5.0, LonMode.FOLLOW, "b", -0.5)
    plan = replacer(Plan)(Plan(state, "r"), longitudinal=cmd, emergency=True)
    assert plan == Plan(state, "r", True, cmd)
    assert state.last_refusal == "pass: waiting"  # the original is untouched


def test_a_class_it_cannot_build_fast_is_refused():
    @dataclasses.dataclass(frozen=True)
    class NoSlots:
        a: float

    @dataclasses.dataclass(frozen=True, slots=True)
    class Checked:
        a: float

        def __post_init__(self) -> None:
            if self.a < 0.0:
                raise ValueError("a < 0")

    for cls in (NoSlots, Checked):
        with pytest.raises(TypeError):
            builder(cls)
