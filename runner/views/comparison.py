"""``lcsim compare``: the command and its chart; the runs are :mod:`runner.batch.compare`'s.

The chart (``DIR/compare.png``) puts the drivers side by side, one panel per metric of
:data:`runner.batch.compare.METRICS`, then the runs by status and the collisions. What of it
does not depend on the runs' values (matplotlib's import, the frame) is prepared while the last
runs finish (:func:`chart_frame`).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np

from runner.batch.compare import (
    COLUMNS,
    DEFAULT_OUT,
    DEFAULT_SEEDS,
    DRIVERS,
    METRICS,
    _by_driver,
    _most_common_rule,
    _numbers,
    _scenarios,
    drive,
    medians_table,
    run_compare,
)
from runner.batch.options import cpu_count, positive_int, positive_seconds, run_function
from runner.config import ConfigError, key_spec
from runner.results import STATUSES, add_command, counted, make_out_dir, out_path, write_rows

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
    worker idle. Call inside :func:`runner.views.charts.style`.

    Laid out with fixed margins rather than constrained layout, and the titles at a fixed
    height (``axes.titley``: no tick labels are above a panel, so matplotlib's search for a
    place above them would find the same place).
    """
    import matplotlib
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullLocator

    with matplotlib.rc_context({"axes.titley": 1.0}):
        fig = Figure(figsize=(14.5, 7.6))
        fig.subplots_adjust(left=0.14, right=0.99, top=0.89, bottom=0.055, wspace=0.12, hspace=0.32)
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

    from runner.views import charts
    from runner.views.charts import STATUS_COLOURS

    groups = _by_driver(rows)
    labels = list(groups)
    frame = frame or chart_frame()
    fig, axes = frame.fig, frame.axes
    ypos = {lab: i for i, lab in enumerate(labels)}
    colour = {"planner": charts.EGO, "cchdm": "#2ca02c", "fsm": "#8c564b", "lc2013": "#d62728",
              "sl2015": "#9467bd"}  # fmt: skip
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
    # in the empty panel beside the collisions, so that it covers no driver's bar
    axes[len(METRICS) + 2].legend(
        handles=handles,
        fontsize=7,
        loc="upper left",
        title="runs by status",
        title_fontsize=7.5,
        frameon=False,
    )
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
    # one line each: two-line labels of neighbouring rows ran into each other
    ticks = [f"{lab} ({rule[lab]})" if rule[lab] else lab for lab in labels]
    for ax in axes[: len(METRICS) + 2]:
        ax.set_ylim(len(labels) - 0.5, -0.5)
    for ax in axes[::PANEL_COLUMNS]:  # the first column
        ax.set_yticks(range(len(labels)), ticks)
    n_seeds = len({r["seed"] for r in rows})
    fig.suptitle(
        f"{title}: this planner (x(t) order 4/5/6 × y(t) order 5/7) against R157's CCHDM and "
        f"FSM and SUMO's LC2013 and SL2015, same traffic, {counted(n_seeds, 'seed')}\n"
        "dots: one run each; black bar: median; '–': no value (e.g. no lane change, nothing "
        "approached); every value measured from the trace, for every driver alike",
        fontsize=9,
    )
    return fig


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``lcsim compare``."""
    p = add_command(
        subparsers,
        "compare",
        main,
        help="this planner (6 order combinations) against R157's reference drivers (CCHDM, FSM) "
        "and SUMO's LC2013 and SL2015: CSV + chart",
        description=(
            "Run the same scenario(s), seeds and background traffic with the ego driven by this "
            "planner (x(t) order 4, 5, 6 x y(t) order 5, 7), by UN R157's reference drivers "
            "(CCHDM, FSM: they brake, in their lane) and by SUMO's LC2013 and SL2015 "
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
    return p


def _prepare_chart(tail: threading.Event, frame: list[ChartFrame]) -> None:
    """A thread of ``lcsim compare``: imports the charts' module at once, then builds the
    chart's frame once ``tail`` is set, into ``frame``. On a failure it leaves ``frame`` empty:
    the main thread then builds it itself and meets the error there."""
    try:
        from runner.views import charts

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
    seed = key_spec("scenario.seed")
    for value in args.seeds:  # here, before the output folder is made, and named as given
        try:
            seed.check(value)
        except ConfigError:
            raise ConfigError(
                f"--seeds {value}: must be {seed.describe()}", key="--seeds"
            ) from None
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
    from runner.views.charts import save, style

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
