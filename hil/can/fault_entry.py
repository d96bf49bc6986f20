"""The one parser of a ``faults:`` entry's common part: window, unknown keys, parameter values.

A scenario's single ``faults:`` list holds bus faults (``can.*`` targets,
:mod:`hil.can.bus_faults_schedule`) and sensor/actuator faults (:mod:`hil.io.faults_spec`). Both
catalogues describe their kinds as a table ``parameter -> (default, check)`` and hand an entry to
:func:`parse_entry`, which checks what every entry has in common, in one order and with one set of
messages (the tests assert them exactly):

- a key that is neither common (``at_s``, ``until_s``, ``target``, ``kind``) nor a parameter of the
  kind: ``faults[3]: key 'copies' = 2: expected one of the keys at_s, until_s, target, kind,
  probability for kind drop``;
- ``at_s`` (a number of seconds >= 0, required), ``until_s`` (optional, > ``at_s``);
- each parameter through its check (:data:`CHECKS`), or its default, or ``faults[i]: missing key
  'k' (required by kind K)``.

It lives in ``hil.can`` because ``hil.io`` may import ``hil.can`` and not the other way round.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, Final

from hil.errors import ConfigError

__all__ = ["CHECKS", "COMMON_KEYS", "REQUIRED", "Check", "is_number", "parse_entry", "parse_value"]

#: the keys of every entry
COMMON_KEYS: Final = ("at_s", "until_s", "target", "kind")

#: the default of a parameter that must be given
REQUIRED: Final = object()


def is_number(value: Any) -> bool:
    """True for a finite int or float (not a bool)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _int_in(lo: int, hi: int) -> Callable[[Any], tuple[bool, Any, str]]:
    def check(v: Any) -> tuple[bool, Any, str]:
        ok = isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi
        return ok, v, f"an integer in {lo}..{hi}"

    return check


def _float_if(test: Callable[[float], bool], expected: str) -> Callable[[Any], tuple[bool, Any, str]]:
    def check(v: Any) -> tuple[bool, Any, str]:
        ok = is_number(v) and test(float(v))
        return ok, float(v) if ok else v, expected

    return check


def _bytes_mask(v: Any) -> tuple[bool, Any, str]:
    ok = (isinstance(v, list | tuple) and 1 <= len(v) <= 64
          and all(isinstance(b, int) and not isinstance(b, bool) and 0 <= b <= 255 for b in v))
    return ok, bytes(v) if ok else v, "a list of 1..64 byte values (0..255) to xor into the data"


#: a check: value -> (valid, the value as stored, what was expected)
Check = Callable[[Any], tuple[bool, Any, str]]

#: every check a parameter of either catalogue uses, by name
CHECKS: Final[dict[str, Check]] = {
    "num": _float_if(lambda v: True, "a finite number"),
    "volt": _float_if(lambda v: v >= 0.0, "a voltage >= 0"),
    "pos": _float_if(lambda v: v > 0.0, "a number > 0"),
    "pos_s": _float_if(lambda v: v > 0.0, "a number of seconds > 0"),
    "nonneg": _float_if(lambda v: v >= 0.0, "a number >= 0"),
    "prob": _float_if(lambda v: 0.0 <= v <= 1.0, "a number in 0..1"),
    "duty": _float_if(lambda v: 0.0 < v < 1.0, "a number in (0, 1)"),
    "pct": _float_if(lambda v: 0.0 <= v <= 100.0, "a percentage in 0..100"),
    "flow": _float_if(lambda v: v > -1.0, "a fraction > -1 (-1 would be no flow)"),
    "bool": lambda v: (isinstance(v, bool), v, "true or false"),
    "nonzero": lambda v: (isinstance(v, int) and not isinstance(v, bool) and v != 0, v,
                          "a nonzero integer"),
    "mask": _bytes_mask,
    "pull": lambda v: (v in ("up", "down"), v, "up or down"),
    "int1_100": _int_in(1, 100),
    "int0_8": _int_in(0, 8),
    "int1_64": _int_in(1, 64),
    "int1_1000": _int_in(1, 1000),
}


def parse_value(i: int, key: str, value: Any, check: str | Check) -> Any:
    """One parameter through its check.

    :param i: the entry's index in the ``faults`` list.
    :param check: a name of :data:`CHECKS` or a check function.
    :raises ConfigError: ``faults[i]: key 'k' = v: expected ...``.
    """
    fn = CHECKS[check] if isinstance(check, str) else check
    ok, stored, expected = fn(value)
    if not ok:
        raise ConfigError(f"faults[{i}]: key {key!r} = {value!r}: expected {expected}")
    return stored


def parse_entry(
    i: int,
    entry: Mapping[str, Any],
    kind: str,
    params: Mapping[str, tuple[Any, str | Check]],
    *,
    kind_note: str = "",
) -> tuple[float, float | None, dict[str, Any]]:
    """The common part of one ``faults`` entry whose target and kind the caller has checked.

    :param i: the entry's index in the ``faults`` list (every message names it).
    :param entry: the entry.
    :param kind: its kind (for messages).
    :param params: the kind's parameters: name -> (default or :data:`REQUIRED`, check).
    :param kind_note: text after ``for kind K`` in the unknown-key message (e.g. `` (inner gain)``).
    :returns: ``(at_s, until_s, values)``; ``values`` holds the parameters the entry gives.
    :raises ConfigError: an unknown key, a bad or missing ``at_s``, a bad ``until_s``, a bad or
        missing parameter.
    """
    for key in entry:
        if key not in COMMON_KEYS and key not in params:
            allowed = ", ".join([*COMMON_KEYS, *params])
            raise ConfigError(f"faults[{i}]: key {key!r} = {entry[key]!r}: expected one of the "
                              f"keys {allowed} for kind {kind}{kind_note}")
    if "at_s" not in entry:
        raise ConfigError(f"faults[{i}]: missing key 'at_s'")
    at_s = entry["at_s"]
    if not is_number(at_s) or at_s < 0:
        raise ConfigError(f"faults[{i}]: key 'at_s' = {at_s!r}: expected a number of seconds >= 0")
    until_s = entry.get("until_s")
    if until_s is not None and (not is_number(until_s) or not until_s > at_s):
        raise ConfigError(f"faults[{i}]: key 'until_s' = {until_s!r}: expected a number of "
                          f"seconds > at_s = {at_s!r}")
    values: dict[str, Any] = {}
    for key, (default, check) in params.items():
        if key in entry:
            values[key] = parse_value(i, key, entry[key], check)
        elif default is REQUIRED:
            raise ConfigError(f"faults[{i}]: missing key {key!r} (required by kind {kind})")
    return float(at_s), None if until_s is None else float(until_s), values
