"""Batch runs and parameter sweeps: ``lcsim sweep SWEEP.toml --out FILE.csv``.

A sweep file names a base scenario, seeds, a ``[grid]`` of values (full cross product) and a
``[random]`` table of ``[low, high]`` ranges sampled ``n`` times. Every run is built and validated
before the first one starts. The runs are the cross product

    grid points x random samples x seeds

numbered in that order (the seed varies fastest), so a run's id, its seed and its values depend on
the sweep file only. Random samples come from numpy's ``Generator`` seeded with ``[random]
sample_seed`` or, by default, a hash of the ``[random]`` table itself (so editing the grid does not
redraw the samples).

Each run executes in a worker process of its own, one at a time per process, because libsumo holds
one simulation per process and is not thread-safe: a local pool of spawned processes by default, or
a Dask distributed cluster (``--scheduler``). A run that raises, or whose worker process dies, is a
row with ``status=error``; the sweep goes on. Rows are appended and flushed as runs finish, and the
file is rewritten in ``run_id`` order at the end (write a temporary file, then rename); ``--resume``
keeps the rows already there and runs the rest.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import csv
import dataclasses
import difflib
import hashlib
import importlib
import io
import itertools
import json
import math
import multiprocessing
import multiprocessing.connection
import os
import signal
import statistics
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from .config import ConfigError, Scenario, key_spec, load_scenario, read_toml
from .results import STATUSES, SUMMARY_COLUMNS, check_out_file, out_path
from .results import cell as _cell

__all__ = [
    "MAIN_METRICS",
    "STATUSES",
    "SUMMARY_COLUMNS",
    "Run",
    "Sweep",
    "SweepReport",
    "add_parser",
    "load_sweep",
    "main",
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
MAX_RUNS = 1_000_000
WORKER_DIED = "worker process died during the run"
_TOP_KEYS = ("base", "seeds", "grid", "random")
_RANDOM_META = ("n", "sample_seed")

RunFunction = Callable[[Scenario], Mapping[str, Any]]


def simulate(scenario: Scenario) -> dict[str, Any]:
    """The default run function: one closed-loop SUMO run, :func:`runner.simulation.run_summary`.

    Imported when called, so that only worker processes load SUMO.
    """
    from runner.simulation import run_summary

    return run_summary(scenario)


# --- the sweep file -------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, slots=True)
class Run:
    """One run of a sweep: its id, seed, swept values (in column order) and its scenario."""

    run_id: int
    seed: int
    values: tuple[tuple[str, Any], ...]
    scenario: Scenario


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A validated sweep file and the runs it stands for.

    Attributes
    ----------
    path
        The sweep file, or ``None`` when built from a mapping without one.
    base
        The base scenario every run starts from.
    seeds
        The ``seeds`` list, or ``None`` (each point then runs once with its own scenario seed).
    grid
        ``(key, values)`` pairs of ``[grid]``, in file order.
    random
        ``(key, (low, high))`` pairs of ``[random]``, in file order.
    n_samples
        ``[random] n``; 1 when there is no ``[random]`` table.
    sample_seed
        The seed of the random samples.
    runs
        Every run, by ``run_id`` (which is its index).
    """

    path: Path | None
    base: Scenario
    seeds: tuple[int, ...] | None
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    random: tuple[tuple[str, tuple[Any, Any]], ...]
    n_samples: int
    sample_seed: int
    runs: tuple[Run, ...]

    @property
    def keys(self) -> tuple[str, ...]:
        """The swept keys, one CSV column each (``scenario.seed`` is the ``seed`` column)."""
        return tuple(k for k, _ in (*self.grid, *self.random) if k != "scenario.seed")

    @property
    def columns(self) -> tuple[str, ...]:
        """The summary CSV's header."""
        return ("run_id", "seed", *self.keys, *SUMMARY_COLUMNS)

    @property
    def n_points(self) -> int:
        """Grid points times random samples."""
        return math.prod(len(v) for _, v in self.grid) * self.n_samples


def load_sweep(path: Path) -> Sweep:
    """Read and validate a sweep file, building every run.

    Raises
    ------
    ConfigError
        The first problem found, in one line naming the file and the key.
    """
    path = Path(path)
    return parse_sweep(read_toml(path), path)


def parse_sweep(data: Mapping[str, Any], path: Path | None = None) -> Sweep:
    """Validate the contents of a sweep file; ``path`` names it in errors and anchors ``base``."""
    source = None if path is None else str(path)

    def fail(message: str, key: str | None = None) -> ConfigError:
        return ConfigError(message, source, key)

    for name in data:
        if name not in _TOP_KEYS:
            raise fail(_unknown_top(name), name)

    base = _parse_base(data.get("base"), path, fail)
    seeds = _parse_seeds(data, fail)
    grid = _parse_grid(data.get("grid", {}), fail)
    random, n_samples, sample_seed = _parse_random(data.get("random"), fail)

    swept = [k for k, _ in grid]
    for key, _ in random:
        if key in swept:
            raise fail(f"{key}: swept both in [grid] and in [random]", key)
        swept.append(key)
    if seeds is not None and "scenario.seed" in swept:
        raise fail("scenario.seed: set by seeds; sweep it in one place only", "scenario.seed")

    n_points = math.prod(len(v) for _, v in grid) * n_samples
    n_runs = n_points * (len(seeds) if seeds is not None else 1)
    if n_runs > MAX_RUNS:
        raise fail(f"{n_runs} runs: more than {MAX_RUNS}; split the sweep")

    samples = _draw(random, n_samples, sample_seed)
    keys = [k for k in swept if k != "scenario.seed"]
    runs: list[Run] = []
    for grid_point in itertools.product(*(values for _, values in grid)):
        for sample in samples:
            point = dict(zip(swept, (*grid_point, *sample), strict=True))
            try:
                scenario = base.with_values(point)
            except ConfigError as e:
                where = ", ".join(f"{k}={_cell(v)}" for k, v in point.items())
                raise fail(f"at {where}: {e.message}", e.key) from None
            values = tuple((k, point[k]) for k in keys)
            for seed in seeds if seeds is not None else (scenario.scenario.seed,):
                seeded = dataclasses.replace(
                    scenario, scenario=dataclasses.replace(scenario.scenario, seed=seed)
                )
                runs.append(Run(len(runs), seed, values, seeded))
    return Sweep(path, base, seeds, grid, random, n_samples, sample_seed, tuple(runs))


def _unknown_top(name: str) -> str:
    try:
        key_spec(name)
    except ConfigError:
        close = difflib.get_close_matches(name, _TOP_KEYS, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]}?)" if close else ""
        return f"{name}: unknown key{hint}; a sweep file has base, seeds, [grid] and [random]"
    return f"{name}: a scenario key at the top level; sweep it under [grid] or [random]"


def _parse_base(base: Any, path: Path | None, fail: Callable[..., ConfigError]) -> Scenario:
    if base is None:
        return load_scenario(None)
    if not isinstance(base, str) or not base:
        raise fail(f"base = {_show(base)}: must be a scenario file name", "base")
    base_path = Path(base)
    if not base_path.is_absolute() and path is not None:
        base_path = path.parent / base_path
    if not base_path.is_file():
        raise fail(f"base = {_show(base)}: no such file {base_path}", "base")
    return load_scenario(base_path)


def _parse_seeds(
    data: Mapping[str, Any], fail: Callable[..., ConfigError]
) -> tuple[int, ...] | None:
    if "seeds" not in data:
        return None
    seeds = data["seeds"]
    spec = key_spec("scenario.seed")
    interval = spec.describe().removeprefix("an integer in ")
    expected = f"must be a non-empty list of distinct integers in {interval}"
    if not isinstance(seeds, list) or not seeds:
        raise fail(f"seeds = {_show(seeds)}: {expected}", "seeds")
    out = []
    for seed in seeds:
        try:
            out.append(spec.check(seed))
        except ConfigError:
            raise fail(f"seeds: {_show(seed)}: {expected}", "seeds") from None
    if len(set(out)) != len(out):
        raise fail(f"seeds = {_show(seeds)}: {expected}", "seeds")
    return tuple(out)


def _flatten(table: Mapping[str, Any], prefix: str = "") -> Iterable[tuple[str, Any]]:
    """Dotted keys of a table; an unquoted ``ego.speed = [...]`` is a nested table in TOML."""
    for name, value in table.items():
        if isinstance(value, dict):
            yield from _flatten(value, f"{prefix}{name}.")
        else:
            yield f"{prefix}{name}", value


def _spec_of(table: str, key: str, fail: Callable[..., ConfigError]):
    try:
        return key_spec(key)
    except ConfigError as e:
        raise fail(f"[{table}] {e.message}", key) from None


def _parse_grid(
    table: Any, fail: Callable[..., ConfigError]
) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    if not isinstance(table, dict):
        raise fail(f"grid = {_show(table)}: must be a table [grid]", "grid")
    grid = []
    for key, values in _flatten(table):
        spec = _spec_of("grid", key, fail)
        if not isinstance(values, list) or not values:
            raise fail(f"[grid] {key} = {_show(values)}: must be a non-empty list of values", key)
        checked = []
        for value in values:
            try:
                checked.append(spec.check(value))
            except ConfigError as e:
                raise fail(f"[grid] {e.message}", key) from None
        if len({(type(v), v) for v in checked}) != len(checked):
            raise fail(f"[grid] {key} = {_show(values)}: lists a value twice", key)
        grid.append((key, tuple(checked)))
    return tuple(grid)


def _parse_random(
    table: Any, fail: Callable[..., ConfigError]
) -> tuple[tuple[tuple[str, tuple[Any, Any]], ...], int, int]:
    if table is None:
        return (), 1, 0
    if not isinstance(table, dict):
        raise fail(f"random = {_show(table)}: must be a table [random]", "random")
    ranges = []
    for key, bounds in _flatten({k: v for k, v in table.items() if k not in _RANDOM_META}):
        spec = _spec_of("random", key, fail)
        if spec.kind not in (int, float):
            raise fail(
                f"[random] {key}: cannot be sampled ({spec.describe()}); list it in [grid]", key
            )
        if not (isinstance(bounds, list) and len(bounds) == 2):
            raise fail(f"[random] {key} = {_show(bounds)}: must be [low, high]", key)
        try:
            low, high = spec.check(bounds[0]), spec.check(bounds[1])
        except ConfigError as e:
            raise fail(f"[random] {e.message}", key) from None
        if low is None or high is None or low > high:
            raise fail(f"[random] {key} = {_show(bounds)}: must be [low, high], low <= high", key)
        if spec.bounds.choices is not None and not _choices_in(spec, low, high):
            raise fail(f"[random] {key} = {_show(bounds)}: no allowed value in it", key)
        ranges.append((key, (low, high)))
    n = table.get("n")
    if n is None:
        raise fail(
            f"[random] n: missing; the number of samples, an integer in [1, {MAX_RUNS}]", "random.n"
        )
    if not ranges:
        raise fail('[random]: no key to sample; give "key" = [low, high] entries', "random")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_RUNS:
        raise fail(f"[random] n = {_show(n)}: must be an integer in [1, {MAX_RUNS}]", "random.n")
    if "sample_seed" in table:
        sample_seed = table["sample_seed"]
        if isinstance(sample_seed, bool) or not isinstance(sample_seed, int) or sample_seed < 0:
            raise fail(
                f"[random] sample_seed = {_show(sample_seed)}: must be an integer >= 0",
                "random.sample_seed",
            )
    else:
        canonical = json.dumps(table, sort_keys=True, separators=(",", ":"), default=str)
        sample_seed = int.from_bytes(hashlib.sha256(canonical.encode()).digest()[:8], "big")
    return tuple(ranges), n, sample_seed


def _choices_in(spec: Any, low: Any, high: Any) -> list[Any]:
    return [c for c in spec.bounds.choices if low <= c <= high]


def _draw(
    ranges: Sequence[tuple[str, tuple[Any, Any]]], n: int, sample_seed: int
) -> list[tuple[Any, ...]]:
    """``n`` samples, each a tuple over ``ranges``; one Generator, keys drawn in file order."""
    if not ranges:
        return [()]
    rng = np.random.Generator(np.random.PCG64(sample_seed))
    columns = []
    for key, (low, high) in ranges:
        spec = key_spec(key)
        if spec.bounds.choices is not None:
            allowed = _choices_in(spec, low, high)
            columns.append([allowed[i] for i in rng.integers(0, len(allowed), size=n)])
        elif spec.kind is int:
            columns.append([int(v) for v in rng.integers(low, high, size=n, endpoint=True)])
        else:
            # 7 significant digits keep the CSV readable; the run uses exactly the written value.
            raw = rng.uniform(low, high, size=n)
            columns.append([min(max(float(f"{v:.7g}"), low), high) for v in raw])
    return list(zip(*columns, strict=True))


# --- rows and the results file --------------------------------------------------------------------


def _show(value: Any) -> str:
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "(a table)"
    return repr(value)


def _error_row(message: str, wall_s: float | None = None, detail: str = "") -> dict[str, Any]:
    """A row of ``status=error``; ``detail`` is shown in the progress output, not written."""
    return {"status": "error", "message": message, "wall_s": wall_s, "detail": detail}


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


# libsumo is not thread-safe: a Dask worker with several threads still runs one simulation at once.
_PROCESS_LOCK = threading.Lock()


def execute(run_fn: RunFunction, scenario: Scenario) -> dict[str, Any]:
    """Call ``run_fn(scenario)`` and return a summary row; an exception becomes an error row.

    This is the function shipped to worker processes (local or Dask), so it is top-level and
    ``run_fn`` must be picklable by reference (a module-level function).
    """
    with _PROCESS_LOCK:
        t0 = time.perf_counter()
        try:
            row = dict(run_fn(scenario))
        except Exception as e:  # every failure of a run is a row; the sweep goes on
            return _error_row(_one_line(e), time.perf_counter() - t0)
        wall_s = time.perf_counter() - t0  # the run's own time, not the wait for the lock
    if row.get("status") not in STATUSES:
        return _error_row(
            f"the run returned status {row.get('status')!r}, not one of {', '.join(STATUSES)}",
            wall_s,
        )
    if row.get("wall_s") is None:
        row["wall_s"] = wall_s
    return row


class _ResultsFile:
    """The summary CSV: appended and flushed row by row, rewritten sorted at the end."""

    def __init__(self, path: Path, sweep: Sweep, resume: bool, overwrite: bool) -> None:
        self.path = path
        self.columns = sweep.columns
        self.rows: dict[int, list[str]] = {}
        exists = path.exists() and path.stat().st_size > 0
        if exists and resume:
            self.rows = self._read_existing(sweep)
        elif exists and not overwrite:
            raise ConfigError(
                "exists; --resume to finish it, or --overwrite to start again", str(path)
            )
        path.parent.mkdir(parents=True, exist_ok=True)
        # Also on resume: drops a row cut short by a crash before appending after it.
        self.rewrite()
        self._file: TextIO | None = path.open("a", newline="", encoding="utf-8")
        self._writer = csv.writer(self._file, lineterminator="\n")

    def _read_existing(self, sweep: Sweep) -> dict[int, list[str]]:
        text = self.path.read_text(encoding="utf-8")
        if not text.endswith("\n"):
            text = text[: text.rfind("\n") + 1]  # the last line was cut short
        lines = list(csv.reader(io.StringIO(text)))
        if not lines or tuple(lines[0]) != self.columns:
            raise ConfigError(
                "its columns are not this sweep's; not resuming (use another --out)", str(self.path)
            )
        rows: dict[int, list[str]] = {}
        for cells in lines[1:]:
            if len(cells) != len(self.columns) or not cells[0].isdigit():
                continue  # a damaged line: run it again
            run_id = int(cells[0])
            if run_id >= len(sweep.runs):
                raise ConfigError(
                    f"run_id {run_id} is not in this sweep ({len(sweep.runs)} runs); not resuming",
                    str(self.path),
                )
            expected = self._identity(sweep.runs[run_id])
            if cells[: len(expected)] != expected:
                raise ConfigError(
                    f"run {run_id} has {', '.join(cells[: len(expected)])}, this sweep has "
                    f"{', '.join(expected)}: the file is from another sweep; not resuming",
                    str(self.path),
                )
            rows.setdefault(run_id, cells)
        return rows

    @staticmethod
    def _identity(run: Run) -> list[str]:
        return [str(run.run_id), str(run.seed), *(_cell(v) for _, v in run.values)]

    def add(self, run: Run, row: Mapping[str, Any]) -> list[str]:
        cells = self._identity(run) + [_cell(row.get(c)) for c in SUMMARY_COLUMNS]
        self.rows[run.run_id] = cells
        if self._file is not None:
            self._writer.writerow(cells)
            self._file.flush()
        return cells

    def rewrite(self) -> None:
        """Write every row in run_id order to a temporary file, then rename it over the file."""
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        with tmp.open("w", newline="", encoding="utf-8") as f:
            writer = csv.writer(f, lineterminator="\n")
            writer.writerow(self.columns)
            writer.writerows(self.rows[k] for k in sorted(self.rows))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
        self.rewrite()


# --- progress -------------------------------------------------------------------------------------


class _Progress:
    """A tqdm bar on a terminal; otherwise a plain line every 5 %, every 30 s and on each error."""

    def __init__(self, total: int, done: Mapping[str, int], stream: TextIO, bar: bool | None):
        self.total = total
        self.counts = collections.Counter(done)
        self.initial = sum(self.counts.values())
        self.stream = stream
        self.t0 = time.monotonic()
        self.last_line = self.t0
        self.last_step = -1
        self.bar = None
        if bar if bar is not None else _isatty(stream):
            from tqdm import tqdm

            self.bar = tqdm(
                total=total,
                initial=self.initial,
                unit="run",
                file=stream,
                dynamic_ncols=True,
                smoothing=0.05,
            )
            self.bar.set_postfix_str(self._counts(), refresh=True)

    def _counts(self) -> str:
        return " ".join(f"{s}={self.counts[s]}" for s in STATUSES if self.counts[s])

    def update(self, run: Run, cells: Mapping[str, str], detail: str = "") -> None:
        self.counts[cells["status"]] += 1
        error = f"run {run.run_id}: error: {cells['message']}" + (f" ({detail})" if detail else "")
        if self.bar is not None:
            self.bar.set_postfix_str(self._counts(), refresh=False)
            self.bar.update(1)
            if cells["status"] == "error":
                self.bar.write(error, file=self.stream)
            return
        done = sum(self.counts.values())
        now = time.monotonic()
        step = done * 20 // max(self.total, 1)
        if cells["status"] == "error":
            print(error, file=self.stream, flush=True)
        if step != self.last_step or now - self.last_line >= 30 or done == self.total:
            self.last_step, self.last_line = step, now
            new = done - self.initial
            rate = new / (now - self.t0) if now > self.t0 else 0.0
            eta = _duration((self.total - done) / rate) if rate > 0 else "?"
            print(
                f"{done}/{self.total} runs, {rate:.2f} runs/s, {eta} left, {self._counts()}",
                file=self.stream,
                flush=True,
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _isatty(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h{m:02d}m" if h else f"{m}m{s:02d}s" if m else f"{s}s"


# --- execution: a local pool of worker processes --------------------------------------------------


def _worker_main(conn: multiprocessing.connection.Connection, run_fn: RunFunction) -> None:
    """A worker process: runs one scenario at a time; leaves after a failed run (a clean slate)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    try:
        conn.send(("ready",))
        while True:
            message = conn.recv()
            if message is None:
                return
            run_id, scenario = message
            row = execute(run_fn, scenario)
            try:
                conn.send(("done", run_id, row))
            except (OSError, EOFError):
                raise
            except Exception as e:  # a value in the row that cannot be pickled
                row = _error_row(f"the run's result cannot be sent: {_one_line(e)}")
                conn.send(("done", run_id, row))
            if row["status"] == "error":
                # A simulation that raised may have left libsumo half-open: start afresh.
                return
    except (EOFError, OSError):
        return  # the parent is gone


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class _Worker:
    def __init__(self, ctx: Any, run_fn: RunFunction, number: int) -> None:
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(
            target=_worker_main, args=(child, run_fn), name=f"lcsim-sweep-{number}", daemon=True
        )
        # Started with SIGINT ignored (kept across exec), so Ctrl-C reaches the parent only, even
        # while the child is still importing; the parent then stops the workers.
        with _sigint_ignored():
            self.process.start()
        child.close()
        self.ready = False
        self.leaving = False  # it ends after its current result (a run that failed)
        self.gone = False
        self.run: Run | None = None
        self.started = 0.0
        self.timed_out = False


def _run_local(
    runs: Sequence[Run],
    run_fn: RunFunction,
    workers: int,
    on_result: Callable[[Run, Mapping[str, Any]], None],
    timeout: float | None = None,
) -> None:
    """Run ``runs`` on ``workers`` spawned processes, replacing any process that ends.

    One task per process at a time, sent only once the process has said it is ready, so a process
    that dies is known to have died during exactly that run (or while starting).
    """
    ctx = multiprocessing.get_context("spawn")  # no inherited threads, SUMO state or big heaps
    pending = collections.deque(runs)
    numbers = itertools.count()
    pool: list[_Worker] = []
    failed_starts = 0
    try:
        while True:
            busy = sum(w.run is not None for w in pool)
            if not pending and not busy:
                return
            while len(pool) < min(workers, len(pending) + busy):
                pool.append(_Worker(ctx, run_fn, next(numbers)))
            for w in pool:
                if w.ready and not w.leaving and w.run is None and pending:
                    w.run = pending.popleft()
                    w.started = time.monotonic()
                    w.conn.send((w.run.run_id, w.run.scenario))
            waitables: dict[Any, _Worker] = {}
            for w in pool:
                waitables[w.process.sentinel] = w
                if not w.gone:
                    waitables[w.conn] = w
            wait_s = None
            if timeout is not None:
                deadlines = [w.started + timeout for w in pool if w.run is not None]
                if deadlines:
                    wait_s = max(0.0, min(deadlines) - time.monotonic()) + 0.01
            for obj in multiprocessing.connection.wait(list(waitables), timeout=wait_s):
                w = waitables[obj]
                if obj is w.conn:
                    _receive(w, on_result)
            now = time.monotonic()
            for w in pool:
                if timeout is not None and w.run is not None and now - w.started > timeout:
                    if not w.timed_out:
                        w.timed_out = True
                        w.process.kill()
            alive = []
            for w in pool:
                if w.process.is_alive():
                    alive.append(w)
                    continue
                _receive(w, on_result)  # a result sent just before the end
                w.process.join()
                w.conn.close()
                if w.run is not None:
                    on_result(w.run, _death(w, timeout, time.monotonic() - w.started))
                    w.run = None
                elif not w.ready:
                    failed_starts += 1
                    if failed_starts > 2 + workers:
                        raise RuntimeError(
                            f"worker processes fail to start (exit code {w.process.exitcode}); "
                            "see the messages above"
                        )
            pool = alive
    finally:
        _stop(pool)


def _receive(w: _Worker, on_result: Callable[[Run, Mapping[str, Any]], None]) -> None:
    try:
        while not w.conn.closed and w.conn.poll():
            message = w.conn.recv()
            if message[0] == "ready":
                w.ready = True
            elif w.run is not None and message[1] == w.run.run_id:
                run, w.run = w.run, None
                w.leaving = message[2].get("status") == "error"
                on_result(run, message[2])
    except (EOFError, OSError):
        w.gone = True


def _death(w: _Worker, timeout: float | None, wall_s: float) -> dict[str, Any]:
    """The error row of a run whose worker process ended during it.

    The message is the same whichever engine ran the sweep (Dask cannot tell the signal), so the
    CSV does not depend on the engine; the cause goes to the progress output as ``detail``.
    """
    if w.timed_out:
        return _error_row(f"timed out after {timeout:g} s", wall_s, "worker process killed")
    code = w.process.exitcode
    if code is not None and code < 0:
        try:
            cause = f"killed by {signal.Signals(-code).name}"
        except ValueError:
            cause = f"killed by signal {-code}"
    else:
        cause = f"exit code {code}"
    return _error_row(WORKER_DIED, wall_s, cause)


def _stop(pool: Sequence[_Worker]) -> None:
    for w in pool:
        if not w.conn.closed:
            try:
                w.conn.send(None)
            except OSError:
                pass
    deadline = time.monotonic() + 2.0
    for w in pool:
        if w.run is not None:
            w.process.kill()  # interrupted mid-run: its row is simply not written
        w.process.join(max(0.0, deadline - time.monotonic()))
        if w.process.is_alive():
            w.process.kill()
            w.process.join()
        if not w.conn.closed:
            w.conn.close()


# --- execution: Dask ------------------------------------------------------------------------------


def _run_dask(
    runs: Sequence[Run],
    run_fn: RunFunction,
    scheduler: str,
    workers: int,
    on_result: Callable[[Run, Mapping[str, Any]], None],
    stream: TextIO,
) -> None:
    """Submit ``runs`` to a Dask cluster (``scheduler`` an address, or ``"local"``)."""
    try:
        import logging

        import dask
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError(
            "--scheduler needs Dask distributed: pip install 'lcsim[dask]'", key="--scheduler"
        ) from None
    cluster = None
    try:
        if scheduler == "local":
            # No retry of a run whose worker died, as in the local pool (it would die again); one
            # task per worker at a time, so that a death is blamed on the run that caused it only.
            local_config = {
                "distributed.scheduler.allowed-failures": 0,
                "distributed.scheduler.worker-saturation": 1.0,
            }
            with dask.config.set(local_config):
                cluster = LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.CRITICAL,
                )
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError, ValueError) as e:
                raise ConfigError(
                    f"--scheduler {scheduler}: cannot reach the Dask scheduler ({_one_line(e)})",
                    key="--scheduler",
                ) from None
        with client:
            threads = client.nthreads()
            if any(n > 1 for n in threads.values()):
                print(
                    "note: Dask workers with several threads run one simulation at a time each; "
                    "start them with --nthreads 1",
                    file=stream,
                )
            # By reference from the installed module, also when this file runs as __main__.
            remote_execute = importlib.import_module("runner.sweep").execute
            tag = uuid.uuid4().hex[:8]
            by_key = {}
            futures = []
            for run in runs:
                future = client.submit(
                    remote_execute,
                    run_fn,
                    run.scenario,
                    key=f"lcsim-run-{run.run_id}-{tag}",
                    pure=False,
                )
                by_key[future.key] = run
                futures.append(future)
            for future in as_completed(futures):
                run = by_key[future.key]
                try:
                    row = future.result()
                except Exception as e:
                    if type(e).__name__ == "KilledWorker":
                        row = _error_row(WORKER_DIED, detail="Dask KilledWorker")
                    else:  # a lost connection, a worker without lcsim installed, ...
                        row = _error_row(_one_line(e))
                on_result(run, row)
                future.release()
    finally:
        if cluster is not None:
            cluster.close()


# --- the sweep ------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SweepReport:
    """What a finished (or interrupted) sweep wrote."""

    path: Path
    total: int
    counts: Mapping[str, int]  # rows by status, the resumed ones included
    medians: Mapping[str, float]  # of MAIN_METRICS over rows that are not errors
    ran: int  # runs executed by this call
    interrupted: bool = False

    @property
    def done(self) -> int:
        return sum(self.counts.values())

    def table(self) -> str:
        """Runs by status, then the medians of the main metrics."""
        lines = [f"{'status':<14}{'runs':>8}"]
        lines += [f"{s:<14}{self.counts[s]:>8}" for s in STATUSES if self.counts.get(s)]
        of = "" if self.done == self.total else f"  of {self.total}"
        lines.append(f"{'total':<14}{self.done:>8}{of}")
        if self.medians:
            lines.append("")
            lines.append(f"{'median of':<14}{'':>8}")
            lines += [f"{k:<14}{v:>8.3g}" for k, v in self.medians.items()]
        return "\n".join(lines)


def run_sweep(
    sweep: Sweep,
    out: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    overwrite: bool = False,
    run_fn: RunFunction = simulate,
    timeout: float | None = None,
    progress: bool | None = None,
    stream: TextIO | None = None,
) -> SweepReport:
    """Run every run of ``sweep`` not yet in ``out`` and write the summary CSV.

    Parameters
    ----------
    sweep
        The validated sweep (:func:`load_sweep`).
    out
        The summary CSV.
    workers
        Local worker processes (or workers of ``--scheduler local``); default: the CPUs available.
    scheduler
        ``None`` for the local pool, ``"local"`` for a Dask LocalCluster, else a Dask address.
    resume
        Keep the rows already in ``out`` and run only the others.
    overwrite
        Start again although ``out`` exists (otherwise an error, to protect finished results).
    run_fn
        ``Scenario -> summary row``, picklable by reference; default :func:`simulate` (SUMO).
    timeout
        [s] wall time after which a run's worker is killed and the run is an error (local pool).
    progress
        Force the progress bar on or off; default: a bar when ``stream`` is a terminal.
    stream
        Where progress goes; default ``sys.stderr``.
    """
    stream = sys.stderr if stream is None else stream
    workers = workers or _cpu_count()
    results = _ResultsFile(Path(out), sweep, resume, overwrite)
    status_at = sweep.columns.index("status")
    done_status = collections.Counter(cells[status_at] for cells in results.rows.values())
    todo = [run for run in sweep.runs if run.run_id not in results.rows]
    bar = _Progress(len(sweep.runs), done_status, stream, progress)

    def on_result(run: Run, row: Mapping[str, Any]) -> None:
        cells = results.add(run, row)
        detail = str(row.get("detail") or "")
        bar.update(run, dict(zip(SUMMARY_COLUMNS, cells[status_at:], strict=True)), detail)

    interrupted = False
    try:
        if scheduler is None:
            _run_local(todo, run_fn, workers, on_result, timeout)
        elif todo:
            _run_dask(todo, run_fn, scheduler, workers, on_result, stream)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        results.close()
    return _report(sweep, results, len(results.rows) - sum(done_status.values()), interrupted)


def _report(sweep: Sweep, results: _ResultsFile, ran: int, interrupted: bool) -> SweepReport:
    at = {c: i for i, c in enumerate(sweep.columns)}
    counts = collections.Counter(cells[at["status"]] for cells in results.rows.values())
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
    return SweepReport(results.path, len(sweep.runs), dict(counts), medians, ran, interrupted)


def _cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


# --- the command line -----------------------------------------------------------------------------


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer >= 1")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not value > 0 or not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a number of seconds > 0")
    return value


def _run_function(text: str) -> RunFunction:
    module, sep, name = text.partition(":")
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r}: expected MODULE:FUNCTION")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as e:
        raise argparse.ArgumentTypeError(f"{text!r}: {_one_line(e)}") from None


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``lcsim sweep`` on argparse ``subparsers``; its ``func`` is :func:`main`."""
    p = subparsers.add_parser(
        "sweep",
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
    p.add_argument("--out", type=out_path, metavar="FILE.csv", help="the summary CSV (required)")
    p.add_argument(
        "--workers",
        type=_positive_int,
        metavar="N",
        help="worker processes (default: the CPU count); with --scheduler local, Dask workers",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS|local",
        help="run on the Dask cluster at ADDRESS (e.g. tcp://host:8786), or 'local' for a "
        "LocalCluster of single-threaded worker processes; needs pip install 'lcsim[dask]'",
    )
    again = p.add_mutually_exclusive_group()
    again.add_argument(
        "--resume", action="store_true", help="keep the rows already in FILE.csv, run the rest"
    )
    again.add_argument(
        "--overwrite", action="store_true", help="start again although FILE.csv exists"
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="print the number of runs and the first few; run none",
    )
    p.add_argument(
        "--timeout",
        type=_positive_float,
        metavar="S",
        help="a run still going after S seconds of wall time is an error (local workers only)",
    )
    p.add_argument(
        "--no-progress",
        dest="progress",
        action="store_false",
        default=None,
        help="no progress bar, plain progress lines",
    )
    # For tests and benchmarks: another MODULE:FUNCTION taking a Scenario, returning a row.
    p.add_argument("--run-function", type=_run_function, default=simulate, help=argparse.SUPPRESS)
    p.set_defaults(func=main)
    return p


def main(args: argparse.Namespace) -> int:
    """The ``lcsim sweep`` handler: 0 all runs gave a row that is not an error, 1 otherwise.

    Raises
    ------
    ConfigError
        A bad sweep file, scenario or option, before any run starts.
    """
    sweep = load_sweep(args.sweep_file)
    if args.dry_run:
        print(_dry_run(sweep))
        return 0
    if args.out is None:
        raise ConfigError("--out FILE.csv is required", key="--out")
    check_out_file(args.out)
    if args.timeout is not None and args.scheduler is not None:
        raise ConfigError(
            "--timeout works with local workers only, not --scheduler", key="--timeout"
        )
    try:
        report = run_sweep(
            sweep,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            overwrite=args.overwrite,
            run_fn=args.run_function,
            timeout=args.timeout,
            progress=args.progress,
        )
    except RuntimeError as e:
        print(f"lcsim: sweep failed: {_one_line(e)}", file=sys.stderr)
        return 1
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
    n_seeds = len(sweep.seeds) if sweep.seeds is not None else 1
    grid_points = math.prod(len(v) for _, v in sweep.grid)
    parts = [f"{grid_points} grid points"]
    if sweep.random:
        parts.append(f"{sweep.n_samples} random samples")
    parts.append(f"{n_seeds} seeds")
    lines = [f"{len(sweep.runs)} runs = {' x '.join(parts)}"]
    if sweep.keys:
        lines.append(f"swept: {', '.join(sweep.keys)}")
    header = ["run_id", "seed", *sweep.keys]
    table = [header] + [_ResultsFile._identity(r) for r in sweep.runs[:first]]
    widths = [max(len(row[i]) for row in table) for i in range(len(header))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)) for row in table]
    if len(sweep.runs) > first:
        lines.append(f"... {len(sweep.runs) - first} more")
    return "\n".join(lines)


def _standalone(argv: Sequence[str] | None = None) -> int:
    """``python -m runner.sweep SWEEP.toml ...``, with the CLI's error convention (exit 2)."""
    parser = argparse.ArgumentParser(prog="lcsim")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["sweep", *(sys.argv[1:] if argv is None else argv)])
    try:
        return args.func(args)
    except ConfigError as e:
        print(f"lcsim: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(_standalone())
