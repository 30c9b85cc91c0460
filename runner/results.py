"""Names and formatting of the result files: ``summary.csv`` and ``trace.csv`` (shared/CONTRACT.md).

A light module (no SUMO, no pandas) shared by single runs and sweeps, so that both write the
same columns in the same way.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: Columns of a summary row after ``run_id``, ``seed`` and any swept keys.
SUMMARY_COLUMNS = (
    "status",
    "message",
    "lc_start_s",
    "lc_duration_s",
    "lc_distance_m",
    "lon_order",
    "lat_order",
    "a6",
    "lc_end_speed",
    "max_lon_acc",
    "min_lon_acc",
    "max_lat_acc",
    "max_lon_jerk",
    "max_lat_jerk",
    "max_fa",
    "planned_lc_start_s",
    "planned_lc_duration_s",
    "planned_lc_distance_m",
    "planned_max_lat_acc",
    "planned_max_lat_jerk",
    "min_gap_m",
    "min_ttc_s",
    "ssm_min_ttc_s",
    "collisions",
    "emergency_brakes",
    "collision_with",
    "collision_kind",
    "start_unavoidable",
    "preventable",
    "reference",
    "aborts",
    "reversals",
    "fallback",
    "time_to_pass_s",
    "mean_speed",
    "wall_s",
)
STATUSES = ("completed", "changed", "no_change", "aborted", "collision", "infeasible", "error")

TRACE_COLUMNS = (
    "time", "x", "y", "speed", "lane", "lat_offset", "lon_acc", "lat_acc", "phase",
    "planned_x", "planned_y", "gap_lead", "gap_target_lead", "gap_target_lag", "reason",
)  # fmt: skip


#: neighbours.csv: one row per trace row and vehicle, the ego first, then every vehicle within
#: the planner's sensing range, as the planner saw them after that step. ``role``: ``ego``,
#: ``B`` (the scenario's lead vehicle), ``target_lead``, ``target_lag``, ``cut_in`` ([cut_in]'s
#: vehicle), ``obstacle`` (the vehicle [cut_out] reveals), ``background``.
NEIGHBOUR_COLUMNS = (
    "time", "id", "role", "x", "y", "heading", "length", "width", "speed", "acc", "lane",
)  # fmt: skip
#: The roles of the scenario's named vehicles (ids as in runner.sim.simulation).
ROLES = {
    "ego": "ego", "lead": "B", "target_lead": "target_lead", "target_lag": "target_lag",
    "cut_in": "cut_in", "obstacle": "obstacle",
}  # fmt: skip
#: manoeuvres.csv: one row per manoeuvre the planner adopted (each replan is a row), with its
#: polynomials' coefficients in ascending powers (x, y: displacements from x0, y0 over
#: [0, duration] s since t0).
COEFF_WIDTH = 8
MANOEUVRE_COLUMNS = (
    "time", "phase", "t0", "x0", "y0", "from_lane", "to_lane", "duration", "fallback",
    *(f"lon_c{i}" for i in range(COEFF_WIDTH)), *(f"lat_c{i}" for i in range(COEFF_WIDTH)),
)  # fmt: skip


def cell(value: Any) -> str:
    """One CSV cell: shortest round-trip floats, empty for None and NaN, one line for text."""
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return "" if math.isnan(value) else repr(float(value))
    return " ".join(str(value).split())


def counted(n: int, noun: str) -> str:
    """``"1 seed"``, ``"3 seeds"``: ``n`` and the noun, plural unless ``n`` is 1."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def add_command(
    subparsers: Any, name: str, main: Callable[[argparse.Namespace], int], **texts: str
) -> argparse.ArgumentParser:
    """Register the ``lcsim`` subcommand ``name`` on argparse ``subparsers`` with its ``help``,
    ``description``, ``epilog`` (and ``usage``) ``texts`` and ``main`` as its handler
    (``args.func``); its options are added to the parser returned."""
    p: argparse.ArgumentParser = subparsers.add_parser(name, **texts)
    p.set_defaults(func=main)
    return p


def out_path(text: str) -> Path:
    """The ``--out`` argument type: a path, refusing the empty one (it would mean the current
    folder, which nobody asks for by leaving the value out)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path; name a folder or file")
    return Path(text)


def make_out_dir(path: Path) -> Path:
    """Create an output folder (``--out``) and prove that files can be written in it, before any
    work is done; else raise a one-line ConfigError naming ``--out``."""
    from runner.config import ConfigError

    if path.exists() and not path.is_dir():
        raise ConfigError(f"--out {path}: is a file; --out names a folder", key="--out")
    _writable_folder(path, f"--out {path}: cannot write in this folder")
    return path


def check_out_file(path: Path) -> None:
    """Make sure an output file (``--out FILE.csv``) can be written, before any run: its folder
    is created and probed; else a one-line ConfigError naming ``--out``."""
    _writable_folder(path.parent, f"--out {path}: cannot write in {path.parent}/")


def _writable_folder(folder: Path, refusal: str) -> None:
    """Create ``folder`` and probe it, or raise ConfigError(``refusal`` and the OS's reason)."""
    from runner.config import ConfigError

    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe_writable(folder)
    except OSError as e:
        raise ConfigError(f"{refusal} ({e.strerror or e})", key="--out") from None


def probe_writable(folder: Path) -> None:
    """Create and remove a file in ``folder``: raises OSError where results could not be written
    (read-only folder or file system, no permission), so that this is known before a long run."""
    fd, name = tempfile.mkstemp(prefix=".lcsim-probe-", dir=folder)
    os.close(fd)
    os.unlink(name)


def write_rows(
    path: str | os.PathLike[str], header: Sequence[str], rows: Iterable[Mapping[str, Any]]
) -> Path:
    """Write ``rows`` (mappings; missing keys are empty cells) under ``header``, atomically."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        for row in rows:
            w.writerow([cell(row.get(c)) for c in header])
    os.replace(tmp, out)
    return out


def write_columns(
    path: str | os.PathLike[str], columns: Mapping[str, Sequence[Any] | np.ndarray]
) -> Path:
    """Write equal-length columns (for example a trace) as CSV, atomically."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    tmp = out.with_name(out.name + ".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(names)
        for values in zip(*(columns[n] for n in names), strict=True):
            w.writerow([cell(v) for v in values])
    os.replace(tmp, out)
    return out


def write_neighbours(path: str | os.PathLike[str], seen: Iterable[tuple[float, Any, Any]]) -> Path:
    """Write neighbours.csv from a run's ``seen`` rows ``(time, ego, neighbours)``.

    Fixed precision (mm, m/s to 1e-3, headings to 1e-6 rad) keeps the file small and its bytes
    stable; it is for drawing, not for recomputing the run.
    """
    out = Path(path)
    tmp = out.with_name(out.name + ".tmp")
    roles = ROLES
    with tmp.open("w", newline="", encoding="utf-8") as f:
        f.write(",".join(NEIGHBOUR_COLUMNS) + "\n")
        lines = []
        for t, ego, neighbours in seen:
            tt = cell(t)
            for v in (ego, *neighbours):
                lines.append(
                    f"{tt},{v.id},{roles.get(v.id, 'background')},{v.x:.3f},{v.y:.3f},"
                    f"{v.heading:.6f},{v.length:.2f},{v.width:.2f},{v.speed:.3f},{v.acc:.3f},"
                    f"{v.lane}\n"
                )
        f.write("".join(lines))
    os.replace(tmp, out)
    return out


def write_manoeuvres(path: str | os.PathLike[str], result: Any) -> Path:
    """Write manoeuvres.csv from a :class:`runner.sim.simulation.RunResult` (times in run time)."""
    rows = []
    for (phase, m), at in zip(result.manoeuvres, result.manoeuvre_times, strict=True):
        traj = m.trajectory
        row = {
            "time": at, "phase": phase, "t0": round(m.t0 - result.t_start, 6), "x0": m.x0,
            "y0": m.y0, "from_lane": m.from_lane, "to_lane": m.to_lane,
            "duration": traj.duration, "fallback": m.fallback,
        }  # fmt: skip
        for axis, poly in (("lon", traj.lon), ("lat", traj.lat)):
            for i, c in enumerate(poly.coeffs):
                row[f"{axis}_c{i}"] = float(c)
        rows.append(row)
    return write_rows(path, MANOEUVRE_COLUMNS, rows)


def scenario_toml(scenario: Any) -> str:
    """Every key of a validated scenario as TOML (absent values as ``"none"``), so that a run's
    folder says exactly what ran: ``lcsim run DIR/scenario.toml`` runs it again."""
    lines = ["# the scenario of this run, every key (written by lcsim run)"]
    for table, values in scenario.to_dict().items():
        lines.append(f"\n[{table}]")
        for key, value in values.items():
            lines.append(f"{key} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    if value is None:
        return '"none"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    return json.dumps(str(value))


def write_scenario(path: str | os.PathLike[str], scenario: Any) -> Path:
    """Write :func:`scenario_toml` of ``scenario`` to ``path``, atomically."""
    out = Path(path)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(scenario_toml(scenario), encoding="utf-8")
    os.replace(tmp, out)
    return out


def write_run_folder(out: Path, scenario: Any, result: Any) -> list[Path]:
    """Write a finished run (a ``runner.sim.simulation.RunResult`` of ``run_scenario`` with
    ``keep_seen=True``) into the folder ``out`` as ``lcsim run`` does: summary, trace, scenario,
    neighbours and manoeuvres, what ``lcsim animate`` and ``lcsim export`` read; the files."""
    return [
        write_rows(out / "summary.csv", ("run_id", "seed", *SUMMARY_COLUMNS), [result.summary]),
        write_columns(out / "trace.csv", {c: result.trace[c] for c in TRACE_COLUMNS}),
        write_scenario(out / "scenario.toml", scenario),
        write_neighbours(out / "neighbours.csv", result.seen),
        write_manoeuvres(out / "manoeuvres.csv", result),
    ]
