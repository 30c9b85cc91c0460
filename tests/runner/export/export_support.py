"""Short real SUMO runs for the export tests: the settings, and how a run folder is made."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

DURATION = 12.0
#: the paper's default scenario, shortened
DEFAULT: tuple[str, ...] = ()
#: B standing 60 m ahead, the target lane blocked beside the ego: the planner brakes at
#: a_emergency (-8 m/s^2) and stops behind B (emergency_brakes 1, no collision)
BRAKING = (
    "lead.speed=0", "lead.gap=60", "target.lag_gap=5", "target.lag_speed=30",
    "target.lead_gap=20", "target.lead_speed=28",
)  # fmt: skip
#: the ego at constant speed (quartic profile, v_i = v_t) changing lanes past a slower B: at the
#: run's smallest TTC (to B) neither accelerates, so CriMe's TTC takes its constant-speed branch
CONSTANT_SPEED = (
    "ego.speed=30", "ego.target_speed=30", "lead.speed=25", "planner.lon_order=4",
)  # fmt: skip

#: a cut-in from the left lane 20 m ahead at 25 m/s, moving over from 1 s at 1 m/s (issue 23)
CUT_IN = ("cut_in.gap=20", "cut_in.speed=25", "cut_in.lateral_speed=1", "cut_in.start=1")
#: B leaves the ego's lane from 1 s at 1 m/s, revealing a standing vehicle 30 m ahead of it
CUT_OUT = (
    "cut_out.start=1", "cut_out.lateral_speed=1", "cut_out.obstacle_gap=30",
    "cut_out.obstacle_speed=0",
)  # fmt: skip


def lcsim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "runner.cli", *args], capture_output=True, text=True, timeout=600
    )


def make_run(out: Path, settings: tuple[str, ...]) -> Path:
    sets = [w for s in (f"scenario.duration={DURATION}", *settings) for w in ("--set", s)]
    p = lcsim("run", "--out", str(out), "--quiet", *sets)
    assert p.returncode == 0, p.stderr
    return out


def summary(run_dir: Path) -> dict[str, str]:
    with (run_dir / "summary.csv").open(newline="") as f:
        return next(csv.DictReader(f))


def missing_extra_error(module: str, fmt: str, run_dir: Path, out: Path) -> str:
    """The error of ``lcsim export RUN_DIR --format FMT --out OUT`` in a child process where
    ``module`` cannot be imported (what a user without the format's extra sees); asserts that
    it is exit 2 with one line ``lcsim: error: ...`` and that nothing was written."""
    code = (
        f"import sys; sys.modules[{module!r}] = None; from runner.cli import main; "
        f"sys.exit(main(['export', {str(run_dir)!r}, '--format', {fmt!r}, '--out', "
        f"{str(out)!r}]))"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("lcsim: error: "), lines
    assert not out.exists()
    return lines[0]
