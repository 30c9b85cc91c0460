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
import difflib
import hashlib
import json
import math
import sys
import warnings
from collections.abc import Callable, Mapping, Sequence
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
from runner.batch.sweep import run_reported
from runner.batch.sweep_file import Run, errors_of, parse_sweep, sample_value, unknown_top
from runner.config import ConfigError, Scenario, key_spec, read_toml, show_value
from runner.results import SUMMARY_COLUMNS, add_command, check_out_file
from runner.results import cell as _cell

if TYPE_CHECKING:
    from typing_extensions import Unpack

__all__ = [
    "ALGORITHMS",
    "CRITICAL_TTC",
    "critical_paths",
    "write_critical",
    "Criticality",
    "SearchFile",
    "SearchReport",
    "SearchSettings",
    "add_parser",
    "batch_size",
    "is_critical",
    "load_search",
    "main",
    "parse_search",
    "run_search",
    "scenario_toml",
]

ALGORITHMS = ("tpe", "cmaes", "random")
MAX_BUDGET = 1_000_000
_TOP_KEYS = ("base", "seeds", "random", "search")
_SEARCH_KEYS = ("algorithm", "batch", "budget", "seed", "startup", "top", "criticality")


# --- the search file ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, slots=True)
class SearchSettings:
    """The ``[search]`` table."""

    algorithm: str = "tpe"  # tpe, cmaes or random (Optuna's samplers)
    batch: int = 8  # points proposed at once, before any of them is told
    budget: int | None = None  # points in all; default [random] n
    seed: int = 0  # of the sampler
    startup: int = 10  # random points before the model (TPE's n_startup_trials)
    top: int = 5  # most critical scenarios written as scenario files
    criticality: Criticality = dataclasses.field(default_factory=Criticality)


@dataclasses.dataclass(frozen=True)
class SearchFile:
    """A validated search file.

    Attributes
    ----------
    path
        The file, or ``None`` when built from a mapping.
    base
        The scenario every point starts from.
    seeds
        The ``seeds`` list, or ``None`` (each point then runs once with the base's seed).
    ranges
        ``(key, (low, high))`` of ``[random]``, in file order: the logical scenario.
    settings
        The ``[search]`` table.
    """

    path: Path | None
    base: Scenario
    seeds: tuple[int, ...] | None
    ranges: tuple[tuple[str, tuple[Any, Any]], ...]
    settings: SearchSettings

    @property
    def keys(self) -> tuple[str, ...]:
        """The searched keys, one CSV column each."""
        return tuple(k for k, _ in self.ranges if k != "scenario.seed")

    @property
    def columns(self) -> tuple[str, ...]:
        """The CSV's header: the sweep's columns, then ``criticality``."""
        return ("run_id", "seed", *self.keys, *SUMMARY_COLUMNS, "criticality")

    @property
    def runs_per_point(self) -> int:
        return len(self.seeds) if self.seeds is not None else 1

    def fingerprint(self, batch: int) -> dict[str, Any]:
        """What a search's rows are made of (plain JSON data), checked on ``--resume``: the
        resolved base scenario, the seeds, the ranges and every [search] setting that changes
        what is proposed (not the budget: a resumed search may go on further)."""
        settings = self.settings
        return {
            "base": self.base.to_dict(),
            "seeds": None if self.seeds is None else list(self.seeds),
            "random": {k: list(v) for k, v in self.ranges},
            "search": {
                "algorithm": settings.algorithm,
                "batch": batch,
                "seed": settings.seed,
                "startup": settings.startup,
                "criticality": dataclasses.asdict(settings.criticality),
            },
        }


def load_search(path: Path) -> SearchFile:
    """Read and validate a search file; ConfigError (one line, naming file and key) if bad."""
    path = Path(path)
    return parse_search(read_toml(path), path)


def parse_search(data: Mapping[str, Any], path: Path | None = None) -> SearchFile:
    """Validate the contents of a search file; ``path`` names it in errors and anchors ``base``."""
    fail = errors_of(path)
    for name in data:
        if name not in _TOP_KEYS:
            raise fail(_unknown_top(name), name)
    random = data.get("random")
    if random is None:
        raise fail('[random]: missing; the logical scenario, "key" = [low, high] entries', "random")
    if not isinstance(random, dict):
        raise fail(f"random = {show_value(random)}: must be a table [random]", "random")
    settings = _parse_settings(data.get("search", {}), random, fail)
    # The sweep's own validation of base, seeds and the ranges, building no point: [random] n is
    # only the default budget, and a point is checked when the optimiser proposes it.
    probe = {k: v for k, v in data.items() if k != "search"}
    probe["random"] = {**random, "n": 1, "sample_seed": 0}
    sweep = parse_sweep(probe, path, build=False)
    if sweep.seeds is not None and "scenario.seed" in dict(sweep.random):
        raise fail("scenario.seed: set by seeds; search it in one place only", "scenario.seed")
    return SearchFile(path, sweep.base, sweep.seeds, sweep.random, settings)


def _unknown_top(name: str) -> str:
    if name == "grid":
        return (
            "[grid]: a search explores [random] ranges only; give fixed values in the base "
            "scenario, or search the key over a [random] range"
        )
    return unknown_top(name, _TOP_KEYS, "a search file has base, seeds, [random] and [search]",
                       "search it under [random]")  # fmt: skip


def _parse_settings(
    table: Any, random: Mapping[str, Any], fail: Callable[..., ConfigError]
) -> SearchSettings:
    if not isinstance(table, dict):
        raise fail(f"search = {show_value(table)}: must be a table [search]", "search")
    for name in table:
        if name not in _SEARCH_KEYS:
            close = difflib.get_close_matches(name, _SEARCH_KEYS, n=1, cutoff=0.6)
            hint = f" (did you mean search.{close[0]}?)" if close else ""
            raise fail(
                f"search.{name}: unknown key{hint}; [search] has {', '.join(_SEARCH_KEYS)}",
                f"search.{name}",
            )

    def integer(name: str, default: int | None, lo: int, hi: int) -> int | None:
        value = table.get(name, default)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise fail(
                f"search.{name} = {show_value(value)}: must be an integer in [{lo}, {hi}]",
                f"search.{name}",
            )
        return value

    def count(name: str, default: int, lo: int, hi: int) -> int:
        value = integer(name, default, lo, hi)
        assert value is not None  # the default is a number
        return value

    algorithm = table.get("algorithm", "tpe")
    if algorithm not in ALGORITHMS:
        raise fail(
            f"search.algorithm = {show_value(algorithm)}: must be one of "
            + ", ".join(f'"{a}"' for a in ALGORITHMS),
            "search.algorithm",
        )
    n = random.get("n")
    default_budget = n if isinstance(n, int) and not isinstance(n, bool) and n >= 1 else None
    seed = integer("seed", None, 0, 2**32 - 1)
    if seed is None:
        # Like the sweep's samples: seeded by the file itself ([random] sample_seed, else a hash
        # of the [random] table), so that the file fixes the search. Optuna takes 32 bits.
        sample_seed = random.get("sample_seed")
        if isinstance(sample_seed, int) and not isinstance(sample_seed, bool) and sample_seed >= 0:
            seed = sample_seed % 2**32
        else:
            canonical = json.dumps(random, sort_keys=True, separators=(",", ":"), default=str)
            seed = int.from_bytes(hashlib.sha256(canonical.encode()).digest()[:4], "big")
    return SearchSettings(
        algorithm=algorithm,
        batch=count("batch", 8, 1, 10_000),
        budget=integer("budget", default_budget, 1, MAX_BUDGET),
        seed=seed,
        startup=count("startup", 10, 0, MAX_BUDGET),
        top=count("top", 5, 0, 1000),
        criticality=_parse_criticality(table.get("criticality", {}), fail),
    )


_CRITICALITY_SCALES = ("ttc_scale", "gap_scale", "braking_scale")


def _parse_criticality(table: Any, fail: Callable[..., ConfigError]) -> Criticality:
    if not isinstance(table, dict):
        raise fail(
            f"search.criticality = {show_value(table)}: must be a table [search.criticality]",
            "search.criticality",
        )
    names = [f.name for f in dataclasses.fields(Criticality)]
    values = {}
    for name, value in table.items():
        key = f"search.criticality.{name}"
        if name not in names:
            close = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
            hint = f" (did you mean search.criticality.{close[0]}?)" if close else ""
            raise fail(f"{key}: unknown key{hint}; it has {', '.join(names)}", key)
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if name in _CRITICALITY_SCALES:
            if not (number and math.isfinite(value) and value > 0):
                raise fail(f"{key} = {show_value(value)}: must be a number in (0, inf)", key)
        elif not (number and math.isfinite(value) and value >= 0):
            raise fail(f"{key} = {show_value(value)}: must be a number in [0, inf)", key)
        values[name] = float(value)
    return Criticality(**values)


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
