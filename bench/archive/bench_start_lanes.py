"""Per-lane traffic at the instant the actors are placed: the pre-filled road against the warm-up.

The equivalence test (``tests/runner/test_traffic_start.py``) compares both lanes together at the
default traffic. A lane-change planner decides on the target lane's gaps, though, and in dense,
slow, widely spread traffic the two starts differ there. This script measures, per lane, in a
window of +-``--half`` m around the ego's start point when the actors are placed: vehicles per
run, mean and 10th-percentile speed, the median and 10th-percentile bumper gap, the share of
gaps under 20 m and the share of vehicles braking harder than 2 m/s^2; and the background lane
changes in the 10 s after, within +-300 m of a point moving at 30 m/s from the ego's start.

With ``--placement N``: over the adversarial benchmark's draws 0..N-1 (``--seed``, as
``bench/bench_adversarial.py`` draws them), per start, the runs in which an actor held at its
speed (B, the target-lane lead or lag) brakes harder than 3 m/s^2 in the two steps after the
actors are placed (before any script makes it brake: those start at the ego's first change).

    python bench/archive/bench_start_lanes.py                       # default traffic, 20 seeds
    python bench/archive/bench_start_lanes.py --set traffic.flow=1730 \\
        --set traffic.speed_mean=22.17 \\
        --set traffic.speed_dev=0.24 --seeds 20              # dense, slow, spread
    python bench/archive/bench_start_lanes.py --placement 200  # actors braking

Figures and what they show: bench/README.md, "The pre-filled road per lane" and "Fifth session:
the start's transients".
"""

from __future__ import annotations

import argparse
import itertools
import sys
import tempfile
from pathlib import Path

import numpy as np

from runner.config import load_scenario
from runner.road import STARTS, VEHICLE_LENGTH, ego_start_x
from runner.sim.simulation import ACTOR_IDS, _Loop, start_traffic


def probe(overrides: list[str], seeds: range, start: str, half: float) -> dict[str, str]:
    """The per-lane figures of one start over ``seeds``."""
    changes = 0
    speeds: dict[int, list[float]] = {0: [], 1: []}
    gaps: dict[int, list[float]] = {0: [], 1: []}
    braking: dict[int, list[bool]] = {0: [], 1: []}
    for seed in seeds:
        sc = load_scenario(None, [f"scenario.seed={seed}", *overrides])
        x0 = ego_start_x(sc, start)
        with tempfile.TemporaryDirectory() as folder:
            sim = start_traffic(sc, Path(folder), start=start)
            veh = sim._s.vehicle
            try:
                ids = veh.getIDList()
                xs = {v: veh.getLanePosition(v) for v in ids}
                for lane in (0, 1):
                    near = [
                        v for v in ids if veh.getLaneIndex(v) == lane and abs(xs[v] - x0) <= half
                    ]
                    w = sorted((xs[v], veh.getSpeed(v)) for v in near)
                    braking[lane] += [veh.getAcceleration(v) < -2.0 for v in near]
                    speeds[lane] += [v for _, v in w]
                    gaps[lane] += [b[0] - a[0] - VEHICLE_LENGTH for a, b in itertools.pairwise(w)]
                last = {v: veh.getLaneIndex(v) for v in ids}
                for k in range(200):
                    sim._s.simulationStep()
                    centre = x0 + 30.0 * (k + 1) * 0.05
                    for v in veh.getIDList():
                        lane = veh.getLaneIndex(v)
                        if v in last and last[v] != lane:
                            changes += abs(veh.getLanePosition(v) - centre) <= 300.0
                        last[v] = lane
            finally:
                sim.close()
    n = len(seeds)
    out = {"lane changes per run in the 10 s after": f"{changes / n:.2f}"}
    for lane in (0, 1):
        v, g = np.array(speeds[lane]), np.array(gaps[lane])
        out[f"lane {lane}"] = (
            f"{v.size / n:5.1f} veh/run, speed mean {v.mean():5.2f} p10 {np.percentile(v, 10):5.2f}"
            f" m/s, gap median {np.median(g):5.1f} p10 {np.percentile(g, 10):5.1f} m,"
            f" share < 20 m {(g < 20.0).mean():.3f},"
            f" braking < -2 m/s^2 {np.mean(braking[lane]):.3f}"
        )
    return out


def placement(n: int, seed: int, start: str) -> dict[str, list[int]]:
    """Per held actor, the adversarial draws 0..n-1 in which it brakes harder than 3 m/s^2 in
    the two steps after the actors are placed."""
    sys.path.insert(0, str(Path(__file__).parent))
    from bench_adversarial import draw, overrides

    forced: dict[str, list[int]] = {a: [] for a in ACTOR_IDS}
    for i in range(n):
        sc = load_scenario(None, overrides(draw(seed, i)))
        with tempfile.TemporaryDirectory() as folder:
            sim = start_traffic(sc, Path(folder), start=start)
            try:
                _Loop(sim, sc, None, "planner").place_actors(ego_start_x(sc, start))
                veh = sim._s.vehicle
                for _ in range(2):
                    sim.step()
                    for a in ACTOR_IDS:
                        hard = a in veh.getIDList() and veh.getAcceleration(a) < -3.0
                        if hard and i not in forced[a]:
                            forced[a].append(i)
            finally:
                sim.close()
    return forced


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--seeds", type=int, default=20, help="seeds 1..N (default 20)")
    ap.add_argument("--half", type=float, default=400.0, help="window half-length [m] (400)")
    ap.add_argument("--placement", type=int, default=0, metavar="N",
                    help="actors braking at the placement in N adversarial draws")  # fmt: skip
    ap.add_argument("--seed", type=int, default=9, help="with --placement: the draws' seed (9)")
    args = ap.parse_args()
    if args.placement:
        for start in STARTS:
            forced = placement(args.placement, args.seed, start)
            counts = ", ".join(f"{a} {len(d)}" for a, d in forced.items())
            print(f"{start}: draws 0..{args.placement - 1} (seed {args.seed}) with an actor "
                  f"braking harder than 3 m/s^2 at the placement: {counts}")  # fmt: skip
            for a, d in forced.items():
                print(f"  {a}: {d}")
        return
    for start in STARTS:
        print(f"{start} (ego at x = {ego_start_x(load_scenario(None, args.set), start):.0f} m), "
              f"{args.seeds} seeds, {' '.join(args.set) or 'default traffic'}")  # fmt: skip
        for key, value in probe(args.set, range(1, args.seeds + 1), start, args.half).items():
            print(f"  {key}: {value}")


if __name__ == "__main__":
    main()
