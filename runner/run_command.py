"""``lcsim run``: one closed-loop SUMO run, written to ``DIR/summary.csv`` and ``DIR/trace.csv``,
with what ``lcsim animate`` needs beside them (``scenario.toml``, ``neighbours.csv``,
``manoeuvres.csv``)."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from runner.config import REFERENCE_DRIVERS, ConfigError, check_input_file, load_scenario
from runner.results import (
    SUMMARY_COLUMNS,
    add_command,
    make_out_dir,
    out_path,
    write_rows,
    write_run_folder,
)

DEFAULT_OUT = Path("results/run")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``lcsim run``."""
    p = add_command(
        subparsers,
        "run",
        main,
        help="one closed-loop SUMO run of a scenario (default: the paper's scenario)",
        description=(
            "Run one scenario in SUMO with the ego driven by the behaviour planner and write "
            "DIR/summary.csv (one row) and DIR/trace.csv (one row per step). Without a file, the "
            "built-in default scenario: the paper's ego at 100 km/h behind a lead car at "
            "110 km/h, target speed 130 km/h, in background traffic of 1200 veh/h/lane."
        ),
        epilog="Example: lcsim run --set planner.lon_order=5 --set traffic.flow=0 --out out/",
    )
    p.add_argument(
        "scenario",
        nargs="?",
        type=Path,
        metavar="SCENARIO.toml",
        help="scenario file (every key optional; see README)",
    )
    p.add_argument(
        "--out",
        type=out_path,
        default=DEFAULT_OUT,
        metavar="DIR",
        help=f"output folder (default: {DEFAULT_OUT}/)",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one scenario key, e.g. --set planner.lon_order=6 (repeatable)",
    )
    p.add_argument(
        "--backend",
        choices=("libsumo", "traci"),
        default="libsumo",
        help="libsumo (in-process, fast; default) or traci (SUMO as a subprocess)",
    )
    p.add_argument(
        "--gui",
        action="store_true",
        help=(
            "watch the run in sumo-gui (implies --backend traci; needs a display): the view "
            "follows the ego, coloured by phase, with the planned trajectory drawn"
        ),
    )
    p.add_argument(
        "--delay",
        type=float,
        metavar="MS",
        help="with --gui: least wall time of one step in ms (default: the step length, real time)",
    )
    p.add_argument(
        "--screenshots",
        type=Path,
        metavar="DIR",
        help="with --gui: save a PNG of the view every --screenshot-every steps into DIR",
    )
    p.add_argument(
        "--screenshot-every",
        type=int,
        default=20,
        metavar="N",
        help="with --screenshots: steps between screenshots (default: 20)",
    )
    p.add_argument(
        "--quit-on-end",
        action="store_true",
        help="with --gui: close sumo-gui when the run ends (default: the window stays open)",
    )
    p.add_argument(
        "--fcd",
        action="store_true",
        help="also write SUMO's floating car data of every vehicle on the road to DIR/fcd.xml "
        "(background out of the ego's reach is removed during the run)",
    )
    p.add_argument(
        "--reference",
        choices=REFERENCE_DRIVERS,
        help="the reference driver that judges a collision (summary's preventable): UN R157's "
        "careful and competent human driver (cchdm) or the Fuzzy Safety Model (fsm); the same as "
        "--set scenario.reference=NAME (default: the scenario's, cchdm)",
    )
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    return p


def main(args: argparse.Namespace) -> int:
    """Handler of ``lcsim run``."""
    if args.scenario is not None:
        check_input_file(args.scenario, "scenario file", "SCENARIO.toml")
    overrides = list(args.overrides)
    if args.reference is not None:
        overrides.append(f"scenario.reference={args.reference}")
    scenario = load_scenario(args.scenario, overrides)
    view = _gui_view(args)
    backend = "traci" if args.gui else args.backend
    made = [d for d in (args.out, *args.out.parents) if not d.exists()]  # innermost first
    out = make_out_dir(args.out)
    from runner.sim.simulation import run_scenario
    from runner.sim.sumo_process import GuiUnavailable

    try:
        result = run_scenario(
            scenario, backend=backend, gui=args.gui, view=view, keep_seen=True,
            fcd_file=out / "fcd.xml" if args.fcd else None,
        )  # fmt: skip
    except GuiUnavailable as e:  # the machine, not the run: nothing is written
        for d in made:  # nor left behind: the folders made for it go again (if still empty)
            if d.is_dir() and not any(d.iterdir()):
                d.rmdir()
        raise ConfigError(f"--gui: {e}", key="--gui") from None
    except Exception as e:  # a failing run is reported in one line and as status=error
        message = " ".join(f"{type(e).__name__}: {e}".split())
        write_rows(
            out / "summary.csv",
            ("run_id", "seed", *SUMMARY_COLUMNS),
            [{"run_id": 0, "seed": scenario.scenario.seed, "status": "error", "message": message}],
        )
        sys.stderr.write(f"lcsim: error: the run failed: {message}\n")
        return 1
    written = write_run_folder(out, scenario, result)
    if args.fcd:
        written.append(out / "fcd.xml")
    if not args.quiet:
        print(format_summary(result.summary, out, [Path(p).name for p in written]))
    return 0


def _gui_view(args: argparse.Namespace):
    """The sumo-gui view of ``--gui`` and its options, checked before anything runs."""
    given = [
        name
        for name, value in (
            ("--delay", args.delay),
            ("--screenshots", args.screenshots),
            ("--quit-on-end", args.quit_on_end or None),
        )
        if value is not None
    ]
    if not args.gui:
        if given:
            raise ConfigError(f"{given[0]} needs --gui", key=given[0])
        return None
    if args.delay is not None and not (0.0 <= args.delay <= 10_000.0):  # NaN fails too
        raise ConfigError(
            f"--delay {args.delay:g}: must be a number in [0, 10000] ms", key="--delay"
        )
    if not 1 <= args.screenshot_every <= 1_000_000:
        raise ConfigError(
            f"--screenshot-every {args.screenshot_every}: must be an integer >= 1",
            key="--screenshot-every",
        )
    if os.name == "posix" and sys.platform != "darwin" and not os.environ.get("DISPLAY"):
        raise ConfigError(
            "--gui needs a display and DISPLAY is not set (without a screen: xvfb-run lcsim run "
            "--gui ...)",
            key="--gui",
        )
    if args.screenshots is not None:
        try:
            args.screenshots.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise ConfigError(
                f"--screenshots {args.screenshots}: cannot create the folder ({e.strerror})",
                key="--screenshots",
            ) from None
    from runner.views.gui import GuiView

    return GuiView(
        delay=args.delay, screenshots=args.screenshots,
        screenshot_every=args.screenshot_every, quit_on_end=args.quit_on_end,
    )  # fmt: skip


def format_summary(
    s: dict[str, Any], out: Path, files: Sequence[str] = ("summary.csv", "trace.csv")
) -> str:
    """A short human-readable account of one run, whose ``files`` were written in ``out``."""

    def num(key: str, unit: str, fmt: str = ".2f") -> str:
        v = s.get(key)
        if v is None or (isinstance(v, float) and v != v):
            return "-"
        return f"{v:{fmt}} {unit}"

    lines = [
        f"status      {s['status']}: {s['message']}",
        f"lane change start {num('lc_start_s', 's')}, duration {num('lc_duration_s', 's')}, "
        f"distance {num('lc_distance_m', 'm', '.1f')} (the trace's first change: 5 cm off its "
        "lane's centre to 5 cm of the other's)",
        f"peaks       x'' {num('min_lon_acc', 'to')} {num('max_lon_acc', 'm/s^2')}, "
        f"|y''| {num('max_lat_acc', 'm/s^2')}, f_a {num('max_fa', 'm/s^2')}, "
        f"|y'''| {num('max_lat_jerk', 'm/s^3')} (the trace's)",
        f"safety      min gap {num('min_gap_m', 'm')}, min TTC {num('min_ttc_s', 's')}, "
        f"collisions {s['collisions']}",
        f"wrote       {out}/: {', '.join(files)} ({s['wall_s']:.2f} s wall)",
    ]
    planned = s.get("planned_lc_duration_s") is not None
    if planned:  # the planner's own plan of its first change
        lines.insert(
            2,
            f"planned     start {num('planned_lc_start_s', 's')}, "
            f"T {num('planned_lc_duration_s', 's')}, "
            f"distance {num('planned_lc_distance_m', 'm', '.1f')} (x order {s['lon_order']}, "
            f"y order {s['lat_order']}); |y''| {num('planned_max_lat_acc', 'm/s^2')}, "
            f"|y'''| {num('planned_max_lat_jerk', 'm/s^3')} (its polynomials)",
        )
    if s.get("fallback"):
        lines.insert(3 if planned else 2, f"fallback    {s['fallback']}")
    if s.get("start_unavoidable") is True:
        lines.insert(
            1,
            "start       unavoidable: at t = 0 avoiding the vehicle ahead needed harder braking "
            "than planner.a_emergency",
        )
    return "\n".join(lines)
