"""The HIL's side of ``ECU_Diag``: the ECU's active DTCs as one 0/1 log column per code.

:class:`DiagReceiver` decodes the map's diagnosis frame (:attr:`hil.can.signal_map.CanMap.diag_frame`)
as the target receives it from the ECU (:class:`hil.io.rx.CommandReceiver` hands it over). It keeps
:attr:`DiagReceiver.row`, one value per code of :data:`hil.can.dtc.DTC_CODES` (NaN until the first
frame: the ECU has not said; then 1.0 for each code the frame carries, 0.0 for the rest), the
MIL and the count, and every change of a code as a transition that the data path turns into a
``dtc_set`` / ``dtc_cleared`` event on the run's clock. The frame carries the first three active
codes only: with more active, the count says so and the codes beyond the third are not in the log
(:attr:`DiagReceiver.hidden_max` is the most that were ever hidden).
"""

from __future__ import annotations

import math
from typing import Final

import can
import numpy as np

from hil.can.dtc import DTC_CODES, DTC_SLOTS, DTCS, dtc_code
from hil.can.signal_map import CanMap

_INDEX: Final = {code: i for i, code in enumerate(DTC_CODES)}
_MEANING: Final = dict(DTCS)


class DiagReceiver:
    """Decode the diagnosis frame into the DTC row; collect the transitions.

    :param can_map: the resolved signal map; it must have a diagnosis frame.
    :raises ValueError: when it has none (build one only for a map with ``diag_frame``).
    """

    def __init__(self, can_map: CanMap) -> None:
        mf = can_map.diag_frame
        if mf is None:
            raise ValueError("the signal map has no diagnosis frame (ECU_Diag)")
        self.layout = mf.layout
        self.name = mf.layout.name
        self.frame_id = mf.layout.frame_id
        self.is_extended = mf.layout.is_extended
        self._signal = {ms.quantity: ms.signal.name for ms in mf.signals}
        #: 1.0 per active code, in DTC_CODES order (NaN before the first frame)
        self.row = np.full(len(DTC_CODES), np.nan)
        self.mil = False
        self.dtc_count = 0
        #: the most codes ever active beyond those the frame carries
        self.hidden_max = 0
        #: codes the frame carried that are not in DTC_CODES (another ECU's codes), first seen
        self.unknown_codes: list[str] = []
        #: (now_ns, code, set) transitions not yet taken by :meth:`take_transitions`
        self._pending: list[tuple[int, str, bool]] = []
        #: received, accepted and bad_length, for the report's ``can.rx`` section
        self.counters: dict[str, int] = {"received": 0, "accepted": 0, "bad_length": 0}

    def matches(self, msg: can.Message) -> bool:
        """Whether ``msg`` is the diagnosis frame (id and id format)."""
        return msg.arbitration_id == self.frame_id and msg.is_extended_id == self.is_extended

    def take(self, msg: can.Message, now_ns: int) -> None:
        """Decode one diagnosis frame received at ``now_ns`` (the caller's clock)."""
        c = self.counters
        c["received"] += 1
        if msg.dlc != self.layout.length or len(msg.data) != self.layout.length:
            c["bad_length"] += 1
            return
        values = self.layout.decode(msg.data)
        c["accepted"] += 1
        active: set[str] = set()
        for slot in DTC_SLOTS:
            name = self._signal.get(slot)
            number = int(values[name]) if name is not None else 0
            if number:
                code = dtc_code(number)
                if code in _INDEX:
                    active.add(code)
                elif code not in self.unknown_codes:
                    self.unknown_codes.append(code)
        if "dtc_count" in self._signal:
            self.dtc_count = int(values[self._signal["dtc_count"]])
        else:
            self.dtc_count = len(active)
        self.mil = bool(values[self._signal["mil"]]) if "mil" in self._signal else bool(active)
        self.hidden_max = max(self.hidden_max, self.dtc_count - len(DTC_SLOTS))
        row = self.row
        for code, i in _INDEX.items():
            on = code in active
            was = row[i] == 1.0
            if on != was:
                self._pending.append((now_ns, code, on))
            row[i] = 1.0 if on else 0.0

    @property
    def has_transitions(self) -> bool:
        """True when :meth:`take_transitions` has something (the row changed since the last call)."""
        return bool(self._pending)

    def take_transitions(self) -> list[tuple[int, str, bool]]:
        """The ``(now_ns, code, set)`` changes since the last call, in arrival order."""
        out, self._pending = self._pending, []
        return out

    @staticmethod
    def event(t_s: float, step: int, code: str, on: bool) -> dict[str, object]:
        """The run event of one transition at run time ``t_s``: ``dtc_set`` or ``dtc_cleared``."""
        kind = "dtc_set" if on else "dtc_cleared"
        verb = "set" if on else "cleared"
        meaning = _MEANING.get(code, "")
        return {"t_s": t_s, "step": step, "kind": kind, "code": code,
                "text": f"DTC {code} {verb} at t = {t_s:.4f} s ({meaning})"}


def first_set(events: list[dict[str, object]]) -> dict[str, float]:
    """``{code: first set time, s}`` of the ``dtc_set`` events, in the order first set."""
    out: dict[str, float] = {}
    for e in events:
        if e.get("kind") == "dtc_set":
            code = str(e["code"])
            t = e["t_s"]
            if code not in out and isinstance(t, int | float) and math.isfinite(t):
                out[code] = float(t)
    return out
