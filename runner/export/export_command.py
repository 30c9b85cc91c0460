"""``lcsim export RUN_DIR --format openscenario|commonroad --out DIR``: one finished run in an
exchange format (docs/export.md)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..config import ConfigError
from ..results import add_command, make_out_dir, out_path

FORMATS = ("openscenario", "commonroad")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``lcsim export``."""
    p = add_command(
        subparsers,
        "export",
        main,
        help="a finished run as OpenSCENARIO 1.2 + OpenDRIVE 1.7, or as a CommonRoad scenario",
        description=(
            "Write one finished run (a folder written by lcsim run) in an exchange format: "
            "openscenario writes DIR/scenario.xosc (ASAM OpenSCENARIO 1.2: the actors, their "
            "initial states and scripted actions, the ego's executed trajectory to follow, the "
            "background seen as recorded trajectories) and DIR/road.xodr (ASAM OpenDRIVE 1.7); "
            "commonroad writes DIR/scenario.xml (CommonRoad: lanelets, the other vehicles as "
            "dynamic obstacles, the ego's planning problem) and DIR/solution.xml (the ego's "
            "executed trajectory, kinematic single-track model, BMW 320i). Needs the extra of "
            "the format: pip install 'lcsim[openscenario]' or 'lcsim[commonroad]'."
        ),
        epilog="Example: lcsim run --out out/run && lcsim export out/run --format openscenario "
        "--out out/xosc",
    )
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a folder written by lcsim run")
    p.add_argument("--format", required=True, choices=FORMATS, help="the exchange format")
    p.add_argument("--out", type=out_path, required=True, metavar="DIR", help="output folder")
    p.add_argument(
        "--no-background",
        action="store_true",
        help="leave out the background vehicles (the scenario's actors are always written)",
    )
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    return p


def main(args: argparse.Namespace) -> int:
    """Handler of ``lcsim export``."""
    written = export_run(args.run_dir, args.format, args.out, background=not args.no_background)
    if not args.quiet:
        print("wrote       " + ", ".join(str(p) for p in written))
    return 0


def export_run(run_dir: Path, fmt: str, out: Path, background: bool = True) -> tuple[Path, ...]:
    """Export the run folder ``run_dir`` as ``fmt`` into ``out``; the files written.

    Raises
    ------
    ConfigError
        An unknown format, the format's extra not installed, or not a run folder.
    """
    check_format(fmt)
    from .run_folder import read_run

    run = read_run(run_dir)
    make_out_dir(out)
    if fmt == "openscenario":
        from .openscenario import write_openscenario

        return write_openscenario(run, out, background=background)
    from .commonroad import write_commonroad

    return write_commonroad(run, out, background=background)


def check_format(fmt: str) -> None:
    """ConfigError for an unknown format or one whose extra is not installed (said before
    anything is read or run)."""
    if fmt not in FORMATS:
        raise ConfigError(f"--format {fmt}: must be one of {', '.join(FORMATS)}", key="--format")
    if fmt == "openscenario":
        from .openscenario import library
    else:
        from .commonroad import library
    library()
