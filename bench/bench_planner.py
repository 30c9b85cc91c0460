"""Planner benchmark: complete candidate trajectories evaluated per second on one core.

A candidate is both axes (x(t) and y(t)), sampled every 0.05 s over [0, T] (T included), with every
constraint of ``PlannerParams().limits`` checked (a_min, f_a, forward motion, lateral acceleration,
lateral and longitudinal jerk). Two ways:

- batched: ``evaluate_candidates`` on coefficient arrays from ``longitudinal_coeffs`` and
  ``lateral_coeffs`` (building them is timed too); a realistic mix of T uniform in [3, 10] s,
  longitudinal orders 4/5/6, lateral orders 5/7, a6 uniform in [-0.01, 0.01] m/s^6, v_t uniform in
  [25, 40] m/s from v_i = 27.778 m/s;
- one at a time: ``plan_lane_change(...).check(limits)``, the time of each call, median over many
  calls with the same mix.

Run by hand: ``python bench/bench_planner.py`` (not a test). Targets (issue 2): at least 100,000
candidates per second batched, under 50 microseconds per single trajectory.
"""

from __future__ import annotations

import os

# single-threaded BLAS, before NumPy is imported
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from lcplanner import (  # noqa: E402
    PlannerParams,
    evaluate_candidates,
    lateral_coeffs,
    longitudinal_coeffs,
    plan_lane_change,
)

BATCH_TARGET = 100_000.0  # candidates per second
SINGLE_TARGET = 50.0  # microseconds per trajectory
VI, W, DT = 27.778, 3.6, 0.05


def candidates(n: int, seed: int) -> dict[str, np.ndarray]:
    """The realistic mix of the module docstring."""
    rng = np.random.default_rng(seed)
    return {
        "T": rng.uniform(3.0, 10.0, n),
        "vt": rng.uniform(25.0, 40.0, n),
        "a6": rng.uniform(-0.01, 0.01, n),
        "lon": rng.choice([4, 5, 6], n),
        "lat": rng.choice([5, 7], n),
    }


def batched(c: dict[str, np.ndarray], limits) -> tuple[float, float]:
    """(seconds, feasible fraction) of building and checking every candidate of ``c``."""
    n = c["T"].size
    t0 = time.perf_counter()
    lon = np.empty((n, 7))
    lat = np.empty((n, 8))
    for order in (4, 5, 6):
        m = c["lon"] == order
        lon[m] = longitudinal_coeffs(order, VI, c["vt"][m], c["T"][m], c["a6"][m])
    for order in (5, 7):
        m = c["lat"] == order
        lat[m] = lateral_coeffs(order, W, c["T"][m])
    batch = evaluate_candidates(lon, lat, c["T"], limits, dt=DT)
    return time.perf_counter() - t0, float(batch.feasible.mean())


def single(c: dict[str, np.ndarray], limits) -> tuple[list[float], list[bool]]:
    """Microseconds of each ``plan_lane_change(...).check(limits)`` and whether it was met."""
    args = [
        (float(T), float(vt), float(a6), int(lo), int(la))
        for T, vt, a6, lo, la in zip(c["T"], c["vt"], c["a6"], c["lon"], c["lat"], strict=True)
    ]
    clock = time.perf_counter_ns
    times, ok = [], []
    for T, vt, a6, lo, la in args:
        t0 = clock()
        report = plan_lane_change(VI, vt, T, W, lo, la, a6).check(limits, DT)
        times.append((clock() - t0) / 1e3)
        ok.append(report.ok)
    return times, ok


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=20_000, help="candidates per batch")
    parser.add_argument("--single", type=int, default=20_000, help="single trajectories timed")
    parser.add_argument("--repeat", type=int, default=5, help="batches timed (best is kept)")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    limits = PlannerParams().limits

    batched(candidates(1000, 0), limits)  # warm the caches (grids, derivative matrices)
    runs = [batched(candidates(args.batch, 1 + i), limits) for i in range(args.repeat)]
    best = min(s for s, _ in runs)
    per_s = args.batch / best
    feasible = statistics.fmean(f for _, f in runs)

    single(candidates(2000, 99), limits)  # warm-up
    times, ok = single(candidates(args.single, 100), limits)
    med = statistics.median(times)
    med_ok = statistics.median(t for t, o in zip(times, ok, strict=True) if o)
    bad = [t for t, o in zip(times, ok, strict=True) if not o]
    med_bad = statistics.median(bad) if bad else float("nan")

    def verdict(good: bool) -> str:
        return "PASS" if good else "FAIL"

    print(f"one core (pid {os.getpid()} pinned), numpy {np.__version__}, dt = {DT} s")
    print(f"{'measure':<44}{'value':>14}{'target':>14}  result")
    print(
        f"{'batched [candidates/s]':<44}{per_s:>14,.0f}{'>= 100,000':>14}  "
        f"{verdict(per_s >= BATCH_TARGET)}"
    )
    print(f"{'single, median [us]':<44}{med:>14.1f}{'< 50':>14}  {verdict(med < SINGLE_TARGET)}")
    print(f"{'  single, constraints met, median [us]':<44}{med_ok:>14.1f}")
    print(f"{'  single, constraint broken, median [us]':<44}{med_bad:>14.1f}")
    print(
        f"(batch of {args.batch}, best of {args.repeat}, {feasible:.0%} feasible; "
        f"{args.single} single calls, {sum(ok) / len(ok):.0%} feasible)"
    )


if __name__ == "__main__":
    main()
