"""Declarative field types for the configuration schema, and the one validator that applies them.

A schema is a nested ``dict`` whose leaves are field objects (``Num``, ``Int``, ``Flag``,
``Choice``, ``Text``, ``NumList``, ``Table1D``, ``Table2D``). ``validate_tree`` walks a loaded YAML
tree against it and raises :class:`hil.errors.ConfigError` whose message names the file, the key
path, the value and what was expected. Unknown keys are errors; so are missing ones.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from hil.errors import ConfigError

#: where each key path came from (file name, or "--set"), for error messages
Origins = Mapping[str, str]


class _Origin(str):
    """The origin of a table, which can also tell the origin of each of its keys."""

    origins: Mapping[str, str]

    def __new__(cls, text: str, origins: Mapping[str, str]) -> _Origin:
        obj = super().__new__(cls, text)
        obj.origins = origins
        return obj


def _sub(origin: str, path: str) -> str:
    """Where the key at ``path`` inside a table came from (an overlay may replace one key only)."""
    if isinstance(origin, _Origin):
        base = path.split("[", 1)[0]
        return str(origin.origins.get(base, str(origin)))
    return origin


def _fmt(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def config_error(origin: str, path: str, expected: str, value: Any) -> ConfigError:
    """Build the standard error: ``<origin>: <key.path>: expected <what>, got <value>``."""
    return ConfigError(f"{_sub(origin, path)}: {path}: expected {expected}, got {_fmt(value)}")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


@dataclass(frozen=True)
class Num:
    """A finite real number with optional bounds (inclusive unless ``*_open``) and a unit."""

    lo: float | None = None
    hi: float | None = None
    unit: str = ""
    lo_open: bool = False
    hi_open: bool = False

    def describe(self) -> str:
        parts = []
        if self.lo is not None:
            parts.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        if self.hi is not None:
            parts.append(f"{'<' if self.hi_open else '<='} {self.hi:g}")
        unit = f" {self.unit}" if self.unit else ""
        return "a number" + (" " + " and ".join(parts) if parts else "") + unit

    def check_scalar(self, value: Any) -> bool:
        if not _is_number(value) or not math.isfinite(float(value)):
            return False
        v = float(value)
        if self.lo is not None and (v <= self.lo if self.lo_open else v < self.lo):
            return False
        return not (self.hi is not None and (v >= self.hi if self.hi_open else v > self.hi))

    def validate(self, value: Any, path: str, origin: str) -> float:
        if not self.check_scalar(value):
            raise config_error(origin, path, self.describe(), value)
        return float(value)


@dataclass(frozen=True)
class Int:
    """A whole number with optional inclusive bounds."""

    lo: int | None = None
    hi: int | None = None
    unit: str = ""

    def describe(self) -> str:
        rng = ""
        if self.lo is not None and self.hi is not None:
            rng = f" in [{self.lo}, {self.hi}]"
        elif self.lo is not None:
            rng = f" >= {self.lo}"
        elif self.hi is not None:
            rng = f" <= {self.hi}"
        return f"a whole number{rng}" + (f" {self.unit}" if self.unit else "")

    def validate(self, value: Any, path: str, origin: str) -> int:
        ok = isinstance(value, int) and not isinstance(value, bool)
        ok = ok and (self.lo is None or value >= self.lo) and (self.hi is None or value <= self.hi)
        if not ok:
            raise config_error(origin, path, self.describe(), value)
        return int(value)


@dataclass(frozen=True)
class Flag:
    """true or false."""

    def validate(self, value: Any, path: str, origin: str) -> bool:
        if not isinstance(value, bool):
            raise config_error(origin, path, "true or false", value)
        return value


@dataclass(frozen=True)
class Choice:
    """One of a fixed set of strings."""

    options: tuple[str, ...]

    def validate(self, value: Any, path: str, origin: str) -> str:
        if value not in self.options:
            raise config_error(origin, path, "one of " + ", ".join(self.options), value)
        return str(value)


@dataclass(frozen=True)
class Text:
    """Free text (names, descriptions)."""

    def validate(self, value: Any, path: str, origin: str) -> str:
        if not isinstance(value, str):
            raise config_error(origin, path, "a string", value)
        return value


def _number_list(value: Any, path: str, origin: str, what: str, min_len: int) -> list[float]:
    if not isinstance(value, list) or len(value) < min_len:
        raise config_error(origin, path, f"a list of at least {min_len} numbers ({what})", value)
    for i, item in enumerate(value):
        if not _is_number(item) or not math.isfinite(float(item)):
            raise config_error(origin, f"{path}[{i}]", f"a finite number ({what})", item)
    return [float(v) for v in value]


def _check_increasing(values: list[float], path: str, origin: str) -> None:
    for i in range(1, len(values)):
        if not values[i] > values[i - 1]:
            raise config_error(
                origin,
                f"{path}[{i}]",
                f"strictly increasing breakpoints (> {values[i - 1]:g} at index {i - 1})",
                values[i],
            )


def _check_range(values: list[float], rng: Num | None, path: str, origin: str) -> None:
    if rng is None:
        return
    for i, v in enumerate(values):
        if not rng.check_scalar(v):
            raise config_error(origin, f"{path}[{i}]", rng.describe(), v)


@dataclass(frozen=True)
class NumList:
    """A list of numbers, optionally strictly increasing and bounded element-wise."""

    item: Num | None = None
    min_len: int = 1
    increasing: bool = False

    def validate(self, value: Any, path: str, origin: str) -> list[float]:
        values = _number_list(value, path, origin, self.item.unit if self.item else "", self.min_len)
        if self.increasing:
            _check_increasing(values, path, origin)
        _check_range(values, self.item, path, origin)
        return values


@dataclass(frozen=True)
class Table1D:
    """A 1-D lookup table: a mapping with breakpoint key ``x`` and value key ``y`` of equal length."""

    x: str
    y: str
    x_range: Num | None = None
    y_range: Num | None = None

    def validate(self, value: Any, path: str, origin: str) -> dict[str, list[float]]:
        expected_keys = {self.x, self.y}
        if not isinstance(value, dict) or set(value) != expected_keys:
            raise config_error(origin, path, f"a table with keys {self.x}, {self.y}", value)
        xs = _number_list(value[self.x], f"{path}.{self.x}", origin, "breakpoints", 2)
        ys = _number_list(value[self.y], f"{path}.{self.y}", origin, "values", 2)
        _check_increasing(xs, f"{path}.{self.x}", origin)
        if len(xs) != len(ys):
            raise config_error(
                origin, f"{path}.{self.y}", f"{len(xs)} values (one per {self.x} breakpoint)",
                f"{len(ys)} values",
            )
        _check_range(xs, self.x_range, f"{path}.{self.x}", origin)
        _check_range(ys, self.y_range, f"{path}.{self.y}", origin)
        return {self.x: xs, self.y: ys}


@dataclass(frozen=True)
class Table2D:
    """A 2-D lookup table: breakpoints ``x`` (rows) and ``y`` (columns), ``values`` of len(x) rows."""

    x: str
    y: str
    x_range: Num | None = None
    y_range: Num | None = None
    z_range: Num | None = None

    def validate(self, value: Any, path: str, origin: str) -> dict[str, Any]:
        expected_keys = {self.x, self.y, "values"}
        if not isinstance(value, dict) or set(value) != expected_keys:
            raise config_error(
                origin, path, f"a table with keys {self.x}, {self.y}, values", value
            )
        xs = _number_list(value[self.x], f"{path}.{self.x}", origin, "breakpoints", 2)
        ys = _number_list(value[self.y], f"{path}.{self.y}", origin, "breakpoints", 2)
        _check_increasing(xs, f"{path}.{self.x}", origin)
        _check_increasing(ys, f"{path}.{self.y}", origin)
        _check_range(xs, self.x_range, f"{path}.{self.x}", origin)
        _check_range(ys, self.y_range, f"{path}.{self.y}", origin)
        rows = value["values"]
        if not isinstance(rows, list) or len(rows) != len(xs):
            n_rows = len(rows) if isinstance(rows, list) else rows
            raise config_error(
                origin, f"{path}.values", f"{len(xs)} rows (one per {self.x} breakpoint)", n_rows
            )
        out_rows = []
        for i, row in enumerate(rows):
            rpath = f"{path}.values[{i}]"
            vals = _number_list(row, rpath, origin, "values", 1)
            if len(vals) != len(ys):
                raise config_error(
                    origin, rpath, f"{len(ys)} values (one per {self.y} breakpoint)",
                    f"{len(vals)} values",
                )
            _check_range(vals, self.z_range, rpath, origin)
            out_rows.append(vals)
        return {self.x: xs, self.y: ys, "values": out_rows}


@dataclass(frozen=True)
class Custom:
    """A field validated by a function ``(value, path, origin) -> validated value``."""

    func: Callable[[Any, str, str], Any]

    def validate(self, value: Any, path: str, origin: str) -> Any:
        return self.func(value, path, origin)


Field = Num | Int | Flag | Choice | Text | NumList | Table1D | Table2D | Custom


def validate_tree(
    tree: Any, schema: Mapping[str, Any], origins: Origins, default_origin: str, prefix: str = ""
) -> dict[str, Any]:
    """Validate ``tree`` against ``schema``; return a new tree of validated values.

    :raises ConfigError: on a missing key, an unknown key or a bad value; the message names the
        file the key came from (``origins``), the key path, the value and what was expected.
    """
    where = origins.get(prefix.rstrip("."), default_origin) if prefix else default_origin
    if not isinstance(tree, dict):
        raise config_error(where, prefix.rstrip(".") or "<top level>", "a mapping of keys", tree)
    out: dict[str, Any] = {}
    for key in tree:
        if key not in schema:
            path = prefix + str(key)
            known = ", ".join(sorted(schema))
            raise ConfigError(
                f"{origins.get(path, where)}: {path}: unknown key (known keys here: {known})"
            )
    for key, spec in schema.items():
        path = prefix + key
        if key not in tree:
            raise ConfigError(f"{where}: {path}: missing key ({_describe(spec)})")
        origin = origins.get(path, where)
        if isinstance(spec, dict):
            out[key] = validate_tree(tree[key], spec, origins, origin, path + ".")
        else:
            out[key] = spec.validate(tree[key], path, _Origin(origin, origins))
    return out


def _describe(spec: Any) -> str:
    if isinstance(spec, dict):
        return "a section with keys " + ", ".join(spec)
    describe = getattr(spec, "describe", None)
    if callable(describe):
        return str(describe())
    return type(spec).__name__
