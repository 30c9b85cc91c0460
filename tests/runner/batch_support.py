"""Helpers of the batch tests (sweep and search, with stand-in runs or real SUMO): their files,
the rows of their CSVs, and a batch killed part-way."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import time
from pathlib import Path


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def without_wall(rows):
    """The rows without their wall time, the one column that differs between equal runs."""
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in rows]


def batch_file(folder: Path, name: str, base: str, text: str) -> Path:
    """``folder/name`` holding ``text``, beside the ``base.toml`` it names holding ``base``."""
    (folder / "base.toml").write_text(base)
    path = folder / name
    path.write_text(text)
    return path


def kill_when_written(
    command: list[str], env: dict[str, str], out: Path, lines: int, timeout: float
) -> None:
    """Run ``command`` in a session of its own and kill its whole group with SIGKILL as soon as
    ``out`` has ``lines`` lines (or after ``timeout`` [s], or once it has ended)."""
    proc = subprocess.Popen(command, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists() and len(out.read_text().splitlines()) >= lines:
                break
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
