"""Benchmark of the closed loop (issues 3 and 13): what the controller costs on top of SUMO.

Run by hand::

    python bench/bench_sim.py [--repeat 5]

Measured side by side in one invocation, interleaved, each run in a fresh process pinned to one
core; the best of the repeats is compared (the figure least disturbed by other load):
(1) the default scenario with the ego driven by the planner (observe, plan, apply, record every
step), (2) the same scenario, seed and traffic with the ego driven by SUMO alone and no Python in
the loop but ``simulationStep`` (and, once a second, the removal of the background out of the
ego's reach, which both runs do: ``runner.sim.start.prune_bounds``), and (3) the default run through
traci instead of libsumo.

Per run, the wall time is split into the start (route file, pre-filled background, SUMO's start
and the settling before the actors are placed), the actors' placement, and the controlled steps
of the run itself. Per controlled step, the time inside SUMO's ``simulationStep`` is measured
apart from the rest of the loop (the controller: observe, plan, apply, record), so that the
controller's own cost per step stands side by side with SUMO's stepping of the same steps, in
the same run and in the SUMO-alone run. Targets: the whole run (1) / (2) <= 1.30 (issue 3).
The same figures by CPU time (``time.process_time``) follow, for a machine that other load slows.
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
    from runner.sim import simulation
    from runner.sim.sumo_adapter import SumoAdapter

    acc = {
        "in_loop": False,
        "sumo_s": 0.0,
        "steps": 0,
        "loop_s": 0.0,
        "place_s": 0.0,
        "sumo_cpu": 0.0,
        "loop_cpu": 0.0,
        "place_cpu": 0.0,
    }
    step = SumoAdapter.step

    def timed_step(self):
        if not acc["in_loop"]:
            return step(self)
        t0, c0 = time.perf_counter(), time.process_time()
        step(self)
        acc["sumo_s"] += time.perf_counter() - t0
        acc["sumo_cpu"] += time.process_time() - c0
        acc["steps"] += 1

    def timed(method, key, in_loop):
        def wrapper(self, *args, **kwargs):
            acc["in_loop"] = in_loop
            t0, c0 = time.perf_counter(), time.process_time()
            try:
                return method(self, *args, **kwargs)
            finally:
                acc[key] += time.perf_counter() - t0
                acc[key.replace("_s", "_cpu")] += time.process_time() - c0
                acc["in_loop"] = False

        return wrapper

    SumoAdapter.step = timed_step
    simulation._Loop.run = timed(simulation._Loop.run, "loop_s", True)
    simulation._Loop.step_only = timed(simulation._Loop.step_only, "loop_s", True)
    simulation._Loop.place_actors = timed(simulation._Loop.place_actors, "place_s", False)

    sc = load_scenario(None, overrides)
    t0, c0 = time.perf_counter(), time.process_time()
    if kind == "planner":
        r = simulation.run_scenario(sc)
    elif kind == "traci":
        r = simulation.run_scenario(sc, backend="traci")
    else:
        r = simulation.run_variant(
            sc.with_values({"ego.driver": "lc2013"}), simulation.Variant(measure=False)
        )
    wall = time.perf_counter() - t0
    acc["cpu"] = time.process_time() - c0
    queue.put((kind, wall, r.summary["status"], dict(acc)))


def measure(kind: str, overrides: list[str]) -> tuple[float, str, dict]:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_one, args=(kind, overrides, q))
    p.start()
    out = q.get()
    p.join()
    return out[1], out[2], out[3]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args()
    kinds = ("planner", "sumo", "traci")
    runs: dict[str, list[tuple[float, dict]]] = {k: [] for k in kinds}
    status = ""
    for _ in range(args.repeat):
        for k in kinds:
            t, st, acc = measure(k, args.overrides)
            runs[k].append((t, acc))
            if k == "planner":
                status = st
    best = {k: min(v, key=lambda r: r[0]) for k, v in runs.items()}
    med = {k: statistics.median(t for t, _ in v) for k, v in runs.items()}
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
        print(f"  {label:48s} {best[k][0]:7.3f} s  {med[k]:7.3f} s")
    ratio = best["planner"][0] / best["sumo"][0]
    verdict = "PASS" if ratio <= 1.30 else "FAIL"
    print(
        f"  controller overhead (best / best): {ratio:.3f}x SUMO's own time, median / median "
        f"{med['planner'] / med['sumo']:.3f}x (target <= 1.30x): {verdict}"
    )
    print(f"  traci / libsumo (best): {best['traci'][0] / best['planner'][0]:.2f}x")
    print("  where the time of the best run goes [s]: start (routes, background, SUMO, settling) "
          "/ placing the actors / the run's controlled steps")  # fmt: skip
    for k, label in rows:
        t, a = best[k]
        start = t - a["loop_s"] - a["place_s"]
        print(f"    {label:46s} {start:7.3f} / {a['place_s']:6.3f} / {a['loop_s']:7.3f}")
    p, s = best["planner"][1], best["sumo"][1]
    n = max(p["steps"], 1)
    ctrl = (p["loop_s"] - p["sumo_s"]) / n
    print(f"  per controlled step ({p['steps']} steps; best runs) [ms]:")
    print(f"    controller (observe, plan, apply, record), planner run   {1e3 * ctrl:7.4f}")
    print(f"    SUMO's simulationStep of the same steps, planner run     "
          f"{1e3 * p['sumo_s'] / n:7.4f}")  # fmt: skip
    print(f"    SUMO's simulationStep of the same steps, SUMO-alone run  "
          f"{1e3 * s['sumo_s'] / max(s['steps'], 1):7.4f}")  # fmt: skip
    print(f"    controller / SUMO's step (planner run): {ctrl / (p['sumo_s'] / n):.2f}x; "
          f"per run: controller {ctrl * n:.3f} s, SUMO's steps {p['sumo_s']:.3f} s")  # fmt: skip
    # the same by CPU time (time.process_time), which other load on the machine inflates far
    # less than wall time; best of the repeats by CPU time
    cbest = {k: min(v, key=lambda r: r[1]["cpu"])[1] for k, v in runs.items()}
    cpu_ratio = cbest["planner"]["cpu"] / cbest["sumo"]["cpu"]
    print(f"  by CPU time (best runs): SUMO alone {cbest['sumo']['cpu']:.3f} s, planner in the "
          f"loop {cbest['planner']['cpu']:.3f} s: {cpu_ratio:.3f}x (target <= 1.30x): "
          f"{'PASS' if cpu_ratio <= 1.30 else 'FAIL'}")  # fmt: skip
    for k, label in rows[:2]:
        a = cbest[k]
        start = a["cpu"] - a["loop_cpu"] - a["place_cpu"]
        print(f"    {label:46s} {start:7.3f} / {a['place_cpu']:6.3f} / {a['loop_cpu']:7.3f}")
    p, s = cbest["planner"], cbest["sumo"]
    n = max(p["steps"], 1)
    ctrl = (p["loop_cpu"] - p["sumo_cpu"]) / n
    own, alone = p["sumo_cpu"] / n, s["sumo_cpu"] / max(s["steps"], 1)
    print(f"    per controlled step [ms]: controller {1e3 * ctrl:.4f}, SUMO's step "
          f"{1e3 * own:.4f} (planner run), {1e3 * alone:.4f} (SUMO-alone run)")  # fmt: skip


if __name__ == "__main__":
    main()
