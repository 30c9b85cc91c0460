"""``lcsim compare``: the same scenarios, seeds and background traffic with the ego driven by this
planner (each of the six order combinations: x(t) of order 4, 5 or 6 times y(t) of order 5 or 7)
and by SUMO's own lane-change models, LC2013 and SL2015 (sublane).

The runs go to the sweep's worker pool (:func:`runner.pool.run_all`), so a failing run is the same
``status=error`` row as in a sweep (the message, a worker that died, ``--timeout``), and the exit
status is 1 when any run errored. Output: ``DIR/compare.csv``, one row per (driver, scenario,
seed) with the summary metrics, and ``DIR/compare.png``, the drivers side by side.

What the SUMO drivers' metrics mean: they change lane with SUMO's own models (LC2013 moves
sideways at constant speed over ``--lanechange.duration`` = 3 s, SL2015 in sublane steps), so their
lateral acceleration and jerk come from finite differences of a piecewise-linear lateral motion and
are large by construction; ``lc_duration_s`` is measured from the trace (first departure from the
lane centre to the other lane's centre) for them, and is the planned T for the planner.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import sys
import threading
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .config import ConfigError, Scenario, check_input_file, load_scenario
from .pool import RunFunction, cpu_count, positive_int, positive_seconds, run_all, run_function
from .results import STATUSES, SUMMARY_COLUMNS, make_out_dir, out_path, write_rows

DEFAULT_OUT = Path("results/compare")
DEFAULT_SEEDS = (1, 2)  # about a minute on 2 cores (16 runs)
ORDERS = tuple((lon, lat) for lon in (4, 5, 6) for lat in (5, 7))
#: (driver label, kind, lon_order, lat_order), in the chart's order
DRIVERS = tuple((f"planner x{lon} y{lat}", "planner", lon, lat) for lon, lat in ORDERS) + (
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
    """One run with the ego driven by ``kind`` (``"planner"``, ``"lc2013"``, ``"sl2015"``): its
    summary row. The pool's run function for ``lcsim compare``: runs in a worker process."""
    kind, sc = payload
    from .simulation import run_scenario

    result = run_scenario(sc, driver=kind)
    summary = dict(result.summary)
    summary.pop("run_id", None)
    if kind != "planner":  # SUMO's models use no polynomial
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


#: tick objects made per panel in advance (:func:`chart_frame`): at least as many as the x axes'
#: locators give at this size (6 to 8), so drawing makes none
TICKS_AHEAD = 10
#: the chart's grid of panels: the metrics, then runs by status and collisions
PANEL_ROWS, PANEL_COLUMNS = 3, 5


@dataclasses.dataclass(frozen=True, slots=True)
class ChartFrame:
    """The chart before its data (:func:`chart_frame`): the figure and its panels."""

    fig: Any  # matplotlib.figure.Figure
    axes: np.ndarray  # the panels, row by row


def chart_frame() -> ChartFrame:
    """The chart's figure, panels and titles, and the tick objects drawing would make: what
    does not depend on the runs' values (about 0.2 s of CPU of the chart's 0.55 s, matplotlib's
    import aside), so that ``lcsim compare`` can build it while its last runs finish, with a
    worker idle. Call inside :func:`runner.charts.style`.

    Laid out with fixed margins rather than constrained layout, and the titles at a fixed
    height (``axes.titley``: no tick labels are above a panel, so matplotlib's search for a
    place above them would find the same place).
    """
    import matplotlib
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullLocator

    with matplotlib.rc_context({"axes.titley": 1.0}):
        fig = Figure(figsize=(14.5, 7.6))
        fig.subplots_adjust(
            left=0.085, right=0.99, top=0.89, bottom=0.055, wspace=0.12, hspace=0.32
        )
        grid = fig.subplots(PANEL_ROWS, PANEL_COLUMNS)
    axes = grid.ravel()
    for ax, (col, name, unit) in zip(axes, METRICS, strict=False):
        ax.set_title(f"{name} [{unit}]", fontsize=8.5)
        if col == "a6":
            ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0))
        ax.grid(True, axis="x")
    axes[len(METRICS)].set_title("runs by status", fontsize=8.5)
    axes[len(METRICS) + 1].set_title("collisions (sum over seeds)", fontsize=8.5)
    for ax in axes[len(METRICS) + 2 :]:
        ax.set_axis_off()
    named = set(grid[:, 0])  # the panels of the first column name the drivers
    for ax in axes[: len(METRICS) + 2]:
        ax.xaxis.get_major_ticks(TICKS_AHEAD)
        if ax in named:
            ax.yaxis.get_major_ticks(len(DRIVERS))
        else:  # the same rows as the first column's, unnamed: no y ticks at all
            ax.yaxis.set_major_locator(NullLocator())
        # no axis labels: placed once here, so drawing does not measure the tick labels
        ax.xaxis.set_label_coords(0.5, -0.1)
        ax.yaxis.set_label_coords(-0.1, 0.5)
        # the rows are drivers: no tick marks to draw on y
        ax.tick_params(axis="y", left=False)
    for ax in grid[:, 0]:
        ax.tick_params(axis="y", labelsize=7)
    return ChartFrame(fig, axes)


def chart(rows: list[dict[str, Any]], title: str, frame: ChartFrame | None = None):
    """Dot plots per metric, one row per driver: every seed as a dot, the median as a bar.

    Drawn on ``frame`` (:func:`chart_frame`, made in advance, used once), else on a new one.
    Built from the rows without pandas and with a few artists per panel: the chart is drawn
    after the runs, so its cost is the command's (issue 11).
    """
    from matplotlib.patches import Patch

    from . import charts
    from .charts import STATUS_COLOURS

    groups = _by_driver(rows)
    labels = list(groups)
    frame = frame or chart_frame()
    fig, axes = frame.fig, frame.axes
    ypos = {lab: i for i, lab in enumerate(labels)}
    colour = {"planner": charts.EGO, "lc2013": "#d62728", "sl2015": "#9467bd"}
    rng = np.random.default_rng(0)  # jitter only, fixed: the chart is reproducible
    for ax, (col, _, _) in zip(axes, METRICS, strict=False):
        # one line of dots per kind of driver and one of median bars per panel (NaN-separated
        # segments): a few artists instead of two per driver
        dots: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {}
        bars: tuple[list[float], list[float]] = ([], [])
        for lab, sub in groups.items():
            v = _numbers(sub, col)
            y = ypos[lab] + rng.uniform(-0.18, 0.18, v.size)
            xs, ys = dots.setdefault(sub[0]["kind"], ([], []))
            xs.append(v)
            ys.append(y)
            if np.isfinite(v).any():
                med = float(np.nanmedian(v))
                bars[0].extend((med, med, np.nan))
                bars[1].extend((ypos[lab] - 0.32, ypos[lab] + 0.32, np.nan))
            missing = int((~np.isfinite(v)).sum())
            if missing:
                ax.annotate(f"{missing}×–", (1.0, ypos[lab]), xycoords=("axes fraction", "data"),
                            xytext=(-2, 0), textcoords="offset points", ha="right", va="center",
                            fontsize=6.5, color="#777777")  # fmt: skip
        for kind, (xs, ys) in dots.items():
            ax.plot(np.concatenate(xs), np.concatenate(ys), "o", ms=3.5, alpha=0.65,
                    color=colour[kind], mec="none")  # fmt: skip
        if bars[0]:
            ax.plot(*bars, color="k", lw=1.6)
    # status and collisions: stacked bars of the runs
    ax = axes[len(METRICS)]
    for lab, sub in groups.items():
        left = 0
        for status in STATUSES:
            n = sum(r["status"] == status for r in sub)
            if n:
                ax.barh(ypos[lab], n, left=left, color=STATUS_COLOURS[status], height=0.6)
                left += n
    seen = {r["status"] for r in rows}
    handles = [Patch(color=STATUS_COLOURS[s], label=s) for s in STATUSES if s in seen]
    ax.legend(handles=handles, fontsize=6.5, loc="lower right")
    ax = axes[len(METRICS) + 1]
    coll = [float(np.nansum(_numbers(sub, "collisions"))) for sub in groups.values()]
    ax.barh([ypos[lab] for lab in labels], coll, color="#d62728", height=0.6)
    for lab, n in zip(labels, coll, strict=True):
        ax.annotate(f"{n:g}", (n, ypos[lab]), xytext=(3, 0), textcoords="offset points",
                    va="center", fontsize=7)  # fmt: skip
    ax.set_xlim(0, max(1.0, 1.2 * max(coll, default=0)))
    # each planner driver with the free parameter's rule it used most (issue 10), named in the
    # first column; every panel has the same rows
    rule = {lab: _most_common_rule(sub) for lab, sub in groups.items()}
    ticks = [f"{lab}\n{rule[lab]}" if rule[lab] else lab for lab in labels]
    for ax in axes[: len(METRICS) + 2]:
        ax.set_ylim(len(labels) - 0.5, -0.5)
    for ax in axes[::PANEL_COLUMNS]:  # the first column
        ax.set_yticks(range(len(labels)), ticks)
    n_seeds = len({r["seed"] for r in rows})
    fig.suptitle(
        f"{title}: this planner (x(t) order 4/5/6 × y(t) order 5/7) against SUMO's LC2013 and "
        f"SL2015, same traffic, {n_seeds} seeds\n"
        "dots: one run each; black bar: median; '–': no value (e.g. no lane change, nothing "
        "approached); lateral values of SUMO's models from finite differences of its lateral moves",
        fontsize=9,
    )
    return fig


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


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``lcsim compare``."""
    p = subparsers.add_parser(
        "compare",
        help="this planner (6 order combinations) against SUMO's LC2013 and SL2015: CSV + chart",
        description=(
            "Run the same scenario(s), seeds and background traffic with the ego driven by this "
            "planner (x(t) order 4, 5, 6 x y(t) order 5, 7) and by SUMO's LC2013 and SL2015 "
            "lane-change models; write DIR/compare.csv (one row per driver, scenario and seed) "
            "and DIR/compare.png (the drivers side by side)."
        ),
        epilog="Example: lcsim compare --seeds 1 2 3 --set traffic.flow=800 --out out/",
    )
    p.add_argument("scenarios", nargs="*", type=Path, metavar="SCENARIO.toml",
                   help="scenario files (default: the built-in default scenario)")  # fmt: skip
    p.add_argument("--out", type=out_path, default=DEFAULT_OUT, metavar="DIR",
                   help=f"output folder (default: {DEFAULT_OUT}/)")  # fmt: skip
    p.add_argument("--seeds", type=int, nargs="+", default=list(DEFAULT_SEEDS), metavar="SEED",
                   help="seeds, each run with every driver (default: "
                   f"{' '.join(map(str, DEFAULT_SEEDS))})")  # fmt: skip
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one key of every scenario (repeatable)")  # fmt: skip
    p.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="parallel SUMO processes (default: the CPUs available)")  # fmt: skip
    p.add_argument("--timeout", type=positive_seconds, metavar="S",
                   help="a run still going after S seconds of wall time is an error")  # fmt: skip
    # For tests and benchmarks: another MODULE:FUNCTION taking (kind, Scenario), returning a row.
    p.add_argument("--run-function", type=run_function, default=drive, help=argparse.SUPPRESS)
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=main)
    return p


def _prepare_chart(tail: threading.Event, frame: list[ChartFrame]) -> None:
    """A thread of ``lcsim compare``: imports the charts' module at once, then builds the
    chart's frame once ``tail`` is set, into ``frame``. On a failure it leaves ``frame`` empty:
    the main thread then builds it itself and meets the error there."""
    try:
        from . import charts

        tail.wait()
        with charts.style():
            frame.append(chart_frame())
    except Exception:
        return


def main(args: argparse.Namespace) -> int:
    """Handler of ``lcsim compare``."""
    scenarios = _scenarios(args.scenarios, args.overrides)
    if len(set(args.seeds)) != len(args.seeds):
        raise ConfigError(f"--seeds {' '.join(map(str, args.seeds))}: seeds repeat", key="--seeds")
    workers = args.workers or cpu_count()
    out = make_out_dir(args.out)
    say = None if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    # What of the chart does not need the runs' values is done before the last run ends (issue
    # 11): matplotlib's import (about 0.3 s of CPU) while the workers run, the frame (0.2 s)
    # once a worker is idle for good. The workers are spawned, so they inherit no thread.
    tail = threading.Event()
    frame: list[ChartFrame] = []
    prepare = threading.Thread(target=_prepare_chart, args=(tail, frame), daemon=True)
    prepare.start()
    rows = run_compare(
        scenarios, list(args.seeds), workers, say,
        timeout=args.timeout, run_fn=args.run_function, on_tail=tail.set,
    )  # fmt: skip
    tail.set()  # already set by the pool's tail; never wait for a frame that is not coming
    prepare.join()
    csv = write_rows(out / "compare.csv", COLUMNS, rows)
    modes = ", ".join(dict.fromkeys(sc.planner.mode for _, sc in scenarios))
    title = ", ".join(name for name, _ in scenarios) + f" scenario, planner.mode = {modes}"
    from .charts import save, style

    with style():
        png = save(chart(rows, title, frame[0] if frame else None), out / "compare.png",
                   compress_level=1)  # fmt: skip
    if not args.quiet:
        print(medians_table(rows))
        print(f"wrote {csv}, {png}")
    errors = sum(r.get("status") == "error" for r in rows)
    if errors:
        print(f"{errors} runs failed (status=error, see the message column)", file=sys.stderr)
        return 1
    return 0
