"""What makes a run critical, and the most critical runs of a batch as scenario files.

:class:`Criticality` scores a summary row (``lcsim search``'s ``criticality`` column: a collision
above every near miss, a preventable one above an unpreventable one, then a low TTC, small gaps,
hard braking); :func:`is_critical` is the benchmarks' and reports' yes or no. The most critical
runs of a search or a sweep are written next to its CSV as complete scenario files that
``lcsim run`` reproduces (:func:`write_critical`, :func:`scenario_toml`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from runner.batch.sweep_file import Run
from runner.config import Scenario, key_spec, load_scenario
from runner.results import cell as _cell

#: The benchmark's (and the report's) definition of a critical run: a collision or TTC below this.
CRITICAL_TTC = 2.0  # [s]


@dataclasses.dataclass(frozen=True, slots=True)
class Criticality:
    """How critical one run was: a weighted sum of four terms, larger is more critical.

    ``criticality = collision * [collided] + preventable * [preventable]
    + ttc * exp(-min_ttc_s / ttc_scale) + gap * exp(-min_gap_m / gap_scale)
    + braking * min(1, -min_lon_acc / braking_scale)``

    Each term but the two collision terms lies in [0, 1]; a term whose metric is empty (no
    vehicle in the ego's path, so no TTC or gap) is 0. With the default weights the three
    near-miss terms add up to at most 1, so a preventable collision (one the reference driver
    avoids in the same scenario, the summary's ``preventable``: >= 2.5) ranks above every
    collision it does not avoid (at most 2), and any collision (>= 1) above every run without
    one; then a low TTC, then a small gap, then hard braking. The README gives the reasons for
    the defaults.
    """

    collision: float = 1.0  # weight of a collision (status collision or collisions > 0)
    # weight of a collision the reference driver avoided (preventable = true), on top
    preventable: float = 1.5
    ttc: float = 0.5  # weight of the time to collision term
    ttc_scale: float = 2.0  # [s] TTC at which its term has fallen to 1/e
    gap: float = 0.3  # weight of the gap term
    gap_scale: float = 10.0  # [m] gap at which its term has fallen to 1/e
    braking: float = 0.2  # weight of the braking term
    braking_scale: float = 8.0  # [m/s^2] deceleration at which its term saturates at 1

    def score(self, row: Mapping[str, Any]) -> float | None:
        """The criticality of a summary row (values or CSV cells); ``None`` for an error row."""
        status = str(row.get("status") or "")
        if status in ("", "error"):
            return None
        collisions = cell_number(row.get("collisions"))
        collided = status == "collision" or (collisions is not None and collisions > 0)
        ttc = cell_number(row.get("min_ttc_s"))
        gap = cell_number(row.get("min_gap_m"))
        acc = cell_number(row.get("min_lon_acc"))
        near_ttc = math.exp(-max(ttc, 0.0) / self.ttc_scale) if ttc is not None else 0.0
        near_gap = math.exp(-max(gap, 0.0) / self.gap_scale) if gap is not None else 0.0
        hard_braking = min(1.0, max(0.0, -acc) / self.braking_scale) if acc is not None else 0.0
        avoidable = collided and str(row.get("preventable")) == "True"
        return float(
            self.collision * collided
            + self.preventable * avoidable
            + self.ttc * near_ttc
            + self.gap * near_gap
            + self.braking * hard_braking
        )


def is_critical(row: Mapping[str, Any], ttc_below: float = CRITICAL_TTC) -> bool:
    """A collision, or a minimum TTC below ``ttc_below`` (the benchmark's definition)."""
    if str(row.get("status") or "") == "collision":
        return True
    collisions = cell_number(row.get("collisions"))
    ttc = cell_number(row.get("min_ttc_s"))
    return (collisions is not None and collisions > 0) or (ttc is not None and ttc < ttc_below)


def cell_number(value: Any) -> float | None:
    """A finite float from a value or a CSV cell; ``None`` for empty, NaN or text."""
    if value is None or isinstance(value, bool):
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def scenario_toml(scenario: Scenario, header: Sequence[str] = ()) -> str:
    """A scenario file that :func:`runner.config.load_scenario` reads back as ``scenario``.

    Every key is written (not only the searched ones), so the file does not depend on defaults;
    floats are written in their shortest round-trip form. ``header`` lines become comments.
    """
    lines = [f"# {line}" for line in header]
    for table, values in scenario.to_dict().items():
        lines += ["", f"[{table}]"]
        lines += _toml_table(table, values)
    return "\n".join(lines).lstrip("\n") + "\n"


def _toml_table(prefix: str, values: Mapping[str, Any]) -> list[str]:
    lines, nested = [], []
    for name, value in values.items():
        key = f"{prefix}.{name}"
        if isinstance(value, dict):
            nested += ["", f"[{key}]", *_toml_table(key, value)]
        elif value is None:
            if key_spec(key).default is not None:
                lines.append(f'{name} = "none"')
            # else: absent is the default (e.g. no target-lane vehicle)
        else:
            lines.append(f"{name} = {_toml_value(value)}")
    return lines + nested


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    raise TypeError(f"cannot write {value!r} to a scenario file")


def critical_paths(out: Path, k: int) -> list[Path]:
    """Where the ``k`` most critical scenarios of the search CSV ``out`` are written."""
    return [out.with_name(f"{out.stem}_critical_{rank}.toml") for rank in range(1, k + 1)]


def write_critical(
    out: Path,
    columns: Sequence[str],
    runs: Mapping[int, Run],
    rows: Mapping[int, list[str]],
    scores: Mapping[int, float | None],
    top: int,
    command: str,
) -> list[tuple[Path, Run, list[str]]]:
    """The ``top`` runs of highest ``scores`` (criticality by run_id; None: not ranked) as
    scenario files next to the results CSV ``out`` (:func:`critical_paths`, rank order) of the
    batch ``command`` (``search``, ``sweep``), whose rows have ``columns``."""
    at = {c: i for i, c in enumerate(columns)}
    scored = []
    for run_id in rows:
        score = scores.get(run_id)
        if score is not None and run_id in runs:
            scored.append((-score, run_id))
    scored.sort()
    written: list[tuple[Path, Run, list[str]]] = []
    for path, (score, run_id) in zip(critical_paths(out, top), scored, strict=False):
        run, cells = runs[run_id], rows[run_id]
        header = [
            f"Rank {len(written) + 1} by criticality in the {command} {out.name}: run_id "
            f"{run_id}, criticality {_cell(-score)}",
            f"status {cells[at['status']]}: {cells[at['message']]}",
            ", ".join(
                f"{c} {cells[at[c]] or '-'}"
                for c in ("min_ttc_s", "min_gap_m", "min_lon_acc", "collisions")
            ),
            f"{'searched' if command == 'search' else 'swept'}: "
            + ", ".join(f"{k} = {_cell(v)}" for k, v in run.values),
            f"reproduce: lcsim run {path.name}",
        ]
        text = scenario_toml(run.scenario, header)
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
        if load_scenario(path) != run.scenario:  # a bug of the writer, never of the input
            raise RuntimeError(f"{path} does not read back as the scenario of run {run_id}")
        written.append((path, run, cells))
    # Files of an earlier batch into the same CSV with a larger top would be taken for this
    # one's.
    for stale in out.parent.glob(f"{out.stem}_critical_*.toml"):
        rank = stale.stem.removeprefix(f"{out.stem}_critical_")
        if rank.isdigit() and int(rank) > len(written):
            stale.unlink()
    return written
