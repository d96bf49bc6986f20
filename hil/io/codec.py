"""The HIL's codec: raw sensor values to CAN frames, command frames to :class:`Commands`.

Everything that can be done once is done in :class:`Codec`'s constructor, the cantools way, from
the signal map resolved against the DBC (:mod:`hil.can.signal_map`): the frames the HIL sends
(name, id, period, a preallocated ``can.Message``, which raw sensor value goes into which
signal, the start values of the signals the map does not name) and the command frame it accepts.
In the loop, :meth:`Codec.encode_sensor_frame` packs the raw values (unscaled, saturated at each
signal's range) and the alive counter with the frame's segment table
(:func:`hil.can.layout_kernel.pack`) straight into the preallocated message's data; decoding a
command frame is one :class:`hil.can.scaled.ScaledCodec` call. The comparison with cantools'
bytes lives in the tests, not in the 0.5 ms tick (docs/realtime.md section 4, Encoding).

A **multiplexed** sensor frame has one segment table per page (the selector a constant in each);
each encode sends the current page and moves on to the next, so the pages go out one per period,
round-robin in ascending selector order (docs/can.md, *Multiplexed sensor frames*). The EGO goes
out as the map says: the narrowband ADC count (``ego_v``) or the wideband sensor's raw value
(``ego_lambda`` / ``ego_afr``, :data:`hil.io.sensor_kernel.C_EGO_WB`), whose factor and offset the
sensor model quantises to (:attr:`Codec.ego`).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Final

import can
import numpy as np
import numpy.typing as npt

from hil.can.dbc import Dbc
from hil.can.layout import FrameLayout, SignalLayout
from hil.can.layout_kernel import N_COLS, pack
from hil.can.resolution import check_resolution
from hil.can.scaled import ScaledCodec
from hil.can.settings import CanSettings, load_can
from hil.can.signal_map import COMMANDS, STATUS, CanMap, MappedFrame, resolve
from hil.engine import layout as elay
from hil.errors import DbcError, DecodeError, EncodeError
from hil.io import sensor_kernel as sk
from hil.io.actuators import Commands
from hil.io.open_loop import open_loop_listing
from hil.io.scaling import expected_scaling

#: the raw value (index C_* of :mod:`hil.io.sensor_kernel`) of each sensor quantity of the map
QUANTITY_COUNTS: Final[dict[str, int]] = {
    "speed_rpm": sk.C_SPEED,
    "map_kpa": sk.C_MAP,
    "maf_g_s": sk.C_MAF,
    "maf_v": sk.C_MAF_V,
    "throttle_deg": sk.C_TPS,
    "ego_v": sk.C_EGO,
    "ego_lambda": sk.C_EGO_WB,
    "ego_afr": sk.C_EGO_WB,
    "manifold_temp_degc": sk.C_TMAN,
    "coolant_temp_degc": sk.C_TCOOL,
    "ambient_temp_degc": sk.C_TAMB,
    "baro_kpa": sk.C_BARO,
}
assert tuple(COMMANDS) == Commands._fields  # one ordering of the commands


@dataclass
class TxFrame:
    """A frame the HIL sends, precompiled."""

    name: str
    frame_id: int
    period_ns: int
    #: preallocated; its ``data`` (a bytearray) is rewritten in place by every encode
    message: can.Message
    #: the frame's compiled layout
    dbc: FrameLayout
    #: (HIL signal name = ``sensor_kernel.SIGNAL_NAMES[index]``, index into the raw values,
    #: largest raw value) per sensor quantity the frame carries; the DBC's own signal names are
    #: in :attr:`dbc_signals`
    signals: tuple[tuple[str, int, int], ...]
    #: the alive counter signal, None without one
    counter: str | None
    counter_value: int = 0
    #: the counter wraps to 0 here (``2 ** length``)
    counter_modulus: int = 16
    #: the segment table of :func:`hil.can.layout_kernel.pack` (sensors, counter, constants)
    table: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, N_COLS), np.int64))
    #: a uint8 view of ``message.data``: the kernel writes the payload through it
    payload: npt.NDArray[np.uint8] = field(default_factory=lambda: np.zeros(0, np.uint8))
    #: the DBC signal of each entry of :attr:`signals`
    dbc_signals: tuple[str, ...] = ()
    #: a multiplexed frame: the selector value and segment table of each page, in the order
    #: they are sent; empty for a plain frame (then :attr:`table` is the only one)
    page_values: tuple[int, ...] = ()
    page_tables: tuple[npt.NDArray[np.int64], ...] = ()
    #: the raw-value indices (C_*) each page carries (one entry, every signal, for a plain frame)
    page_counts: tuple[tuple[int, ...], ...] = ()
    #: the position in :attr:`page_values` of the page the next encode sends
    page: int = 0


@dataclass
class RxFrame:
    """A command frame the HIL accepts, precompiled."""

    name: str
    frame_id: int
    length: int
    period_ns: int
    dbc: FrameLayout
    #: the alive counter signal, None when the map gives the frame none (no counter check)
    counter: str | None
    #: decodes the carried commands (into their Commands slots), then the alive counter
    packer: ScaledCodec
    #: the decoded values in Commands order plus the counter; the commands the map does not
    #: carry hold their open-loop values
    values: list[float]
    counter_modulus: int = 16


def _tx_frame(mf: MappedFrame, sources: Mapping[str, int]) -> TxFrame:
    layout = mf.layout
    msg = layout.new_message()
    counter = mf.counter
    counter_name = counter.name if counter else None
    table = layout.table(sources, counter=counter_name)
    signals = tuple(
        (sk.SIGNAL_NAMES[sources[ms.signal.name]], sources[ms.signal.name], ms.signal.raw_max)
        for ms in mf.signals if ms.signal.name in sources
    )
    page_counts: tuple[tuple[int, ...], ...] = (tuple(sources.values()),)
    page_tables: tuple[npt.NDArray[np.int64], ...] = ()
    if mf.pages:
        assert layout.selector is not None
        by_page = [{ms.signal.name: sources[ms.signal.name] for ms in mf.page_signals(p)
                    if ms.signal.name in sources} for p in mf.pages]
        page_tables = tuple(
            layout.table(src, counter=counter_name, constants={layout.selector.name: p})
            for p, src in zip(mf.pages, by_page, strict=True))
        page_counts = tuple(tuple(src.values()) for src in by_page)
        table = page_tables[0]
    return TxFrame(
        name=layout.name, frame_id=layout.frame_id, period_ns=mf.period_ns, message=msg,
        dbc=layout, signals=signals, counter=counter.name if counter else None,
        counter_modulus=counter.raw_max + 1 if counter else 16, table=table,
        payload=np.frombuffer(msg.data, dtype=np.uint8),
        dbc_signals=tuple(ms.signal.name for ms in mf.signals if ms.signal.name in sources),
        page_values=mf.pages, page_tables=page_tables, page_counts=page_counts,
    )


def _raw_range(sig: SignalLayout) -> tuple[int, int]:
    """The raw values of a signal's DBC range ``[minimum|maximum]`` within its bits: a wideband
    sensor reports within its measuring range (free air reads as the maximum)."""
    up = sig.scale > 0  # the DBC minimum is the smallest raw value
    lo = (sig.raw_min if up else sig.raw_max) if sig.minimum is None else sig.to_raw(sig.minimum)
    hi = (sig.raw_max if up else sig.raw_min) if sig.maximum is None else sig.to_raw(sig.maximum)
    lo, hi = min(lo, hi), max(lo, hi)
    return max(lo, sig.raw_min), min(hi, sig.raw_max)


#: the plant inputs (``hil.engine.layout`` U_*) each command sets: for a command the signal map
#: does not carry, the data path lays the open-loop inputs over these (:attr:`Codec.open_loop_u_slots`)
COMMAND_U_SLOTS: Final[dict[str, tuple[int, ...]]] = {
    "pulse_width_ms": (elay.U_IDEAL_AF, elay.U_FUEL_PER_PULSE_KG, elay.U_PW_S),
    "soi_to_ivc_deg": (elay.U_SOI_IVC_DEG,),
    "spark_adv_deg": (elay.U_SPARK_MBT, elay.U_SPARK_DEG),
    "egr_pct": (elay.U_EGR_CDA_M2,),
    "iac_pct": (elay.U_IAC_FLOW_STD_KG_S,),
}


def _open_loop_values(tree: Mapping[str, Any], missing: tuple[str, ...]) -> dict[str, float]:
    """The open-loop configuration's value of each command the map does not carry.

    Ideal feed-forward fuel and an MBT spark are no command values: those fields hold a value
    inside the actuator limits (never clamped nor counted), and the plant inputs come from the
    open-loop configuration through :attr:`Codec.open_loop_u_slots`.
    """
    act = tree["actuators"]
    ol = act["open_loop"]
    out: dict[str, float] = {}
    for name in missing:
        if name == "pulse_width_ms":
            out[name] = float(act["injector"]["min_pulse_width_ms"])
        elif name == "spark_adv_deg":
            ign = act["ignition"]
            spark = 0.0 if ol["spark"] == "mbt" else float(ol["spark"])
            out[name] = min(max(spark, float(ign["min_advance_deg"])),
                            float(ign["max_advance_deg"]))
        else:
            out[name] = float(ol[name])
    return out


class Codec:
    """Encode the HIL's frames and decode the ECU's, for one DBC, signal map and configuration.

    :param db_or_layer: a loaded DBC (:func:`hil.can.dbc.load_dbc`; the configuration's
        ``can.signal_map`` and ``can.rest_bus`` are resolved against it) or a resolved
        :class:`~hil.can.signal_map.CanMap`; None loads what ``can`` configures.
    :param tree: the validated configuration tree; the sensor resolutions must fit the DBC.
    :raises DbcError: when the map does not fit the DBC or a configured resolution does not fit
        its signal.
    """

    def __init__(self, db_or_layer: Dbc | CanMap | None, tree: Mapping[str, Any]) -> None:
        if db_or_layer is None:
            cmap = load_can(tree)
        elif isinstance(db_or_layer, CanMap):
            cmap = db_or_layer
        else:
            settings = CanSettings.from_config(tree)
            cmap = resolve(db_or_layer, settings.signal_map, rest_bus=settings.rest_bus)
        check_resolution(cmap, expected_scaling(tree))
        for q in cmap.sensors:
            if q not in QUANTITY_COUNTS:
                raise DbcError(f"can.signal_map: sensors.{q}: the sensor models produce no raw "
                               "value for it")
        #: the EGO the frames carry: ``(quantity, factor, offset, (raw_min, raw_max))`` in the
        #: quantity's unit (V, lambda or AFR); ``("ego_v", ...)`` when the map carries none
        self.ego: tuple[str, float, float, tuple[int, int]] = ("ego_v", 1.0, 0.0, (0, 0))
        for q in ("ego_lambda", "ego_afr"):
            ms = cmap.sensors.get(q)
            if ms is None:
                continue
            if ms.signal.is_float:
                raise DbcError(f'{cmap.dbc.path}: signal "{ms.signal.name}" of message '
                               f"{ms.frame.label} is an IEEE float: sensors.{q} needs an integer "
                               "signal (the sensor frames are packed from raw integers)")
            self.ego = (q, ms.factor, ms.offset, _raw_range(ms.signal))
        self.map = cmap
        self.db = cmap.dbc
        #: the frames carrying sensor signals, in DBC order, then (rest bus) the HIL node's
        #: other frames at their start values; index = ``encode_sensor_frame``'s
        self.sensor_frames: list[TxFrame] = [
            _tx_frame(mf, {ms.signal.name: QUANTITY_COUNTS[ms.quantity] for ms in mf.signals})
            for mf in cmap.sensor_frames
        ] + [_tx_frame(mf, {}) for mf in cmap.rest_frames]
        st = cmap.status_frame
        #: the HIL status frame (None when the map carries no status)
        self.status_frame: TxFrame | None = None
        #: the status raw values (STATUS order), rewritten by every encode_status
        self._status_raw = np.zeros(len(STATUS), dtype=np.int64)
        self._tick_mask = 0xFFFFFFFF
        if st is not None:
            sources = {ms.signal.name: list(STATUS).index(ms.quantity) for ms in st.signals}
            self.status_frame = _tx_frame(st, sources)
            self.status_frame.signals = ()
            tick = cmap.status.get("tick_count")
            self._tick_mask = tick.signal.raw_max if tick is not None else 0
        #: every frame the HIL sends: the sensor (and rest-bus) frames, then the status frame
        self.tx_frames: list[TxFrame] = [*self.sensor_frames,
                                         *([self.status_frame] if self.status_frame else [])]
        #: the commands the map does not carry: they hold their open-loop values
        self.open_loop_commands: tuple[str, ...] = cmap.open_loop_commands
        #: those commands with their open-loop values and the sensors not sent, for the reports
        #: (:func:`hil.io.open_loop.open_loop_listing`)
        self.map_listing: dict[str, Any] = open_loop_listing(tree, cmap)
        #: the plant inputs of those commands: the data path takes them from the open-loop
        #: inputs (``ActuatorModel.apply_open_loop``) after applying a command
        self.open_loop_u_slots: npt.NDArray[np.int64] = np.array(
            sorted(i for q in cmap.open_loop_commands for i in COMMAND_U_SLOTS[q]),
            dtype=np.int64)
        commands: dict[int, RxFrame] = {}
        cf = cmap.command_frame
        if cf is not None:
            fill = _open_loop_values(tree, cmap.open_loop_commands)
            names = [ms.signal.name for ms in cmap.commands.values()]
            positions = [Commands._fields.index(q) for q in cmap.commands]
            gains = [(ms.gain, ms.bias) for ms in cmap.commands.values()]
            if cf.counter is not None:
                names.append(cf.counter.name)
                positions.append(len(Commands._fields))
                gains.append((1.0, 0.0))
            values = [fill.get(f, 0.0) for f in Commands._fields] + [0.0]
            commands[cf.layout.frame_id] = RxFrame(
                cf.layout.name, cf.layout.frame_id, cf.layout.length, cf.period_ns, cf.layout,
                cf.counter.name if cf.counter else None,
                cf.layout.scaled(names, positions, gains), values,
                cf.counter.raw_max + 1 if cf.counter else 16,
            )
        #: the accepted command frames by arbitration id
        self.command_frames: dict[int, RxFrame] = commands
        #: the shortest command period, ns (the receiver's timeout is a multiple of it); 0
        #: without a command frame
        self.command_period_ns: int = min((f.period_ns for f in commands.values()), default=0)

    @contextmanager
    def dry_run(self) -> Iterator[Codec]:
        """Encode and decode with this codec, then put back everything a run sees: the sent
        frames' alive counters, pages and payloads and the last decoded commands. For work
        before the run, such as the steady start's ECU rounds (a second codec would cost more
        than those rounds)."""
        sent = [(f.counter_value, f.page, f.table, bytes(f.message.data)) for f in self.tx_frames]
        decoded = [list(f.values) for f in self.command_frames.values()]
        try:
            yield self
        finally:
            for f, (counter, page, table, data) in zip(self.tx_frames, sent, strict=True):
                f.counter_value, f.page, f.table = counter, page, table
                f.message.data[:] = data  # in place: the payload view writes through it
            for rx, values in zip(self.command_frames.values(), decoded, strict=True):
                rx.values[:] = values

    @property
    def can_filters(self) -> list[dict[str, Any]]:
        """python-can ``can_filters`` passing only the command frames (kernel filtering)."""
        from hil.can.bus import filters_for

        return filters_for([f.dbc for f in self.command_frames.values()])

    def encode_sensor_frame(self, index: int, counts: npt.NDArray[np.int64]) -> can.Message:
        """Encode sensor frame ``index`` from the raw values ``counts`` (int64[N_C], index C_*
        of :mod:`hil.io.sensor_kernel`, as :meth:`SensorModel.sample` fills it).

        Raw values beyond a signal's range saturate at its limits; the frame's alive counter
        advances by one; a multiplexed frame sends its current page (:attr:`TxFrame.page`) and
        moves on to the next. Returns the frame's preallocated message, updated in place. Never
        raises for int64 counts: the packing table was checked against the DBC when the codec
        was built.
        """
        frame = self.sensor_frames[index]
        pack(counts, frame.table, frame.counter_value, frame.payload)
        frame.counter_value = (frame.counter_value + 1) % frame.counter_modulus
        if frame.page_tables:  # multiplexed: the next encode sends the next page
            frame.page = (frame.page + 1) % len(frame.page_tables)
            frame.table = frame.page_tables[frame.page]
        return frame.message

    def encode_status(
        self, tick_count: int, overrun_count: int, fail_safe: bool, stalled: bool, rejected: int
    ) -> can.Message:
        """Encode the status frame; the tick count wraps, the other counts saturate.

        Only called for a map that carries a status frame (it is then the last of
        :attr:`tx_frames`); never raises for one.
        """
        frame = self.status_frame
        assert frame is not None, "the signal map carries no status frame"
        raw = self._status_raw
        raw[0] = int(tick_count) & self._tick_mask
        raw[1] = int(overrun_count)
        raw[2] = 1 if fail_safe else 0
        raw[3] = 1 if stalled else 0
        raw[4] = int(rejected)
        pack(raw, frame.table, frame.counter_value, frame.payload)
        frame.counter_value = (frame.counter_value + 1) % frame.counter_modulus
        return frame.message

    def decode_command_counter(self, msg: can.Message) -> tuple[Commands, int]:
        """Decode a command frame into :class:`Commands` (engineering units) and its alive counter
        (0 for a frame without one).

        :raises DecodeError: for an unknown id or a wrong length.
        """
        frame = self.command_frames.get(msg.arbitration_id)
        if frame is None:
            raise DecodeError(f"frame 0x{msg.arbitration_id:03x} is not a command frame")
        if msg.dlc != frame.length or len(msg.data) != frame.length:
            raise DecodeError(
                f"command frame {frame.name} (0x{frame.frame_id:03x}): expected "
                f"{frame.length} data bytes, got {len(msg.data)} (DLC {msg.dlc})"
            )
        out = frame.values
        frame.packer.decode_into(msg.data, out)  # the length was checked above
        return Commands(out[0], out[1], out[2], out[3], out[4]), int(out[5])

    def decode_command(self, msg: can.Message) -> Commands:
        """Decode a command frame into :class:`Commands`.

        :raises DecodeError: for an unknown id or a wrong length.
        """
        return self.decode_command_counter(msg)[0]

    def encode_command(self, cmd: Commands, counter: int) -> can.Message:
        """Encode a command frame (what an ECU sends): for tests and tools (the slow path).

        Signals the map does not name carry their start values.

        :raises EncodeError: for a value outside its DBC range (strict, cantools' text).
        """
        frame = next(iter(self.command_frames.values()))
        cmap = self.map
        values: dict[str, float] = {s.name: s.from_raw(s.initial_raw) for s in frame.dbc.signals}
        for q, ms in cmap.commands.items():
            values[ms.signal.name] = (float(getattr(cmd, q)) - ms.bias) / ms.gain
        if frame.counter is not None:
            values[frame.counter] = counter % frame.counter_modulus
        try:
            payload = frame.dbc.encode(values, scaling=True, strict=True)
        except EncodeError as err:
            raise EncodeError(f"cannot encode command frame {frame.name}: {err}") from err
        return can.Message(arbitration_id=frame.frame_id, data=payload,
                           is_extended_id=frame.dbc.is_extended, is_fd=frame.dbc.is_fd)
