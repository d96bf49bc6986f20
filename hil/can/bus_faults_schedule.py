"""Bus-fault schedule: the fault kinds, the typed fault record, the YAML list parser and the timeline.

A scenario's ``faults:`` list mixes CAN faults (targets ``can.<FrameName>``) with sensor and
actuator faults. :func:`parse_can_faults` validates and returns the CAN ones as :class:`BusFault`
records and hands every other entry back untouched, with its index, for the sensor/actuator
fault parser. Every error names the entry index, the key, the value and what was expected (the common part of
an entry is checked by :func:`hil.can.fault_entry.parse_entry`, the one parser both catalogues
use)::

    faults[2]: key 'probability' = 1.5: expected a number in 0..1

Windows: a fault is active for ``at_s <= t < until_s`` (``at_s`` inclusive, ``until_s``
exclusive; no ``until_s`` means until the end of the run). :class:`FaultTimeline` turns the
windows into ``fault_started`` / ``fault_ended`` events stamped with the scheduled times, in
time order (at equal times: ends before starts, then by entry index).
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from hil.can.fault_entry import REQUIRED, parse_entry
from hil.errors import ConfigError


class FaultKind(enum.StrEnum):
    """The bus-fault kinds (see docs/e2e.md for what the receiving ECU sees)."""

    STOP = "stop"
    DROP = "drop"
    DELAY = "delay"
    JITTER = "jitter"
    DUPLICATE = "duplicate"
    WRONG_DLC = "wrong_dlc"
    CORRUPT = "corrupt"
    COUNTER_FREEZE = "counter_freeze"
    COUNTER_JUMP = "counter_jump"
    COUNTER_REPEAT = "counter_repeat"
    WRONG_CRC = "wrong_crc"
    BURST = "burst"
    ERROR_FRAME = "error_frame"


COUNTER_KINDS = (FaultKind.COUNTER_FREEZE, FaultKind.COUNTER_JUMP, FaultKind.COUNTER_REPEAT)
TARGET_PREFIX = "can."

# Parameters per kind: name -> (default or REQUIRED, check of hil.can.fault_entry.CHECKS).
_PARAMS: dict[FaultKind, dict[str, tuple[Any, str]]] = {
    FaultKind.STOP: {},
    FaultKind.DROP: {"probability": (1.0, "prob")},
    FaultKind.DELAY: {"delay_s": (REQUIRED, "pos_s")},
    FaultKind.JITTER: {"jitter_s": (REQUIRED, "pos_s")},
    FaultKind.DUPLICATE: {"copies": (1, "int1_100")},
    FaultKind.WRONG_DLC: {"dlc": (REQUIRED, "int0_8")},
    FaultKind.CORRUPT: {"bits": (None, "int1_64"), "mask": (None, "mask")},
    FaultKind.COUNTER_FREEZE: {"recompute_crc": (False, "bool")},
    FaultKind.COUNTER_JUMP: {"by": (1, "nonzero"), "recompute_crc": (False, "bool")},
    FaultKind.COUNTER_REPEAT: {"times": (1, "int1_1000"), "recompute_crc": (False, "bool")},
    FaultKind.WRONG_CRC: {"xor": (0xFF, "nonzero")},
    FaultKind.BURST: {"n": (5, "int1_1000"), "random": (False, "bool")},
    FaultKind.ERROR_FRAME: {},
}


@dataclass(frozen=True)
class BusFault:
    """One scheduled CAN fault. Parameters not used by ``kind`` keep their defaults.

    :param index: position of the entry in the scenario's ``faults`` list (for messages).
    :param target: ``can.<FrameName>``.
    :param kind: the fault kind.
    :param at_ns: start of the window (inclusive), ns on the run's clock.
    :param until_ns: end of the window (exclusive), or None for the rest of the run.
    """

    index: int
    target: str
    kind: FaultKind
    at_ns: int
    until_ns: int | None = None
    probability: float = 1.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    copies: int = 1
    dlc: int = 0
    bits: int | None = None
    mask: bytes | None = None
    by: int = 1
    times: int = 1
    recompute_crc: bool = False
    xor: int = 0xFF
    n: int = 5
    random: bool = False

    @property
    def frame(self) -> str:
        """The frame name without the ``can.`` prefix."""
        return self.target.removeprefix(TARGET_PREFIX)

    def active(self, now_ns: int) -> bool:
        """True for ``at_ns <= now_ns < until_ns``."""
        return self.at_ns <= now_ns and (self.until_ns is None or now_ns < self.until_ns)

    def where(self) -> str:
        """``faults[i] (kind on target)`` for messages."""
        return f"faults[{self.index}] ({self.kind.value} on {self.target})"


def _parse_one(i: int, entry: Mapping[str, Any]) -> BusFault:
    kind_raw = entry.get("kind")
    if kind_raw is None:
        raise ConfigError(f"faults[{i}]: missing key 'kind'")
    try:
        kind = FaultKind(kind_raw)
    except ValueError:
        raise ConfigError(
            f"faults[{i}]: key 'kind' = {kind_raw!r}: expected one of {', '.join(k.value for k in FaultKind)}"
        ) from None
    target = entry["target"]
    at_s, until_s, values = parse_entry(i, entry, kind.value, _PARAMS[kind])
    if target == TARGET_PREFIX:
        raise ConfigError(f"faults[{i}]: key 'target' = {target!r}: expected can.<FrameName>")
    if kind is FaultKind.CORRUPT:
        if ("bits" in values) == ("mask" in values):
            raise ConfigError(f"faults[{i}]: kind corrupt takes exactly one of 'bits' or 'mask'")
    return BusFault(
        index=i,
        target=target,
        kind=kind,
        at_ns=round(at_s * 1e9),
        until_ns=None if until_s is None else round(until_s * 1e9),
        **values,
    )


def parse_can_faults(entries: Any) -> tuple[list[BusFault], list[tuple[int, Any]]]:
    """Split a scenario's ``faults`` list into validated CAN faults and everything else.

    :param entries: the YAML list (or None for no faults).
    :returns: ``(can_faults, others)``; ``others`` are ``(index, entry)`` pairs of the entries
        whose ``target`` does not start with ``can.``, returned untouched.
    :raises ConfigError: ``faults[i]: key 'k' = v: expected ...`` for a bad CAN entry.
    """
    if entries is None:
        return [], []
    if not isinstance(entries, Sequence) or isinstance(entries, str | bytes):
        raise ConfigError(f"faults = {entries!r}: expected a list of fault entries")
    faults: list[BusFault] = []
    others: list[tuple[int, Any]] = []
    for i, entry in enumerate(entries):
        target = entry.get("target") if isinstance(entry, Mapping) else None
        if isinstance(target, str) and target.startswith(TARGET_PREFIX):
            faults.append(_parse_one(i, entry))
        else:
            others.append((i, entry))
    return faults, others


@dataclass(frozen=True)
class FaultEvent:
    """A fault window boundary for the log and the report.

    :param t_s: the scheduled time of the boundary (``at_s`` or ``until_s``), seconds.
    :param event: ``"fault_started"`` or ``"fault_ended"``.
    """

    t_s: float
    event: str
    target: str
    kind: str
    index: int


class FaultTimeline:
    """The windows of a set of faults: which are active, and the boundary events in order.

    :param faults: the scheduled faults.
    """

    def __init__(self, faults: Sequence[BusFault]) -> None:
        self.faults = tuple(faults)
        marks: list[tuple[int, int, int, str, BusFault]] = []
        for f in self.faults:
            marks.append((f.at_ns, 1, f.index, "fault_started", f))
            if f.until_ns is not None:
                marks.append((f.until_ns, 0, f.index, "fault_ended", f))
        marks.sort(key=lambda m: m[:3])  # time, ends before starts, entry index
        self._marks = marks
        self._next = 0

    def active(self, now_ns: int) -> list[BusFault]:
        """The faults whose window contains ``now_ns``, in entry order."""
        return [f for f in self.faults if f.active(now_ns)]

    def events(self, now_ns: int) -> list[FaultEvent]:
        """Boundary events with scheduled time <= ``now_ns`` not returned before, in order."""
        out = []
        while self._next < len(self._marks) and self._marks[self._next][0] <= now_ns:
            t_ns, _, index, name, f = self._marks[self._next]
            out.append(FaultEvent(t_ns / 1e9, name, f.target, f.kind.value, index))
            self._next += 1
        return out
