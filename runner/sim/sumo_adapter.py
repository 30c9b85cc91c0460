"""The one module that talks to SUMO (libsumo or traci); everything else sees plain values.

Conventions of the values returned (checked in ``tests/runner/test_sumo_adapter.py`` and
``docs/sumo-probes.md``):

- States are ``lcplanner.observation.VehicleState``, so they go straight into an observation.
- ``x, y`` is SUMO's vehicle position, the centre of the **front bumper**; the rear bumper
  centre is ``length`` behind it along the heading.
- ``heading`` is the direction of travel in radians from +x, counterclockwise (to the left is
  positive); SUMO's own angle is navigational degrees (0 = north, clockwise).
- ``lane`` is the lane SUMO has the vehicle on: the lane that contains the front bumper centre. A
  vehicle moved with :meth:`SumoAdapter.move_to_xy` belongs to one lane only, even while it
  straddles the lane line, and SUMO checks collisions only within that lane, so a straddling
  vehicle's overlap with the other lane goes unreported: the runner needs its own overlap check.
- Gaps are bumper to bumper (SUMO's ``getLeader`` subtracts the follower's minGap; added back here).

libsumo allows one simulation per process: use one adapter at a time and always :meth:`close`
it (the adapter is a context manager).
"""

from __future__ import annotations

import contextlib
import io
import math
import operator
import os
import subprocess
import tempfile
from collections.abc import Iterable, Sequence
from typing import Any

import traci.constants as tc

from lcplanner.observation import VehicleState, builder
from runner.sim.network import EDGE_ID, ROUTE_ID, lane_center_y
from runner.sim.sumo_process import GuiUnavailable, SumoStartError, command_line

BACKENDS = ("libsumo", "traci")
GUI_VIEW = "View #0"  # sumo-gui's main view


# Speed mode 31 (SUMO's default): safe speed, acceleration and deceleration limits, right of way.
_DEFAULT_SPEED_MODE = 31

#: the variables subscribed to every step; a vehicle's length and width, fixed by its type, are
#: read once per vehicle instead (SumoAdapter._size): fewer values for SUMO to hand over each step
_STATE_VARS = (
    tc.VAR_POSITION,
    tc.VAR_SPEED,
    tc.VAR_ACCELERATION,
    tc.VAR_ANGLE,
    tc.VAR_LANE_INDEX,
)


def _num(x: float) -> str:
    return repr(float(x))


class SumoAdapter:
    """A running SUMO simulation, driven step by step.

    Typical use::

        with SumoAdapter() as sim:
            sim.start(NET_FILE, route_file, step_length=0.05, seed=42, ssm_vehicle="ego")
            while sim.time < warm_up:
                sim.step()
            sim.remove_vehicles_between(x0 - 200.0, x0 + 300.0)
            sim.add_vehicle("ego", "ego", lane=0, pos=x0, speed=27.8, max_speed=36.1)
            sim.step()
    """

    def __init__(self) -> None:
        self._sumo: Any = None
        self._proc: subprocess.Popen | None = None  # the SUMO process of the traci backend
        self._keep_gui = False
        self._step_length = 0.0
        self._collision_check = False  # whether SUMO checks for collisions (start())
        self._min_gap: dict[str, float] = {}
        self._context: dict[str, float] = {}
        self._subscribed: set[str] = set()
        self._driven: set[str] = set()  # vehicles given their speed by drive_to (speed mode 0)
        self._sizes: dict[str, tuple[float, float]] = {}  # (length, width) [m] by id
        # SUMO's time and step in its own unit, integer milliseconds: time is counted here
        # instead of asked for (twice a step); SUMO's getTime is exactly ms / 1000
        self._now_ms = 0
        self._step_ms = 0

    # ------------------------------------------------------------------ life cycle
    def start(
        self,
        net_file: str | os.PathLike[str],
        route_file: str | os.PathLike[str],
        *,
        step_length: float,
        seed: int,
        backend: str = "libsumo",
        gui: bool = False,
        fcd_file: str | os.PathLike[str] | None = None,
        ssm_vehicle: str | None = None,
        ssm_range: float = 100.0,
        extra_args: Sequence[str] = (),
        gui_quit_on_end: bool = True,
        collision_check: bool = False,
    ) -> None:
        """Start SUMO on the network and route file.

        Parameters
        ----------
        net_file, route_file
            SUMO network and route files.
        step_length
            [s] simulation step.
        seed
            SUMO's random seed; the same seed gives the same run with either backend.
        backend
            ``"libsumo"`` (in-process, fast) or ``"traci"`` (a SUMO subprocess; needed for the GUI).
        gui
            Run ``sumo-gui`` (only with ``backend="traci"``).
        fcd_file
            If given, write floating car data (x, y, angle, speed, lane, posLat) of every
            vehicle to this file.
        ssm_vehicle
            Id of the vehicle (added later) whose SSM device is read with :meth:`ssm_min_ttc`;
            given, the SSM measures are configured. The device itself comes from the vehicle's
            type (``<param key="has.ssm.device" value="true"/>``, as the route file's ``ego``
            type has it), not from ``--device.ssm.explicit``: libsumo keeps the explicit ids of
            the first simulation of a process for all later ones.
        ssm_range
            [m] detection range of the SSM device.
        extra_args
            Further SUMO command line arguments, appended last.
        collision_check
            Let SUMO check for collisions (contact only: ``--collision.action warn
            --collision.mingap-factor 0``), read with :meth:`collisions`. Off by default
            (``--collision.action none``): the check is about half of SUMO's step in this
            project's traffic, it changes nothing in the traffic (a "warn" collision only
            records), and the runner's own overlap check finds every contact SUMO finds and the
            ones across the lane line that SUMO misses (docs/sumo-probes.md).
        gui_quit_on_end
            With ``gui``: close the window when the run ends; False leaves it open
            (:meth:`close` then returns without waiting for it).
        """
        if self._sumo is not None:
            raise RuntimeError("this adapter is already running a simulation; close() it first")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if gui and backend != "traci":
            raise ValueError("gui=True needs backend='traci' (the PyPI libsumo has no GUI)")
        if step_length <= 0.0:
            raise ValueError(f"step_length must be > 0 s, got {step_length}")
        args = command_line(
            net_file, route_file, step_length=step_length, seed=seed, gui=gui,
            fcd_file=fcd_file, ssm_vehicle=ssm_vehicle, ssm_range=ssm_range,
            extra_args=extra_args, gui_quit_on_end=gui_quit_on_end,
            collision_check=collision_check,
        )  # fmt: skip
        if backend == "libsumo":
            import libsumo

            libsumo.start(args)
            self._sumo = libsumo
        else:
            self._sumo, self._proc = _start_traci(args, gui)
            self._keep_gui = gui and not gui_quit_on_end
        self._step_length = float(step_length)
        self._collision_check = bool(collision_check)
        self._now_ms = round(self._sumo.simulation.getTime() * 1000.0)
        self._step_ms = round(self._sumo.simulation.getDeltaT() * 1000.0)  # as SUMO rounded it
        self._min_gap = {}
        self._context = {}
        self._subscribed = set()
        self._driven = set()
        self._sizes = {}
        # y of every vehicle in the ego's context at the last two step times, for their lateral
        # speed from y one step apart (a --lanechange.duration change moves a car sideways at
        # 1.2 m/s; its angle shows only part of that). SUMO's own VAR_SPEED_LAT reports the same
        # speed: reading it would be simpler, but rounds differently, so it would change results
        self._y_now: tuple[float, dict[str, float]] = (math.nan, {})
        self._y_before: tuple[float, dict[str, float]] = (math.nan, {})

    def close(self) -> None:
        """End the simulation (does nothing if none is running).

        A sumo-gui started with ``gui_quit_on_end=False`` keeps its window open: this returns
        at once and the window stays until the user closes it.
        """
        if self._sumo is None:
            return
        sumo, self._sumo = self._sumo, None
        proc, self._proc = self._proc, None
        if proc is None:
            sumo.close()
            return
        try:
            sumo.close(wait=not self._keep_gui)
        except Exception:
            _kill(proc)
            raise

    def abort(self) -> None:
        """End the simulation after a failure or an interrupt, without talking to SUMO.

        An interrupt (Ctrl-C) can land in the middle of a traci message, after which the
        connection cannot be used: the SUMO process is killed instead of being asked to close.
        """
        if self._sumo is None:
            return
        sumo, self._sumo = self._sumo, None
        proc, self._proc = self._proc, None
        if proc is None:
            sumo.close()
            return
        _kill(proc)
        with contextlib.suppress(Exception):
            sumo._socket.close()

    def __enter__(self) -> SumoAdapter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def _s(self) -> Any:
        if self._sumo is None:
            raise RuntimeError("no simulation running: call start() first")
        return self._sumo

    # ------------------------------------------------------------------ time
    def step(self) -> None:
        """Advance by one step; commands given since the last step take effect during it."""
        self._s.simulationStep()
        self._now_ms += self._step_ms

    @property
    def time(self) -> float:
        """[s] current simulation time (SUMO's ``simulation.getTime()``, counted, not asked)."""
        self._s  # noqa: B018  (raises without a simulation, as asking SUMO would)
        return self._now_ms / 1000.0

    @property
    def step_length(self) -> float:
        """[s] simulation step."""
        return self._step_length

    # ------------------------------------------------------------------ vehicles in and out
    def add_vehicle(
        self,
        veh_id: str,
        type_id: str,
        lane: int,
        pos: float,
        speed: float,
        *,
        max_speed: float | None = None,
        lane_changes: bool = True,
        force: bool = False,
    ) -> None:
        """Insert a vehicle on the next step with its front bumper at ``pos`` in ``lane``.

        After the next :meth:`step` the vehicle stands exactly at ``x = pos`` on the lane centre
        with speed ``speed`` (insertion does not move it during that step).

        Parameters
        ----------
        veh_id
            New vehicle id.
        type_id
            A vType of the route file (``ego``, ``lead``, ``actor``, ``background``).
        lane
            0 = right lane, 1 = left lane.
        pos
            [m] x of the front bumper.
        speed
            [m/s] initial speed.
        max_speed
            [m/s] the vehicle's maximum speed, which is its desired speed under car following
            (the controlled types' speedFactor lifts the lane limit above it).
        lane_changes
            False stops SUMO's own lane changes for this vehicle.
        force
            Insert even where SUMO's insertion checks (safe gaps to leader and follower) would
            delay it indefinitely. Without it, an unsafe spot raises after the step in
            :meth:`check_inserted`.
        """
        s = self._s
        self._sizes.pop(veh_id, None)  # an id may come back with another type
        s.vehicle.add(
            veh_id,
            ROUTE_ID,
            typeID=type_id,
            depart="now",
            departLane=str(int(lane)),
            departPos=_num(pos),
            departSpeed=_num(speed),
        )
        if max_speed is not None:
            s.vehicle.setMaxSpeed(veh_id, float(max_speed))
        if not lane_changes:
            s.vehicle.setLaneChangeMode(veh_id, 0)
        if force:
            # A position command on a not yet inserted vehicle inserts it without checks.
            s.vehicle.moveToXY(veh_id, EDGE_ID, int(lane), float(pos), lane_center_y(lane), 90.0, 2)

    def road_state(self) -> list[tuple[int, float, float, float]]:
        """``(lane index, front bumper's lane position [m], speed [m/s], speed factor)`` of every
        vehicle on the road, in SUMO's order of ids (the pre-run's snapshot, runner.sim.prerun)."""
        v = self._s.vehicle
        return [
            (v.getLaneIndex(i), v.getLanePosition(i), v.getSpeed(i), v.getSpeedFactor(i))
            for i in v.getIDList()
        ]

    def pending(self) -> tuple[str, ...]:
        """Ids of added vehicles that SUMO has not been able to insert yet."""
        return tuple(self._s.simulation.getPendingVehicles())

    def remove_pending(self, prefix: str = "") -> list[str]:
        """Withdraw the vehicles (whose id starts with ``prefix``) still waiting for insertion.

        Returns
        -------
        list[str]
            Their ids.
        """
        gone = [v for v in self.pending() if v.startswith(prefix)]
        for veh_id in gone:
            self._s.vehicle.remove(veh_id, tc.REMOVE_VAPORIZED)
            self._sizes.pop(veh_id, None)
        return gone

    def check_inserted(self, veh_ids: Iterable[str]) -> None:
        """Raise ``RuntimeError`` if any of ``veh_ids`` is still waiting for insertion."""
        waiting = set(self.pending())
        stuck = [v for v in veh_ids if v in waiting]
        if stuck:
            raise RuntimeError(f"SUMO could not insert {stuck}: the spot is blocked or unsafe")

    def remove_vehicles_between(
        self,
        x_from: float,
        x_to: float,
        *,
        keep: Iterable[str] = (),
        lanes: Iterable[int] | None = None,
    ) -> list[str]:
        """Remove every vehicle whose body overlaps ``x_from <= x <= x_to``.

        Parameters
        ----------
        x_from, x_to
            [m] the window along the road.
        keep
            Ids not to remove.
        lanes
            Only these lane indices (default: every lane).

        Returns
        -------
        list[str]
            The removed ids. They are gone at once: the space is free for insertion on the
            next step.
        """
        s = self._s
        keep_set = set(keep)
        removed = []
        lane_set = None if lanes is None else {int(lane) for lane in lanes}
        for veh_id in s.vehicle.getIDList():
            if veh_id in keep_set:
                continue
            if lane_set is not None and s.vehicle.getLaneIndex(veh_id) not in lane_set:
                continue
            x_front = s.vehicle.getPosition(veh_id)[0]
            x_back = x_front - s.vehicle.getLength(veh_id)
            if x_front >= x_from and x_back <= x_to:
                s.vehicle.remove(veh_id, tc.REMOVE_VAPORIZED)
                self._sizes.pop(veh_id, None)
                removed.append(veh_id)
        return removed

    def moving_into(
        self, lane: int, x_from: float, x_to: float, *, keep: Iterable[str] = ()
    ) -> list[str]:
        """Ids of the vehicles in another lane whose body overlaps ``x_from <= x <= x_to`` [m]
        and that move sideways towards ``lane`` (SUMO's lateral speed above 0.01 m/s towards
        it: a lane change under way, ``--lanechange.duration`` or the sublane model)."""
        v = self._s.vehicle
        keep_set = set(keep)
        out = []
        for veh_id in v.getIDList():
            if veh_id in keep_set:
                continue
            own = v.getLaneIndex(veh_id)
            if own == lane:
                continue
            towards = 1.0 if lane > own else -1.0  # lane indices grow to the left
            if towards * v.getLateralSpeed(veh_id) <= 0.01:
                continue
            x_front = v.getPosition(veh_id)[0]
            if x_front >= x_from and x_front - v.getLength(veh_id) <= x_to:
                out.append(veh_id)
        return out

    def remove(self, veh_ids: Iterable[str]) -> None:
        """Remove these vehicles from the road (gone at once)."""
        v = self._s.vehicle
        for veh_id in veh_ids:
            v.remove(veh_id, tc.REMOVE_VAPORIZED)
            self._sizes.pop(veh_id, None)

    def has_vehicle(self, veh_id: str) -> bool:
        """Whether the vehicle is on the road after the last step."""
        return veh_id in self._s.vehicle.getIDList()

    def front_x(self, veh_id: str) -> float:
        """[m] x of one vehicle's front bumper after the last step."""
        return self._s.vehicle.getPosition(veh_id)[0]

    def front_xs(self) -> dict[str, float]:
        """[m] x of every vehicle's front bumper after the last step, by id."""
        v = self._s.vehicle
        return {veh_id: v.getPosition(veh_id)[0] for veh_id in v.getIDList()}

    # ------------------------------------------------------------------ reading
    def vehicle_ids(self) -> tuple[str, ...]:
        """Ids of the vehicles on the road."""
        return tuple(self._s.vehicle.getIDList())

    def state(self, veh_id: str) -> VehicleState:
        """State of one vehicle after the last step.

        Raises ``ValueError`` for a vehicle that is not on the road (libsumo would return
        placeholder numbers for one still waiting to be inserted). The first call subscribes to
        the vehicle's variables, so that later calls read them in one go.
        """
        s = self._s
        if veh_id in self._subscribed:
            values = s.vehicle.getSubscriptionResults(veh_id)
            if values and values[_LANE] >= 0:
                return _state_from(veh_id, values, self._sizes.get(veh_id) or self._size(veh_id))
        v = s.vehicle
        lane = v.getLaneIndex(veh_id)
        if lane < 0:
            raise ValueError(f"vehicle {veh_id!r} is not on the road (not inserted yet?)")
        values = {
            tc.VAR_POSITION: v.getPosition(veh_id),
            tc.VAR_SPEED: v.getSpeed(veh_id),
            tc.VAR_ACCELERATION: v.getAcceleration(veh_id),
            tc.VAR_ANGLE: v.getAngle(veh_id),
            tc.VAR_LANE_INDEX: lane,
        }
        v.subscribe(veh_id, list(_STATE_VARS))
        self._subscribed.add(veh_id)
        return _state_from(veh_id, values, self._size(veh_id))

    def _size(self, veh_id: str) -> tuple[float, float]:
        """[m] the vehicle's (length, width), read from SUMO on the first call for its id."""
        size = self._sizes.get(veh_id)
        if size is None:
            v = self._s.vehicle
            size = self._sizes[veh_id] = (float(v.getLength(veh_id)), float(v.getWidth(veh_id)))
        return size

    def neighbours(self, ego_id: str, radius: float) -> tuple[VehicleState, ...]:
        """States of all other vehicles whose front bumper is within ``radius`` of the ego's.

        Uses a SUMO context subscription (cheap with traci too), created on the first call for
        this ego and radius. Sorted by x.
        """
        return self._context_states(ego_id, radius)[1]

    def around(self, ego_id: str, radius: float) -> tuple[VehicleState, tuple[VehicleState, ...]]:
        """The ego's :meth:`state` and its :meth:`neighbours`, both read from the one context
        subscription (SUMO puts the ego in its own context, with the values :meth:`state` reads
        from its own subscription): one call a step instead of two."""
        ego, others = self._context_states(ego_id, radius)
        return (ego if ego is not None else self.state(ego_id)), others

    def _context_states(
        self, ego_id: str, radius: float
    ) -> tuple[VehicleState | None, tuple[VehicleState, ...]]:
        s = self._s
        if self._context.get(ego_id) != radius:
            s.vehicle.subscribeContext(
                ego_id, tc.CMD_GET_VEHICLE_VARIABLE, float(radius), list(_STATE_VARS)
            )
            self._context[ego_id] = radius
            if ego_id in self._subscribed:
                # its context holds the same values: SUMO need not collect them twice a step
                s.vehicle.unsubscribe(ego_id)
                self._subscribed.discard(ego_id)
        results = s.vehicle.getContextSubscriptionResults(ego_id)
        if not results:
            return None, ()
        sizes, new, values = self._sizes, _new_state, _VALUES
        now = self._now_ms / 1000.0
        if now != self._y_now[0]:
            self._y_before, self._y_now = self._y_now, (now, {})
        t_before, y_before = self._y_before
        y_now = self._y_now[1]
        dt = now - t_before  # NaN before the second step: no lateral speed yet
        moved = dt > 0.0
        ego = None
        states = []
        for vid, vals in results.items():
            (x, y), speed, acc, angle, lane = values(vals)
            y_now[vid] = y
            lat = 0.0
            if moved:
                y0 = y_before.get(vid)
                if y0 is not None:
                    lat = (y - y0) / dt
                    if not -_LAT_SPEED_MAX <= lat <= _LAT_SPEED_MAX:
                        lat = 0.0  # a jump (insertion, a moved vehicle), not a lane change
            length, width = sizes.get(vid) or self._size(vid)
            # as _state_from, inline: some ten a step
            state = new(vid, x, y, speed, acc, length, width, lane, (90.0 - angle) * _DEG, lat)
            if vid == ego_id:
                ego = state if lane >= 0 else None
            else:
                states.append(state)
        states.sort(key=_X)
        return ego, tuple(states)

    def lat_offset(self, veh_id: str) -> float:
        """[m] the front bumper centre's offset from the centre of its lane, + = left."""
        return float(self._s.vehicle.getLateralLanePosition(veh_id))

    def leader(self, veh_id: str, max_dist: float = 200.0) -> tuple[str, float] | None:
        """Nearest vehicle ahead in the same lane and the bumper-to-bumper gap [m] to it."""
        found = self._s.vehicle.getLeader(veh_id, float(max_dist))
        if not found or not found[0]:
            return None
        return found[0], float(found[1]) + self._own_min_gap(veh_id)

    def follower(self, veh_id: str, max_dist: float = 200.0) -> tuple[str, float] | None:
        """Nearest vehicle behind in the same lane and the bumper-to-bumper gap [m] to it."""
        found = self._s.vehicle.getFollower(veh_id, float(max_dist))
        if not found or not found[0]:
            return None
        return found[0], float(found[1]) + self._own_min_gap(found[0])

    def _own_min_gap(self, veh_id: str) -> float:
        if veh_id not in self._min_gap:
            self._min_gap[veh_id] = float(self._s.vehicle.getMinGap(veh_id))
        return self._min_gap[veh_id]

    @property
    def collision_check(self) -> bool:
        """Whether SUMO checks for collisions (``start(..., collision_check=True)``)."""
        return self._collision_check

    def collisions(self) -> list[tuple[str, str]]:
        """``(collider, victim)`` pairs SUMO detected during the last step (same lane only);
        always empty unless started with ``collision_check=True``."""
        if not self._collision_check:
            return []
        return [(c.collider, c.victim) for c in self._s.simulation.getCollisions()]

    def ssm_min_ttc(self, veh_id: str) -> float:
        """[s] smallest time to collision the vehicle's SSM device has measured so far.

        ``math.inf`` if it has seen no conflict yet. SUMO rounds it to 0.01 s and ignores
        lateral conflicts with the neighbouring lane. Needs ``start(..., ssm_vehicle=veh_id)``.
        """
        text = self._s.vehicle.getParameter(veh_id, "device.ssm.minTTC")
        try:
            return float(text)
        except ValueError:  # "" before the first conflict
            return math.inf

    # ------------------------------------------------------------------ commands
    def move_to_xy(self, veh_id: str, x: float, y: float, heading: float = 0.0) -> None:
        """Place the vehicle's front bumper centre at exactly ``(x, y)``, facing ``heading``.

        The move is applied at the end of the next :meth:`step` (before it, :meth:`state`
        still returns the old position). SUMO then reports as speed the distance moved along
        the road divided by the step, and resumes car following from that speed when the
        moves stop.

        Parameters
        ----------
        x, y
            [m] target of the front bumper centre.
        heading
            [rad] direction of travel from +x, counterclockwise; SUMO draws the vehicle and
            checks same-lane collisions with it.
        """
        angle = 90.0 - math.degrees(heading)
        self._s.vehicle.moveToXY(veh_id, EDGE_ID, -1, float(x), float(y), angle, 2)

    def drive_to(self, veh_id: str, x: float, y: float, heading: float, speed: float) -> None:
        """:meth:`move_to_xy`, and SUMO is given the speed [m/s] the vehicle has there
        (:meth:`drive_at`)."""
        self.move_to_xy(veh_id, x, y, heading)
        self.drive_at(veh_id, speed)

    def drive_at(self, veh_id: str, speed: float) -> None:
        """Give the vehicle its speed [m/s] for the next step, along its lane, where it is.

        With speed mode 0 SUMO neither caps nor changes it: the vehicle moves and reports
        exactly this speed (and the acceleration from it), and its followers' car following
        sees it (:meth:`release` restores SUMO's own control). Without a :meth:`move_to_xy` it
        keeps its lateral position (cheaper: a moveToXY costs SUMO about 0.1 ms a step).
        """
        v = self._s.vehicle
        if veh_id not in self._driven:
            v.setSpeedMode(veh_id, 0)
            self._driven.add(veh_id)
        v.setSpeed(veh_id, max(float(speed), 0.0))

    def hold_speed(self, veh_id: str, speed: float) -> None:
        """Keep the vehicle at ``speed`` [m/s] until :meth:`release`.

        SUMO still brakes it if it would otherwise hit its leader, and its own lane-keeping
        rules (no overtaking on the right) do not slow it.
        """
        self._s.vehicle.setSpeed(veh_id, float(speed))

    def allow_hard_braking(self, veh_id: str) -> None:
        """Let :meth:`hold_speed` brake the vehicle harder than its type's ``decel``.

        Speed mode 27: SUMO's default 31 without bit 2 (regard the maximum deceleration); the
        safe speed (bit 0: do not run into the leader SUMO knows) and the acceleration limit stay.
        """
        self._s.vehicle.setSpeedMode(veh_id, _DEFAULT_SPEED_MODE & ~4)

    def release(self, veh_id: str) -> None:
        """Hand the vehicle back to SUMO's car following, from its current speed."""
        self._s.vehicle.setSpeed(veh_id, -1.0)
        self._s.vehicle.setSpeedMode(veh_id, _DEFAULT_SPEED_MODE)
        self._driven.discard(veh_id)

    def set_max_speed(self, veh_id: str, speed: float) -> None:
        """Set the vehicle's maximum (= desired, under car following) speed [m/s]."""
        self._s.vehicle.setMaxSpeed(veh_id, float(speed))

    def disable_lane_changes(self, veh_id: str) -> None:
        """Stop SUMO's own lane changes for the vehicle."""
        self._s.vehicle.setLaneChangeMode(veh_id, 0)

    # ------------------------------------------------------------------ sumo-gui
    def gui_follow(self, veh_id: str, width: float) -> None:
        """Make sumo-gui's view track ``veh_id``, showing about ``width`` [m] of road across."""
        gui = self._s.gui
        gui.trackVehicle(GUI_VIEW, veh_id)
        (x0, _), (x1, _) = gui.getBoundary(GUI_VIEW)
        gui.setZoom(GUI_VIEW, gui.getZoom(GUI_VIEW) * (x1 - x0) / float(width))

    def gui_schema(self, name: str) -> None:
        """Choose sumo-gui's colour scheme (``"real world"`` draws lane markings and car shapes)."""
        self._s.gui.setSchema(GUI_VIEW, name)

    def set_colour(self, veh_id: str, rgba: tuple[int, int, int, int]) -> None:
        """Colour of a vehicle in sumo-gui (0..255 per channel)."""
        self._s.vehicle.setColor(veh_id, tuple(int(c) for c in rgba))

    def draw_line(
        self,
        line_id: str,
        points: Sequence[tuple[float, float]],
        rgba: tuple[int, int, int, int],
        width: float = 0.3,
    ) -> None:
        """Draw (or move) an open polyline ``line_id`` through ``points`` [m] in sumo-gui."""
        shape = [(float(x), float(y)) for x, y in points]
        colour = tuple(int(c) for c in rgba)
        poly = self._s.polygon
        if line_id in poly.getIDList():
            poly.setShape(line_id, shape)
            poly.setColor(line_id, colour)
        else:
            poly.add(line_id, shape, colour, fill=False, layer=10, lineWidth=float(width))

    def remove_line(self, line_id: str) -> None:
        """Remove a polyline drawn by :meth:`draw_line` (nothing if there is none)."""
        poly = self._s.polygon
        if line_id in poly.getIDList():
            poly.remove(line_id)

    def screenshot(self, path: str | os.PathLike[str]) -> None:
        """Save sumo-gui's view as an image; SUMO writes it at the end of the next step."""
        self._s.gui.screenshot(GUI_VIEW, str(path))


def _start_traci(args: list[str], gui: bool) -> tuple[Any, subprocess.Popen]:
    """Start SUMO as a subprocess and connect traci to it.

    SUMO gets a session of its own, so that Ctrl-C in the terminal reaches only lcsim (which
    then ends SUMO itself) instead of killing SUMO in the middle of a traci message. traci's
    connection retries print to stdout; they are swallowed. If SUMO ends before accepting the
    connection (sumo-gui without a display does so at once), this raises at once with SUMO's
    own first line of complaint.
    """
    import traci

    port = traci.getFreeSocketPort()
    err = tempfile.TemporaryFile()
    proc = subprocess.Popen(
        [*args, "--remote-port", str(port)],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err, start_new_session=True,
    )  # fmt: skip
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            conn = traci.connect(port, numRetries=60, proc=proc)
    except BaseException as e:
        _kill(proc)
        err.seek(0)
        said = [ln.strip() for ln in err.read().decode(errors="replace").splitlines()]
        said = [ln for ln in said if ln and not ln.startswith("Fontconfig")]
        what = said[0] if said else f"{type(e).__name__}: {e}"
        if not isinstance(e, Exception):
            raise
        if gui:
            raise GuiUnavailable(f"sumo-gui could not start: {what}") from None
        raise SumoStartError(f"SUMO could not start: {what}") from None
    finally:
        err.close()
    return conn, proc


def _kill(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait()


def rear_point(state: VehicleState) -> tuple[float, float]:
    """[m] ``(x, y)`` of the rear bumper centre, ``length`` behind the front along the heading."""
    return (
        state.x - state.length * math.cos(state.heading),
        state.y - state.length * math.sin(state.heading),
    )


def _state_from(veh_id: str, values: dict[int, Any], size: tuple[float, float]) -> VehicleState:
    x, y = values[_POS]
    return _new_state(
        veh_id, x, y, values[_SPEED], values[_ACC], size[0], size[1], values[_LANE],
        (90.0 - values[_ANGLE]) * _DEG,
    )  # fmt: skip


_POS, _SPEED, _ACC, _ANGLE = tc.VAR_POSITION, tc.VAR_SPEED, tc.VAR_ACCELERATION, tc.VAR_ANGLE
_LANE = tc.VAR_LANE_INDEX
#: one subscription result's (position, speed, acceleration, angle, lane index), in one call
_VALUES = operator.itemgetter(_POS, _SPEED, _ACC, _ANGLE, _LANE)
_LAT_SPEED_MAX = 4.0  # [m/s] faster sideways is a jump (SUMO's lane changes move at 1.2 m/s)
_DEG = math.pi / 180.0
_new_state = builder(VehicleState)  # some ten a step: the fast constructor
_X = operator.attrgetter("x")
