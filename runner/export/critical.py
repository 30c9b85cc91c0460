"""``--export-critical N`` of ``lcsim search`` and ``lcsim sweep``: the N most critical runs of a
batch, run again into run folders and exported.

A batch keeps one summary row a run, not the run's trace, so each of its most critical concrete
scenarios (the ``FILE_critical_K.toml`` files that :func:`runner.batch.critical.write_critical`
writes next to the CSV: the search's own, or for a sweep the same files ranked by the search's
default criticality) is run again in this process, as ``lcsim run FILE_critical_K.toml`` would
run it, into ``FILE_critical_K/run/``, and exported into ``FILE_critical_K/FORMAT/``.

The batch commands know nothing of it (``runner.batch`` does not import ``runner.export``): the
command line :func:`extend` s their parsers with the options and wraps their handlers.
"""

from __future__ import annotations

import argparse
import csv
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..config import ConfigError, load_scenario
from .export_command import FORMATS, check_format, export_run

#: the commands whose parsers :func:`extend` extends
BATCH_COMMANDS = ("sweep", "search")


def extend(p: argparse.ArgumentParser, command: str) -> None:
    """Give the parser of ``lcsim sweep`` or ``lcsim search`` the options of :func:`add_options`
    and wrap its handler: the options are checked before the batch runs, and after it (unless
    it was interrupted or was a dry run) the most critical runs are exported."""
    add_options(p)
    inner: Callable[[argparse.Namespace], int] = p.get_default("func")

    def handler(args: argparse.Namespace) -> int:
        if not args.export_critical:
            return inner(args)
        most = None
        if command == "search":
            from ..batch.search_file import load_search

            most = load_search(args.search_file).settings.top
        check_options(args, most)
        code = inner(args)
        out = getattr(args, "out", None)
        if code in (0, 1) and not getattr(args, "dry_run", False) and out is not None:
            export_batch(args, critical_files(command, args, out))
        return code

    p.set_defaults(func=handler)


def critical_files(command: str, args: argparse.Namespace, out: Path) -> list[Path]:
    """The most critical scenario files of a finished batch, most critical first (a sweep's
    are written here, :func:`write_sweep_critical`)."""
    from ..batch.search import critical_paths
    from ..batch.search_file import load_search

    if command == "search":
        top = load_search(args.search_file).settings.top
        return [p for p in critical_paths(out, top) if p.is_file()]
    from ..batch.sweep_file import load_sweep

    return write_sweep_critical(load_sweep(args.sweep_file), out, args.export_critical)


def write_sweep_critical(sweep: Any, out: Path, top: int) -> list[Path]:
    """The ``top`` most critical runs of the finished sweep CSV ``out`` as scenario files next
    to it (``FILE_critical_K.toml``, ranked by :class:`runner.batch.critical.Criticality`'s
    default weights, as ``lcsim search`` ranks); their paths, most critical first."""
    from ..batch.search import Criticality, write_critical

    with out.open(newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        columns = next(reader)
        rows = {int(cells[0]): cells for cells in reader}
    score = Criticality().score
    scores = {i: score(dict(zip(columns, cells, strict=True))) for i, cells in rows.items()}
    runs = {run.run_id: run for run in sweep.runs}
    written = write_critical(out, columns, runs, rows, scores, top, "sweep")
    return [path for path, _, _ in written]


def add_options(p: argparse.ArgumentParser) -> None:
    """``--export-critical N`` and ``--export-format FORMAT`` of a batch command."""
    p.add_argument(
        "--export-critical",
        type=int,
        default=0,
        metavar="N",
        help="run the N most critical scenarios again into run folders next to the CSV "
        "(FILE_critical_K/run/) and export them (FILE_critical_K/FORMAT/)",
    )
    p.add_argument(
        "--export-format",
        choices=FORMATS,
        default="openscenario",
        help="with --export-critical: the format (default: openscenario)",
    )


def check_options(args: argparse.Namespace, most: int | None = None) -> None:
    """Refuse a bad ``--export-critical`` before the batch runs, and a format whose extra is
    missing; ``most`` caps N (the search writes only its ``[search] top`` scenarios)."""
    n = args.export_critical
    if n == 0:
        return
    if n < 0 or (most is not None and n > most):
        allowed = f"[1, {most}] (the search's [search] top)" if most is not None else ">= 1"
        raise ConfigError(
            f"--export-critical {n}: must be an integer in {allowed}", key="--export-critical"
        )
    check_format(args.export_format)


def export_critical(
    scenario_files: Sequence[Path], fmt: str, background: bool = True
) -> list[tuple[Path, tuple[Path, ...]]]:
    """Run each scenario file again and export it; ``[(run folder, files written), ...]``.

    Parameters
    ----------
    scenario_files
        ``FILE_critical_K.toml`` files, most critical first.
    fmt
        ``openscenario`` or ``commonroad``.
    background
        Whether the background vehicles are exported.
    """
    from ..results import write_run_folder
    from ..sim.simulation import run_scenario

    done = []
    for path in scenario_files:
        scenario = load_scenario(path)
        folder = path.with_suffix("")
        run_dir = folder / "run"
        run_dir.mkdir(parents=True, exist_ok=True)
        result = run_scenario(scenario, keep_seen=True)
        write_run_folder(run_dir, scenario, result)
        done.append((run_dir, export_run(run_dir, fmt, folder / fmt, background=background)))
    return done


def report(done: Sequence[tuple[Path, tuple[Path, ...]]]) -> str:
    """Lines naming what :func:`export_critical` wrote."""
    return "\n".join(f"exported    {run} -> {', '.join(map(str, files))}" for run, files in done)


def export_batch(args: argparse.Namespace, scenario_files: Sequence[Path]) -> Any:
    """Export the first ``--export-critical`` of ``scenario_files`` and print what was written."""
    done = export_critical(list(scenario_files)[: args.export_critical], args.export_format)
    if done:
        print(report(done))
    return done
