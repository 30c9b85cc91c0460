"""Agreement of lcsim's reference drivers (lcplanner.reference) with the JRC's implementation.

A free road of two lanes (3.5 m) and the JRC's three scenario types (ec-jrc/JRC-FSM,
utility/comparison_*.py), simulated here by lcsim's own code with the JRC's bodies (4.3 m by
1.9 m) and step (0.1 s; ``--dt 0.05`` for lcsim's SUMO step):

- ``cut_in``: a vehicle in the next lane at a constant speed starts moving towards the ego's lane
  at 1.5 m/s^2 lateral acceleration; when it has reached its lateral speed it is ``long_dist``
  ahead of the ego (bumper to bumper) with 1.6 m between the bodies' sides, and it goes on to the
  ego's lane centre;
- ``cut_out``: the ego follows its leader at the same speed at the model's own following distance
  (the JRC's: CCHDM 2 s, FSM the distance where the PFS starts); a standing vehicle stands
  ``front_distance`` ahead of the leader, which leaves the lane at a constant lateral speed from
  the start (and stops where it hits the standing vehicle);
- ``car_following``: the same following distance, the leader brakes to a stop at a constant
  deceleration from the start.

Every cell is run with the reference driver as the ego's driver (the ego's speed integrated as
v += a dt, x += v dt, like the JRC's); crash = the bodies overlapped at a step. The JRC's results
are its CSV files (``--jrc-results DIR``: the ``results`` folder its ``safety_check_runner.py
comparison ...`` writes; bench/README.md says how). Per grid it prints the cells, the agreement
and the disagreements by their explanation class:

- ``ttc_cutoff``: the JRC's CCHDM cut-in run ends (as no crash) when the TTC at the first lateral
  overlap of the bodies is above 2 s (comparison_cut_in.py, ``large_TTC``; 2 s itself when its
  rounding falls above, and the overlap by its rounding of a touch); lcsim's driver simulates on
  and brakes for that vehicle, too late;
- ``perception``: the CCHDM perceives the cut-in when it leaves the wandering zone (R157 Table 1);
  with the JRC's perception at the bodies' lateral overlap lcsim's outcome is the JRC's (or the
  remaining difference is one of the classes below);
- ``touch``: the outcome with the bodies 1 cm narrower (or wider) sideways, for the contact and
  for what the driver sees, is the JRC's: the cut-in vehicle's side lands on the ego's exactly
  at a step (lateral speeds 1.0 and 1.6 m/s put it 1.6 m in after a whole number of steps), and
  which side of 1.9 m the rounding of its position falls decides;
- ``reaction_step``: lcsim's outcome with the reaction time one step shorter or longer is the
  JRC's (the JRC's reaction counter starts or ends a step apart from lcsim's clock);
- ``step``: lcsim's outcome at the other step (0.05 s when run at the JRC's 0.1 s, 0.1 s when
  run at any other) is the JRC's;
- ``boundary``: lcsim's outcome changes within half a grid step of the cell's distance (the
  crash boundary passes through the cell);
- ``near_miss``: lcsim's run comes within 0.3 m of contact where the JRC's crashes;
- ``unexplained``: none of those.

    python bench/bench_reference.py --jrc-results /work/jrc/results
    python bench/bench_reference.py --jrc-results DIR --grids cut_in_high --drivers fsm --list
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from lcplanner.observation import EgoState, Observation, Road, VehicleState
from lcplanner.reference import CCHDMParams, FSMParams, new_driver

LENGTH = 4.3  # [m] the JRC's bodies (global_parameters.py)
WIDTH = 1.9  # [m]
ROAD = Road(lane_width=3.5, n_lanes=2, right_center=0.0)
KMH = 1.0 / 3.6
LAT_ACC = 1.5  # [m/s^2] the cut-in vehicle's lateral acceleration up to its lateral speed
LAT_GAP = 1.6  # [m] between the bodies' sides when the cut-in vehicle has its lateral speed
JRC_DT = 0.1  # [s] the JRC's step (global_parameters.freq = 10)
JRC_MODELS = {"cchdm": "CC_human_driver", "fsm": "FSM"}


@dataclasses.dataclass(slots=True)
class Actor:
    """A scripted vehicle (front bumper x, centre y)."""

    id: str
    x: float
    y: float
    speed: float
    lat_speed: float = 0.0
    acc: float = 0.0
    decel: float = 0.0  # [m/s^2] constant braking to a stop (car_following's leader)
    lat_target: float = 0.0  # [m] y where its lateral motion ends
    lat_max: float = 0.0  # [m/s] lateral speed reached at LAT_ACC (cut-in); 0: at once
    lat_dir: float = 0.0  # -1, 0, +1
    crashed: bool = False

    def state(self, shrink: float = 0.0) -> VehicleState:
        return VehicleState(
            id=self.id,
            x=self.x,
            y=self.y,
            speed=self.speed,
            acc=self.acc,
            length=LENGTH,
            width=WIDTH - 2.0 * shrink,  # the ego's is WIDTH: their half sum less `shrink`
            lane=ROAD.lane_at(self.y),
            lat_speed=self.lat_speed,
        )

    def moving_sideways(self) -> bool:
        return not self.crashed and self.lat_dir != 0.0 and self.y != self.lat_target

    def advance(self, dt: float) -> None:
        """One step: the longitudinal speed first, then the positions (the JRC's order)."""
        if self.crashed:
            self.speed = self.lat_speed = self.acc = 0.0
            return
        if self.decel > 0.0:
            self.speed = max(self.speed - self.decel * dt, 0.0)
            self.acc = -self.decel if self.speed > 0.0 else 0.0
        self.x += self.speed * dt
        if self.lat_dir != 0.0:
            y = self.y + self.lat_speed * dt
            if (self.lat_target - y) * self.lat_dir <= 0.0:
                y, self.lat_dir = self.lat_target, 0.0
            self.y = y
            if self.lat_dir == 0.0:
                self.lat_speed = 0.0
            elif self.lat_max > 0.0:  # the ramp at LAT_ACC (explicit in y, like the JRC's)
                self.lat_speed = self.lat_dir * min(
                    abs(self.lat_speed) + LAT_ACC * dt, self.lat_max
                )


@dataclasses.dataclass(frozen=True, slots=True)
class Cell:
    grid: str
    key: tuple[float, ...]  # the JRC's row key (see jrc_rows)
    make: Callable[[float], tuple[float, list[Actor]]]  # dt -> (ego speed, actors)
    horizon: float  # [s]
    distance: float  # [m] the cell's distance parameter (for the boundary test)
    shift: Callable[[float], Cell]  # the same cell with the distance moved by +x m


def overlap(ego_x: float, a: Actor, shrink: float = 0.0) -> bool:
    """The JRC's crash: the bodies overlap (centre distances below the half sums), by more than
    ``shrink`` [m] each way."""
    return abs(a.y) < WIDTH - shrink and abs(ego_x - a.x) < LENGTH - shrink


def run_cell(
    cell: Cell, driver: str, params: object, dt: float, shrink: float = 0.0
) -> tuple[bool, float]:
    """(crash, the smallest clearance [m] seen while overlapping laterally, 0 at a crash); a
    contact counts where the bodies overlap by more than ``shrink`` [m], and the driver sees the
    other bodies that much narrower on each side."""
    speed, actors = cell.make(dt)
    drv = new_driver(driver, params)  # type: ignore[arg-type]
    x, acc = 0.0, 0.0
    n = int(round(cell.horizon / dt))
    clearance = math.inf
    for k in range(n):
        t = k * dt
        for a in actors:  # a scripted vehicle stops where it hits another one
            if not a.crashed and any(
                b is not a and abs(a.y - b.y) < WIDTH and abs(a.x - b.x) < LENGTH for b in actors
            ):
                a.crashed = True
                a.acc = -a.speed / dt
        for a in actors:
            if overlap(x, a, shrink):
                return True, 0.0
            if abs(a.y) < WIDTH and a.x > x:
                clearance = min(clearance, a.x - LENGTH - x)
        obs = Observation(
            time=t,
            ego=EgoState(x, 0.0, speed, acc, 0.0, 0.0, 0.0, LENGTH, WIDTH, 0),
            neighbours=tuple(a.state(shrink) for a in actors),
            road=ROAD,
        )
        cmd = drv.step(obs, dt)
        new = max(speed + cmd * dt, 0.0)
        acc, speed = (new - speed) / dt, new
        x += speed * dt
        for a in actors:
            a.advance(dt)
        if settled(x, speed, acc, actors):
            break
    return False, clearance


def settled(x: float, speed: float, acc: float, actors: list[Actor]) -> bool:
    """No contact can come any more: nothing moves sideways or brakes, and the ego, which never
    accelerates, closes on nothing ahead of it in its path."""
    for a in actors:
        if a.moving_sideways() or a.acc < 0.0:
            return False
        if abs(a.y) < WIDTH and a.x > x - LENGTH and speed > a.speed:
            return False
    return acc <= 0.0


# --- the JRC's grids (utility/comparison_*.py) ---------------------------------------------


def cut_in_cells(speed_range: str) -> Iterator[Cell]:
    if speed_range == "high":
        dists, egos, step = np.arange(1, 120, 2), [70, 90, 110, 130], 30
    else:
        dists, egos, step = np.arange(1, 60, 1), [10, 20, 30, 40, 50, 60], 10
    lat_vels = np.arange(0.0, 1.8, 0.1)
    for ego in egos:
        for cut in range(10, ego, step):
            for d in dists:
                for i, vy in enumerate(lat_vels):
                    yield cut_in_cell(f"cut_in_{speed_range}", ego, cut, float(d), i, float(vy))


def cut_in_cell(grid: str, ego: int, cut: int, dist: float, i: int, vy: float) -> Cell:
    def make(dt: float) -> tuple[float, list[Actor]]:
        # the ramp to vy at LAT_ACC ends where the gap is `dist`: start that much earlier
        ramp, lat = [], 0.0
        while vy > 0.0 and lat < vy - 1e-9:
            ramp.append(lat)
            lat = min(lat + LAT_ACC * dt, vy)
        y0 = WIDTH + LAT_GAP + sum(ramp) * dt
        gap0 = dist + (ego - cut) * KMH * len(ramp) * dt
        actor = Actor(
            "cut_in",
            x=gap0 + LENGTH,
            y=y0,
            speed=cut * KMH,
            lat_target=0.0,
            lat_max=vy,
            lat_dir=-1.0 if vy > 0.0 else 0.0,
        )
        return ego * KMH, [actor]

    ramp_time = math.ceil(vy / (LAT_ACC * 0.1) - 1e-9) * 0.1 if vy > 0 else 0.0
    return Cell(
        grid,
        (ego, cut, dist, i),
        make,
        horizon=35.0 + ramp_time,
        distance=dist,
        shift=lambda s: cut_in_cell(grid, ego, cut, dist + s, i, vy),
    )


def following_distance(driver: str, speed: float) -> float:
    """[m] the JRC's initial distance behind the leader (models.CC_distance, FSM_distance)."""
    if driver == "cchdm":
        return 2.0 * speed
    p = FSMParams()
    return (
        speed * p.reaction_time
        + speed**2 / (2 * p.comfortable_deceleration)
        - speed**2 / (2 * p.leader_braking)
        + 2 * p.stop_margin
    )


def cut_out_cells(driver: str) -> Iterator[Cell]:
    for v in np.arange(10, 132, 10):
        for f in np.arange(2, 152, 5):
            for i, vy in enumerate(np.arange(0.1, 3.1, 0.2)):
                yield cut_out_cell(driver, int(v), float(f), i, float(vy))


def cut_out_cell(driver: str, v: int, front: float, i: int, vy: float) -> Cell:
    speed = v * KMH
    gap = following_distance(driver, speed)

    def make(dt: float) -> tuple[float, list[Actor]]:
        lead = Actor("lead", x=gap + LENGTH, y=0.0, speed=speed, lat_speed=vy, lat_target=4.0,
                     lat_dir=1.0)  # fmt: skip
        obstacle = Actor("obstacle", x=gap + LENGTH + front + LENGTH, y=0.0, speed=0.0)
        return speed, [lead, obstacle]

    return Cell("cut_out", (v, front, i), make, horizon=35.0, distance=front,
                shift=lambda s: cut_out_cell(driver, v, front + s, i, vy))  # fmt: skip


def car_following_cells(driver: str) -> Iterator[Cell]:
    for i, g in enumerate(np.arange(0.05, 1, 0.05)):
        for v in np.arange(12, 130, 2):
            yield car_following_cell(driver, i, float(g), int(v), 0.0)


def car_following_cell(driver: str, i: int, g: float, v: int, extra: float) -> Cell:
    speed = v * KMH
    gap = following_distance(driver, speed) + extra

    def make(dt: float) -> tuple[float, list[Actor]]:
        return speed, [Actor("lead", x=gap + LENGTH, y=0.0, speed=speed, decel=9.81 * g)]

    return Cell("car_following", (i, v), make, horizon=34.9, distance=extra,
                shift=lambda s: car_following_cell(driver, i, g, v, extra + s))  # fmt: skip


GRIDS = ("cut_in_high", "cut_in_low", "cut_out", "car_following")
CRITICAL_TTC = 2.0  # [s] the JRC's CC_critical_ttc
TOUCH = 0.01  # [m] an overlap or a clearance at a step below this is rounding at the touch
HALF_STEP = {"cut_in_high": 1.0, "cut_in_low": 0.5, "cut_out": 2.5, "car_following": 0.5}


def cells_of(grid: str, driver: str) -> list[Cell]:
    if grid.startswith("cut_in"):
        return list(cut_in_cells(grid.removeprefix("cut_in_")))
    if grid == "cut_out":
        return list(cut_out_cells(driver))
    return list(car_following_cells(driver))


def jrc_rows(root: Path, grid: str, driver: str) -> dict[tuple[float, ...], bool]:
    """The JRC's crash per cell key, from its results folder."""
    model = JRC_MODELS[driver]
    out: dict[tuple[float, ...], bool] = {}
    if grid.startswith("cut_in"):
        folder = root / f"cut_in_{grid.removeprefix('cut_in_')}_speed"
        lat = [round(float(v), 6) for v in np.arange(0.0, 1.8, 0.1)]
        for path in sorted(folder.glob(f"{model}_*.csv")):
            ego, cut = (int(s) for s in path.stem.removeprefix(model + "_").split("_"))
            for row in csv.DictReader(path.open()):
                i = lat.index(round(float(row["lat_vel"]), 6))
                out[(ego, cut, float(row["long_dist"]), i)] = row["Crash"] == "True"
    elif grid == "cut_out":
        lat = [round(float(v), 6) for v in -np.arange(0.1, 3.1, 0.2)]
        for row in csv.DictReader((root / "cut_out" / f"{model}_cut_out.csv").open()):
            i = lat.index(round(float(row["lateral_velocities"]), 6))
            key = (int(row["velocity"]), float(row["front_distance"]), i)
            out[key] = row["Crash"] == "True"
    else:
        decs = [round(float(v), 6) for v in np.arange(0.05, 1, 0.05)]
        for row in csv.DictReader((root / "car_following" / f"{model}_car_following.csv").open()):
            i = decs.index(round(float(row["max_deceleration"]), 6))
            out[(i, int(row["velocity"]))] = row["Crash"] == "True"
    return out


def ttc_at_overlap(cell: Cell, dt: float, touch: float = 0.0) -> float:
    """[s] the TTC when the cut-in vehicle first overlaps the ego laterally, the ego driving on
    at its speed (what the JRC's CCHDM sees before it reacts), or comes within ``touch`` [m] of
    it; -inf where the ego is past it then, nan if it never overlaps."""
    speed, actors = cell.make(dt)
    a = actors[0]
    x = 0.0
    for _ in range(int(round(cell.horizon / dt))):
        if abs(a.y) - WIDTH <= touch:
            if a.x - 0.5 * LENGTH <= x - 0.5 * LENGTH:
                return -math.inf  # the ego is past it: the JRC's check is safe, no cut-off
            closing = speed - a.speed
            gap = a.x - LENGTH - x
            return abs(gap / closing) if closing != 0 else math.inf
        x += speed * dt
        a.advance(dt)
    return math.nan  # never: no cut-off


def explain(cell: Cell, driver: str, params: object, dt: float, jrc: bool, clearance: float) -> str:
    """The first class (see the module's docstring) whose test explains a disagreement."""
    if driver == "cchdm" and cell.grid.startswith("cut_in"):
        jrc_reading = dataclasses.replace(params, cut_in_perception="overlap")  # type: ignore
        if params != jrc_reading:
            reading = run_cell(cell, driver, jrc_reading, dt)[0]
            if reading == jrc:
                return "perception"
            why = explain(cell, driver, jrc_reading, dt, jrc, clearance)
            if why != "unexplained":  # the JRC's perception leaves a difference of that class
                return "perception" if run_cell(cell, driver, params, dt)[0] != reading else why
        if not jrc and any(
            ttc_at_overlap(cell, dt, touch) >= CRITICAL_TTC - 1e-9 for touch in (0.0, TOUCH)
        ):
            return "ttc_cutoff"
    return explain_rest(cell, driver, params, dt, jrc, clearance)


def explain_rest(
    cell: Cell, driver: str, params: object, dt: float, jrc: bool, clearance: float
) -> str:
    """The classes that do not depend on the CCHDM's cut-in perception."""
    if any(run_cell(cell, driver, params, dt, shrink=s)[0] == jrc for s in (TOUCH, -TOUCH)):
        return "touch"
    for tau in (-dt, dt):
        if run_cell(cell, driver, shifted_reaction(params, tau), dt)[0] == jrc:
            return "reaction_step"
    if run_cell(cell, driver, params, JRC_DT if dt != JRC_DT else dt / 2)[0] == jrc:
        return "step"
    half = HALF_STEP[cell.grid]
    for s in (-half, half):
        if run_cell(cell.shift(s), driver, params, dt)[0] == jrc:
            return "boundary"
    if jrc and clearance < 0.3:
        return "near_miss"
    return "unexplained"


def shifted_reaction(params: object, tau: float) -> object:
    return dataclasses.replace(params, reaction_time=params.reaction_time + tau)  # type: ignore


def params_for(driver: str, variant: str) -> object:
    if driver == "fsm":
        return FSMParams()
    if variant == "overlap":
        return CCHDMParams(cut_in_perception="overlap")
    if variant == "regulation":
        return CCHDMParams(risk_evaluation_time=0.4)
    return CCHDMParams()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jrc-results", type=Path, required=True, help="the JRC's results folder")
    ap.add_argument("--grids", nargs="+", default=list(GRIDS), choices=GRIDS)
    ap.add_argument("--drivers", nargs="+", default=["cchdm", "fsm"], choices=["cchdm", "fsm"])
    ap.add_argument("--dt", type=float, default=0.1, help="[s] the simulation step")
    ap.add_argument(
        "--cchdm",
        default="default",
        choices=["default", "overlap", "regulation"],
        help="CCHDM parameters: lcsim's default, the JRC's cut-in perception at body overlap, "
        "or the default with the regulation's 0.4 s risk evaluation time",
    )
    ap.add_argument("--every", type=int, default=1, help="run every N-th cell only (quick looks)")
    ap.add_argument("--list", action="store_true", help="list every disagreement")
    args = ap.parse_args(argv)
    for driver in args.drivers:
        params = params_for(driver, args.cchdm)
        for grid in args.grids:
            t0 = time.perf_counter()
            jrc = jrc_rows(args.jrc_results, grid, driver)
            cells = cells_of(grid, driver)[:: args.every]
            missing = [c.key for c in cells if c.key not in jrc]
            if missing:
                print(f"lcsim: error: {grid}: {len(missing)} cells not in the JRC's results "
                      f"(first {missing[0]})", file=sys.stderr)  # fmt: skip
                return 2
            classes: Counter[str] = Counter()
            listed = []
            crashes = [0, 0]
            for cell in cells:
                crash, clearance = run_cell(cell, driver, params, args.dt)
                crashes[0] += crash
                crashes[1] += jrc[cell.key]
                if crash != jrc[cell.key]:
                    why = explain(cell, driver, params, args.dt, jrc[cell.key], clearance)
                    classes[why] += 1
                    listed.append((cell.key, crash, jrc[cell.key], why))
            agree = 100.0 * (len(cells) - sum(classes.values())) / len(cells)
            label = driver if driver == "fsm" else f"cchdm ({args.cchdm})"
            line = (
                f"{grid:14s} {label:20s} cells {len(cells):6d}  agreement {agree:6.2f} %  "
                f"crashes lcsim {crashes[0]:5d} JRC {crashes[1]:5d}  "
                f"disagreements {sum(classes.values()):4d} {dict(sorted(classes.items()))}"
            )
            if driver == "cchdm" and grid.startswith("cut_in"):
                # the cells whose JRC run ends at the first overlap as no crash (TTC above 2 s)
                cut = sum(ttc_at_overlap(c, args.dt) >= CRITICAL_TTC - 1e-9 for c in cells)
                rest = len(cells) - cut
                agree_rest = 100.0 * (rest - sum(classes.values()) + classes["ttc_cutoff"]) / rest
                line += f"; JRC cut off {cut}, agreement on the other {rest}: {agree_rest:.2f} %"
            print(f"{line}  ({time.perf_counter() - t0:.0f} s)", flush=True)
            if args.list:
                for key, ours, theirs, why in listed:
                    print(f"    {key}: lcsim {'crash' if ours else 'no crash'}, JRC "
                          f"{'crash' if theirs else 'no crash'}: {why}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
