"""Adversarial benchmark (issue 9): random concrete scenarios built to make the ego collide.

Run by hand (takes long; ``nice``, in the background, output to a file; figures in
bench/README.md)::

    nice -n 10 python bench/bench_adversarial.py --csv adv.csv > adv.txt 2>&1 &
    python bench/bench_adversarial.py --n 40 --first 400          # other draws
    python bench/bench_adversarial.py --report adv.csv            # the report of a finished CSV
    python bench/bench_adversarial.py --report adv.csv --harsh-out harsh/   # 24 harsh TOMLs
    lcsim compare harsh/*.toml --seeds 1 --out harsh_cmp/
    python bench/bench_adversarial.py --compare harsh_cmp/compare.csv       # who passed B

Scenario ``i`` is drawn from ``numpy.random.default_rng([seed, i])`` (``--seed``, default 9), so
the draws do not depend on ``--n`` or on the order the runs finish in. Each draw sets, uniformly:
ego speed 20-36 m/s and desired speed up to 40 m/s; B 10-32 m/s, 20-80 m ahead, braking from the
ego's first lane change at 1-6 m/s^2 in 35 % of the draws; background flow 1000-2800
veh/h/lane, mean desired speed 22-38 m/s; a target-lane lead (85 % of the draws) 15-80 m ahead
at 12-36 m/s (often slower than the ego), braking at 1-6 m/s^2 in half of those; a target-lane
lag (85 %) 8-60 m behind at 18-36 m/s, accelerating at 0-5 m/s^2.

Each run is one closed-loop SUMO run in its own process (a spawn pool with one task per child).
Reported: runs per status, collisions by ``collision_kind`` and by ``start_unavoidable``,
emergency-braking episodes, lane changes made (runs whose ego drove at least one change out to its
end, whatever happened later), with the targets of issue 9.
"""

from __future__ import annotations

import argparse
import collections
import csv
import math
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

KEYS = (
    "scenario.seed",
    "ego.speed",
    "ego.target_speed",
    "lead.speed",
    "lead.gap",
    "lead.accel",
    "traffic.flow",
    "traffic.speed_mean",
    "traffic.speed_dev",
    "target.lead_gap",
    "target.lead_speed",
    "target.lead_accel",
    "target.lag_gap",
    "target.lag_speed",
    "target.lag_accel",
)
OUT_COLUMNS = (
    "index", *KEYS, "status", "collision_with", "collision_kind", "start_unavoidable",
    "preventable", "emergency_brakes", "aborts", "reversals", "lc_start_s", "time_to_pass_s",
    "min_ttc_s", "min_lon_acc", "max_lon_jerk", "wall_s", "message",
)  # fmt: skip


def draw(seed: int, index: int) -> dict[str, float | int | None]:
    """The scenario keys of draw ``index`` (``None``: the target-lane vehicle is absent)."""
    import numpy as np

    rng = np.random.default_rng([seed, index])
    u = rng.uniform
    ego = u(20.0, 36.0)
    values: dict[str, float | int | None] = {
        "scenario.seed": int(rng.integers(1, 2**31 - 1)),
        "ego.speed": ego,
        "ego.target_speed": u(max(ego, 24.0) + 2.0, 42.0),
        "lead.speed": u(10.0, 32.0),
        "lead.gap": u(20.0, 80.0),
        "lead.accel": -u(1.0, 6.0) if rng.random() < 0.35 else 0.0,
        "traffic.flow": u(1000.0, 2800.0),
        "traffic.speed_mean": u(22.0, 38.0),
        "traffic.speed_dev": u(0.02, 0.3),
    }
    has_lead, has_lag = rng.random() < 0.85, rng.random() < 0.85
    lead = (u(15.0, 80.0), u(12.0, 36.0), -u(1.0, 6.0) if rng.random() < 0.5 else 0.0)
    lag = (u(8.0, 60.0), u(18.0, 36.0), u(0.0, 5.0))
    values["target.lead_gap"], values["target.lead_speed"] = lead[:2] if has_lead else (None, None)
    values["target.lead_accel"] = lead[2] if has_lead else 0.0
    values["target.lag_gap"], values["target.lag_speed"] = lag[:2] if has_lag else (None, None)
    values["target.lag_accel"] = lag[2] if has_lag else 0.0
    return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in values.items()}


def overrides(values: dict) -> list[str]:
    """``--set`` strings of a draw (absent target-lane vehicles left out)."""
    return [f"{k}={v!r}" for k, v in values.items() if v is not None]


def _init_worker() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"


def _one(job: tuple[int, int, str, float]) -> dict:
    seed, index, start, warmup_extra = job
    import numpy as np

    from runner.config import load_scenario
    from runner.sim.simulation import Variant, run_variant

    values = draw(seed, index)
    row: dict = {"index": index, **values}
    try:
        sc = load_scenario(None, overrides(values))
        r = run_variant(sc, Variant(start=start, warmup_extra=warmup_extra))
    except Exception as exc:  # a failed run is reported, not fatal to the benchmark
        row.update(status="error", message=f"{type(exc).__name__}: {exc}")
        return row
    s = r.summary
    t = np.asarray(r.trace["time"], float)
    lon = np.asarray(r.trace["lon_acc"], float)
    row.update({c: s.get(c) for c in OUT_COLUMNS if c in s})
    row["min_lon_acc"] = float(lon[t >= 1.0].min(initial=0.0))
    # a change out was driven to its end: the phase after it is PASS (or DONE in change mode)
    row["changed_lane"] = any(ph in ("pass", "done") for ph in r.trace["phase"])
    return row


def _cell(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return repr(v) if isinstance(v, float) else str(v)


def write_csv(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow([*OUT_COLUMNS, "changed_lane"])
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in (*OUT_COLUMNS, "changed_lane")])


def read_csv(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _true(v) -> bool:
    return str(v) == "True"


def reversal_lines(rows: list[dict]) -> list[tuple[str, str, str, str]]:
    """The report's line of manoeuvre reversals (issue 26), where the rows have the column."""
    if not rows or "reversals" not in rows[0]:
        return []
    total = sum(int(float(r.get("reversals") or 0)) for r in rows)
    runs = sum(int(float(r.get("reversals") or 0)) > 0 for r in rows)
    return [("reversals (aborts, aborts of aborts included)", f"{total} in {runs} runs", "", "")]


def report(rows: list[dict], out=sys.stdout) -> None:
    """Print the figures of a finished benchmark (rows from the run or from its CSV)."""
    n = len(rows)
    status = collections.Counter(str(r["status"]) for r in rows)
    col = [r for r in rows if r["status"] == "collision"]
    avoidable = [r for r in col if not _true(r.get("start_unavoidable"))]
    # the verdict of issue 23: the reference driver (CCHDM) avoided it in the same scenario
    preventable = [r for r in col if _true(r.get("preventable"))]
    by_kind = collections.Counter(
        (str(r.get("collision_kind") or "?"),
         "unavoidable" if _true(r.get("start_unavoidable")) else "avoidable")
        for r in col
    )  # fmt: skip
    unavoidable_starts = sum(_true(r.get("start_unavoidable")) for r in rows)
    emerg = [int(float(r.get("emergency_brakes") or 0)) for r in rows]
    changed = sum(_true(r.get("changed_lane")) for r in rows)
    passed = sum(str(r.get("time_to_pass_s") or "") not in ("", "nan") for r in rows)

    def p(line: str) -> None:
        print(line, file=out)

    p(f"{n} runs; runs per status: "
      + ", ".join(f"{k} {v}" for k, v in sorted(status.items())))  # fmt: skip
    p(f"{'measure':<52} {'value':>10} {'target':>8}  result")
    lines = [
        ("collisions, start_unavoidable false", f"{len(avoidable)}", "0",
         "PASS" if not avoidable else "FAIL"),
        ("collisions, start_unavoidable true", f"{len(col) - len(avoidable)}", "", ""),
        ("collisions, preventable (the CCHDM avoids them)", f"{len(preventable)}", "0",
         "PASS" if not preventable else "FAIL"),
        ("runs with start_unavoidable true", f"{unavoidable_starts}", "", ""),
        ("runs that changed lane (completed a change)", f"{changed} ({changed / n:.1%})",
         ">= 25 %", "PASS" if changed >= 0.25 * n else "FAIL"),
        ("runs that passed B (time_to_pass_s set)", f"{passed} ({passed / n:.1%})", "", ""),
        ("runs with emergency braking", f"{sum(e > 0 for e in emerg)}", "", ""),
        ("emergency-braking episodes", f"{sum(emerg)}", "", ""),
        *reversal_lines(rows),
        ("errors", f"{status.get('error', 0)}", "0", "PASS" if not status.get("error") else "FAIL"),
    ]  # fmt: skip
    for a, b, c, d in lines:
        p(f"{a:<52} {b:>10} {c:>8}  {d}")
    if by_kind:
        p("collisions by kind: " + ", ".join(f"{k} ({a}) {v}" for (k, a), v in
                                             sorted(by_kind.items())))  # fmt: skip
    for r in col + [r for r in rows if r["status"] == "error"]:
        p(f"  draw {r['index']}: {r['status']} with {r.get('collision_with') or '-'} "
          f"({r.get('collision_kind') or '-'}, start_unavoidable {r.get('start_unavoidable')}, "
          f"preventable {r.get('preventable')}): "
          f"{str(r.get('message'))[:140]}")  # fmt: skip
        p("    lcsim run " + " ".join(f"--set {o}" for o in overrides(
            {k: _value(r.get(k)) for k in KEYS})))  # fmt: skip


def _value(v):
    if v in (None, ""):
        return None
    if isinstance(v, int | float):
        return v
    f = float(v)
    return int(f) if f.is_integer() and "." not in str(v) else f


def harsh(rows: list[dict], k: int) -> list[dict]:
    """The ``k`` harshest draws that start avoidable: a braking leader (either lane) at 3 m/s^2
    or more, or a lag accelerating at 3 m/s^2 or more, in flows >= 1500; in order of draw."""

    def score(r: dict) -> float:
        brake = max(-float(r.get("lead.accel") or 0), -float(r.get("target.lead_accel") or 0))
        lag = float(r.get("target.lag_accel") or 0)
        return max(brake, lag)

    pool = [r for r in rows if not _true(r.get("start_unavoidable")) and r["status"] != "error"
            and float(r["traffic.flow"]) >= 1500.0 and score(r) >= 3.0]  # fmt: skip
    pool.sort(key=lambda r: -score(r))
    return sorted(pool[:k], key=lambda r: int(r["index"]))


def write_harsh(rows: list[dict], folder: Path, k: int) -> list[Path]:
    """One scenario TOML per harsh draw (of ``rows``), for ``lcsim compare``."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for r in harsh(rows, k):
        tables: dict[str, list[str]] = collections.defaultdict(list)
        for key in KEYS:
            v = _value(r.get(key))
            if v is not None:
                table, name = key.split(".")
                tables[table].append(f"{name} = {v!r}")
        text = "".join(f"[{t}]\n" + "\n".join(lines) + "\n\n" for t, lines in tables.items())
        path = folder / f"draw{int(r['index']):04d}.toml"
        path.write_text(f"# bench_adversarial draw {r['index']}\n" + text, encoding="utf-8")
        paths.append(path)
    return paths


def harsh_draws(seed: int, n: int, k: int) -> list[dict]:
    """The ``k`` harshest of draws ``0..n-1``, chosen from their keys alone (as :func:`harsh`):
    avoidable at t = 0 (B's braking need at most 8 m/s^2), flow >= 1500, a leader braking or a
    lag accelerating at 3 m/s^2 or more; rows as the CSV's (``index`` and the keys)."""
    from lcplanner.safety import braking_to_avoid

    rows = []
    for i in range(n):
        d = draw(seed, i)
        need = braking_to_avoid(float(d["lead.gap"]), float(d["ego.speed"]),
                                float(d["lead.speed"]))  # fmt: skip
        rows.append({"index": i, **d, "status": "", "start_unavoidable": str(need > 8.0)})
    return harsh(rows, k)


def run_harsh_compare(seed: int, n: int, k: int, folder: Path, workers: int) -> Path:
    """Write the harsh draws as TOMLs in ``folder`` and run them, seed as drawn, with the
    planner (default orders x6 y5) and SUMO's LC2013 and SL2015 through ``lcsim compare``'s own
    run function (:func:`runner.batch.compare.drive`, one process per run);
    ``folder/compare.csv``."""
    import concurrent.futures as cf

    from runner.batch.compare import COLUMNS, drive
    from runner.config import load_scenario
    from runner.results import write_rows

    chosen = harsh_draws(seed, n, k)
    paths = write_harsh(chosen, folder, k)
    jobs = []
    for path in paths:
        sc = load_scenario(path)
        for label, kind in (("planner x6 y5", "planner"), ("SUMO LC2013", "lc2013"),
                            ("SUMO SL2015", "sl2015")):  # fmt: skip
            jobs.append((label, kind, path.stem, sc))
    ctx = mp.get_context("spawn")
    with cf.ProcessPoolExecutor(workers, mp_context=ctx, max_tasks_per_child=1) as pool:
        results = list(pool.map(drive, [(kind, sc) for _, kind, _, sc in jobs]))
    rows = [
        {"driver": label, "kind": kind, "scenario": name, **summary}
        for (label, kind, name, _), summary in zip(jobs, results, strict=True)
    ]
    return write_rows(folder / "compare.csv", COLUMNS, rows)


def compare_report(path: Path, out=sys.stdout) -> None:
    """Per driver of an ``lcsim compare`` CSV: runs, runs that passed B, collisions."""
    rows = read_csv(path)
    drivers: dict[str, list[dict]] = collections.defaultdict(list)
    for r in rows:
        drivers[r["driver"]].append(r)
    print(f"{'driver':<16} {'runs':>5} {'passed B':>9} {'passed B, no collision':>23} "
          f"{'collisions':>11}", file=out)  # fmt: skip
    for name, rs in drivers.items():
        passed = [r for r in rs if r.get("time_to_pass_s") not in ("", None)]
        clean = [r for r in passed if r["status"] != "collision"]
        coll = sum(r["status"] == "collision" for r in rs)
        print(f"{name:<16} {len(rs):>5} {len(passed):>9} {len(clean):>23} {coll:>11}", file=out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=400, help="number of draws (default 400)")
    ap.add_argument("--first", type=int, default=0, help="index of the first draw")
    ap.add_argument("--seed", type=int, default=9, help="seed of the draws (default 9)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--csv", type=Path, help="write one row per run here")
    ap.add_argument("--only", type=int, nargs="+", help="run only these draw indices")
    ap.add_argument(
        "--start",
        choices=("prefill", "model", "warmup"),
        default="prefill",
        help="how the road is filled: the pre-filled road from SUMO's coarse pre-run (default), "
        "from the Newell model of the sixth session, or the long warm-up of before issue 13 "
        "(docs/traffic-start.md), to compare them",
    )
    ap.add_argument(
        "--warmup-extra",
        type=float,
        default=0.0,
        metavar="S",
        help="with --start warmup: a warm-up S seconds longer; 120 is the steady-state reference "
        "of issue 13's comparison (docs/traffic-start.md, 'Is the warm-up in steady state?')",
    )
    ap.add_argument("--report", type=Path, help="report a finished CSV instead of running")
    ap.add_argument("--harsh-out", type=Path, help="with --report: write harsh TOMLs here")
    ap.add_argument("--harsh", type=int, default=24, help="how many harsh scenarios (24)")
    ap.add_argument("--compare", type=Path, help="report an lcsim compare CSV of them")
    ap.add_argument(
        "--harsh-compare",
        type=Path,
        metavar="DIR",
        help="pick the harsh draws from their keys, run planner / LC2013 / SL2015",
    )
    args = ap.parse_args()
    if args.harsh_compare:
        path = run_harsh_compare(args.seed, args.n, args.harsh, args.harsh_compare, args.workers)
        compare_report(path)
        return
    if args.compare:
        compare_report(args.compare)
        return
    if args.report:
        rows = read_csv(args.report)
        report(rows)
        if args.harsh_out:
            for path in write_harsh(rows, args.harsh_out, args.harsh):
                print(f"wrote {path}")
        return
    indices = args.only or list(range(args.first, args.first + args.n))
    if args.warmup_extra and args.start != "warmup":
        ap.error("--warmup-extra lengthens the warm-up: it needs --start warmup")
    if not 0.0 <= args.warmup_extra < float("inf"):
        ap.error(f"--warmup-extra {args.warmup_extra:g}: must be a finite number >= 0 [s]")
    jobs = [(args.seed, i, args.start, args.warmup_extra) for i in indices]
    ctx = mp.get_context("spawn")
    t0 = time.perf_counter()
    out: list[dict] = []
    live = None
    if args.csv:  # rows are written as they come (a long run stopped early keeps them)
        live = args.csv.with_name(args.csv.name + ".partial")
        write_csv(live, [])
    with ctx.Pool(args.workers, initializer=_init_worker, maxtasksperchild=1) as pool:
        for o in pool.imap_unordered(_one, jobs):
            out.append(o)
            if live is not None:
                with live.open("a", newline="") as f:
                    row = [_cell(o.get(c)) for c in (*OUT_COLUMNS, "changed_lane")]
                    csv.writer(f, lineterminator="\n").writerow(row)
            if len(out) % 20 == 0:
                print(f"  {len(out)}/{len(jobs)} runs, {time.perf_counter() - t0:.0f} s",
                      flush=True)  # fmt: skip
    out.sort(key=lambda o: o["index"])
    start = args.start + (f" +{args.warmup_extra:g} s" if args.warmup_extra else "")
    print(f"seed {args.seed}, draws {indices[0]}..{indices[-1]}, start {start}, "
          f"{args.workers} workers, "
          f"{time.perf_counter() - t0:.0f} s wall")  # fmt: skip
    if args.csv:
        write_csv(args.csv, out)
        if live is not None:
            live.unlink()
    report(out)


if __name__ == "__main__":
    main()
