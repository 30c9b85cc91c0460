"""Two sets of runs of the same draws compared draw by draw (issue 13's equivalence item): for
each outcome, the draws where only A or only B has it, and the two-sided sign test over those
that differ (exact binomial, p = 1/2), with both totals.

    nice -n 10 python bench/bench_adversarial.py --workers 2 --n 200 --csv A.csv
    nice -n 10 python bench/bench_adversarial.py --workers 2 --n 200 --start warmup --csv B.csv
    python bench/paired_adversarial.py A.csv B.csv [--list "emergency braking"]
    python bench/paired_adversarial.py A9.csv,A10.csv,A11.csv B9.csv,B10.csv,B11.csv
    python bench/paired_adversarial.py bw.csv,bw201.csv b.csv,b201.csv   # bench_behaviour --csv

A side is one CSV or several, comma-separated, paired file by file (the sets of several
``--seed`` values, or of several ``--first-seed`` values); a draw is its row's ``index``
(``bench_adversarial.py``) or ``seed`` (``bench_behaviour.py``). An outcome whose column a CSV
lacks counts as absent. Figures: bench/README.md, "Fifth session: the start's transients" and
"Seventh session".
"""

from __future__ import annotations

import argparse
import collections
import csv
import math
from collections.abc import Callable
from pathlib import Path


def _rows(paths: str) -> dict[tuple[int, int], dict[str, str]]:
    """The rows of the comma-separated CSVs, by (file's place in the list, draw)."""
    out: dict[tuple[int, int], dict[str, str]] = {}
    for k, path in enumerate(Path(p) for p in paths.split(",")):
        with path.open(newline="") as f:
            for r in csv.DictReader(f):
                out[(k, int(r["index"] if "index" in r else r["seed"]))] = r
    return out


def sign_test(a: int, b: int) -> float:
    """Two-sided exact sign test of ``a`` against ``b`` discordant pairs."""
    n = a + b
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(a, b) + 1)) / 2**n
    return min(1.0, 2.0 * tail)


def _true(v: str | None) -> bool:
    return str(v) == "True"


OUTCOMES: dict[str, Callable[[dict[str, str]], bool]] = {
    "drove a change to its end": lambda r: _true(r.get("changed_lane")),
    "completed": lambda r: r["status"] == "completed",
    "changed (the status)": lambda r: r["status"] == "changed",
    "no_change": lambda r: r["status"] == "no_change",
    "passed B": lambda r: (r.get("time_to_pass_s") or "") not in ("", "nan"),
    "emergency braking": lambda r: int(float(r.get("emergency_brakes") or 0)) > 0,
    "collisions": lambda r: r["status"] == "collision",
    "collisions (avoidable)": lambda r: (
        r["status"] == "collision" and not _true(r.get("start_unavoidable"))
    ),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", help="CSV, or CSVs separated by commas")
    ap.add_argument("b", help="as many CSVs as for a, in the same order")
    ap.add_argument("--list", default="", help="print the draws of this outcome that differ")
    args = ap.parse_args()
    if args.a.count(",") != args.b.count(","):
        ap.error("a and b need as many CSVs each")
    a, b = _rows(args.a), _rows(args.b)
    idx = sorted(set(a) & set(b))
    print(f"{len(idx)} paired draws; A = {args.a}, B = {args.b}")
    print(f"{'outcome':28s} only A / only B   sign test p   totals A / B")
    for name, has in OUTCOMES.items():
        only_a = [i for i in idx if has(a[i]) and not has(b[i])]
        only_b = [i for i in idx if has(b[i]) and not has(a[i])]
        ta, tb = sum(has(a[i]) for i in idx), sum(has(b[i]) for i in idx)
        p = sign_test(len(only_a), len(only_b))
        print(f"{name:28s} {len(only_a):6d} / {len(only_b):<6d}   {p:11.3f}   {ta:8d} / {tb}")
        if name == args.list:
            print(f"  only A: {only_a}\n  only B: {only_b}")
    for label, rows in (("A", a), ("B", b)):
        status = collections.Counter(rows[i]["status"] for i in idx)
        episodes = sum(int(float(rows[i].get("emergency_brakes") or 0)) for i in idx)
        print(f"{label}: statuses {dict(sorted(status.items()))}, emergency-braking episodes "
              f"{episodes}")  # fmt: skip


if __name__ == "__main__":
    main()
