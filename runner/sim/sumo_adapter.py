"""The one module that talks to SUMO (libsumo or traci); everything else sees plain values.

Conventions of the values returned (checked in ``tests/runner/test_sumo_adapter.py`` and
``docs/sumo-probes.md``):

- States are ``lcplanner.observation.VehicleState``, for an observation as they are; what
  ``x, y`` and ``heading`` are: :mod:`runner.sim.sumo_values`, which builds them.
- ``lane`` is the lane SUMO has the vehicle on: the lane that contains the front bumper centre. A
  vehicle moved with :meth:`SumoAdapter.move_to_xy` belongs to one lane only, even while it
  straddles the lane line, and SUMO checks collisions only within that lane, so a straddling
  vehicle's overlap with the other lane goes unreported: the runner needs its own overlap check.
- Gaps are bumper to bumper (SUMO's ``getLeader`` subtracts the follower's minGap; added back).

libsumo allows one simulation per process: use one adapter at a time and always :meth:`close`
it (the adapter is a context manager).
"""

from __future__ import annotations

import contextlib
import io
import operator
import os
import subprocess
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import traci.constants as tc

from lcplanner.observation import VehicleState
from runner.sim.network import EDGE_ID, ROUTE_ID, lane_center_y
from runner.sim.sumo_process import SumoOptions, kill, launch, num, start_failure
from runner.sim.sumo_values import ContextStates, Reading, min_ttc, state_of, sumo_angle

GUI_VIEW = "View #0"  # sumo-gui's main view


# Speed mode 31 (SUMO's default): safe speed, acceleration and deceleration limits, right of way.
_DEFAULT_SPEED_MODE = 31

#: the variables subscribed to every step; a vehicle's length and width, fixed by its type, are
#: read once per vehicle instead (SumoAdapter._size): fewer values for SUMO to hand over each step
_STATE_VARS = (tc.VAR_POSITION, tc.VAR_SPEED, tc.VAR_ACCELERATION, tc.VAR_ANGLE, tc.VAR_LANE_INDEX)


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
        self._options = SumoOptions(step_length=1.0, seed=0)  # of the last start()
        self._reset(0, 0)

    def _reset(self, now_ms: int, step_ms: int) -> None:
        """Forget every vehicle: a new simulation starts at ``now_ms`` with steps of
        ``step_ms``."""
        # SUMO's time and step in its own unit, integer milliseconds: time is counted here
        # instead of asked for (twice a step); SUMO's getTime is exactly ms / 1000
        self._now_ms = now_ms
        self._step_ms = step_ms
        self._min_gap: dict[str, float] = {}
        self._context: dict[str, float] = {}
        self._subscribed: set[str] = set()
        self._driven: set[str] = set()  # vehicles given their speed by drive_to (speed mode 0)
        self._sizes: dict[str, tuple[float, float]] = {}  # (length, width) [m] by id
        self._around = ContextStates()

    # ------------------------------------------------------------------ life cycle
    def start(
        self,
        net_file: str | os.PathLike[str],
        route_file: str | os.PathLike[str],
        **options: Any,
    ) -> None:
        """Start SUMO on the network and route file.

        Parameters
        ----------
        net_file, route_file
            SUMO network and route files.
        **options
            The fields of :class:`runner.sim.sumo_process.SumoOptions`: ``step_length`` [s]
            and ``seed`` (required), ``backend``, ``gui``, ``fcd_file``, ``ssm_vehicle``,
            ``ssm_range``, ``extra_args``, ``gui_quit_on_end``, ``collision_check``.
        """
        if self._sumo is not None:
            raise RuntimeError("this adapter is already running a simulation; close() it first")
        opts = SumoOptions(**options)
        args = opts.command_line(net_file, route_file)
        if opts.backend == "libsumo":
            import libsumo

            libsumo.start(args)
            self._sumo = libsumo
        else:
            self._sumo, self._proc = _start_traci(args, opts.gui)
            self._keep_gui = opts.gui and not opts.gui_quit_on_end
        self._options = opts
        now_ms = round(self._sumo.simulation.getTime() * 1000.0)
        self._reset(now_ms, round(self._sumo.simulation.getDeltaT() * 1000.0))  # as SUMO rounded

    def close(self) -> None:
        """End the simulation (does nothing if none is running).

        A sumo-gui started with ``gui_quit_on_end=False`` keeps its window open: this returns
        at once and the window stays until the user closes it.
        """
        proc, sumo = self._detach()
        if proc is None:
            return
        try:
            sumo.close(wait=not self._keep_gui)
        except Exception:
            kill(proc)
            raise

    def abort(self) -> None:
        """End the simulation after a failure or an interrupt, without talking to SUMO.

        An interrupt (Ctrl-C) can land in the middle of a traci message, after which the
        connection cannot be used: the SUMO process is killed instead of being asked to close.
        """
        proc, sumo = self._detach()
        if proc is None:
            return
        kill(proc)
        with contextlib.suppress(Exception):
            sumo._socket.close()

    def _detach(self) -> tuple[subprocess.Popen | None, Any]:
        """Forget the simulation: traci's process and connection for the caller to end, or
        ``(None, libsumo)`` closed here, or ``(None, None)`` if none runs."""
        if self._sumo is None:
            return None, None
        sumo, self._sumo = self._sumo, None
        proc, self._proc = self._proc, None
        if proc is None:
            sumo.close()
        return proc, sumo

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
        return float(self._options.step_length)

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
            veh_id, ROUTE_ID, typeID=type_id, depart="now", departLane=str(int(lane)),
            departPos=num(pos), departSpeed=num(speed),
        )  # fmt: skip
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
        """Withdraw the vehicles (whose id starts with ``prefix``) still waiting for insertion;
        their ids."""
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
        v = self._s.vehicle
        lane_set = None if lanes is None else {int(lane) for lane in lanes}
        removed = self._in_window(
            x_from, x_to, keep, lambda i: lane_set is None or v.getLaneIndex(i) in lane_set
        )
        self.remove(removed)
        return removed

    def moving_into(
        self, lane: int, x_from: float, x_to: float, *, keep: Iterable[str] = ()
    ) -> list[str]:
        """Ids of the vehicles in another lane whose body overlaps ``x_from <= x <= x_to`` [m]
        and that move sideways towards ``lane`` (SUMO's lateral speed above 0.01 m/s towards
        it: a lane change under way, ``--lanechange.duration`` or the sublane model)."""
        v = self._s.vehicle

        def towards(veh_id: str) -> bool:
            own = v.getLaneIndex(veh_id)
            sign = 1.0 if lane > own else -1.0  # lane indices grow to the left
            return own != lane and sign * v.getLateralSpeed(veh_id) > 0.01

        return self._in_window(x_from, x_to, keep, towards)

    def _in_window(
        self, x_from: float, x_to: float, keep: Iterable[str], wanted: Callable[[str], bool]
    ) -> list[str]:
        """Ids of the vehicles but ``keep`` that are ``wanted`` and whose body overlaps
        ``x_from <= x <= x_to`` [m], in SUMO's order of ids."""
        v = self._s.vehicle
        keep_set = set(keep)
        found = []
        for veh_id in v.getIDList():
            if veh_id in keep_set or not wanted(veh_id):
                continue
            x_front = v.getPosition(veh_id)[0]
            if x_front >= x_from and x_front - v.getLength(veh_id) <= x_to:
                found.append(veh_id)
        return found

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
        v = self._s.vehicle
        if veh_id in self._subscribed:
            values = v.getSubscriptionResults(veh_id)
            if values and values[_LANE] >= 0:
                return state_of(veh_id, _VALUES(values), self._size(veh_id))
        lane = v.getLaneIndex(veh_id)
        if lane < 0:
            raise ValueError(f"vehicle {veh_id!r} is not on the road (not inserted yet?)")
        reading: Reading = (
            v.getPosition(veh_id), v.getSpeed(veh_id), v.getAcceleration(veh_id),
            v.getAngle(veh_id), lane,
        )  # fmt: skip
        v.subscribe(veh_id, list(_STATE_VARS))
        self._subscribed.add(veh_id)
        return state_of(veh_id, reading, self._size(veh_id))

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
        readings = ((vid, _VALUES(vals)) for vid, vals in results.items())
        return self._around.states(self._now_ms / 1000.0, ego_id, readings, self._sizes, self._size)

    def lat_offset(self, veh_id: str) -> float:
        """[m] the front bumper centre's offset from the centre of its lane, + = left."""
        return float(self._s.vehicle.getLateralLanePosition(veh_id))

    def leader(self, veh_id: str, max_dist: float = 200.0) -> tuple[str, float] | None:
        """Nearest vehicle ahead in the same lane and the bumper-to-bumper gap [m] to it."""
        return self._bumper_gap(self._s.vehicle.getLeader(veh_id, float(max_dist)), veh_id)

    def follower(self, veh_id: str, max_dist: float = 200.0) -> tuple[str, float] | None:
        """Nearest vehicle behind in the same lane and the bumper-to-bumper gap [m] to it."""
        return self._bumper_gap(self._s.vehicle.getFollower(veh_id, float(max_dist)), None)

    def _bumper_gap(self, found: Any, follower: str | None) -> tuple[str, float] | None:
        """SUMO's ``(id, gap)`` of a leader or follower (``follower`` None: the one found), with
        the follower's minGap, which SUMO subtracts, added back."""
        if not found or not found[0]:
            return None
        follower = found[0] if follower is None else follower
        if follower not in self._min_gap:
            self._min_gap[follower] = float(self._s.vehicle.getMinGap(follower))
        return found[0], float(found[1]) + self._min_gap[follower]

    @property
    def collision_check(self) -> bool:
        """Whether SUMO checks for collisions (``start(..., collision_check=True)``)."""
        return bool(self._options.collision_check)

    def collisions(self) -> list[tuple[str, str]]:
        """``(collider, victim)`` pairs SUMO detected during the last step (same lane only);
        always empty unless started with ``collision_check=True``."""
        if not self._options.collision_check:
            return []
        return [(c.collider, c.victim) for c in self._s.simulation.getCollisions()]

    def ssm_min_ttc(self, veh_id: str) -> float:
        """[s] smallest time to collision the vehicle's SSM device has measured so far.

        ``math.inf`` if it has seen no conflict yet. SUMO rounds it to 0.01 s and ignores
        lateral conflicts with the neighbouring lane. Needs ``start(..., ssm_vehicle=veh_id)``.
        """
        return min_ttc(self._s.vehicle.getParameter(veh_id, "device.ssm.minTTC"))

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
        self._s.vehicle.moveToXY(veh_id, EDGE_ID, -1, float(x), float(y), sumo_angle(heading), 2)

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
    """Start SUMO as a subprocess (:func:`runner.sim.sumo_process.launch`) and connect traci to
    it. traci's connection retries print to stdout; they are swallowed. If SUMO ends before
    accepting the connection (sumo-gui without a display does so at once), this raises at once
    with SUMO's own first line of complaint.
    """
    import traci

    port = traci.getFreeSocketPort()
    proc, err = launch(args, port)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            conn = traci.connect(port, numRetries=60, proc=proc)
    except BaseException as e:
        kill(proc)
        if not isinstance(e, Exception):
            raise
        raise start_failure(err, e, gui) from None
    finally:
        err.close()
    return conn, proc


_LANE = tc.VAR_LANE_INDEX
#: one subscription result's reading (runner.sim.sumo_values.Reading), in one call
_VALUES = operator.itemgetter(*_STATE_VARS)
