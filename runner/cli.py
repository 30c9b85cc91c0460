"""The ``lcsim`` command line: ``run``, ``sweep``, ``search``, ``figures``, ``compare``, ``plot``,
``animate``, ``export``.

Exit status: 0 success; 2 bad input (file, key, value, option), with one line
``lcsim: error: ...`` on stderr and no traceback; 1 a failure while running.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import importlib.util
import os
import sys
import typing
from collections.abc import Sequence

#: Modules that register one subcommand each with ``add_parser(subparsers)``, in --help order.
SUBCOMMANDS = (
    "runner.run_command",
    "runner.batch.sweep",
    "runner.batch.search",
    "runner.views.figures",
    "runner.views.comparison",
    "runner.views.plots",
    "runner.views.animate",
    "runner.export.export_command",
)
#: The command each of them registers: ``lcsim COMMAND ...`` imports that command's module only
#: (the others bring matplotlib, 0.4 s of CPU time before a sweep's first run could start).
COMMAND_OF = {
    "runner.run_command": "run",
    "runner.batch.sweep": "sweep",
    "runner.batch.search": "search",
    "runner.views.figures": "figures",
    "runner.views.comparison": "compare",
    "runner.views.plots": "plot",
    "runner.views.animate": "animate",
    "runner.export.export_command": "export",
}
#: commands that run their simulations on local worker processes (runner.batch.pool), unless asked
#: not to (a dry run, help, a Dask scheduler)
POOL_COMMANDS = ("sweep", "compare", "search")
_NO_LOCAL_WORKERS = ("--dry-run", "-h", "--help", "--scheduler")


def _no_local_workers(word: str) -> bool:
    """Whether the word is one of :data:`_NO_LOCAL_WORKERS`, or a long option's abbreviation of
    one (argparse takes ``--dry`` for ``--dry-run``)."""
    name = word.split("=")[0]
    if name in _NO_LOCAL_WORKERS:
        return True
    return (
        name.startswith("--")
        and len(name) > 2
        and any(o.startswith(name) for o in _NO_LOCAL_WORKERS)
    )


class _Parser(argparse.ArgumentParser):
    """argparse, with usage errors as one line and exit status 2 (the contract's form)."""

    def error(self, message: str) -> typing.NoReturn:
        # One prefix: the command is named where to look for help, not before the message again.
        sys.stderr.write(f"lcsim: error: {message} (see {self.prog} --help)\n")
        raise SystemExit(2)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The full parser, every subcommand registered; with ``command``, that one only (the
    others' modules are only checked to be there)."""
    parser = _Parser(
        prog="lcsim",
        description=(
            "Simulation-based analysis of highway lane-change trajectory planning: a behaviour "
            "planner with high-order polynomial trajectories (longitudinal 4th/5th/6th, lateral "
            "5th/7th order), driven closed-loop in Eclipse SUMO traffic."
        ),
        epilog="Run 'lcsim COMMAND --help' for the options of a command.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in SUBCOMMANDS:
        # No command is skipped: a module missing from the package is an error, not a command
        # silently dropped from --help.
        if command is not None and COMMAND_OF.get(name) != command:
            if importlib.util.find_spec(name) is None:
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
            continue
        p = importlib.import_module(name).add_parser(sub)
        if COMMAND_OF[name] in ("sweep", "search"):
            # --export-critical N: the batch's most critical runs exported (runner.batch knows
            # nothing of runner.export; the command line puts them together)
            from .export.critical import extend

            extend(p, COMMAND_OF[name])
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lcsim`` console script."""
    words = list(sys.argv[1:] if argv is None else argv)
    command = words[0] if words and words[0] in COMMAND_OF.values() else None
    if command in POOL_COMMANDS and not any(_no_local_workers(w) for w in words):
        # the workers' forkserver imports NumPy, the runner and libsumo while this process
        # imports the command's modules (NumPy and lcplanner too: 0.25 s), not after
        from runner.batch.forkserver import prestart

        prestart()
    from runner.config import ConfigError  # brings NumPy (lcplanner's parameters)

    parser = build_parser(command)
    args = parser.parse_args(words)
    try:
        return int(args.func(args) or 0)
    except ConfigError as e:
        sys.stderr.write(f"lcsim: error: {e}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("lcsim: interrupted\n")
        return 130
    except BrokenPipeError:
        # the reader went away (lcsim ... | head): not an error of ours; silence the final flush
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def console() -> typing.NoReturn:
    """The ``lcsim`` console script (and ``python -m runner.cli``): :func:`main`, then exit.

    Before the interpreter's teardown the collector is frozen (:func:`gc.freeze`): the
    collections over every live object that the teardown would run, with matplotlib loaded and a
    figure drawn, took 0.1 s of a ``lcsim compare`` (against 0.015 s frozen:
    ``bench/archive/compare_overhead.py exit``), and nothing is left for them to do. Every output
    file is closed by then; the ``atexit`` handlers (the workers' forkserver is stopped by one)
    run as before. Only here, not in :func:`main`, which tests call in their own process.

    BLAS runs on one thread unless the user set its variables
    (:func:`runner.batch.forkserver.one_blas_thread`), before NumPy is imported.
    """
    from runner.batch.forkserver import one_blas_thread

    one_blas_thread(os.environ)  # before NumPy's import, here and in every worker
    code = main()
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    console()
