"""The scenario file (TOML): read once with :mod:`tomllib`, validated into frozen typed objects.

Every key is a dataclass field declared with :func:`lcplanner.fields.param`, so its default, its
allowed range and its documentation are written once, side by side (the tables:
:mod:`runner.schema`, re-exported here). The ``[planner]`` table is
:class:`lcplanner.params.PlannerParams` itself; the validator here is generic over the fields'
metadata and type hints, so a parameter added there is a valid scenario key at once.

Values are checked by type as well as range: an integer is accepted where a float is expected (and
stored as a float, so ``ego.speed = 30`` and ``ego.speed = 30.0`` give equal scenarios), booleans
and strings are never numbers, and a field that may be ``None`` (a comfort limit switched off)
accepts the string ``"none"``, since TOML has no null.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import re
import tomllib
import types
import typing
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import lcplanner.params
from lcplanner.fields import Bounds
from runner.schema import (  # the tables, re-exported: runner.config is where users find them
    DRIVERS,
    REFERENCE_DRIVERS,
    CutInSection,
    CutOutSection,
    EgoSection,
    LeadSection,
    PairError,
    ScenarioSection,
    TargetSection,
    TrafficSection,
)

if TYPE_CHECKING:
    from lcplanner.params import PlannerParams

__all__ = [
    "DRIVERS",
    "REFERENCE_DRIVERS",
    "ConfigError",
    "CutInSection",
    "CutOutSection",
    "EgoSection",
    "KeySpec",
    "LeadSection",
    "Scenario",
    "ScenarioSection",
    "TargetSection",
    "TrafficSection",
    "check_input_file",
    "key_spec",
    "load_scenario",
    "parse_override",
    "read_toml",
    "scenario_keys",
]


class ConfigError(ValueError):
    """Bad scenario or sweep input. ``str()`` is one line: ``source: key = value: allowed range``.

    Parameters
    ----------
    message
        The message without the source, e.g. ``"ego.speed = -3.0: must be a number in (0, 70]"``.
    source
        Where the input came from (a file name, ``"--set"``), or ``None``.
    key
        The dotted key concerned, if one is.
    """

    def __init__(self, message: str, source: str | None = None, key: str | None = None) -> None:
        self.message = " ".join(message.split())
        self.source = source
        self.key = key
        super().__init__(str(self))

    def __str__(self) -> str:
        return f"{self.source}: {self.message}" if self.source else self.message

    def with_source(self, source: str | None) -> ConfigError:
        """The same error attributed to ``source`` (kept if it already has one)."""
        if self.source is not None or source is None:
            return self
        return ConfigError(self.message, source, self.key)


def _planner_class() -> type:
    # Looked up at call time: lcplanner.params is written in parallel, and tests substitute it.
    try:
        return lcplanner.params.PlannerParams
    except AttributeError:
        raise ImportError("lcplanner.params.PlannerParams is not defined yet") from None


def _default_planner() -> PlannerParams:
    return _planner_class()()


@dataclasses.dataclass(frozen=True, slots=True)
class Scenario:
    """One concrete scenario: the validated contents of a scenario file.

    Build it with :func:`load_scenario`; derive variants with :meth:`with_values`.
    """

    scenario: ScenarioSection = dataclasses.field(default_factory=ScenarioSection)
    ego: EgoSection = dataclasses.field(default_factory=EgoSection)
    lead: LeadSection = dataclasses.field(default_factory=LeadSection)
    target: TargetSection = dataclasses.field(default_factory=TargetSection)
    traffic: TrafficSection = dataclasses.field(default_factory=TrafficSection)
    cut_in: CutInSection = dataclasses.field(default_factory=CutInSection)
    cut_out: CutOutSection = dataclasses.field(default_factory=CutOutSection)
    planner: PlannerParams = dataclasses.field(default_factory=_default_planner)

    def get(self, key: str) -> Any:
        """The value of a dotted key, e.g. ``get("ego.speed")``."""
        spec = key_spec(key)
        obj: Any = self
        for part in spec.path:
            obj = getattr(obj, part)
        return obj

    def to_dict(self) -> dict[str, Any]:
        """Nested ``{table: {key: value}}`` like the file; ``None`` where a value is absent."""
        return _as_dict(self)

    def with_values(self, values: Mapping[str, Any]) -> Scenario:
        """A copy with some dotted keys replaced, validated like a file.

        Parameters
        ----------
        values
            ``{"ego.speed": 30.0, ...}``; ``None`` (or ``"none"``) clears an optional key.

        Raises
        ------
        ConfigError
            An unknown key or a value outside its range (the error has no source).
        """
        data = self.to_dict()
        for key, value in values.items():
            _set_dotted(data, key, value, None)
        return _build(data, None, frozenset())


@dataclasses.dataclass(frozen=True, slots=True)
class KeySpec:
    """What a dotted scenario key accepts."""

    key: str
    path: tuple[str, ...]
    default: Any
    bounds: Bounds
    kind: type | None  # float, int, str, bool; None when the hint is something else
    optional: bool  # None is allowed (written "none")
    doc: str

    def describe(self) -> str:
        """The allowed values, as in error messages: ``a number in (0, 70]``."""
        return _expectation(self)

    def check(self, value: Any) -> Any:
        """The value as stored (an int made a float where a float is expected); else ConfigError."""
        return _check_value(self, value)


def _root_tables() -> dict[str, type]:
    return {
        f.name: (_planner_class() if f.name == "planner" else cast(type, f.default_factory))
        for f in dataclasses.fields(Scenario)
    }


@functools.cache
def _hints(cls: type) -> Mapping[str, Any]:
    """The resolved type hint of each dataclass field of ``cls``, in declaration order."""
    hints = typing.get_type_hints(cls)
    return types.MappingProxyType({f.name: hints[f.name] for f in dataclasses.fields(cls)})


def _walk(cls: type, prefix: tuple[str, ...]) -> Iterator[KeySpec]:
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            yield from _walk(hint, (*prefix, f.name))
            continue
        kind, optional = _kind(hint)
        path = (*prefix, f.name)
        default = f.default if f.default is not dataclasses.MISSING else None
        yield KeySpec(
            key=".".join(path),
            path=path,
            default=default,
            bounds=f.metadata.get("bounds", Bounds()),
            kind=kind,
            optional=optional,
            doc=f.metadata.get("doc", ""),
        )


def _all_specs() -> Mapping[str, KeySpec]:
    return _specs_for(_planner_class())


@functools.cache
def _specs_for(planner_class: type) -> Mapping[str, KeySpec]:
    specs: dict[str, KeySpec] = {}
    for table, cls in _root_tables().items():
        for spec in _walk(cls, (table,)):
            specs[spec.key] = spec
    return types.MappingProxyType(specs)


def scenario_keys() -> list[str]:
    """Every dotted key of a scenario file, in file order (``scenario.seed`` ... ``planner.*``)."""
    return list(_all_specs())


def key_spec(key: str) -> KeySpec:
    """The declaration of a dotted key; ConfigError (with a suggestion) if there is no such key."""
    specs = _all_specs()
    try:
        return specs[key]
    except KeyError:
        if key in _root_tables():
            example = next(k for k in specs if k.startswith(key + "."))
            raise ConfigError(f"{key}: a table, not a key (e.g. {example})", key=key) from None
        raise ConfigError(f"{key}: unknown key{_suggest(key, specs)}", key=key) from None


def _suggest(name: str, candidates: typing.Iterable[str]) -> str:
    """`` (did you mean X?)`` for the closest candidate, compared by the last dotted part first.

    Comparing whole dotted keys would let a shared table prefix make unrelated names look close.
    """
    candidates = list(candidates)
    last = {c: c.rsplit(".", 1)[-1] for c in candidates}
    table, _, part = name.rpartition(".")
    same_table = [c for c in candidates if c.rpartition(".")[0] == table] if table else []
    for pool, cutoff in ((same_table, 0.6), (candidates, 0.75)):
        names = [last[c] for c in pool]
        close = difflib.get_close_matches(part, names, n=1, cutoff=cutoff)
        if close:
            return f" (did you mean {pool[names.index(close[0])]}?)"
    close = difflib.get_close_matches(name, candidates, n=1, cutoff=0.75)
    return f" (did you mean {close[0]}?)" if close else ""


def _kind(hint: Any) -> tuple[type | None, bool]:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        rest = [a for a in args if a is not type(None)]
        optional = len(rest) < len(args)
        kind = rest[0] if len(rest) == 1 and isinstance(rest[0], type) else None
        return kind, optional
    return (hint if isinstance(hint, type) else None), False


def _fmt_num(x: float, integer: bool) -> str:
    if integer and float(x).is_integer():
        return str(int(x))
    return f"{x:g}"


def _expectation(spec: KeySpec) -> str:
    b = spec.bounds
    if b.choices is not None:
        shown = [show_value(c) for c in b.choices]
        text = " or ".join(shown) if len(shown) == 2 else "one of " + ", ".join(shown)
    elif spec.kind is bool:
        text = "true or false"
    elif spec.kind is str:
        text = "a string"
    else:
        integer = b.integer or spec.kind is int
        # Bounds.describe() prints with %g, which turns 2**31 - 1 into 2.14748e+09.
        left, right = ("(" if b.lo_open else "["), (")" if b.hi_open else "]")
        lo = "-inf" if b.lo is None else _fmt_num(b.lo, integer)
        hi = "inf" if b.hi is None else _fmt_num(b.hi, integer)
        text = f"{'an integer' if integer else 'a number'} in {left}{lo}, {hi}{right}"
    return text + ' or "none"' if spec.optional else text


def show_value(value: Any) -> str:
    """A value as it is written in TOML, for error messages (a table as ``(a table)``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, dict):
        return "(a table)"
    return repr(value)


def _check_value(spec: KeySpec, value: Any) -> Any:
    if spec.optional and (value is None or (isinstance(value, str) and value.lower() == "none")):
        return None
    b, kind, given = spec.bounds, spec.kind, value
    is_number = isinstance(value, int | float) and not isinstance(value, bool)
    if kind is float and is_number:
        value = float(value)
    if kind is bool:
        ok = isinstance(value, bool)
    elif kind is str:
        ok = isinstance(value, str)
    elif kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif kind is float:
        ok = isinstance(value, float)
    else:
        ok = True
    if ok and (b.choices is not None or kind not in (bool, str)):
        ok = b.contains(value)
    if not ok:
        raise ConfigError(
            f"{spec.key} = {show_value(given)}: must be {_expectation(spec)}", key=spec.key
        )
    return value


def _set_dotted(data: dict[str, Any], key: str, value: Any, source: str | None) -> None:
    try:
        spec = key_spec(key)
    except ConfigError as e:
        raise e.with_source(source) from None
    node = data
    for part in spec.path[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            return  # the file's own error (a value where a table belongs) is reported by _build
    node[spec.path[-1]] = value


def _build(data: Mapping[str, Any], source: str | None, override_keys: frozenset[str]) -> Scenario:
    """Validate a nested mapping into a Scenario. Errors about ``override_keys`` say ``--set``."""

    def fail(message: str, key: str | None) -> ConfigError:
        origin = "--set" if key in override_keys else source
        return ConfigError(message, origin, key)

    specs = _all_specs()
    tables = _root_tables()
    sections: dict[str, Any] = {}
    for name, table in data.items():
        if name not in tables:
            if not isinstance(table, Mapping):  # a key above every table
                owners = [k for k in specs if k.rsplit(".", 1)[-1] == name]
                if name in specs:
                    table_name, _, last = name.rpartition(".")
                    hint = f" (write {last} = ... under [{table_name}])"
                else:
                    hint = f" (did you mean {owners[0]}?)" if len(owners) == 1 else ""
                raise fail(
                    f"{name}: unknown key at top level; keys belong in a table: "
                    f"{', '.join(f'[{t}]' for t in tables)}{hint}",
                    name,
                )
            if name in specs or "." in name:
                raise fail(f"{name}: unknown key{_suggest(name, specs)}", name)
            hint = _suggest(f"[{name}]", [f"[{t}]" for t in tables])
            raise fail(f"[{name}]: unknown table{hint}", name)
        if not isinstance(table, Mapping):
            raise fail(f"{name} = {show_value(table)}: must be a table [{name}]", name)
    for name, cls in tables.items():
        try:
            sections[name] = _build_table(cls, data.get(name, {}), (name,), specs, fail)
        except PairError as e:
            raise fail(e.text, f"{e.table}.{e.given}") from None
    sc = Scenario(**sections)
    _check_actors(sc, fail)
    _check_road(sc, fail)
    return sc


def _check_actors(sc: Scenario, fail: typing.Callable[[str, str | None], ConfigError]) -> None:
    """The scripted actors must be placeable: no two bodies in one lane overlap at the start (a
    cut-in vehicle inside B, a cut-out's B moving onto a target-lane vehicle), and a cut-in
    comes from a lane other than the ego's."""
    from runner.road import VEHICLE_LENGTH

    ci, co = sc.cut_in, sc.cut_out
    own, other = sc.ego.lane, 1 - sc.ego.lane
    if ci.lane is not None and ci.lane == own:
        raise fail(
            f"cut_in.lane = {ci.lane}: must be {other}, the lane beside the ego (ego.lane = "
            f"{own}); a vehicle ahead in the ego's own lane that leaves it is [cut_out]",
            "cut_in.lane",
        )
    # (name, key of its gap, lane at the start, lane it moves into or None, rear, front) with
    # x measured from the ego's front bumper
    length = VEHICLE_LENGTH
    b_rear = sc.lead.gap
    bodies = [("B", "lead.gap", own, other if co.present else None, b_rear, b_rear + length)]
    t = sc.target
    if t.lead_gap is not None:
        bodies.append(("the target-lane lead", "target.lead_gap", other, None, t.lead_gap,
                       t.lead_gap + length))  # fmt: skip
    if t.lag_gap is not None:
        rear = -length - t.lag_gap - length
        bodies.append(("the target-lane lag", "target.lag_gap", other, None, rear, rear + length))
    if ci.gap is not None:
        bodies.append(("the cut-in vehicle", "cut_in.gap", other, own, ci.gap, ci.gap + length))
    if co.obstacle_gap is not None:
        rear = b_rear + length + co.obstacle_gap
        bodies.append(("the obstacle", "cut_out.obstacle_gap", own, None, rear, rear + length))
    for i, (name, key, lane, into, rear, front) in enumerate(bodies):
        for name2, key2, lane2, into2, rear2, front2 in bodies[:i]:
            # rears and fronts [m] from the ego's front bumper
            shared = {lane, into} & {lane2, into2} - {None}
            if shared and rear < front2 and rear2 < front:
                raise fail(
                    f"{key}: {name} overlaps {name2} ({key2}) along the road at the start, in a "
                    "lane both drive in: their bodies must not overlap",
                    key,
                )


def _check_road(sc: Scenario, fail: typing.Callable[[str, str | None], ConfigError]) -> None:
    """A run must never leave the finite road: ``scenario.duration`` is bounded by the rest."""
    from runner.road import longest_duration

    longest, why = longest_duration(sc)
    duration = sc.scenario.duration
    if duration > longest:
        raise fail(
            f"scenario.duration = {show_value(duration)}: must be a number in (0, "
            f"{math.floor(longest * 10.0) / 10.0:g}] for this scenario, so that {why}",
            "scenario.duration",
        )


def _build_table(
    cls: type,
    table: Mapping[str, Any],
    prefix: tuple[str, ...],
    specs: Mapping[str, KeySpec],
    fail: typing.Callable[[str, str | None], ConfigError],
) -> Any:
    hints = _hints(cls)
    kwargs: dict[str, Any] = {}
    for name, value in table.items():
        key = ".".join((*prefix, name))
        if name not in hints:
            raise fail(f"{key}: unknown key{_suggest(key, specs)}", key)
        hint = hints[name]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            if not isinstance(value, Mapping):
                raise fail(f"{key} = {show_value(value)}: must be a table [{key}]", key)
            kwargs[name] = _build_table(hint, value, (*prefix, name), specs, fail)
            continue
        try:
            kwargs[name] = _check_value(specs[key], value)
        except ConfigError as e:
            raise fail(e.message, key) from None
    try:
        return cls(**kwargs)
    except PairError:
        raise
    except (ValueError, TypeError) as e:
        # A cross-field rule of the class itself (e.g. t_min <= t_max).
        message, where = " ".join(str(e).split()), ".".join(prefix)
        first = message.split(" ", 1)[0]
        if first.startswith(where + "."):
            raise fail(message, first) from None
        raise fail(f"[{where}]: {message}", where) from None


def _as_dict(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _as_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    return obj


_TOML_POSITION = re.compile(r"\s*\(at line (\d+), column (\d+)\)$")


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file; every failure is a one-line ConfigError naming the file (and line)."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("no such file", str(path)) from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"not UTF-8 text ({e.reason})", str(path)) from None
    except OSError as e:
        raise ConfigError(e.strerror or str(e), str(path)) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        message = str(e)
        m = _TOML_POSITION.search(message)
        if m:
            where = f"line {m[1]}, column {m[2]}"
            message = message[: m.start()]
        else:
            where = "end of file"
        raise ConfigError(f"invalid TOML at {where}: {message}", str(path)) from None


def check_input_file(path: Path, what: str, key: str) -> None:
    """An input file must be a file: a one-line ConfigError for a missing one (``no such
    scenario file``) and for a folder (``is a folder, not a scenario file``), ``what`` naming it."""
    if path.is_dir():
        raise ConfigError(f"{path}: is a folder, not a {what}", key=key)
    if not path.is_file():
        raise ConfigError(f"{path}: no such {what}", key=key)


def parse_override(text: str) -> tuple[str, Any]:
    """Split ``KEY=VALUE`` (as given to ``--set``) into the key and a TOML-parsed value.

    The value is read as a TOML value (``1`` an int, ``2.5`` a float, ``true`` a bool, ``"x"`` a
    string); anything that is not a TOML value is taken as a bare string, so ``mode=optimal`` works.
    """
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key:
        raise ConfigError(f"{text!r}: expected KEY=VALUE, e.g. ego.speed=30", "--set")
    value: Any = raw
    if raw.lower() in ("true", "false"):  # like "none", in any case (Python's True too)
        return key, raw.lower() == "true"
    if "\n" not in raw and "\r" not in raw:
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
    return key, value


def load_scenario(path: Path | None, overrides: Sequence[str] = ()) -> Scenario:
    """Read, override and validate a scenario.

    Parameters
    ----------
    path
        A scenario TOML file, or ``None`` for the built-in default scenario.
    overrides
        ``KEY=VALUE`` strings as given to ``--set``, e.g. ``"planner.lon_order=6"``, applied in
        order on top of the file.

    Raises
    ------
    ConfigError
        Unreadable or invalid TOML, an unknown table or key, a value outside its range, or half of a
        ``[target]`` pair; the message is one line naming the file (or ``--set``) and the key.
    """
    source = None if path is None else str(path)
    data: dict[str, Any] = {} if path is None else read_toml(Path(path))
    override_keys = set()
    for text in overrides:
        key, value = parse_override(text)
        _set_dotted(data, key, value, "--set")
        override_keys.add(key)
    return _build(data, source, frozenset(override_keys))
