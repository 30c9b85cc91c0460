"""Benchmark of the behaviour planner in dense traffic (issue 4): safety, outcome, decision time.

Run by hand (takes minutes; the figures go into bench/README.md)::

    python bench/bench_behaviour.py                      # 200 seeds, flow 1500, 2 workers
    python bench/bench_behaviour.py --seeds 50 --set planner.lon_order=5
    python bench/bench_behaviour.py --start warmup --warmup-extra 120 --csv ref.csv   # reference

Each seed is one closed-loop SUMO run of the default scenario with ``traffic.flow=1500`` per lane,
in a pool of worker processes (spawn context, one simulation per process at a time, BLAS and
OpenMP single-threaded). Reported: collisions (target 0), runs per status, the share completed,
constraint violations (target 0: manoeuvres whose trajectory fails its limits, and executed
manoeuvre rows of the trace beyond them), and the planner's decision time per step over all steps
of all runs (target p99 < 1 ms): wall time as the runner measures it, and the planner thread's CPU
time, which leaves out the time the process was preempted (on a loaded 2-core machine a preempted
step shows as a 4 ms wall-time outlier although it computed for 0.05 ms).
"""

from __future__ import annotations

import argparse
import collections
import multiprocessing as mp
import os
import time

#: tolerances on the executed trace [m/s^2]: lon_acc is SUMO's speed difference per step,
#: lat_acc a second difference of y (exact to O(dt^2) for the polynomials)
LON_TOL = 0.05
LAT_TOL = 0.05


def _init_worker() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"


def _one(args: tuple[int, list[str], str, float]) -> dict:
    seed, overrides, start, warmup_extra = args
    import numpy as np

    from lcplanner.behaviour import manoeuvre_limits, plan
    from runner.config import load_scenario
    from runner.sim.simulation import Variant, run_variant

    cpu: list[float] = []

    def timed(obs, state, params):
        # CPU time of this thread: the planner's own cost, without preemption by other processes
        t0 = time.thread_time()
        out = plan(obs, state, params)
        cpu.append(time.thread_time() - t0)
        return out

    sc = load_scenario(None, [f"scenario.seed={seed}", "traffic.flow=1500", *overrides])
    try:
        r = run_variant(sc, Variant(start=start, warmup_extra=warmup_extra), planner=timed)
    except Exception as exc:  # a failed run is reported, not fatal to the benchmark
        return {
            "seed": seed,
            "status": "error",
            "message": repr(exc),
            "decision": np.zeros(0),
            "cpu": np.zeros(0),
        }
    s = r.summary
    tr = r.trace
    p = sc.planner
    bad_plans = []
    bad_rows = 0
    t = np.asarray(tr["time"], float)
    planned = ~np.isnan(np.asarray(tr["planned_x"], float))
    lon = np.asarray(tr["lon_acc"], float)
    lat = np.asarray(tr["lat_acc"], float)
    first = next((m for ph, m in r.manoeuvres if ph == "change"), None)
    # trace times are from the run's start; manoeuvre times are SUMO's
    offset = first.t0 - s["planned_lc_start_s"] if first is not None else 0.0
    worst = {"lon": 0.0, "lat": 0.0}
    ends = [m.t0 for _, m in r.manoeuvres[1:]] + [float("inf")]
    for (ph, m), cut in zip(r.manoeuvres, ends, strict=False):
        lim = manoeuvre_limits(m, p)
        rep = m.trajectory.check(lim)
        if not rep.ok:
            bad_plans.append(f"{ph} at {m.t0 - offset:.2f} s: {rep}")
        # the rows it drove: until it ended or the next manoeuvre (an abort) replaced it
        end = min(m.t_end, cut) - offset
        rows = planned & (t > m.t0 - offset + 1e-6) & (t <= end + 1e-6)
        rows &= ~np.isnan(lat)
        lo_ex = np.maximum(lim.a_min - lon[rows], lon[rows] - lim.a_max)
        over = lo_ex > LON_TOL
        if lim.lat_acc_max is not None:
            la_ex = np.abs(lat[rows]) - lim.lat_acc_max
            over |= la_ex > LAT_TOL
            worst["lat"] = max(worst["lat"], float(la_ex.max(initial=-np.inf)))
        worst["lon"] = max(worst["lon"], float(lo_ex.max(initial=-np.inf)))
        bad_rows += int(over.sum())
    # hard braking by SUMO's car following outside the manoeuvres (informational), from 1 s on:
    # the first steps are SUMO inserting the actors the runner places, before any decision
    hard = int(((lon < p.a_min - LON_TOL) & ~planned & (t >= 1.0)).sum())
    first = float(lon[t < 1.0].min(initial=0.0))
    # x'' continuity (issue 9): steps changing x'' by more than lon_jerk_max * dt
    jumps = int((np.abs(np.diff(lon)) > p.lon_jerk_max * sc.scenario.step_length + 1e-6).sum())
    return {
        "seed": seed,
        "status": s["status"],
        "message": s["message"],
        "collisions": int(s["collisions"]),
        "preventable": s.get("preventable") is True,
        "min_ttc": float(s["min_ttc_s"]),
        "bad_plans": bad_plans,
        "bad_rows": bad_rows,
        "worst": worst,
        "hard_brake_rows": hard,
        "min_lon_acc": float(lon[t >= 1.0].min(initial=0.0)),
        "first_second_hard": first < p.a_min - LON_TOL,
        "aborts": int(s["aborts"]),
        "reversals": int(s.get("reversals") or 0),
        "jerk_jumps": jumps,
        "emergency_brakes": int(s.get("emergency_brakes", 0)),
        "decision": np.asarray(r.decision_times, float),
        "cpu": np.asarray(cpu, float),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--csv", help="also write one row per run (seed, status, message, ...) here")
    ap.add_argument(
        "--start",
        choices=("prefill", "model", "warmup"),
        default="prefill",
        help="how the road is filled (runner.sim.start; default: the pre-filled road)",
    )
    ap.add_argument("--warmup-extra", type=float, default=0.0, metavar="S",
                    help="with --start warmup: a warm-up S seconds longer; 120 is the steady "
                    "state (docs/traffic-start.md)")  # fmt: skip
    args = ap.parse_args()
    if args.warmup_extra and args.start != "warmup":
        ap.error("--warmup-extra lengthens the warm-up: it needs --start warmup")
    import numpy as np

    ctx = mp.get_context("spawn")
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    jobs = [(s, args.overrides, args.start, args.warmup_extra) for s in seeds]
    t0 = time.perf_counter()
    with ctx.Pool(args.workers, initializer=_init_worker, maxtasksperchild=20) as pool:
        out = []
        for o in pool.imap_unordered(_one, jobs):
            out.append(o)
            if len(out) % 20 == 0:
                done = f"{len(out)}/{len(jobs)} runs"
                print(f"  {done}, {time.perf_counter() - t0:.0f} s", flush=True)
    out.sort(key=lambda o: o["seed"])
    wall = time.perf_counter() - t0
    n = len(out)
    status = collections.Counter(o["status"] for o in out)
    collisions = sum(o.get("collisions", 0) for o in out)
    preventable = sum(bool(o.get("preventable")) for o in out)
    bad_plans = sum(len(o.get("bad_plans", ())) for o in out)
    bad_rows = sum(o.get("bad_rows", 0) for o in out)
    hard = [o for o in out if o.get("hard_brake_rows", 0)]
    n_first = sum(bool(o.get("first_second_hard")) for o in out)
    n_emergency = sum(bool(o.get("emergency_brakes")) for o in out)
    n_jumps = sum(bool(o.get("jerk_jumps")) and not o.get("emergency_brakes") for o in out)
    d = np.concatenate([o["decision"] for o in out]) * 1e3
    c = np.concatenate([o["cpu"] for o in out]) * 1e3
    med, p99 = (np.median(d), np.percentile(d, 99)) if d.size else (np.nan, np.nan)
    c_med, c_p99 = (np.median(c), np.percentile(c, 99)) if c.size else (np.nan, np.nan)
    # the runner times the same calls (around the CPU-timing wrapper), step for step
    preempted = float(((d - c) > 0.5).mean()) if c.size == d.size and d.size else np.nan
    load = os.getloadavg()
    share = status["completed"] / n

    def verdict(ok: bool) -> str:
        return "PASS" if ok else "FAIL"

    print(f"{n} runs (seeds {jobs[0][0]}..{jobs[-1][0]}, flow 1500/lane), {args.workers} workers, "
          f"{wall:.0f} s wall; overrides: {' '.join(args.overrides) or 'none'}; start {args.start}"
          f"{f' +{args.warmup_extra:g} s' if args.warmup_extra else ''}; "
          f"load average at the end {load[0]:.2f} (1 min), {load[1]:.2f} (5 min), "
          f"{os.cpu_count()} CPUs")  # fmt: skip
    print(f"{'measure':<44} {'value':>12} {'target':>10}  result")
    rows = [
        ("collisions", f"{collisions}", "0", verdict(collisions == 0)),
        ("collisions the CCHDM avoids (preventable)", f"{preventable}", "0",
         verdict(preventable == 0)),
        ("manoeuvres whose trajectory fails its limits", f"{bad_plans}", "0",
         verdict(not bad_plans)),
        ("executed manoeuvre rows beyond the limits", f"{bad_rows}", "0", verdict(not bad_rows)),
        ("share completed", f"{share:.1%}", "", ""),
        ("decision time per step, median [ms]", f"{med:.3f}", "", ""),
        ("decision time per step, p99 [ms]", f"{p99:.3f}", "< 1", verdict(p99 < 1.0)),
        ("decision time per step, p99.9 [ms]", f"{np.percentile(d, 99.9):.3f}", "", ""),
        ("decision time per step, max [ms]", f"{d.max(initial=0):.3f}", "", ""),
        ("decision CPU time per step, median [ms]", f"{c_med:.3f}", "", ""),
        ("decision CPU time per step, p99 [ms]", f"{c_p99:.3f}", "< 1", verdict(c_p99 < 1.0)),
        ("decision CPU time per step, max [ms]", f"{c.max(initial=0):.3f}", "", ""),
        ("steps with CPU time > 1 ms", f"{(c > 1.0).mean():.2%}", "", ""),
        ("steps preempted (wall - CPU > 0.5 ms)", f"{preempted:.2%}", "", ""),
        ("runs braking < a_min off-manoeuvre", f"{len(hard)}", "", ""),
        ("  ... in the first 1 s (actors' insertion)", f"{n_first}", "", ""),
        ("runs with emergency braking", f"{n_emergency}", "", ""),
        ("reversals (aborts, aborts of aborts included)",
         f"{sum(o.get('reversals', 0) for o in out)}", "", ""),
        ("runs without it, x'' step > lon_jerk_max dt", f"{n_jumps}", "0", verdict(not n_jumps)),
    ]  # fmt: skip
    for r in rows:
        print(f"{r[0]:<44} {r[1]:>12} {r[2]:>10}  {r[3]}")
    print("runs per status: " + ", ".join(f"{k} {v}" for k, v in sorted(status.items())))
    for o in out:
        if o["status"] in ("collision", "error") or o.get("bad_plans") or o.get("bad_rows"):
            print(f"  seed {o['seed']}: {o['status']}: {o['message'][:160]}; "
                  f"plans {o.get('bad_plans')}, rows {o.get('bad_rows')}, "
                  f"worst {o.get('worst')}")  # fmt: skip
    for o in hard[:10]:
        print(f"  seed {o['seed']}: {o['status']}, braked to {o['min_lon_acc']:.2f} m/s^2 "
              f"outside a manoeuvre, {o.get('emergency_brakes')} emergency brakes")  # fmt: skip
    if args.csv:
        import csv

        with open(args.csv, "w", newline="") as f:
            w = csv.writer(f)
            cols = ["seed", "status", "aborts", "collisions", "min_ttc", "min_lon_acc", "message"]
            w.writerow(cols)
            for o in out:
                w.writerow([o["seed"], o["status"], o.get("aborts"), o.get("collisions"),
                            o.get("min_ttc"), o.get("min_lon_acc"), o["message"]])  # fmt: skip
    other = [o for o in out if o["status"] not in ("completed",)]
    for o in other[:15]:
        print(f"  seed {o['seed']}: {o['status']}: {o['message'][:200]}")


if __name__ == "__main__":
    main()
