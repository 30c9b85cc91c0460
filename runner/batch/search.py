"""Criticality search: ``lcsim search SEARCH.toml --out FILE.csv``.

A search file is a sweep file (``base``, ``seeds``, ``[random]`` ranges) plus an optional
``[search]`` table. The ``[random]`` ranges are the *logical scenario*; instead of sampling them
uniformly, an optimiser (Optuna's TPE sampler by default, CMA-ES as an option) proposes concrete
scenarios in batches, the batch runs on the sweep's worker pool (or Dask), and every run's
*criticality* (:class:`Criticality`) is told back, so that later batches concentrate where the
planner gets into trouble.

Determinism: the sampler is seeded, a batch's points are asked for in order, and the results are
told in run order once the whole batch has finished, never in completion order. The batch size
does not depend on the number of workers (unless fewer points than workers would leave some idle,
see :func:`batch_size`), so the same file gives the same CSV with one or two workers.

Resume: the rows already in the CSV are checked against the points the seeded optimiser proposes
again, re-told batch by batch, and only the runs missing from the file are run; the search then
goes on exactly as if it had not been interrupted.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from runner.batch.critical import (  # re-exported: the search's score and files
    CRITICAL_TTC,
    Criticality,
    cell_number,
    critical_paths,
    is_critical,
    scenario_toml,
    write_critical,
)
from runner.batch.options import (
    BatchOptions,
    Progress,
    add_batch_options,
    batch_options,
    batch_setup,
    positive_int,
    run_function,
    standalone,
)
from runner.batch.pool import run_all, simulate
from runner.batch.results_file import BatchReport, ResultsFile
from runner.batch.search_file import SearchFile, SearchSettings, load_search
from runner.batch.sweep import run_reported
from runner.batch.sweep_file import Run, sample_value
from runner.config import ConfigError, key_spec
from runner.results import SUMMARY_COLUMNS, add_command, check_out_file
from runner.results import cell as _cell

if TYPE_CHECKING:
    from typing_extensions import Unpack

__all__ = [
    "CRITICAL_TTC",
    "critical_paths",
    "write_critical",
    "Criticality",
    "SearchReport",
    "add_parser",
    "batch_size",
    "is_critical",
    "main",
    "run_search",
    "scenario_toml",
]


# --- the optimiser --------------------------------------------------------------------------------


def batch_size(search: SearchFile, workers: int) -> int:
    """Points per batch: ``[search] batch``, raised so that a batch has a run for every worker."""
    return max(search.settings.batch, -(-workers // search.runs_per_point))


def _optuna():
    import optuna

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


def _sampler(settings: SearchSettings, batch: int):
    optuna = _optuna()
    if settings.algorithm == "random":
        return optuna.samplers.RandomSampler(seed=settings.seed)
    if settings.algorithm == "cmaes":
        # One CMA-ES generation per batch; the startup points come from a seeded random sampler.
        return optuna.samplers.CmaEsSampler(
            seed=settings.seed,
            n_startup_trials=settings.startup,
            popsize=max(batch, 2),
            independent_sampler=optuna.samplers.RandomSampler(seed=settings.seed),
            warn_independent_sampling=False,
        )
    # Multivariate TPE models the keys jointly (critical regions are conjunctions: a close gap
    # *and* hard braking); the constant liar counts the batch's pending points as bad, so that one
    # batch spreads out instead of proposing the same point eight times.
    return optuna.samplers.TPESampler(
        seed=settings.seed,
        n_startup_trials=settings.startup,
        multivariate=True,
        constant_liar=True,
    )


def _distributions(search: SearchFile) -> dict[str, Any]:
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    out: dict[str, Any] = {}
    for key, (low, high) in search.ranges:
        spec = key_spec(key)
        if spec.bounds.choices is not None:
            allowed = [c for c in spec.bounds.choices if low <= c <= high]
            out[key] = CategoricalDistribution(allowed)
        elif spec.kind is int:
            out[key] = IntDistribution(int(low), int(high))
        else:
            out[key] = FloatDistribution(float(low), float(high))
    return out


def _point(search: SearchFile, params: Mapping[str, Any]) -> dict[str, Any]:
    """A trial's parameters as scenario values, rounded as the sweep's random samples are."""
    point = {}
    for key, (low, high) in search.ranges:
        value = params[key]
        choice = key_spec(key).bounds.choices is not None
        point[key] = value if choice else sample_value(key, low, high, value)
    return point


def _runs_of(
    search: SearchFile, index: int, point: Mapping[str, Any]
) -> tuple[list[Run], str | None]:
    """The runs of point ``index`` (one per seed), and why the point is not a valid scenario.

    A point inside every range can still break a rule between keys (``planner.t_min`` above
    ``planner.t_max``); it is not run but written as error rows (the base scenario stands in as
    their scenario), and told to the optimiser as failed.
    """
    invalid = None
    try:
        scenario = search.base.with_values(point)
    except ConfigError as e:
        invalid = f"invalid point: {e.message}"
        scenario = search.base
    values = tuple((k, point[k]) for k in search.keys)
    seeds = search.seeds if search.seeds is not None else (scenario.scenario.seed,)
    runs = []
    for i, seed in enumerate(seeds):
        seeded = dataclasses.replace(scenario.scenario, seed=seed)
        runs.append(
            Run(
                index * len(seeds) + i, seed, values, dataclasses.replace(scenario, scenario=seeded)
            )
        )
    return runs, invalid


def _source(search: SearchFile) -> str | None:
    return None if search.path is None else str(search.path)


# --- the most critical runs --------------------------------------------------------------------


def _write_critical(
    out: Path, search: SearchFile, runs: Mapping[int, Run], rows: Mapping[int, list[str]]
) -> list[tuple[Path, Run, list[str]]]:
    """The ``[search] top`` most critical runs as scenario files next to ``out`` (rank order)."""
    at = search.columns.index("criticality")
    scores = {run_id: cell_number(cells[at]) for run_id, cells in rows.items()}
    return write_critical(out, search.columns, runs, rows, scores, search.settings.top, "search")


# --- the search -----------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, kw_only=True)
class SearchReport(BatchReport):
    """What a finished (or interrupted) search wrote (``total``: the runs the budget stands for)."""

    critical: int  # rows with a collision or TTC < CRITICAL_TTC
    first_critical: tuple[int, ...]  # run_ids of the critical rows, in run order
    top: tuple[tuple[Path, int, float], ...]  # (scenario file, run_id, criticality)

    def table(self) -> str:
        """Runs by status, critical runs, then the most critical scenarios."""
        lines = [super().table()]
        lines.append(f"{'critical':<14}{self.critical:>8}  (collision or TTC < {CRITICAL_TTC:g} s)")
        if self.top:
            lines += ["", "most critical:"]
            lines += [f"  {c:8.4f}  run {r:<6} {p}" for p, r, c in self.top]
        return "\n".join(lines)


def run_search(
    search: SearchFile, out: Path, *, budget: int | None = None, **options: Unpack[BatchOptions]
) -> SearchReport:
    """Search the logical scenario of ``search`` for critical runs; write the CSV and the top files.

    ``search`` is the validated search file (:func:`load_search`); ``out`` the search CSV, with
    the most critical scenarios next to it (:func:`critical_paths`); ``budget`` the points to
    propose in all (each runs once per seed; default ``[search] budget``, then ``[random] n``).
    ``options`` are those of a sweep (:class:`runner.batch.options.BatchOptions`); ``resume``
    re-tells the rows already in ``out`` to the optimiser and runs only what is missing.
    """
    workers, scheduler, stream = batch_setup(options)
    budget = budget if budget is not None else search.settings.budget
    if budget is None:
        raise ConfigError(
            "--budget N is required: the file has no [search] budget and no [random] n",
            _source(search),
            "--budget",
        )
    batch = batch_size(search, workers)
    optuna = _optuna()
    study = optuna.create_study(direction="maximize", sampler=_sampler(search.settings, batch))
    distributions = _distributions(search)
    # The rows' identities (run_id, seed, searched values) are checked batch by batch against
    # what the optimiser proposes again (_check_row), since nothing is known before it asks.
    results = ResultsFile(
        Path(out),
        search.columns,
        fingerprint=search.fingerprint(batch),
        resume=options.get("resume", False),
        overwrite=options.get("overwrite", False),
    )
    at = {c: i for i, c in enumerate(search.columns)}
    total = budget * search.runs_per_point
    if results.rows and max(results.rows) >= total:
        # ranking only the budget's rows would write a worse top list over the critical files
        points = max(results.rows) // search.runs_per_point + 1
        results.close()
        raise ConfigError(
            f"--budget {budget}: the file holds {points} points, more than the budget; "
            f"give --budget {points} or more to resume it",
            str(out),
            "--budget",
        )
    bar = Progress(total, results.status_counts(), stream, options.get("progress"))
    score = search.settings.criticality.score
    runs: dict[int, Run] = {}
    ran = 0
    interrupted = False

    def on_result(run: Run, row: Mapping[str, Any]) -> None:
        cells = run.identity() + [_cell(row.get(c)) for c in SUMMARY_COLUMNS]
        cells.append(_cell(score(dict(zip(search.columns, cells, strict=False)))))
        results.add(run.run_id, cells)
        status_on = dict(zip(SUMMARY_COLUMNS, cells[at["status"] :], strict=False))
        bar.update(run, status_on, str(row.get("detail") or ""))

    try:
        for start in range(0, budget, batch):
            trials = [study.ask(distributions) for _ in range(min(batch, budget - start))]
            batch_runs: list[Run] = []
            invalid: dict[int, str] = {}
            for i, trial in enumerate(trials):
                point_runs, why = _runs_of(search, start + i, _point(search, trial.params))
                batch_runs += point_runs
                if why is not None:
                    invalid.update((run.run_id, why) for run in point_runs)
            for run in batch_runs:
                _check_row(results, run)
                if run.run_id not in invalid:
                    runs[run.run_id] = run
                elif run.run_id not in results.rows:
                    on_result(run, {"status": "error", "message": invalid[run.run_id]})
            todo = [r for r in batch_runs if r.run_id not in results.rows]
            run_all(todo, options.get("run_fn", simulate), workers=workers, on_result=on_result,
                    scheduler=scheduler, stream=stream)  # fmt: skip
            ran += len(todo)
            n = search.runs_per_point
            for i, trial in enumerate(trials):
                values = [
                    cell_number(results.rows[r.run_id][at["criticality"]])
                    for r in batch_runs[i * n : (i + 1) * n]
                ]
                finite = [v for v in values if v is not None]
                if finite:
                    # The worst seed: a point is as critical as its most critical run.
                    study.tell(trial, max(finite))
                else:  # every run of the point failed: nothing to learn from it
                    study.tell(trial, state=optuna.trial.TrialState.FAIL)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        results.close()
    top = _write_critical(Path(out), search, runs, results.rows) if not interrupted else []
    return _report(search, results, total, top, ran, interrupted)


def _check_row(results: ResultsFile, run: Run) -> None:
    """ConfigError if the file's row of ``run.run_id`` is of another point or seed."""
    cells = results.rows.get(run.run_id)
    expected = run.identity()
    if cells is not None and cells[: len(expected)] != expected:
        raise ConfigError(
            f"run {run.run_id} has {', '.join(cells[: len(expected)])}, this search proposes "
            f"{', '.join(expected)}: the file is from another search; not resuming (use another "
            "--out, or --overwrite)",
            str(results.path),
        )


def _report(
    search: SearchFile,
    results: ResultsFile,
    total: int,
    top: Sequence[tuple[Path, Run, list[str]]],
    ran: int,
    interrupted: bool,
) -> SearchReport:
    at = {c: i for i, c in enumerate(search.columns)}
    critical = tuple(
        run_id
        for run_id in sorted(results.rows)
        if is_critical(dict(zip(search.columns, results.rows[run_id], strict=True)))
    )
    shown = tuple((p, run.run_id, float(cells[at["criticality"]])) for p, run, cells in top)
    return SearchReport.of(
        results,
        total=total,
        critical=len(critical),
        first_critical=critical,
        top=shown,
        ran=ran,
        interrupted=interrupted,
    )


# --- the command line -----------------------------------------------------------------------------


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``lcsim search`` on argparse ``subparsers``; its ``func`` is :func:`main`."""
    p = add_command(
        subparsers,
        "search",
        main,
        help="search the [random] ranges of a sweep-like file for critical scenarios",
        description=(
            "Search the logical scenario given by the [random] ranges of a sweep-like file for "
            "critical concrete scenarios (collisions, low TTC, small gaps, hard braking): an "
            "optimiser (Optuna's TPE by default) proposes points in batches, runs them in SUMO "
            "on local worker processes or a Dask cluster, and learns from their criticality. "
            "Writes one summary row per run, with a criticality column, and the most critical "
            "scenarios as scenario files next to the CSV (FILE_critical_1.toml, ...)."
        ),
        epilog=(
            'search file: base = "scenario.toml"; seeds = [1]; [random] "target.lead_gap" = '
            '[10.0, 80.0], ... (n = default budget); [search] algorithm = "tpe" | "cmaes" | '
            '"random", batch = 8, budget = 100, seed = 1, startup = 10, top = 5; '
            "[search.criticality] collision = 1.0, ttc = 0.5, ttc_scale = 2.0, gap = 0.3, "
            "gap_scale = 10.0, braking = 0.2, braking_scale = 8.0."
        ),
    )
    p.add_argument("search_file", metavar="SEARCH.toml", type=Path, help="the search file")
    p.add_argument(
        "--out", type=Path, required=True, metavar="FILE.csv", help="the search CSV (required)"
    )
    p.add_argument(
        "--budget",
        type=positive_int,
        metavar="N",
        help="points to propose (each run once per seed); default [search] budget or [random] n",
    )
    add_batch_options(
        p, resume_help="re-tell the rows already in FILE.csv to the optimiser, then go on"
    )
    p.add_argument("--run-function", type=run_function, default=simulate, help=argparse.SUPPRESS)
    return p


def main(args: argparse.Namespace) -> int:
    """The ``lcsim search`` handler: 0 done without error rows, 1 otherwise, 130 interrupted."""
    search = load_search(args.search_file)
    check_out_file(args.out)
    return run_reported(
        "search", lambda: run_search(search, args.out, budget=args.budget, **batch_options(args))
    )


def _standalone(argv: Sequence[str] | None = None) -> int:
    """``python -m runner.batch.search SEARCH.toml ...``, with the CLI's error convention
    (exit 2)."""
    return standalone("search", add_parser, argv)


if __name__ == "__main__":
    sys.exit(_standalone())
