"""What the planner's state says once a run is over, and what a manoeuvre was planned to meet:
the run status of shared/CONTRACT.md (:func:`run_status`), why the run ended so
(:func:`run_message`), and a manoeuvre's limits (:func:`manoeuvre_limits`). Re-exported by
:mod:`lcplanner.behaviour`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from .observation import Manoeuvre, Phase, PlannerState
from .params import Limits, PlannerParams


def _changing_across(state: PlannerState, lane: int | None) -> bool | None:
    """For a first change still being driven at the end: whether the ego's centre has crossed
    into its target lane (``lane``: the ego's lane by its centre then; None: unknown, taken as
    crossed). None when no first change is being driven."""
    man = state.manoeuvre
    if state.phase is not Phase.CHANGE or state.completed > 0 or man is None:
        return None
    return lane is None or lane == man.to_lane


def run_status(state: PlannerState, behaviour: str = "overtake", lane: int | None = None) -> str:
    """The run status of shared/CONTRACT.md implied by the planner's final state.

    ``completed``: overtook and returned (DONE in overtake mode); ``changed``: a change out was
    completed, or is still being driven with the ego's centre already in the target lane
    (``lane``, the ego's lane by its centre at the end; None: not known, taken as crossed),
    without the return; ``aborted``: changes were started and all abandoned, or the last
    overtake was given up and the ego is back behind B (rule 7); ``infeasible``: none started
    and the latest search found no trajectory meeting the limits; ``no_change``: none started,
    or the one begun had not brought the ego's centre across when the run ended.
    ``collision`` and ``error`` are the runner's.
    """
    if state.phase is Phase.DONE:
        return "completed" if behaviour == "overtake" else "changed"
    if state.phase is Phase.KEEP_LANE and state.given_up > 0:
        return "aborted"  # the last overtake was given up, back behind B (rule 7)
    crossed = _changing_across(state, lane)
    if state.completed > 0 or crossed:
        return "changed"
    if state.aborts > 0:
        return "aborted"
    if crossed is False:
        return "no_change"
    return "infeasible" if state.infeasible else "no_change"


def run_message(state: PlannerState, behaviour: str = "overtake", lane: int | None = None) -> str:
    """Why the run ended in :func:`run_status`: the abort's or the latest refusal's reason, or
    how far a change had got."""
    status = run_status(state, behaviour, lane)
    crossed = _changing_across(state, lane)
    man = state.manoeuvre
    if crossed is not None and man is not None and status in ("changed", "no_change"):
        where = "already in it" if crossed else f"still in lane {man.from_lane}"
        return (
            f"the change to lane {man.to_lane} (T = {man.trajectory.duration:.2f} s) was under way "
            f"when the run ended, the ego's centre {where}"
        )
    if status == "aborted":
        return state.last_abort
    if status in ("no_change", "infeasible"):
        return state.last_refusal
    if status == "changed" and behaviour != "overtake":
        return f"changed lane (planner.behaviour = {behaviour!r}: one change, no return planned)"
    if status == "changed" and state.phase is Phase.PASS:
        return state.last_refusal or "changed lane; no return within the duration"
    return ""


def manoeuvre_limits(manoeuvre: Manoeuvre, params: PlannerParams) -> Limits:
    """The limits ``manoeuvre`` was planned to meet.

    ``params.limits`` without the limits the decision relaxed (``manoeuvre.decision.relaxed``;
    an abort may relax the comfort limits, rule 6: it meets only the dynamic limits a_min,
    f_a <= a_max and forward motion).
    """
    if manoeuvre.decision.limits is not None:  # a slow-down or emergency braking
        return manoeuvre.decision.limits
    relaxed = manoeuvre.decision.relaxed
    if not relaxed:
        return params.limits
    off: dict[str, Any] = dict.fromkeys(relaxed)
    return dataclasses.replace(params.limits, **off)


__all__ = ["manoeuvre_limits", "run_message", "run_status"]
