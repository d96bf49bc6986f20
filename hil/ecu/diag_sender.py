"""The reference ECU's diagnostic frame (``ECU_Diag``): the active DTCs, encoded into the map's
``diagnosis`` frame, cyclic at the frame's period and at once when the active codes change."""

from __future__ import annotations

import math

import can

from hil.can.dtc import DIAGNOSIS, DTC_SLOTS
from hil.can.scaled import base_payload
from hil.can.signal_map import MappedFrame
from hil.ecu.diagnosis import Diagnosis


class DiagSender:
    """Encodes :meth:`hil.ecu.diagnosis.Diagnosis.frame` into the map's diagnosis frame: cyclic at
    the frame's period and at once on a change of the active codes (a "cyclic and on change"
    frame), its alive counter (if the map names one) incremented per frame sent."""

    def __init__(self, mf: MappedFrame) -> None:
        layout = mf.layout
        self.period_s = mf.period_ns / 1e9
        self.quantities = tuple(q for q in DIAGNOSIS if q in {ms.quantity for ms in mf.signals})
        by_q = {ms.quantity: ms for ms in mf.signals}
        names = [by_q[q].signal.name for q in self.quantities]
        self._count_max = float(by_q["dtc_count"].signal.raw_max) if "dtc_count" in by_q else 0.0
        self._modulus = mf.counter.raw_max + 1 if mf.counter is not None else 0
        if mf.counter is not None:
            names.append(mf.counter.name)
        self._packer = layout.scaled(names, None, [(1.0, 0.0)] * len(names))
        self._base = base_payload(layout, names)
        self._values = [0.0] * len(names)
        self._alive = 0
        self._due_s = -math.inf
        self._signature: tuple[int, int] | None = None
        self.msg = can.Message(arbitration_id=layout.frame_id, is_extended_id=layout.is_extended,
                               is_fd=layout.is_fd, dlc=layout.length,
                               data=bytearray(layout.length))

    def reset(self) -> None:
        """As at power-on: the next :meth:`due` sends, with the alive counter at 0."""
        self._alive = 0
        self._due_s = -math.inf
        self._signature = None

    def due(self, diag: Diagnosis, t_s: float) -> can.Message | None:
        """The encoded frame if it is due at ``t_s``, else None."""
        signature = diag.signature
        if t_s < self._due_s - 1e-9 and signature == self._signature:
            return None
        self._signature = signature
        self._due_s = t_s + self.period_s
        f = diag.frame()
        slots = dict(zip(DTC_SLOTS, f.dtcs, strict=False))
        content = {"dtc_count": min(float(f.dtc_count), self._count_max), "mil": float(f.mil),
                   "limp_home": 1.0 if f.limp else 0.0}
        values = self._values
        for i, q in enumerate(self.quantities):
            # a slot beyond the codes the frame carries (ecu.diagnosis.mil_codes) reads 0: no code
            values[i] = float(slots.get(q, 0)) if q in DTC_SLOTS else content[q]
        if self._modulus:
            values[-1] = self._alive
            self._alive = (self._alive + 1) % self._modulus
        self.msg.data = self._packer.encode(values, self._base)
        self.msg.timestamp = t_s
        return self.msg

__all__ = ["DiagSender"]
