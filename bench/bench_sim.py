"""Benchmark of the closed loop (issue 3): what the controller costs on top of SUMO.

Run by hand::

    python bench/bench_sim.py [--repeat 5]

Measured side by side in one invocation, interleaved, each run in a fresh process pinned to one
core; the best of the repeats is compared (the figure least disturbed by other load):
(1) the default scenario with the ego driven by the planner (observe, plan, apply, record every
step), (2) the same scenario, seed and traffic with the ego driven by SUMO alone and no Python in
the loop but ``simulationStep``, and (3) the default run through traci instead of libsumo.
Target: (1) / (2) <= 1.30. Wall times include SUMO's start-up and the background's warm-up,
which both variants share.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import statistics
import time


def _one(kind: str, overrides: list[str], queue) -> None:
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    from runner.config import load_scenario
    from runner.simulation import run_scenario

    sc = load_scenario(None, overrides)
    t0 = time.perf_counter()
    if kind == "planner":
        r = run_scenario(sc)
    elif kind == "traci":
        r = run_scenario(sc, backend="traci")
    else:
        r = run_scenario(sc, driver="lc2013", measure=False)
    queue.put((kind, time.perf_counter() - t0, r.summary["status"]))


def measure(kind: str, overrides: list[str]) -> tuple[float, str]:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_one, args=(kind, overrides, q))
    p.start()
    out = q.get()
    p.join()
    return out[1], out[2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args()
    kinds = ("planner", "sumo", "traci")
    times: dict[str, list[float]] = {k: [] for k in kinds}
    status = ""
    for _ in range(args.repeat):
        for k in kinds:
            t, st = measure(k, args.overrides)
            times[k].append(t)
            if k == "planner":
                status = st
    best = {k: min(v) for k, v in times.items()}
    med = {k: statistics.median(v) for k, v in times.items()}
    print(
        f"default scenario ({' '.join(args.overrides) or 'no overrides'}), {args.repeat} runs "
        f"of each, interleaved; wall time per run, best and median; planner status: {status}; "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    rows = (
        ("sumo", "SUMO alone (ego driven by SUMO, no controller)"),
        ("planner", "planner in the loop, libsumo"),
        ("traci", "planner in the loop, traci"),
    )
    for k, label in rows:
        print(f"  {label:48s} {best[k]:7.3f} s  {med[k]:7.3f} s")
    ratio = best["planner"] / best["sumo"]
    verdict = "PASS" if ratio <= 1.30 else "FAIL"
    print(
        f"  controller overhead (best / best): {ratio:.3f}x SUMO's own time, median / median "
        f"{med['planner'] / med['sumo']:.3f}x (target <= 1.30x): {verdict}"
    )
    print(f"  traci / libsumo (best): {best['traci'] / best['planner']:.2f}x")


if __name__ == "__main__":
    main()
