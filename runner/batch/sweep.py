"""``lcsim sweep SWEEP.toml --out FILE.csv``: a batch of runs over a grid and/or random samples.

The command only; its rooms are

- :mod:`runner.batch.sweep_file`: the sweep TOML (parse, validate, the runs, the fingerprint);
- :mod:`runner.batch.pool`: the worker pool, local spawned processes or Dask (``run_all``);
- :mod:`runner.batch.results_file`: the summary CSV (appended and flushed as runs finish, rewritten
  in
  ``run_id`` order at the end, ``--resume``, the lock that refuses a second sweep on it).

Every run is built and validated before the first one starts. A run that raises, or whose worker
process dies or runs over ``--timeout``, is a row with ``status=error``; the sweep goes on.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from runner.batch.options import (
    BatchOptions,
    Progress,
    add_batch_options,
    batch_options,
    batch_setup,
    positive_seconds,
    run_function,
    standalone,
)
from runner.batch.pool import (
    WORKER_DIED,
    RunFunction,
    check_options,
    execute,
    one_line,
    run_all,
    simulate,
)
from runner.batch.results_file import BatchReport, ResultsFile
from runner.batch.sweep_file import MAX_RUNS, Run, Sweep, load_sweep, parse_sweep
from runner.config import ConfigError
from runner.results import STATUSES, SUMMARY_COLUMNS, add_command, check_out_file, counted, out_path
from runner.results import cell as _cell

if TYPE_CHECKING:
    from typing_extensions import Unpack

__all__ = [
    "MAIN_METRICS",
    "MAX_RUNS",
    "STATUSES",
    "SUMMARY_COLUMNS",
    "WORKER_DIED",
    "Run",
    "RunFunction",
    "Sweep",
    "SweepReport",
    "add_parser",
    "execute",
    "load_sweep",
    "main",
    "parse_sweep",
    "run_sweep",
    "simulate",
]

#: Metrics whose medians end the sweep's report.
MAIN_METRICS = (
    "lc_duration_s",
    "lc_distance_m",
    "max_lon_acc",
    "max_lat_acc",
    "max_lat_jerk",
    "min_gap_m",
    "min_ttc_s",
    "wall_s",
)
#: A dry run checks every run up to this many; beyond, the first few (the sweep checks them all).
DRY_RUN_CHECKS_ALL = 10_000


@dataclasses.dataclass(frozen=True, kw_only=True)
class SweepReport(BatchReport):
    """What a finished (or interrupted) sweep wrote."""

    medians: Mapping[str, float]  # of MAIN_METRICS over rows that are not errors

    def table(self) -> str:
        """Runs by status, then the medians of the main metrics."""
        lines = [super().table()]
        if self.medians:
            lines.append("")
            lines.append(f"{'median of':<14}{'':>8}")
            lines += [f"{k:<14}{v:>8.3g}" for k, v in self.medians.items()]
        return "\n".join(lines)


def run_sweep(
    sweep: Sweep, out: Path, *, timeout: float | None = None, **options: Unpack[BatchOptions]
) -> SweepReport:
    """Run every run of ``sweep`` (:func:`load_sweep`) not yet in the summary CSV ``out``, and
    write it.

    ``timeout`` [s] is the wall time after which a run's worker is killed and the run is an error
    (local pool); ``options`` are the pool's, the results file's and the progress bar's
    (:class:`runner.batch.options.BatchOptions`: ``workers``, ``scheduler``, ``resume``,
    ``overwrite``, ``run_fn``, ``progress``, ``stream``).
    """
    workers, scheduler, stream = batch_setup(options, timeout)
    runs = sweep.runs
    results = ResultsFile(
        Path(out),
        sweep.columns,
        fingerprint=sweep.fingerprint(),
        identity=lambda i: runs[i].identity() if i < len(runs) else None,
        resume=options.get("resume", False),
        overwrite=options.get("overwrite", False),
    )
    status_at = sweep.columns.index("status")
    done_status = results.status_counts()
    todo = [run for run in runs if run.run_id not in results.rows]
    bar = Progress(len(runs), done_status, stream, options.get("progress"))

    def on_result(run: Run, row: Mapping[str, Any]) -> None:
        cells = run.identity() + [_cell(row.get(c)) for c in SUMMARY_COLUMNS]
        results.add(run.run_id, cells)
        detail = str(row.get("detail") or "")
        bar.update(run, dict(zip(SUMMARY_COLUMNS, cells[status_at:], strict=True)), detail)

    interrupted = False
    try:
        run_all(
            todo,
            options.get("run_fn", simulate),
            workers=workers,
            scheduler=scheduler,
            timeout=timeout,
            on_result=on_result,
            stream=stream,
        )
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        results.close()
    return _report(sweep, results, len(results.rows) - sum(done_status.values()), interrupted)


def _report(sweep: Sweep, results: ResultsFile, ran: int, interrupted: bool) -> SweepReport:
    at = {c: i for i, c in enumerate(sweep.columns)}
    medians = {}
    for metric in MAIN_METRICS:
        values = []
        for cells in results.rows.values():
            if cells[at["status"]] == "error":
                continue
            try:
                value = float(cells[at[metric]])
            except ValueError:
                continue
            if not math.isnan(value):
                values.append(value)
        if values:
            medians[metric] = statistics.median(values)
    return SweepReport.of(
        results, total=sweep.n_runs, medians=medians, ran=ran, interrupted=interrupted
    )


# --- the command line -----------------------------------------------------------------------------


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``lcsim sweep`` on argparse ``subparsers``; its ``func`` is :func:`main`."""
    p = add_command(
        subparsers,
        "sweep",
        main,
        # Written out: argparse would show --out as optional, and it is required but with --dry-run.
        usage="%(prog)s SWEEP.toml (--out FILE.csv | --dry-run) [--workers N]\n"
        "       [--scheduler ADDRESS|local] [--resume | --overwrite] [--timeout S] [--no-progress]",
        help="a batch of runs over a grid and/or random samples of scenario keys",
        description=(
            "Run every point of a sweep file (grid points x random samples x seeds) in SUMO, one "
            "summary row per run, in local worker processes or on a Dask cluster. Every run is "
            "validated before the first starts."
        ),
        epilog=(
            'sweep file: base = "scenario.toml" (optional, relative to the sweep file); seeds = '
            '[1, 2, 3]; [grid] "ego.speed" = [25.0, 30.0] (cross product); [random] n = 100, '
            '"lead.gap" = [20.0, 60.0] (uniform samples), sample_seed = 1 (optional).'
        ),
    )
    p.add_argument("sweep_file", metavar="SWEEP.toml", type=Path, help="the sweep file")
    p.add_argument(
        "--out",
        type=out_path,
        metavar="FILE.csv",
        help="the summary CSV (required but with --dry-run)",
    )
    add_batch_options(
        p,
        resume_help="keep the rows already in FILE.csv, run the rest",
        local_cluster="LocalCluster of single-threaded worker processes",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="print the number of runs and the first few; run none (every run is checked up to "
        f"{DRY_RUN_CHECKS_ALL} runs, beyond that the first few)",
    )
    p.add_argument(
        "--timeout",
        type=positive_seconds,
        metavar="S",
        help="a run still going after S seconds of wall time is an error (local workers only)",
    )
    # For tests and benchmarks: another MODULE:FUNCTION taking a Scenario, returning a row.
    p.add_argument("--run-function", type=run_function, default=simulate, help=argparse.SUPPRESS)
    return p


def main(args: argparse.Namespace) -> int:
    """The ``lcsim sweep`` handler: 0 all runs gave a row that is not an error, 1 otherwise.

    Raises
    ------
    ConfigError
        A bad sweep file, scenario or option, before any run starts.
    """
    if args.dry_run:
        print(_dry_run(load_sweep(args.sweep_file, build=False)))
        return 0
    if args.out is None:
        raise ConfigError("--out FILE.csv is required (or --dry-run)", key="--out")
    check_options(args.workers or 1, args.scheduler, args.timeout)
    sweep = load_sweep(args.sweep_file)
    check_out_file(args.out)
    return run_reported(
        "sweep", lambda: run_sweep(sweep, args.out, timeout=args.timeout, **batch_options(args))
    )


def run_reported(command: str, run: Callable[[], BatchReport]) -> int:
    """Run a batch (``run()`` returns its report) and give :func:`report_exit`'s status; a
    failure of the batch itself (a ``RuntimeError``: the cluster, the results file) is one line
    ``lcsim: COMMAND failed: ...`` and exit status 1."""
    try:
        report = run()
    except RuntimeError as e:
        print(f"lcsim: {command} failed: {one_line(e)}", file=sys.stderr)
        return 1
    return report_exit(report)


def report_exit(report: BatchReport) -> int:
    """Print a finished batch's table and where it went; the exit status of ``lcsim sweep`` and
    ``lcsim search``: 0 done without error rows, 1 with any, 130 interrupted (``--resume``)."""
    print(report.table())
    if report.interrupted:
        print(
            f"interrupted: {report.done} of {report.total} runs in {report.path}; "
            "--resume to finish",
            file=sys.stderr,
        )
        return 130
    print(f"wrote {report.path}")
    errors = report.counts.get("error", 0)
    if errors:
        print(f"{errors} runs failed (status=error, see the message column)", file=sys.stderr)
        return 1
    return 0


def _dry_run(sweep: Sweep, first: int = 5) -> str:
    """The count (by arithmetic) and the first runs; every run is built (checked) only up to
    :data:`DRY_RUN_CHECKS_ALL` runs, so a million-run sweep is counted without a million runs."""
    shown = list(sweep.iter_runs(0, first))
    if sweep.n_runs <= DRY_RUN_CHECKS_ALL:
        sweep.runs  # noqa: B018  (builds every run: the first bad point raises)
    parts = [counted(sweep.n_grid_points, "grid point")]
    if sweep.random:
        parts.append(counted(sweep.n_samples, "random sample"))
    parts.append(counted(sweep.n_seeds, "seed"))
    lines = [f"{counted(sweep.n_runs, 'run')} = {' x '.join(parts)}"]
    if sweep.keys:
        lines.append(f"swept: {', '.join(sweep.keys)}")
    header = ["run_id", "seed", *sweep.keys]
    table = [header] + [run.identity() for run in shown]
    widths = [max(len(row[i]) for row in table) for i in range(len(header))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)) for row in table]
    if sweep.n_runs > first:
        lines.append(f"... {sweep.n_runs - first} more")
    if sweep.n_runs > DRY_RUN_CHECKS_ALL:
        lines.append(
            f"(checked: the runs shown; all {sweep.n_runs} are checked when the sweep starts)"
        )
    return "\n".join(lines)


def _standalone(argv: Sequence[str] | None = None) -> int:
    """``python -m runner.batch.sweep SWEEP.toml ...``, with the CLI's error convention (exit 2)."""
    return standalone("sweep", add_parser, argv)


if __name__ == "__main__":
    sys.exit(_standalone())
