"""Names and formatting of the result files: ``summary.csv`` and ``trace.csv`` (shared/CONTRACT.md).

A light module (no SUMO, no pandas) shared by single runs and sweeps, so that both write the
same columns in the same way.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import tempfile
from collections.abc import Iterable, Mapping, Sequence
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
    "max_lon_acc",
    "min_lon_acc",
    "max_lat_acc",
    "max_lon_jerk",
    "max_lat_jerk",
    "max_fa",
    "exec_max_lat_acc",
    "exec_max_lat_jerk",
    "min_gap_m",
    "min_ttc_s",
    "ssm_min_ttc_s",
    "collisions",
    "emergency_brakes",
    "collision_with",
    "collision_kind",
    "start_unavoidable",
    "aborts",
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


def out_path(text: str) -> Path:
    """The ``--out`` argument type: a path, refusing the empty one (it would mean the current
    folder, which nobody asks for by leaving the value out)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path; name a folder or file")
    return Path(text)


def make_out_dir(path: Path) -> Path:
    """Create an output folder (``--out``) and prove that files can be written in it, before any
    work is done; else raise a one-line ConfigError naming ``--out``."""
    from .config import ConfigError

    try:
        path.mkdir(parents=True, exist_ok=True)
        probe_writable(path)
    except OSError as e:
        raise ConfigError(
            f"--out {path}: cannot write in this folder ({e.strerror or e})", key="--out"
        ) from None
    return path


def check_out_file(path: Path) -> None:
    """Make sure an output file (``--out FILE.csv``) can be written, before any run: its folder
    is created and probed; else a one-line ConfigError naming ``--out``."""
    from .config import ConfigError

    folder = path.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe_writable(folder)
    except OSError as e:
        raise ConfigError(
            f"--out {path}: cannot write in {folder}/ ({e.strerror or e})", key="--out"
        ) from None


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


def write_columns(path: str | os.PathLike[str], columns: Mapping[str, Sequence[Any]]) -> Path:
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
