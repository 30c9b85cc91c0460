"""``lcsim compare``: the same scenarios, seeds and background traffic with the ego driven by this
planner (each of the six order combinations: x(t) of order 4, 5 or 6 times y(t) of order 5 or 7),
by UN R157's reference drivers (the careful and competent human driver, CCHDM, and the Fuzzy
Safety Model, FSM: they brake and keep their lane, :mod:`lcplanner.reference`) and by SUMO's own
lane-change models, LC2013 and SL2015 (sublane).

The runs go to the sweep's worker pool (:func:`runner.batch.pool.run_all`), so a failing run is the
same
``status=error`` row as in a sweep (the message, a worker that died, ``--timeout``), and the exit
status is 1 when any run errored. Output: ``DIR/compare.csv``, one row per (driver, scenario,
seed) with the summary metrics, and ``DIR/compare.png``, the drivers side by side.

Every compared metric is measured the same way for every driver, from the trace: the lane
change (``lc_start_s``, ``lc_duration_s``, ``lc_distance_m``: 5 cm off the lane's centre to 5 cm
of the other's) and the lateral peaks (finite differences of y). The planner's own plan is in the
``planned_*`` columns, empty for SUMO's drivers. SUMO's models change lane their own way (LC2013
moves sideways at constant speed over ``--lanechange.duration`` = 3 s, SL2015 in sublane steps),
so their lateral acceleration and jerk come from a piecewise-linear lateral motion and are large
by construction.
"""

from __future__ import annotations

import collections
import dataclasses
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from runner.batch.pool import RunFunction, run_all
from runner.config import Scenario, check_input_file, load_scenario
from runner.results import SUMMARY_COLUMNS

DEFAULT_OUT = Path("results/compare")
DEFAULT_SEEDS = (1, 2)  # about a minute on 2 cores (16 runs)
ORDERS = tuple((lon, lat) for lon in (4, 5, 6) for lat in (5, 7))
#: (driver label, kind, lon_order, lat_order), in the chart's order
DRIVERS = tuple((f"planner x{lon} y{lat}", "planner", lon, lat) for lon, lat in ORDERS) + (
    ("R157 CCHDM", "cchdm", None, None),
    ("R157 FSM", "fsm", None, None),
    ("SUMO LC2013", "lc2013", None, None),
    ("SUMO SL2015", "sl2015", None, None),
)
#: the order in which the kinds of run are handed to the workers: SUMO's SL2015 (its sublane model
#: steps much slower) first, then the planner's runs, LC2013 (the cheapest) last
DISPATCH_RANK = {"sl2015": 0, "planner": 1, "lc2013": 2}
#: ``freedom``: the free parameter of the first change and how it was chosen (issue 10), e.g.
#: ``a6: nearest_given`` (the sextic's a6, the feasible value nearest planner.a6), ``d: as_given``
#: (the quintic's d from eq. 10); empty for the quartic and SUMO's models
COLUMNS = ("driver", "kind", "scenario", "seed", *SUMMARY_COLUMNS, "freedom")
#: (column, title, unit) of the chart's panels
METRICS = (
    ("min_ttc_s", "minimum TTC", "s"),
    ("min_gap_m", "minimum gap", "m"),
    ("max_lon_acc", "peak x''", "m/s²"),
    ("min_lon_acc", "strongest braking x''", "m/s²"),
    ("max_lat_acc", "peak |y''|", "m/s²"),
    ("max_lon_jerk", "peak |x'''|", "m/s³"),
    ("max_lat_jerk", "peak |y'''|", "m/s³"),
    ("lc_duration_s", "lane-change duration", "s"),
    ("time_to_pass_s", "time to pass B", "s"),
    ("mean_speed", "mean speed", "m/s"),
    ("lc_end_speed", "planned end speed, first change", "m/s"),
    ("a6", "a6 of the first change", "m/s⁶"),
)


@dataclasses.dataclass(frozen=True, slots=True)
class Job:
    """One run of the comparison: a driver on one scenario and seed (a pool task)."""

    run_id: int  # its index in :func:`jobs`
    label: str
    kind: str
    name: str
    scenario: Scenario

    @property
    def payload(self) -> tuple[str, Scenario]:
        """What :func:`drive` is called with in a worker."""
        return self.kind, self.scenario


def drive(payload: tuple[str, Scenario]) -> dict[str, Any]:
    """One run with the ego driven by ``kind`` (``"planner"``, ``"cchdm"``, ``"fsm"``,
    ``"lc2013"``, ``"sl2015"``): its
    summary row. The pool's run function for ``lcsim compare``: runs in a worker process."""
    kind, sc = payload
    from runner.sim.simulation import run_scenario

    result = run_scenario(sc.with_values({"ego.driver": kind}))
    summary = dict(result.summary)
    summary.pop("run_id", None)
    if kind != "planner":  # the reference drivers and SUMO's models use no polynomial
        summary["lon_order"] = summary["lat_order"] = None
    summary["freedom"] = freedom_used(result.manoeuvres)
    return summary


def freedom_used(manoeuvres) -> str:
    """The free parameter of the first change and the rule that chose it, from its decision
    (``"a6: nearest_given"``, ``"d: as_given"``, ...); empty for the quartic or no change."""
    first = next((m for phase, m in manoeuvres if phase == "change"), None)
    if first is None or first.decision.freedom is None:
        return ""
    name = "a6" if first.decision.a6 is not None else "d"
    return f"{name}: {first.decision.freedom.name.lower()}"


def jobs(scenarios: list[tuple[str, Scenario]], seeds: list[int]) -> list[tuple]:
    """Every (driver, scenario, seed), scenarios outermost, then seeds, then drivers."""
    out = []
    for name, sc in scenarios:
        for seed in seeds:
            for label, kind, lon, lat in DRIVERS:
                values: dict[str, Any] = {"scenario.seed": seed}
                if kind == "planner":
                    values |= {"planner.lon_order": lon, "planner.lat_order": lat}
                out.append((label, kind, name, sc.with_values(values)))
    return out


def run_compare(
    scenarios: list[tuple[str, Scenario]],
    seeds: list[int],
    workers: int,
    progress: Callable[[str], None] | None = None,
    *,
    timeout: float | None = None,
    run_fn: RunFunction = drive,
    on_tail: Callable[[], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every job on the worker pool; rows in the order of :func:`jobs`.

    A run that fails is a ``status=error`` row, as in a sweep; Ctrl-C stops the pool and
    propagates (nothing is written). ``on_tail()`` is called once, in this process, as soon as
    fewer runs are left than ``workers``: from then on a worker is idle for good.
    """
    todo = [Job(i, *job) for i, job in enumerate(jobs(scenarios, seeds))]
    rows: list[dict[str, Any] | None] = [None] * len(todo)
    done = 0
    tail_announced = False

    def at_tail() -> None:
        nonlocal tail_announced
        if on_tail is not None and not tail_announced and len(todo) - done < workers:
            tail_announced = True
            on_tail()

    def on_result(job: Job, result: Mapping[str, Any]) -> None:
        nonlocal done
        row: dict[str, Any] = {"driver": job.label, "kind": job.kind, "scenario": job.name}
        row.update((k, v) for k, v in result.items() if k not in ("seed", "detail"))
        row["seed"] = job.scenario.scenario.seed
        rows[job.run_id] = row
        done += 1
        if progress is not None:
            detail = f" ({result['detail']})" if result.get("detail") else ""
            message = f": {row['message']}{detail}" if row["status"] == "error" else ""
            progress(f"[{done}/{len(todo)}] {job.label}, {job.name}, seed {row['seed']}: "
                     f"{row['status']}{message}")  # fmt: skip
        at_tail()

    at_tail()
    # the costliest runs first, so that the last ones to finish are short and no worker waits
    # long for the others at the end; the rows stay in the order of jobs()
    order = sorted(todo, key=lambda job: DISPATCH_RANK.get(job.kind, 1))
    run_all(order, run_fn, workers=workers, timeout=timeout, on_result=on_result)
    return [r for r in rows if r is not None]


def _numbers(rows: list[dict[str, Any]], col: str) -> np.ndarray:
    """The column as floats; NaN where a row has no number (empty, None, text)."""
    out = np.full(len(rows), np.nan)
    for i, row in enumerate(rows):
        try:
            out[i] = float(row.get(col))  # type: ignore[arg-type]
        except (TypeError, ValueError):
            pass
    return out


def _by_driver(rows: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """The rows of each driver present, in the chart's order of :data:`DRIVERS`."""
    groups: dict[str, list[dict[str, Any]]] = {d[0]: [] for d in DRIVERS}
    for row in rows:
        groups.setdefault(row["driver"], []).append(row)
    return {label: sub for label, sub in groups.items() if sub}


def _most_common_rule(sub: list[dict[str, Any]]) -> str:
    """The free parameter's rule a driver used most often (the first in text order on a tie);
    empty when it never used one."""
    rules = [r.get("freedom") or "" for r in sub]
    if not any(rules):
        return ""
    counts = collections.Counter(rules)
    top = max(counts.values())
    return min(rule for rule, n in counts.items() if n == top)


#: columns of :func:`medians_table`
TABLE_COLUMNS = ("min_ttc_s", "min_gap_m", "max_lon_acc", "min_lon_acc", "max_lat_acc",
                 "max_lat_jerk", "lc_duration_s", "lc_end_speed", "a6", "time_to_pass_s",
                 "mean_speed")  # fmt: skip


def medians_table(rows: list[dict[str, Any]]) -> str:
    """A plain-text table of the medians per driver (printed after the runs): runs completed,
    collisions (sum), the median of each of :data:`TABLE_COLUMNS` (NaN where no run has a
    value) and the free parameter's rule used most often."""
    header = ["driver", "completed", "collisions", *TABLE_COLUMNS, "freedom"]
    lines = [header]
    for lab, sub in _by_driver(rows).items():
        cells = [lab, f"{sum(r['status'] == 'completed' for r in sub)}/{len(sub)}",
                 f"{int(np.nansum(_numbers(sub, 'collisions')))}"]  # fmt: skip
        for col in TABLE_COLUMNS:
            v = _numbers(sub, col)
            fmt = ".3g" if col == "a6" else ".2f"  # a6 is of the order of 0.01
            cells.append(f"{np.nanmedian(v):{fmt}}" if np.isfinite(v).any() else "NaN")
        cells.append(_most_common_rule(sub))
        lines.append(cells)
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    text = [
        "  ".join(c.ljust(w) if i in (0, len(header) - 1) else c.rjust(w)
                  for i, (c, w) in enumerate(zip(line, widths, strict=True))).rstrip()
        for line in lines
    ]  # fmt: skip
    return "medians over seeds\n" + "\n".join(text)


def _scenarios(paths: list[Path], overrides: list[str]) -> list[tuple[str, Scenario]]:
    if not paths:
        return [("default", load_scenario(None, overrides))]
    out = []
    for p in paths:
        check_input_file(p, "scenario file", "SCENARIO.toml")
        out.append((p.stem, load_scenario(p, overrides)))
    return out
