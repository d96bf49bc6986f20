"""The reference ECU's CAN face: decode the HIL's sensor frames, encode its command, run in real time.

:class:`EcuNode` knows the CAN contract only through the DBC and the signal map
(:mod:`hil.can.signal_map`): the input conditioning from raw ADC counts to engineering units *is*
the DBC's factor and offset (and the unit conversion to the quantity's unit), applied by the
frame layouts' :class:`~hil.can.scaled.ScaledCodec`. The map's sensor quantities are the
:class:`~hil.ecu.signals.EcuInputs` fields of the same name; its command quantities the
:class:`~hil.ecu.signals.EcuOutputs` fields. The node keeps the latest value of every sensor
signal and the time each frame arrived, runs :class:`~hil.ecu.controller.ReferenceEcu` on them,
and encodes the commands into one preallocated :class:`can.Message`. With ``ecu.diagnosis``
enabled the controller runs behind the on-board diagnosis (:mod:`hil.ecu.diagnosis`), and when the
map has a ``diagnosis`` frame (``ECU_Diag``) the node sends the active DTCs on it every period and
at once when they change (:meth:`EcuNode.diag_message`).

The EGO input is whichever the map carries: ``ego_v`` (narrowband volts, the rich/lean trim) or
a wideband ``ego_lambda`` / ``ego_afr`` (decoded into ``ego_lambda``, an AFR divided by the
calibration's ``ego.stoich_afr``; the trim then works on the proportional error). A multiplexed
sensor frame is decoded by its selector (:class:`~hil.can.scaled.PagedCodec`), and each page
keeps its own arrival time: a quantity's age is that of the page that carries it.
:meth:`EcuNode.run_realtime` is the ECU as its own process, stepping on its own clock or on the
frame that carries the engine speed (:mod:`hil.ecu.triggers`).
"""

from __future__ import annotations

import logging
import math
import threading
from typing import Final

import can
import numpy as np

from hil.can.dbc import Dbc
from hil.can.e2e_link import E2eLink
from hil.can.layout import FrameLayout
from hil.can.scaled import PagedCodec, ScaledCodec, base_payload
from hil.can.signal_map import COMMANDS, EGO_QUANTITIES, CanMap, resolve
from hil.ecu import layout as lay
from hil.ecu.calibration import EcuCalibration
from hil.ecu.controller import ReferenceEcu, outputs_from_array
from hil.ecu.diag_sender import DiagSender
from hil.ecu.diagnosis import INVALID_ENGINE1, INVALID_ENGINE2
from hil.ecu.signals import EcuInputs, EcuOutputs
from hil.ecu.triggers import RealtimeStats, run_node
from hil.errors import DbcError

LOGGER = logging.getLogger(__name__)

#: the sensor inputs whose frames' age is ``engine1_age_s`` (the fast frame); the other inputs'
#: frames give ``engine2_age_s``. An input's name is its signal-map quantity.
FAST_INPUTS: Final = ("speed_rpm", "map_kpa", "maf_g_s", "throttle_deg", "maf_v")
assert set(FAST_INPUTS) <= set(EcuInputs._fields)


def _limits(lo: float | None, hi: float | None) -> tuple[float, float]:
    """A DBC range as floats (unbounded where the DBC gives none)."""
    return (-math.inf if lo is None else float(lo)), (math.inf if hi is None else float(hi))


class EcuNode:
    """The reference ECU on CAN: sensor frames in, the command frame out.

    :param can_map: the signal map resolved against the DBC
        (:func:`hil.can.settings.load_can`), or a loaded DBC with the shipped default map.
    :param cal: the ECU calibration.
    :raises DbcError: when the map carries no command frame, or an input the ECU cannot read.
    """

    def __init__(self, can_map: CanMap | Dbc, cal: EcuCalibration) -> None:
        cmap = can_map if isinstance(can_map, CanMap) else resolve(can_map)
        self.map = cmap
        self.cal = cal
        ego = next((q for q in EGO_QUANTITIES if q in cmap.sensors), "ego_v")
        #: the EGO quantity the map carries (``ego_v`` when none)
        self.ego_quantity = ego
        self.ecu = ReferenceEcu(cal, diagnosis=cal.diagnosis.enabled,
                                wideband_ego=ego != "ego_v")
        cf = cmap.command_frame
        if cf is None:
            raise DbcError("can.signal_map: no commands: the reference ECU has nothing to send")
        self._command: FrameLayout = cf.layout
        if abs(cf.period_ns / 1e9 - cal.period_s) > 1e-9:
            LOGGER.warning("ecu.period_s = %g s differs from the period of %s (%g ms)",
                           cal.period_s, cf.layout.name, cf.period_ns / 1e6)
        fields = EcuInputs._fields
        # the input each quantity decodes into, and the extra gain: an AFR becomes lambda
        into = {"ego_afr": ("ego_lambda", 1.0 / cal.ego.stoich_afr),
                "ego_lambda": ("ego_lambda", 1.0)}
        #: per sensor frame: (layout, decoder into the inputs array, its first arrival slot);
        #: a multiplexed frame has one arrival slot per page
        self._sensor_frames: list[tuple[FrameLayout, ScaledCodec | PagedCodec, int]] = []
        fast: list[int] = []
        slow: list[int] = []
        slot = 0
        trigger_slot = -1
        for mf in cmap.sensor_frames:
            first = slot
            codecs: dict[int, ScaledCodec] = {}
            for page in (mf.pages or (-1,)):
                sigs = mf.page_signals(page) if mf.pages else mf.signals
                names = [ms.signal.name for ms in sigs]
                target = [into.get(ms.quantity, (ms.quantity, 1.0)) for ms in sigs]
                positions = [fields.index(field) for field, _ in target]
                gains = [(ms.gain * k, ms.bias * k) for ms, (_, k) in zip(sigs, target,
                                                                          strict=True)]
                codecs[page] = mf.layout.scaled(names, positions, gains)
                quantities = {ms.quantity for ms in sigs}
                if "speed_rpm" in quantities:
                    trigger_slot = slot
                if quantities & set(FAST_INPUTS):
                    fast.append(slot)
                if quantities - set(FAST_INPUTS):
                    slow.append(slot)  # a frame (page) with both kinds ages both groups
                slot += 1
            decoder = PagedCodec(mf.layout, codecs) if mf.pages else codecs[-1]
            self._sensor_frames.append((mf.layout, decoder, first))
        self._fast, self._slow = tuple(fast), tuple(slow)
        #: the one frame of each age group (the shipped map: HIL_Engine1, HIL_Engine2), -1 when
        #: a group has none or several (then :meth:`_ages` takes the oldest)
        self._fast1 = fast[0] if len(fast) == 1 else -1
        self._slow1 = slow[0] if len(slow) == 1 else -1
        #: id -> (is extended, decoder, first arrival slot) of each sensor frame
        self._rx = {
            layout.frame_id: (layout.is_extended, codec, first)
            for layout, codec, first in self._sensor_frames
        }
        # HIL status is informative only (the ECU runs without it)
        self._status: FrameLayout | None = (cmap.status_frame.layout if cmap.status_frame
                                            else None)
        # (outputs slot, low, high) per mapped command, in the map's COMMANDS order; the DBC's
        # range (in the command's unit) keeps the frame encodable whatever the calibration says
        out_fields = EcuOutputs._fields
        self._cmd_slots = tuple(
            (i, out_fields.index(q), *_limits(*cmap.commands[q].range()))
            for i, q in enumerate(q for q in COMMANDS if q in cmap.commands)
        )
        names = [cmap.commands[q].signal.name for q in COMMANDS if q in cmap.commands]
        gains = [(cmap.commands[q].gain, cmap.commands[q].bias)
                 for q in COMMANDS if q in cmap.commands]
        if cf.counter is not None:
            names.append(cf.counter.name)
            gains.append((1.0, 0.0))
        self._alive_modulus = cf.counter.raw_max + 1 if cf.counter is not None else 1
        self._cmd_packer = self._command.scaled(names, None, gains)
        #: every other signal of the command frame at its start value
        self._cmd_base = base_payload(self._command, names)
        self._cmd_values: list[float] = [0.0] * len(names)
        self._has_counter = cf.counter is not None
        self._frame = can.Message(
            arbitration_id=self._command.frame_id,
            is_extended_id=self._command.is_extended,
            is_fd=self._command.is_fd,
            dlc=self._command.length,
            data=bytearray(self._command.length),
        )
        self._alive = 0
        #: the latest sensor values, in EcuInputs field order (``I_*``): the decoders write into
        #: it and the controller reads it as it is, so a step copies nothing
        self._latest = np.array(EcuInputs(), dtype=np.float64)
        #: arrival time of the latest frame, per arrival slot (a frame, or a page of a
        #: multiplexed one; -inf: none yet)
        self._arrival = [-math.inf] * slot
        engine = cmap.sensors.get("speed_rpm")
        trigger = engine.frame if engine is not None else (
            self._sensor_frames[0][0] if self._sensor_frames else None)
        if trigger_slot < 0 and self._sensor_frames:
            trigger_slot = self._sensor_frames[0][2]
        self._trigger_index = trigger_slot
        self._trigger_id = trigger.frame_id if trigger is not None else -1
        self._now_s = 0.0
        #: latest HIL status values by DBC signal name (TickCount, ...), empty before the first
        self.hil_status: dict[str, float] = {}
        self._stepped = False
        #: frame counters: received (known), ignored (unknown id, remote or error frame),
        #: rejected (known id that failed to decode, e.g. too short), sent (commands), diag_sent
        self.counts: dict[str, int] = {"received": 0, "ignored": 0, "rejected": 0, "sent": 0,
                                       "diag_sent": 0}
        self._diag = DiagSender(cmap.diag_frame) if (
            cmap.diag_frame is not None and self.ecu.diagnosis is not None) else None
        # AUTOSAR E2E from the map (frames.<name>.e2e): protect the command, check the HIL's
        # frames; a frame it rejects is not decoded (its age grows: the stale handling applies)
        link = E2eLink(cmap, "ecu")
        #: the E2E link (None: no frame protected); ``e2e.valid(frame_id)`` per checked frame
        self.e2e: E2eLink | None = link if link.active else None
        if self.e2e is not None:
            self.counts["e2e_rejected"] = 0

    def reset(self) -> None:
        """Back to power-on, as if just built: no frame received (every input at its default, every
        arrival at -inf), the controller and the diagnosis cleared, the alive counters, the E2E
        state and the counts at their start. The map, the decoders and the calibration stay (what
        makes a new node cost about a millisecond)."""
        self._latest[:] = np.array(EcuInputs(), dtype=np.float64)
        self._arrival = [-math.inf] * len(self._arrival)
        self._now_s = 0.0
        self.hil_status = {}
        self._stepped = False
        self.counts = dict.fromkeys(self.counts, 0)
        self._alive = 0
        self.ecu.reset()
        self.ecu.invalid_frames = 0
        if self._diag is not None:
            self._diag.reset()
        if self.e2e is not None:
            self.e2e = E2eLink(self.map, "ecu")

    def _ages(self, t_s: float) -> tuple[float, float]:
        """``(engine1_age_s, engine2_age_s)``: the age of the oldest frame of each group (0 for a
        group without frames)."""
        arr = self._arrival
        e1 = t_s - min((arr[i] for i in self._fast), default=t_s)
        e2 = t_s - min((arr[i] for i in self._slow), default=t_s)
        return e1, e2

    # ---- receive --------------------------------------------------------------------------------
    def on_frame(self, msg: can.Message, t_s: float | None = None) -> None:
        """Take one received frame: decode the sensor frames this ECU knows, ignore the others.

        :param t_s: arrival time on the controller's clock; default: the time of the latest
            :meth:`step` (so a frame that arrived between two steps is one period old at the next).
        """
        if msg.is_error_frame or msg.is_remote_frame:
            self.counts["ignored"] += 1
            return
        arrival_s = self._now_s if t_s is None else t_s
        ident = msg.arbitration_id
        if self.e2e is not None and not self.e2e.check(ident, msg.is_extended_id, msg.data,
                                                       round(arrival_s * 1e9)):
            self.counts["e2e_rejected"] += 1
            return
        entry = self._rx.get(ident)
        if entry is not None and entry[0] == msg.is_extended_id:
            # True (a plain frame: its slot) or 1 + the page's position (multiplexed); 0/False:
            # too short, or a page the DBC does not define
            decoded = entry[1].decode_into(msg.data, self._latest)
            if decoded:
                self._arrival[entry[2] + decoded - 1] = arrival_s
                self.counts["received"] += 1
            else:
                self.counts["rejected"] += 1
        elif (self._status is not None and ident == self._status.frame_id
              and msg.is_extended_id == self._status.is_extended):
            if len(msg.data) < self._status.length:
                self.counts["rejected"] += 1
                return
            self.hil_status.update(self._status.decode(msg.data))
            self.counts["received"] += 1
        else:
            self.counts["ignored"] += 1

    # ---- step -----------------------------------------------------------------------------------
    def inputs(self, t_s: float) -> EcuInputs:
        """The latest sensor values as controller inputs, with the frame ages at ``t_s``."""
        latest = self._latest
        latest[lay.I_ENGINE1_AGE_S], latest[lay.I_ENGINE2_AGE_S] = self._ages(t_s)
        return EcuInputs._make(latest.tolist())

    @property
    def last_outputs(self) -> EcuOutputs | None:
        """The outputs of the latest step (None before the first), built when asked for: the
        per-step path keeps them as the controller's outputs array only."""
        return outputs_from_array(self.ecu.out) if self._stepped else None

    def step(self, t_s: float) -> can.Message:
        """Run the controller on the latest inputs and return the encoded command frame.

        The frame is one preallocated :class:`can.Message`, rewritten at every call (a bus's
        ``send`` copies or transmits it at once); its alive counter is 0 on the first frame and
        then increments by one, modulo ``2 ** length`` of the counter signal (16 in the shipped
        DBC). Each command is clamped to its DBC range (in the command's unit) first.
        """
        self._now_s = t_s
        latest = self._latest
        if self._fast1 >= 0 and self._slow1 >= 0:  # the shipped map: one frame each
            arrival = self._arrival
            latest[lay.I_ENGINE1_AGE_S] = t_s - arrival[self._fast1]
            latest[lay.I_ENGINE2_AGE_S] = t_s - arrival[self._slow1]
        else:
            latest[lay.I_ENGINE1_AGE_S], latest[lay.I_ENGINE2_AGE_S] = self._ages(t_s)
        if self.e2e is not None and self.ecu.diagnosis is not None:
            self.ecu.invalid_frames = self._invalid_frames()  # U1400/U1401
        # one tolist() gives Python floats: cheaper than indexing the array five times, and the
        # encoder then sees exactly the values it saw before the controller became a kernel
        out = self.ecu.step_into(latest, t_s).tolist()
        self._stepped = True
        values = self._cmd_values
        for i, field, lo, hi in self._cmd_slots:
            value = out[field]
            values[i] = lo if not value >= lo else (hi if value > hi else value)
        if self._has_counter:
            values[-1] = self._alive
            self._alive = (self._alive + 1) % self._alive_modulus
        frame = self._frame
        frame.data = self._cmd_packer.encode(values, self._cmd_base)
        if self.e2e is not None:  # E2E counter and CRC, then the timeouts of the checked frames
            self.e2e.protect(frame.arbitration_id, frame.is_extended_id, frame.data)
            self.e2e.poll(round(t_s * 1e9))
        frame.timestamp = t_s
        self.counts["sent"] += 1
        return frame

    # ---- real time ------------------------------------------------------------------------------
    def run_realtime(
        self, bus: can.BusABC, stop: threading.Event | float, *, duration_s: float | None = None
    ) -> RealtimeStats:
        """Run the ECU on ``bus`` in real time until ``stop`` is set or has elapsed (s), stepping on
        its own clock or on HIL_Engine1 (``ecu.trigger``); see :mod:`hil.ecu.triggers`.

        ``duration_s`` bounds a run that an event stops (whichever comes first).
        """
        return run_node(self, bus, stop, duration_s=duration_s)

    def send_command(self, bus: can.BusABC, t_s: float, stats: RealtimeStats) -> None:
        """Step at controller time ``t_s`` and send the command frame; a failed send is counted and its
        alive counter reused (the frame never left, or the HIL would see a gap)."""
        frame = self.step(t_s)
        try:
            bus.send(frame)
            stats.frames_sent += 1
        except can.CanError as err:
            stats.tx_errors += 1
            self._alive = (self._alive - 1) % self._alive_modulus
            self.counts["sent"] -= 1
            LOGGER.debug("%s send failed: %s", self._command.name, err)
        diag = self.diag_message(t_s)
        if diag is not None:
            try:  # frames_sent counts the command frames (one per cycle); counts["diag_sent"] these
                bus.send(diag)
            except can.CanError as err:  # stats count the command frame's errors
                self.counts["diag_sent"] -= 1
                LOGGER.debug("diagnosis frame send failed: %s", err)

    # ---- diagnosis ------------------------------------------------------------------------------
    def _invalid_frames(self) -> int:
        """The diagnosis' INVALID_ENGINE1|2 bits: a received sensor frame of that age group whose
        E2E state machine is not VALID (frames never received are the U110x codes' business)."""
        e2e = self.e2e
        bits = 0
        for group, bit in ((self._fast, INVALID_ENGINE1), (self._slow, INVALID_ENGINE2)):
            for i in group:
                layout = self._sensor_frames[i][0]
                if (self._arrival[i] > -math.inf and e2e is not None
                        and not e2e.valid(layout.frame_id, layout.is_extended)):
                    bits |= bit
        return bits

    def diag_message(self, t_s: float) -> can.Message | None:
        """The ``ECU_Diag`` frame when it is due at ``t_s`` (its period since the last one, or the
        set of active codes changed), else None; call it after :meth:`step`. None without a
        diagnosis frame in the map or with ``ecu.diagnosis.enabled: false``."""
        diag = self.ecu.diagnosis
        if self._diag is None or diag is None:
            return None
        msg = self._diag.due(diag, t_s)
        if msg is not None:
            self.counts["diag_sent"] += 1
        return msg

    @property
    def engine1_frame_id(self) -> int:
        """Arbitration id of the frame carrying the engine speed (HIL_Engine1 in the shipped
        DBC): the frame a frame-triggered ECU steps on (-1: no sensor frame)."""
        return self._trigger_id

    @property
    def engine1_arrival_s(self) -> float:
        """Arrival time of the latest decoded trigger frame on the controller's clock (-inf:
        none)."""
        return self._arrival[self._trigger_index] if self._trigger_index >= 0 else -math.inf

    @property
    def listen_to(self) -> list[FrameLayout]:
        """The frames this node reads (sensor frames and the status frame)."""
        frames = [layout for layout, _, _ in self._sensor_frames]
        return frames + ([self._status] if self._status is not None else [])

