"""The road at the instant the actors are placed, for each start (issue 13, seventh session).

    python bench/archive/bench_start_density.py [--seeds 20] [--set KEY=VALUE ...]
    python bench/archive/bench_start_density.py --set traffic.flow=1082 \\
        --set traffic.speed_mean=28.3 \\
        --set traffic.speed_dev=0.29        # adversarial draw 23's traffic

For each seed and each start (the pre-run's road, ``prefill``; the Newell model's, ``model``;
the warm-up lengthened to the steady state, ``warmup`` + ``STEADY_EXTRA``), SUMO is driven to the
instant the actors are placed and the background from 400 m behind to 600 m ahead of the ego's
start point is read. Reported per start, as means over the seeds: density and flow of both lanes
(Edie's, at one instant: vehicles, and the sum of speeds, over the length), the space-mean speed,
per lane in +-400 m the vehicles and their mean speed; in the left lane, where the ego's first
change goes, the median gaps from the ego's start point to the nearest vehicles behind and
ahead, and the share of seeds where either is under 30 m; and the CPU time of the start. Figures in
docs/traffic-start.md ("The pre-run against the steady warm-up").
"""

from __future__ import annotations

import argparse
import math
import statistics
import tempfile
import time
from pathlib import Path

BEHIND, AHEAD = 400.0, 600.0  # [m] the stretch read, around the ego's start point
LANE_HALF = 400.0  # [m] the per-lane window


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    from runner.config import load_scenario
    from runner.road import VEHICLE_LENGTH, ego_start_x
    from runner.sim.simulation import start_traffic
    from runner.sim.start import STEADY_EXTRA

    km = (BEHIND + AHEAD) / 1000.0
    print(f"{args.seeds} seeds; overrides: {' '.join(args.overrides) or 'none'}")
    for start, extra in (("prefill", 0.0), ("model", 0.0), ("warmup", STEADY_EXTRA)):
        dens, flow, cpu = [], [], []
        lanes: list[list[float]] = [[], [], [], []]  # right n, right speeds, left n, left speeds
        lag, lead = [], []  # [m] left lane: from the ego's start point to the nearest behind, ahead
        for seed in range(1, args.seeds + 1):
            sc = load_scenario(None, [f"scenario.seed={seed}", *args.overrides])
            x0 = ego_start_x(sc, start)
            c0 = time.process_time()
            with tempfile.TemporaryDirectory() as tmp:
                sim = start_traffic(sc, Path(tmp), start=start, warmup_extra=extra)
                cpu.append(time.process_time() - c0)
                try:
                    road = sim.road_state()
                finally:
                    sim.close()
            near = [(lane, x - x0, v) for lane, x, v, _ in road if -BEHIND <= x - x0 < AHEAD]
            dens.append(len(near) / km)
            flow.append(sum(v for _, _, v in near) / km * 3.6)
            left = sorted(dx for k, dx, _ in near if k == 1)
            lag.append(-max((dx for dx in left if dx <= 0.0), default=-BEHIND) - VEHICLE_LENGTH)
            lead.append(min((dx for dx in left if dx > 0.0), default=AHEAD) - VEHICLE_LENGTH)
            for lane in (0, 1):
                speeds = [v for k, dx, v in near if k == lane and abs(dx) <= LANE_HALF]
                lanes[2 * lane].append(len(speeds))
                lanes[2 * lane + 1].extend(speeds)
        d, q = statistics.mean(dens), statistics.mean(flow)
        name = start if not extra else f"{start} + {extra:g} s"
        short = sum(a < 30.0 or b < 30.0 for a, b in zip(lag, lead, strict=True))
        right_v = statistics.mean(lanes[1]) if lanes[1] else math.nan
        left_v = statistics.mean(lanes[3]) if lanes[3] else math.nan
        print(f"{name:>16}: {d:5.1f} veh/km, flow {q:5.0f} veh/h, space-mean speed "
              f"{q / d / 3.6 if d else math.nan:5.2f} m/s; +-{LANE_HALF:g} m: right "
              f"{statistics.mean(lanes[0]):5.1f} vehicles at {right_v:5.2f} m/s, left "
              f"{statistics.mean(lanes[2]):5.1f} at {left_v:5.2f} m/s; left lane gaps behind / "
              f"ahead {statistics.median(lag):5.1f} / {statistics.median(lead):5.1f} m (median), "
              f"either < 30 m in {short / len(lag):.0%}; start CPU "
              f"{statistics.median(cpu) * 1000:.0f} ms (median)", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
