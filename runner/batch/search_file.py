"""A criticality search's file: a sweep file (``base``, ``seeds``, ``[random]`` ranges) plus an
optional ``[search]`` table (the optimiser, its batch and budget, the criticality's weights),
read and validated into a :class:`SearchFile` (``lcsim search``: :mod:`runner.batch.search`).
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from runner.batch.critical import Criticality
from runner.batch.sweep_file import errors_of, parse_sweep, unknown_top
from runner.config import ConfigError, Scenario, read_toml, show_value
from runner.results import SUMMARY_COLUMNS

ALGORITHMS = ("tpe", "cmaes", "random")
MAX_BUDGET = 1_000_000
_TOP_KEYS = ("base", "seeds", "random", "search")
_SEARCH_KEYS = ("algorithm", "batch", "budget", "seed", "startup", "top", "criticality")


@dataclasses.dataclass(frozen=True, slots=True)
class SearchSettings:
    """The ``[search]`` table."""

    algorithm: str = "tpe"  # tpe, cmaes or random (Optuna's samplers)
    batch: int = 8  # points proposed at once, before any of them is told
    budget: int | None = None  # points in all; default [random] n
    seed: int = 0  # of the sampler
    startup: int = 10  # random points before the model (TPE's n_startup_trials)
    top: int = 5  # most critical scenarios written as scenario files
    criticality: Criticality = dataclasses.field(default_factory=Criticality)


@dataclasses.dataclass(frozen=True)
class SearchFile:
    """A validated search file.

    Attributes
    ----------
    path
        The file, or ``None`` when built from a mapping.
    base
        The scenario every point starts from.
    seeds
        The ``seeds`` list, or ``None`` (each point then runs once with the base's seed).
    ranges
        ``(key, (low, high))`` of ``[random]``, in file order: the logical scenario.
    settings
        The ``[search]`` table.
    """

    path: Path | None
    base: Scenario
    seeds: tuple[int, ...] | None
    ranges: tuple[tuple[str, tuple[Any, Any]], ...]
    settings: SearchSettings

    @property
    def keys(self) -> tuple[str, ...]:
        """The searched keys, one CSV column each."""
        return tuple(k for k, _ in self.ranges if k != "scenario.seed")

    @property
    def columns(self) -> tuple[str, ...]:
        """The CSV's header: the sweep's columns, then ``criticality``."""
        return ("run_id", "seed", *self.keys, *SUMMARY_COLUMNS, "criticality")

    @property
    def runs_per_point(self) -> int:
        return len(self.seeds) if self.seeds is not None else 1

    def fingerprint(self, batch: int) -> dict[str, Any]:
        """What a search's rows are made of (plain JSON data), checked on ``--resume``: the
        resolved base scenario, the seeds, the ranges and every [search] setting that changes
        what is proposed (not the budget: a resumed search may go on further)."""
        settings = self.settings
        return {
            "base": self.base.to_dict(),
            "seeds": None if self.seeds is None else list(self.seeds),
            "random": {k: list(v) for k, v in self.ranges},
            "search": {
                "algorithm": settings.algorithm,
                "batch": batch,
                "seed": settings.seed,
                "startup": settings.startup,
                "criticality": dataclasses.asdict(settings.criticality),
            },
        }


def load_search(path: Path) -> SearchFile:
    """Read and validate a search file; ConfigError (one line, naming file and key) if bad."""
    path = Path(path)
    return parse_search(read_toml(path), path)


def parse_search(data: Mapping[str, Any], path: Path | None = None) -> SearchFile:
    """Validate the contents of a search file; ``path`` names it in errors and anchors ``base``."""
    fail = errors_of(path)
    for name in data:
        if name not in _TOP_KEYS:
            raise fail(_unknown_top(name), name)
    random = data.get("random")
    if random is None:
        raise fail('[random]: missing; the logical scenario, "key" = [low, high] entries', "random")
    if not isinstance(random, dict):
        raise fail(f"random = {show_value(random)}: must be a table [random]", "random")
    settings = _parse_settings(data.get("search", {}), random, fail)
    # The sweep's own validation of base, seeds and the ranges, building no point: [random] n is
    # only the default budget, and a point is checked when the optimiser proposes it.
    probe = {k: v for k, v in data.items() if k != "search"}
    probe["random"] = {**random, "n": 1, "sample_seed": 0}
    sweep = parse_sweep(probe, path, build=False)
    if sweep.seeds is not None and "scenario.seed" in dict(sweep.random):
        raise fail("scenario.seed: set by seeds; search it in one place only", "scenario.seed")
    return SearchFile(path, sweep.base, sweep.seeds, sweep.random, settings)


def _unknown_top(name: str) -> str:
    if name == "grid":
        return (
            "[grid]: a search explores [random] ranges only; give fixed values in the base "
            "scenario, or search the key over a [random] range"
        )
    return unknown_top(name, _TOP_KEYS, "a search file has base, seeds, [random] and [search]",
                       "search it under [random]")  # fmt: skip


def _parse_settings(
    table: Any, random: Mapping[str, Any], fail: Callable[..., ConfigError]
) -> SearchSettings:
    if not isinstance(table, dict):
        raise fail(f"search = {show_value(table)}: must be a table [search]", "search")
    for name in table:
        if name not in _SEARCH_KEYS:
            close = difflib.get_close_matches(name, _SEARCH_KEYS, n=1, cutoff=0.6)
            hint = f" (did you mean search.{close[0]}?)" if close else ""
            raise fail(
                f"search.{name}: unknown key{hint}; [search] has {', '.join(_SEARCH_KEYS)}",
                f"search.{name}",
            )

    def integer(name: str, default: int | None, lo: int, hi: int) -> int | None:
        value = table.get(name, default)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise fail(
                f"search.{name} = {show_value(value)}: must be an integer in [{lo}, {hi}]",
                f"search.{name}",
            )
        return value

    def count(name: str, default: int, lo: int, hi: int) -> int:
        value = integer(name, default, lo, hi)
        assert value is not None  # the default is a number
        return value

    algorithm = table.get("algorithm", "tpe")
    if algorithm not in ALGORITHMS:
        raise fail(
            f"search.algorithm = {show_value(algorithm)}: must be one of "
            + ", ".join(f'"{a}"' for a in ALGORITHMS),
            "search.algorithm",
        )
    n = random.get("n")
    default_budget = n if isinstance(n, int) and not isinstance(n, bool) and n >= 1 else None
    seed = integer("seed", None, 0, 2**32 - 1)
    if seed is None:
        # Like the sweep's samples: seeded by the file itself ([random] sample_seed, else a hash
        # of the [random] table), so that the file fixes the search. Optuna takes 32 bits.
        sample_seed = random.get("sample_seed")
        if isinstance(sample_seed, int) and not isinstance(sample_seed, bool) and sample_seed >= 0:
            seed = sample_seed % 2**32
        else:
            canonical = json.dumps(random, sort_keys=True, separators=(",", ":"), default=str)
            seed = int.from_bytes(hashlib.sha256(canonical.encode()).digest()[:4], "big")
    return SearchSettings(
        algorithm=algorithm,
        batch=count("batch", 8, 1, 10_000),
        budget=integer("budget", default_budget, 1, MAX_BUDGET),
        seed=seed,
        startup=count("startup", 10, 0, MAX_BUDGET),
        top=count("top", 5, 0, 1000),
        criticality=_parse_criticality(table.get("criticality", {}), fail),
    )


_CRITICALITY_SCALES = ("ttc_scale", "gap_scale", "braking_scale")


def _parse_criticality(table: Any, fail: Callable[..., ConfigError]) -> Criticality:
    if not isinstance(table, dict):
        raise fail(
            f"search.criticality = {show_value(table)}: must be a table [search.criticality]",
            "search.criticality",
        )
    names = [f.name for f in dataclasses.fields(Criticality)]
    values = {}
    for name, value in table.items():
        key = f"search.criticality.{name}"
        if name not in names:
            close = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
            hint = f" (did you mean search.criticality.{close[0]}?)" if close else ""
            raise fail(f"{key}: unknown key{hint}; it has {', '.join(names)}", key)
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if name in _CRITICALITY_SCALES:
            if not (number and math.isfinite(value) and value > 0):
                raise fail(f"{key} = {show_value(value)}: must be a number in (0, inf)", key)
        elif not (number and math.isfinite(value) and value >= 0):
            raise fail(f"{key} = {show_value(value)}: must be a number in [0, inf)", key)
        values[name] = float(value)
    return Criticality(**values)
