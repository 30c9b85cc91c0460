"""The start of a run, computed once as a value (:class:`RunStart`) that the loop consumes.

:func:`plan_start` decides everything about the start from the scenario: the background on the
road at t = 0 (SUMO's pre-run, the Newell model, or none for the warm-up and an empty road), how
long SUMO drives it before the actors come (:func:`runner.sim.start.settle_time`), where the ego
starts (:func:`runner.road.ego_start_x`) and the actors' :class:`runner.sim.actors.Placement`
(what is cleared, where each goes). :func:`start_traffic` starts SUMO on it and drives it to the
placement; :func:`place_actors` clears the road and inserts the actors. The three starts are
described in :mod:`runner.sim.start`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from runner.config import DRIVERS as CONFIG_DRIVERS
from runner.config import Scenario
from runner.road import STARTS, ego_start_x
from runner.sim.actors import EGO_ID, Placement, placement
from runner.sim.prerun import sumo_background
from runner.sim.start import EMULATED_UPSTREAM, prefill_end, settle_time
from runner.sim.sumo_adapter import SumoAdapter
from runner.sim.traffic import PREFILL_PREFIX, BackgroundVehicle, steady_background, write_routes
from sumo_net import NET_FILE

#: ``ego.driver`` (runner.config.DRIVERS): the planner; a reference driver of UN R157
#: (lcplanner.reference), which only brakes and stays in its lane; SUMO's own models
DRIVERS = CONFIG_DRIVERS
REFERENCE_DRIVERS = ("cchdm", "fsm")
SUMO_DRIVERS = ("lc2013", "sl2015")
#: SUMO options per driver. Every vehicle's lane change takes 3 s of lateral motion
#: (``--lanechange.duration``; SUMO's default 0 is a jump within one step), a common setting, the
#: same for the planner's runs and the LC2013 baseline, so that the background drives alike.
#: SL2015 needs the sublane model (``--lateral-resolution``, 0.8 m as SUMO's docs suggest), which
#: then moves every vehicle sideways by its own dynamics: the background differs in that.
SUMO_DRIVER_ARGS = {
    "planner": ("--lanechange.duration", "3"),
    "cchdm": ("--lanechange.duration", "3"),  # the reference drivers: the planner's background
    "fsm": ("--lanechange.duration", "3"),
    "lc2013": ("--lanechange.duration", "3"),
    "sl2015": ("--lateral-resolution", "0.8"),
}


@dataclasses.dataclass(frozen=True, slots=True)
class RunStart:
    """How one run starts (:func:`plan_start`)."""

    start: str  # "prefill", "model" or "warmup" (runner.sim.start)
    driver: str  # who drives the ego (ego.driver)
    settle: float  # [s] SUMO time at which the actors are placed
    background: tuple[BackgroundVehicle, ...]  # inserted along the road at t = 0
    ego_x: float  # [m] the ego's front bumper when the actors are placed
    placement: Placement  # what is cleared, where each actor goes


def plan_start(
    sc: Scenario, folder: Path, *, start: str = "prefill", warmup_extra: float = 0.0
) -> RunStart:
    """The start of a run of ``sc``; the pre-run (``start="prefill"``) writes its route file
    into ``folder``.

    ``warmup_extra`` [s] lengthens the warm-up (``start="warmup"``: the benchmarks' reference
    in steady state).
    """
    if start not in STARTS:
        raise ValueError(f"start = {start!r}: must be one of {', '.join(STARTS)}")
    driver = sc.ego.driver
    settle = settle_time(sc, start, warmup_extra)
    tr = sc.traffic
    background: list[BackgroundVehicle] = []
    if start == "prefill" and tr.flow > 0:
        background = sumo_background(sc, folder, sumo_args=SUMO_DRIVER_ARGS[driver])
    elif start == "model" and tr.flow > 0:
        background = steady_background(
            sc.scenario.seed, flow_per_lane=tr.flow, speed_mean=tr.speed_mean,
            speed_dev=tr.speed_dev, x_to=prefill_end(sc), upstream=EMULATED_UPSTREAM,
        )  # fmt: skip
    x0 = ego_start_x(sc, start)
    return RunStart(start, driver, settle, tuple(background), x0, placement(sc, x0))


def start_traffic(
    sc: Scenario,
    folder: Path,
    plan: RunStart,
    *,
    backend: str = "libsumo",
    gui: bool = False,
    fcd_file: str | Path | None = None,
    gui_quit_on_end: bool = True,
    collision_check: bool = False,
) -> SumoAdapter:
    """Start SUMO on the run's background and drive it to the instant the actors are placed.

    Parameters
    ----------
    sc
        The validated scenario.
    folder
        Where the route file is written (it must exist until the simulation is closed).
    plan
        The run's start (:func:`plan_start`).
    backend, gui, fcd_file, collision_check
        As for :func:`runner.sim.simulation.run_scenario`.
    gui_quit_on_end
        As for :meth:`runner.sim.sumo_adapter.SumoAdapter.start`.

    Returns
    -------
    SumoAdapter
        The running simulation at ``plan.settle``; the caller closes it.
    """
    tr = sc.traffic
    routes = write_routes(
        folder / "run.rou.xml",
        flow_per_lane=tr.flow,
        speed_mean=tr.speed_mean,
        speed_dev=tr.speed_dev,
        end_time=plan.settle + sc.scenario.duration + 10.0,
        prefill=list(plan.background),
        **_ego_type_args(sc, plan.driver),
    )
    sim = SumoAdapter()
    sim.start(
        NET_FILE, routes, step_length=sc.scenario.step_length, seed=sc.scenario.seed,
        backend=backend, gui=gui, fcd_file=fcd_file, ssm_vehicle=EGO_ID,
        extra_args=SUMO_DRIVER_ARGS[plan.driver], gui_quit_on_end=gui_quit_on_end,
        collision_check=collision_check,
    )  # fmt: skip
    try:
        if plan.background:
            sim.step()
            # the pre-filled road keeps every vehicle safe to insert; one SUMO still refused would
            # be inserted later at a place that is no longer free: it goes
            sim.remove_pending(prefix=PREFILL_PREFIX)
        while sim.time < plan.settle - 1e-9:
            sim.step()
    except BaseException:  # a failure or Ctrl-C, maybe within a traci message
        sim.abort()
        raise
    return sim


def place_actors(sim: SumoAdapter, sc: Scenario, plan: RunStart) -> frozenset[str]:
    """Clear the road and insert the actors as ``plan`` places them (one SUMO step), hold the
    scripted ones at their speeds and hand a SUMO-driven ego to SUMO.

    Returns
    -------
    frozenset[str]
        The background removed after the insertion step (cars that began to change into the
        ego's lane in it): the step's subscription results still hold them.
    """
    place = plan.placement
    for lane, lo, hi in place.clear:
        sim.remove_vehicles_between(lo, hi, lanes=[lane])
    by_sumo = plan.driver in SUMO_DRIVERS
    for a in place.actors:
        is_ego = a.id == EGO_ID
        sim.add_vehicle(
            a.id, a.type, a.lane, a.front, a.speed,
            max_speed=sc.ego.target_speed if is_ego else a.speed,
            lane_changes=is_ego and by_sumo, force=True,
        )  # fmt: skip
    sim.step()
    sim.check_inserted(place.ids)
    # a background car that began to change into the ego's lane in this step (it saw the lane
    # cleared before the actors were inserted) would cut in at t = 0: it goes too
    lane, lo, hi = place.recheck
    cut_ins = sim.moving_into(lane, lo, hi, keep=place.ids)
    sim.remove(cut_ins)
    for a in place.actors:
        if a.held:
            sim.hold_speed(a.id, a.speed)
    if by_sumo:
        sim.release(EGO_ID)
    return frozenset(cut_ins)


def _ego_type_args(sc: Scenario, driver: str) -> dict[str, Any]:
    """Route-file options for the ego's type: its limits, and SUMO's lane-change model."""
    return {
        "ego_accel": sc.planner.a_max,
        "ego_decel": -sc.planner.a_min,
        "ego_lc_model": "SL2015" if driver == "sl2015" else "LC2013",
    }
