"""Benchmark of ``lcsim search`` (issue 15): runs needed to find the first 10 critical runs.

    python bench/bench_search.py [--seeds 1 2 3] [--budget 150] [--random-runs 400] [--workers 2]
                                 [--out DIR] [--json FILE]

A logical scenario of six ranged keys (the ego's speed, B's speed and gap, the target-lane lead's
gap, speed and acceleration from the ego's first lane change on: it brakes where negative), on an
empty road (no background traffic, so a point's outcome does not depend on the seed) for 20 s.
A run is *critical* when it collides or its minimum TTC is below 2 s
(:func:`runner.batch.search.is_critical`).

For each seed, the search (``lcsim search``'s TPE, seeded with it, batches of 8 on ``--workers``
processes) and uniform random sampling of the same ranges (``lcsim sweep``'s ``[random]``, with
``sample_seed`` = the seed) each run until their budget; the figure is the number of runs, in run
order, up to and including the 10th critical one. Where random sampling does not reach 10 within
``--random-runs``, the expected number 10 / p is given, p the share of critical runs over all the
random runs of all seeds (a negative binomial's mean). Target: the search needs at least 3 times
fewer runs than random sampling.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from runner.batch.search import is_critical, run_search
from runner.batch.search_file import load_search
from runner.batch.sweep import load_sweep, run_sweep

FIRST = 10  # critical runs to find
BASE = """\
[scenario]
duration = 20.0
[traffic]
flow = 0
"""
RANGES = """\
"ego.speed" = [22.0, 34.0]
"lead.speed" = [16.0, 34.0]
"lead.gap" = [25.0, 300.0]
"target.lead_gap" = [10.0, 200.0]
"target.lead_speed" = [22.0, 38.0]
"target.lead_accel" = [-2.0, 3.0]
"""


def runs_to_first(path: Path, k: int = FIRST) -> tuple[int | None, int, int]:
    """(runs up to and including the k-th critical one or None, critical runs, runs) of a CSV."""
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    found = 0
    at = None
    for i, row in enumerate(rows):
        if is_critical(row):
            found += 1
            if found == k and at is None:
                at = i + 1
    return at, found, len(rows)


def _commit() -> str:
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, check=True)  # fmt: skip
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--", "lcplanner",
                                "runner"], capture_output=True, text=True).stdout  # fmt: skip
        return out.stdout.strip() + ("+dirty" if dirty.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    p.add_argument("--budget", type=int, default=150, help="points of each search (default 150)")
    p.add_argument("--random-runs", type=int, default=400, help="uniform runs per seed")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, help="keep the CSVs here (default: a temporary folder)")
    p.add_argument("--json", type=Path, help="also write the figures as JSON")
    args = p.parse_args(argv)
    if args.out is None:
        args.out = Path(tempfile.mkdtemp(prefix="lcsim-bench-search-"))
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "base.toml").write_text(BASE)
    quiet = io.StringIO()
    commit = _commit()
    print(f"lcsim {commit}; {len(args.seeds)} seeds; critical = collision or TTC < 2 s; "
          f"first {FIRST} critical runs; CSVs in {args.out}", flush=True)  # fmt: skip
    results = []
    for seed in args.seeds:
        search_file = args.out / f"search-{seed}.toml"
        search_file.write_text(f'base = "base.toml"\nseeds = [1]\n[random]\n{RANGES}'
                               f"[search]\nseed = {seed}\nbatch = 8\n")  # fmt: skip
        sweep_file = args.out / f"random-{seed}.toml"
        sweep_file.write_text(f'base = "base.toml"\nseeds = [1]\n[random]\n{RANGES}'
                              f"n = {args.random_runs}\nsample_seed = {seed}\n")  # fmt: skip
        t0 = time.perf_counter()
        run_search(load_search(search_file), args.out / f"search-{seed}.csv", budget=args.budget,
                   workers=args.workers, overwrite=True, progress=False, stream=quiet)  # fmt: skip
        t1 = time.perf_counter()
        run_sweep(load_sweep(sweep_file), args.out / f"random-{seed}.csv", workers=args.workers,
                  overwrite=True, progress=False, stream=quiet)  # fmt: skip
        t2 = time.perf_counter()
        s_at, s_found, s_runs = runs_to_first(args.out / f"search-{seed}.csv")
        r_at, r_found, r_runs = runs_to_first(args.out / f"random-{seed}.csv")
        results.append({
            "seed": seed, "search_runs_to_10": s_at, "search_critical": s_found,
            "search_runs": s_runs, "random_runs_to_10": r_at, "random_critical": r_found,
            "random_runs": r_runs, "search_wall_s": round(t1 - t0, 1),
            "random_wall_s": round(t2 - t1, 1),
        })  # fmt: skip
        print(f"seed {seed}: search {s_at or f'>{s_runs}'} runs to the {FIRST}th critical "
              f"({s_found} critical in {s_runs}); random {r_at or f'>{r_runs}'} "
              f"({r_found} critical in {r_runs})", flush=True)  # fmt: skip
    p_random = sum(r["random_critical"] for r in results) / sum(r["random_runs"] for r in results)
    expected = FIRST / p_random if p_random > 0 else float("inf")
    print()
    print(f"{'seed':>6}{'search':>10}{'random':>10}{'ratio':>9}")
    ratios = []
    for r in results:
        s = r["search_runs_to_10"]
        rnd = r["random_runs_to_10"]
        rnd_shown = f"{rnd}" if rnd is not None else f"~{expected:.0f}"
        rnd_value = rnd if rnd is not None else expected
        ratio = rnd_value / s if s else float("nan")
        ratios.append(ratio)
        print(f"{r['seed']:>6}{s or '-':>10}{rnd_shown:>10}{ratio:>9.2f}")
    med_s = statistics.median(r["search_runs_to_10"] or float("inf") for r in results)
    print(
        f"random sampling: {100 * p_random:.1f} % of its runs critical, so 10 / p = "
        f"{expected:.0f} runs expected to the {FIRST}th critical"
    )
    print(f"median search {med_s:g} runs; ratio to random per seed: "
          + ", ".join(f"{x:.2f}" for x in ratios)
          + f"; median {statistics.median(ratios):.2f} (target >= 3)")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps({"commit": commit, "seeds": results,
                                         "random_share_critical": p_random,
                                         "random_expected_runs_to_10": expected,
                                         "ratios": ratios}, indent=2))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
