"""Declared parameters: a dataclass field that carries its allowed range and its documentation.

Configuration layers (the runner's TOML validator) read this metadata, so a range is written once,
next to the default it constrains.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any


@dataclasses.dataclass(frozen=True, slots=True)
class Bounds:
    """Allowed values of one parameter: a numeric interval or a set of choices."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[Any, ...] | None = None
    integer: bool = False
    optional: bool = False  # None is allowed as well (it switches the check off)

    def describe(self) -> str:
        """Human-readable form of the allowed values, for error messages."""
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        left = "(" if self.lo_open else "["
        right = ")" if self.hi_open else "]"
        lo = "-inf" if self.lo is None else _fmt(self.lo)
        hi = "inf" if self.hi is None else _fmt(self.hi)
        kind = "an integer" if self.integer else "a number"
        return f"{kind} in {left}{lo}, {hi}{right}"

    def contains(self, value: Any) -> bool:
        """Whether ``value`` is allowed (type included)."""
        if self.choices is not None:
            return any(value == c and type(value) is type(c) for c in self.choices)
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        if self.integer and not isinstance(value, int):
            return False
        if not math.isfinite(value):
            return False
        if self.lo is not None and (value < self.lo or (self.lo_open and value == self.lo)):
            return False
        return not (
            self.hi is not None and (value > self.hi or (self.hi_open and value == self.hi))
        )


def _fmt(x: float) -> str:
    # whole numbers in full (2**31 - 1, not 2.14748e+09), others in their shortest form
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def param(default: Any, doc: str, **bounds: Any) -> Any:
    """A dataclass field with a default, a one-line documentation and its :class:`Bounds`."""
    return dataclasses.field(default=default, metadata={"doc": doc, "bounds": Bounds(**bounds)})


def bounds_of(cls: type, name: str) -> Bounds:
    """The declared bounds of field ``name`` of dataclass ``cls``."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f.metadata.get("bounds", Bounds())
    raise KeyError(name)


def validate(obj: Any, prefix: str = "") -> None:
    """Raise ``ValueError`` naming the first field of ``obj`` outside its bounds."""
    for f in dataclasses.fields(obj):
        b = f.metadata.get("bounds")
        if b is None:
            continue
        value = getattr(obj, f.name)
        if value is None and (f.default is None or b.optional):
            continue
        if not b.contains(value):
            raise ValueError(f"{prefix}{f.name} = {value!r}: must be {b.describe()}")
