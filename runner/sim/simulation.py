"""One closed-loop run: SUMO traffic, the ego driven by the behaviour planner.

The loop is four verbs each step: observe (the ego and its neighbours, from SUMO), plan (the pure
planner of ``lcplanner``), apply (``moveToXY`` along the trajectory while a manoeuvre runs, with
its speed given to SUMO too; otherwise the plan's longitudinal command, its speed given to SUMO
with speed mode 0 so that SUMO moves the ego along its lane at exactly that speed; SUMO's car
following only for a planner that gives no longitudinal command), record (one trace row). Only
:mod:`runner.sim.sumo_adapter` talks to SUMO.

A run is three parts: the start, computed once as a value (:mod:`runner.sim.setup`: the
background, the settling, the actors' places), the stepping here, and the measures of the
finished run (:mod:`runner.sim.metrics`). The actors' scripted motion is
:class:`runner.sim.actors.ActorScript`'s.

Timing: a move commanded before a step is applied at the end of that step, so the position planned
for ``t + dt`` is sent before stepping from ``t``, and the trace row of ``t + dt`` holds both the
executed and the planned position for that same instant.
"""

from __future__ import annotations

import collections
import dataclasses
import inspect
import math
import tempfile
import time as wallclock
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from lcplanner.longitudinal import LonCommand
from lcplanner.observation import (
    DecisionKind,
    EgoState,
    Manoeuvre,
    Observation,
    Phase,
    Plan,
    PlannerState,
    Road,
    VehicleState,
    builder,
)
from lcplanner.params import PlannerParams
from runner.config import Scenario
from runner.results import TRACE_COLUMNS
from runner.road import LANE_WIDTH, N_LANES
from runner.sim.actors import EGO_ID, ActorScript, is_scripted, path_ids
from runner.sim.metrics import judge, start_unavoidable, summary_row, trace_gaps
from runner.sim.network import lane_center_y
from runner.sim.safety_monitor import SafetyMonitor
from runner.sim.setup import (
    DRIVERS,
    REFERENCE_DRIVERS,
    SUMO_DRIVERS,
    RunStart,
    place_actors,
    plan_start,
    start_traffic,
)
from runner.sim.start import PRUNE_INTERVAL, prune_bounds
from runner.sim.sumo_adapter import SumoAdapter
from runner.sim.traffic import BACKGROUND_MAX_SPEED

_NO_XY = (math.nan, math.nan)
_LANE_CENTER = tuple(lane_center_y(lane) for lane in range(N_LANES))  # [m] y of each lane's centre
_new_ego, _new_observation = builder(EgoState), builder(Observation)  # one of each a step

Planner = Callable[[Observation, PlannerState, PlannerParams], Plan]


@dataclasses.dataclass(frozen=True, slots=True)
class RunResult:
    """A finished run: its summary row, its trace (columns of equal length) and the planner's
    decision time of every step [s] (not in the summary: timings differ between runs).

    ``actor_paths`` maps the named actors (``lead`` = B, ``target_lead``, ``target_lag``) to an
    array (n, 2) of their front-bumper x, y [m] at every trace row; NaN where the actor was not
    within the ego's sensing range (for the figures: the neighbours' paths).
    """

    summary: dict[str, Any]
    trace: dict[str, np.ndarray | list]
    decision_times: np.ndarray
    actor_paths: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    manoeuvres: tuple[tuple[str, Manoeuvre], ...] = ()  # (phase, manoeuvre) of every one started
    # for the animation (neighbours.csv, manoeuvres.csv): the run time [s] at which each of
    # ``manoeuvres`` was decided, the simulation time [s] of run time 0, and (only with
    # ``run_scenario(..., keep_seen=True)``) per trace row the run time, the ego's state and
    # every vehicle within sensing range
    manoeuvre_times: tuple[float, ...] = ()
    t_start: float = 0.0
    seen: tuple[tuple[float, VehicleState, tuple[VehicleState, ...]], ...] = ()

    def trace_frame(self):
        """The trace as a pandas DataFrame (imported here: the loop itself does not need it)."""
        import pandas as pd

        return pd.DataFrame({c: self.trace[c] for c in TRACE_COLUMNS})


def _default_planner() -> Planner:
    from lcplanner.behaviour import plan

    return plan


@dataclasses.dataclass(frozen=True, slots=True)
class Variant:
    """How a run is done, for research and benchmarks (:func:`run_variant`); the defaults are
    every user-facing run's (:func:`run_scenario`).

    Attributes
    ----------
    start
        How the background reaches steady state before the actors are placed
        (:mod:`runner.sim.start`): ``"prefill"``, a road filled at t = 0 from SUMO's coarse
        pre-run (:mod:`runner.sim.prerun`) and settled for a few seconds; ``"model"``, the same
        from the Newell model of the road; or ``"warmup"``, the older long warm-up of an empty
        road (the last two kept to compare).
    warmup_extra
        [s] with ``start="warmup"``: that much longer a warm-up
        (:func:`runner.sim.start.warmup_time`).
    measure
        False (with a SUMO driver only): just step SUMO after placing the actors, with no
        observation or recording at all; the summary is then mostly empty. The benchmark's
        baseline of SUMO's own cost.
    collision_check
        Let SUMO check for collisions too, besides the runner's own overlap check (which finds
        every contact SUMO finds): the same run, about 1.4 times dearer; a collision's message
        then says which of the two found it.
    """

    start: str = "prefill"
    warmup_extra: float = 0.0
    measure: bool = True
    collision_check: bool = False


def run_scenario(
    sc: Scenario,
    *,
    planner: Planner | None = None,
    backend: str = "libsumo",
    gui: bool = False,
    view: Any = None,
    fcd_file: str | Path | None = None,
    keep_seen: bool = False,
    verdict: bool = True,
) -> RunResult:
    """Run one scenario in SUMO and return its summary and trace.

    ``sc.ego.driver`` drives the ego: ``"planner"`` (``planner``); ``"cchdm"`` / ``"fsm"``, a
    reference driver of UN R157 (:mod:`lcplanner.reference`), given the observation the planner
    gets each step, its acceleration integrated to the speed the ego is driven at along its
    lane, which it never leaves; ``"lc2013"`` / ``"sl2015"``, SUMO alone, with that lane-change
    model (the comparison baseline). A run that ends in a collision is judged (``verdict``):
    the scenario's reference driver (``scenario.reference``) drives the same concrete scenario,
    same seed and traffic, and the summary's ``preventable`` says whether it avoided a
    collision (:func:`judge`).

    Parameters
    ----------
    sc
        The validated scenario.
    planner
        The behaviour planner, ``plan(observation, state, params) -> Plan``; default
        :func:`lcplanner.behaviour.plan`.
    backend
        ``"libsumo"`` (in-process) or ``"traci"`` (SUMO as a subprocess; needed for ``gui``).
    gui
        Show the run in ``sumo-gui`` (traci only, needs a display).
    view
        With ``gui`` (required then): the view that follows the ego in sumo-gui, a
        :class:`runner.views.gui.GuiView`; the simulation calls its ``start(loop)`` and
        ``update(loop)`` and imports none of the pictures.
    fcd_file
        Also write SUMO's floating car data of the ego to this file.
    keep_seen
        Keep the ego's and the neighbours' states of every step in ``RunResult.seen`` (what
        ``lcsim run`` writes to neighbours.csv). Off by default: a sweep does not need them, and
        an hour-long run would hold some hundred MB of them.
    verdict
        Judge a collision by the reference driver's run (:func:`judge`; one more run, only after
        a collision, not counted in ``wall_s``); False leaves ``preventable`` empty.
    """
    return run_variant(
        sc, Variant(), planner=planner, backend=backend, gui=gui, view=view,
        fcd_file=fcd_file, keep_seen=keep_seen, verdict=verdict,
    )  # fmt: skip


def run_variant(sc: Scenario, variant: Variant, **options: Any) -> RunResult:
    """:func:`run_scenario` done another way (:class:`Variant`: another start, SUMO's own
    collision check, SUMO alone without the loop): the benchmarks' and the studies' runs. The
    reference driver's run that judges a collision is done the same way.

    ``options`` are :func:`run_scenario`'s keywords, checked and completed by its signature.
    """
    given = _RUN_SCENARIO.bind(sc, **options)
    given.apply_defaults()
    planner, backend, gui, view, fcd_file, keep_seen, verdict = (
        given.arguments[k]
        for k in ("planner", "backend", "gui", "view", "fcd_file", "keep_seen", "verdict")
    )
    driver = sc.ego.driver
    if not variant.measure and driver not in SUMO_DRIVERS:
        raise ValueError("measure=False needs a SUMO driver: the others need observations")
    if driver not in DRIVERS:
        raise ValueError(f"driver = {driver!r}: must be one of {', '.join(DRIVERS)}")
    wall0 = wallclock.perf_counter()
    plan_fn = (planner or _default_planner()) if driver == "planner" else None
    if gui and view is None:
        # the view draws into sumo-gui (runner.views.gui.GuiView); the simulation does not
        # import the pictures: the caller hands it one
        raise ValueError("gui=True needs a view: pass view=runner.views.gui.GuiView(...)")
    with tempfile.TemporaryDirectory(prefix="lcsim-") as tmp:
        start = plan_start(sc, Path(tmp), start=variant.start, warmup_extra=variant.warmup_extra)
        sim = start_traffic(
            sc, Path(tmp), start, backend=backend, gui=gui, fcd_file=fcd_file,
            gui_quit_on_end=view.quit_on_end if gui else True,
            collision_check=variant.collision_check,
        )  # fmt: skip
        try:
            loop = _Loop(sim, sc, plan_fn, driver, view if gui else None)
            if not keep_seen:
                loop.seen = None
            loop.place_actors(start)
            loop.run() if variant.measure else loop.step_only()
            summary = loop.summary()
            trace = loop.trace()
        except BaseException:  # a failure or Ctrl-C, maybe within a traci message
            sim.abort()
            raise
        sim.close()
    summary["wall_s"] = round(wallclock.perf_counter() - wall0, 3)
    if verdict:
        judge(
            sc, summary, driver,
            lambda ref: run_variant(
                sc.with_values({"ego.driver": ref}), variant, verdict=False
            ).summary,
        )  # fmt: skip
    return RunResult(
        summary, trace, np.asarray(loop.decision_s), loop.actor_paths(), tuple(loop.manoeuvres),
        tuple(loop.manoeuvre_times), loop.t_start, tuple(loop.seen or ()),
    )  # fmt: skip


_RUN_SCENARIO = inspect.signature(run_scenario)


def run_summary(sc: Scenario) -> dict[str, Any]:
    """One run's summary row (the sweeps' run function)."""
    return run_scenario(sc).summary


class _Loop:
    """State of one run; each tick: observe, plan, apply, record."""

    def __init__(
        self, sim: SumoAdapter, sc: Scenario, planner: Planner | None, driver: str, view=None
    ):
        self.sim = sim
        self.view = view  # runner.views.gui.GuiView, or None without sumo-gui
        self.sc = sc
        self.params = sc.planner
        self.planner = planner
        self.driver = driver
        # a reference driver of UN R157 drives the ego (lcplanner.reference), or None
        self.reference = _new_reference(driver) if driver in REFERENCE_DRIVERS else None
        self.reference_state: tuple[bool, bool, str] | None = (False, False, "")  # its record
        self.dt = sc.scenario.step_length
        self.road = Road(lane_width=LANE_WIDTH, n_lanes=N_LANES, right_center=lane_center_y(0))
        self.home = sc.ego.lane
        self.state = PlannerState()
        self.phase_text = self.state.phase.value  # the trace's phase column, set with state
        self.t_start = 0.0
        self.controlled = False  # the ego is being moved with moveToXY
        # the planner's longitudinal command of this step (Plan.longitudinal)
        self.lon: LonCommand | None = None
        self.lon_commanded: tuple[float, float, float] | None = None  # (time, speed, x'') moved to
        self.rows: list[tuple] = []
        self.monitor = SafetyMonitor(EGO_ID, sumo_checks=sim.collision_check)
        self.ssm_ttc = math.inf  # [s] SUMO's SSM device's smallest TTC so far (record)
        self.first_change: Manoeuvre | None = None
        self.manoeuvres: list[tuple[str, Manoeuvre]] = []
        self.manoeuvre_times: list[float] = []
        self.seen: list[tuple[float, VehicleState, tuple[VehicleState, ...]]] | None = []
        self.fallbacks: list[str] = []
        self.decision_s: list[float] = []
        self.reason = ""
        self.lag_start: float | None = None  # time the scripted target-lane manoeuvres start
        self.reference_command = (math.nan, sc.ego.speed, 0.0)  # (time, speed, x'') next step
        self.neighbours: tuple[VehicleState, ...] = ()
        self.planned: tuple[float, float] | None = None
        self.commanded: tuple[float, tuple[float, ...]] = (math.nan, ())  # (time, state) moved to
        self.commanded_by: Manoeuvre | None = None
        self.row_reason = ""
        self.prev_y: collections.deque[float] = collections.deque(maxlen=3)  # last three y
        # the named actors' x, y at every trace row, one row after the other (actor_paths)
        self.actor_xy: list[float] = []
        self._paths: tuple[int, dict[str, np.ndarray]] | None = None  # (values, actor_paths)
        self.passed_at = math.nan  # [s] when the ego's rear first passed B's front
        self.emergency_brakes = 0  # episodes of the planner's emergency braking (Plan.emergency)
        self.emergency_now = False
        self.start_unavoidable = False
        self.ego_start: VehicleState | None = None  # the ego at run time 0
        self.actor_ids: tuple[str, ...] = ()  # the named vehicles placed (ego first)
        self.prune_at = math.inf  # [s] next removal of the background out of reach
        self.known_x: dict[str, tuple[float, float]] = {}  # id -> (x [m], time [s]) last read
        self.scripted = is_scripted(sc)  # any scripted actor (else apply skips the script)
        self.script: ActorScript | None = None  # made when the actors are placed
        self.path_ids = path_ids(sc)  # the named actors whose paths are kept (actor_paths)
        self.path_column = {vid: 2 * i for i, vid in enumerate(self.path_ids)}  # its x in a row
        self.no_paths = _NO_XY * len(self.path_ids)
        self._trace: tuple[int, dict[str, np.ndarray | list]] | None = None  # (rows, columns)

    # -- set-up -----------------------------------------------------------------------------
    def place_actors(self, start: RunStart) -> None:
        """Clear the actors' places and insert them (:func:`runner.sim.setup.place_actors`),
        and take the run's first observation."""
        sim = self.sim
        gone = place_actors(sim, self.sc, start)
        self.actor_ids = start.placement.ids
        self.script = ActorScript(sim, self.sc, sim.time, self.actor_ids)
        self.t_start = self.now = sim.time
        self.ego_now = sim.state(EGO_ID)
        # the step's subscription results still hold the background removed after it
        self.neighbours = tuple(
            n for n in sim.neighbours(EGO_ID, self.params.sensing_range) if n.id not in gone
        )
        self.start_unavoidable = start_unavoidable(self.ego_now, self.neighbours, self.params)
        self.ego_start = self.ego_now
        self.prune_at = self.t_start

    def prune(self, now: float) -> None:
        """Every :data:`runner.sim.start.PRUNE_INTERVAL`, remove the background that can no
        longer come within the ego's sensing range before the run ends
        (:func:`runner.sim.start.prune_bounds`).
        """
        if now < self.prune_at - 1e-9:
            return
        self.prune_at = now + PRUNE_INTERVAL
        self.sim.remove(self.out_of_reach(now))

    def out_of_reach(self, now: float) -> list[str]:
        """Ids of the background that can no longer come within the ego's sensing range.

        A vehicle's x is read from SUMO only where the last one read cannot decide: no vehicle
        drives backwards, and none of the background faster than its type's top speed
        (BACKGROUND_MAX_SPEED, SUMO's cap), so one whose last x was (1 m) inside the bounds and
        that cannot have passed the one ahead since stays, one that cannot have reached the
        one behind goes (1 % and 1 m to spare). The same ids as reading every x.
        """
        sim = self.sim
        ids = sim.vehicle_ids()
        if EGO_ID not in ids:
            return []
        actors = [sim.front_x(a) for a in self.actor_ids[1:] if a in ids]
        left = self.t_start + self.sc.scenario.duration - now
        behind, ahead = prune_bounds(self.sc, sim.front_x(EGO_ID), actors, left)
        known = self.known_x
        gone = []
        for v in ids:
            if v in self.actor_ids:
                continue
            last = known.get(v)
            if last is not None:
                x0, t0 = last
                farthest = x0 + 1.01 * BACKGROUND_MAX_SPEED * (now - t0) + 1.0
                if farthest < behind:
                    gone.append(v)
                    continue
                if x0 - 1.0 >= behind and farthest <= ahead:
                    continue
            x = known[v] = (sim.front_x(v), now)
            if x[0] < behind or x[0] > ahead:
                gone.append(v)
        return gone

    # -- the loop ---------------------------------------------------------------------------
    def run(self) -> None:
        end = self.t_start + self.sc.scenario.duration - 1e-9
        if self.view is not None:
            self.view.start(self)
        while self.now < end:
            self.prune(self.now)
            obs = self.observe()
            self.decide(obs)
            self.apply(obs.time)
            self.sim.step()
            self.record()
            if self.view is not None:
                self.view.update(self)
            if self.monitor.collided:
                break

    def step_only(self) -> None:
        end = self.t_start + self.sc.scenario.duration - 1e-9
        while (now := self.sim.time) < end:
            self.prune(now)
            self.sim.step()

    def observe(self) -> Observation:
        st = self.ego_now
        m = self.state.manoeuvre
        now = self.now
        lon = self.lon_commanded
        # EgoState(x, y, speed, acc, lat_speed, lat_acc, lat_jerk, length, width, lane), by
        # position (faster than by keyword, every step)
        if self.controlled and lon is not None:
            # driven by the planner's longitudinal command: the state it gave for now
            ego = _new_ego(st.x, st.y, lon[1], lon[2], 0.0, 0.0, 0.0, st.length, st.width, st.lane)
        elif self.controlled and m is not None:
            # the state the last move was planned for is the state now (moves land exactly)
            t_k, k = self.commanded
            if t_k != now or self.commanded_by is not m:
                k = m.state_at(now)
            ego = _new_ego(st.x, st.y, k[2], k[4], k[3], k[5], k[7], st.length, st.width, st.lane)
        else:
            ego = _new_ego(
                st.x, st.y, st.speed, st.acc, 0.0, 0.0, 0.0, st.length, st.width, st.lane
            )
        # Observation(time, ego, neighbours, road, target_speed, home_lane)
        return _new_observation(
            now, ego, self.neighbours, self.road, self.sc.ego.target_speed, self.home
        )

    def decide(self, obs: Observation) -> None:
        if self.reference is not None:
            self._decide_reference(obs)
            return
        if self.planner is None:
            return
        t0 = wallclock.perf_counter()
        plan = self.planner(obs, self.state, self.params)
        self.decision_s.append(wallclock.perf_counter() - t0)
        new = plan.state
        if new.manoeuvre is not None and new.manoeuvre is not self.state.manoeuvre:
            self.manoeuvres.append((new.phase.value, new.manoeuvre))
            self.manoeuvre_times.append(round(obs.time - self.t_start, 6))
            if self.first_change is None and new.phase is Phase.CHANGE:
                self.first_change = new.manoeuvre
            if new.manoeuvre.decision.kind is not DecisionKind.EQ9:
                self.fallbacks.append(new.manoeuvre.fallback)
        if plan.reason:
            self.reason = plan.reason
        was_emergency = self.emergency_now
        if plan.emergency and not self.emergency_now:
            self.emergency_brakes += 1
        self.emergency_now = plan.emergency
        self.lon = plan.longitudinal
        # the trace shows the reason where the decision changes the phase or the manoeuvre
        # (a slow-down, an emergency braking) or starts emergency braking
        changed = new.phase is not self.state.phase or new.manoeuvre is not self.state.manoeuvre
        started = plan.emergency and not was_emergency
        self.row_reason = plan.reason if changed or started else ""
        if new.phase is not self.state.phase:
            self.phase_text = new.phase.value
        self.state = new

    def _decide_reference(self, obs: Observation) -> None:
        """The reference driver's step: its acceleration for the next step, integrated to the
        speed the ego is driven at (applied like the planner's longitudinal command)."""
        ref = self.reference
        assert ref is not None  # for the type checker: decide calls this only with one
        t0 = wallclock.perf_counter()
        acc = ref.step(obs, self.dt)
        self.decision_s.append(wallclock.perf_counter() - t0)
        v = max(obs.ego.speed + acc * self.dt, 0.0)
        self.reference_command = (obs.time + self.dt, v, acc)
        rec = ref.last
        state = (rec.reacting, rec.braking, rec.target) if rec is not None else None
        if state != self.reference_state:
            self.row_reason = _reference_reason(ref.name, rec)
            self.reference_state = state

    def apply(self, now: float) -> None:
        sim = self.sim
        if self.first_change is not None and self.lag_start is None:
            self.lag_start = self.first_change.t0
        t_next = now + self.dt
        if self.scripted and self.script is not None:
            self.script.apply(now, t_next, self.lag_start)
        m = self.state.manoeuvre
        if self.reference is not None:
            # the reference driver's speed, along the lane (drive_at keeps the lateral place)
            self.lon_commanded = self.reference_command
            sim.drive_at(EGO_ID, self.reference_command[1])
            self.planned = None
            self.controlled = True
        elif m is not None and now < m.t_end - 1e-9:
            k = m.state_at(t_next)
            sim.drive_to(EGO_ID, k[0], k[1], math.atan2(k[3], k[2]), k[2])
            self.planned = (k[0], k[1])
            self.commanded, self.commanded_by = (t_next, k), m
            self.lon_commanded = None
            self.controlled = True
        elif self.lon is not None:
            # the planner's longitudinal command: SUMO drives the ego along its lane (at the
            # lane centre, where every manoeuvre ends) at exactly the planned speed
            _, v, a = self.lon.state_at(t_next)
            sim.drive_at(EGO_ID, v)
            self.planned = None
            self.lon_commanded = (t_next, v, a)
            self.controlled = True
        else:
            self.planned = None
            self.lon_commanded = None
            if self.controlled:
                sim.release(EGO_ID)
                self.controlled = False

    def record(self) -> None:
        sim = self.sim
        self.ego_now, self.neighbours = st, neighbours = sim.around(
            EGO_ID, self.params.sensing_range
        )
        self.now = now = sim.time
        t_run = round(now - self.t_start, 6)
        if self.seen is not None:
            self.seen.append((t_run, st, neighbours))
        row = list(self.no_paths)  # x, y of each named actor; NaN where it is not seen
        b = None
        path_column = self.path_column
        for v in neighbours:
            column = path_column.get(v.id)
            if column is not None:
                row[column], row[column + 1] = v.x, v.y
                if column == 0:
                    b = v  # B, the lead (ACTOR_IDS[0])
        self.actor_xy += row
        if b is not None and math.isnan(self.passed_at) and st.x - st.length > b.x:
            self.passed_at = t_run
        self.monitor.update(t_run, st, neighbours, sim.collisions())
        # the device's minTTC is over its encounters active now, not over the run (it forgets
        # an encounter once it has ended): its running minimum is kept here
        self.ssm_ttc = min(self.ssm_ttc, sim.ssm_min_ttc(EGO_ID))
        lane = st.lane
        self.prev_y.append(st.y)
        if len(self.prev_y) >= 3:
            y2, y1, y0 = self.prev_y
            lat_acc = (y0 - 2.0 * y1 + y2) / self.dt**2
        else:
            lat_acc = 0.0
        gaps = trace_gaps(st, neighbours, lane, self.params.sensing_range)
        planned = self.planned or _NO_XY
        self.rows.append((
            t_run, st.x, st.y, st.speed, lane, st.y - _LANE_CENTER[lane], st.acc, lat_acc,
            self.phase_text, planned[0], planned[1], *gaps, self.row_reason,
        ))  # fmt: skip
        self.row_reason = ""

    # -- results ----------------------------------------------------------------------------
    def actor_paths(self) -> dict[str, np.ndarray]:
        # made once for the summary (B's path) and the result
        if self._paths is not None and self._paths[0] == len(self.actor_xy):
            return self._paths[1]
        width = 2 * len(self.path_ids)
        a = np.array(self.actor_xy, float).reshape(len(self.actor_xy) // width, width)
        paths = {vid: a[:, 2 * i : 2 * i + 2] for i, vid in enumerate(self.path_ids)}
        self._paths = (len(self.actor_xy), paths)
        return paths

    def trace(self) -> dict[str, np.ndarray | list]:
        if self._trace is not None and self._trace[0] == len(self.rows):
            return self._trace[1]
        out = self._columns()
        self._trace = (len(self.rows), out)
        return out

    def _columns(self) -> dict[str, np.ndarray | list]:
        cols = list(zip(*self.rows, strict=True)) if self.rows else [()] * len(TRACE_COLUMNS)
        out: dict[str, np.ndarray | list] = {}
        for name, values in zip(TRACE_COLUMNS, cols, strict=True):
            out[name] = list(values) if name in ("phase", "reason") else np.asarray(values)
        return out

    def summary(self) -> dict[str, Any]:
        """The run's summary row (:func:`runner.sim.metrics.summary_row`)."""
        return summary_row(self)


def _new_reference(name: str) -> Any:
    """A fresh reference driver (imported here: a planner run does not need the module)."""
    from lcplanner.reference import new_driver

    return new_driver(name)


def _reference_reason(name: str, rec: Any) -> str:
    """The trace's reason where the reference driver's state changes (from its DriverRecord)."""
    if rec is None:
        return ""
    what = "braking" if rec.braking else "reacting" if rec.reacting else "not braking"
    return f"{name}: {what}" + (f" for {rec.target} {rec.gap:.1f} m ahead" if rec.target else "")
