"""The signal map: which DBC signal carries which quantity of the HIL <-> ECU contract.

The contract is a fixed set of *quantities*, each kept in one unit (the unit is in its name).
A map names, per quantity, the ``FRAME.SIGNAL`` of a DBC that carries it (the configuration's
``can.signal_map``; :data:`DEFAULT_MAP` for the shipped ``dbc/hil_engine.dbc``)::

    nodes:    {hil: HIL, ecu: ECU}              # optional: who sends what (default: from frames)
    sensors:  {speed_rpm: HIL_Engine1.EngineSpeed, map_kpa: HIL_Engine1.ManifoldPressure, ...}
    status:   {tick_count: HIL_Status.TickCount, ...}
    commands: {pulse_width_ms: ECU_Command.InjectorPulseWidth, ...}
    diagnosis: {dtc_count: ECU_Diag.DtcCount, dtc_1: ECU_Diag.Dtc1, ...}   # optional
    frames:   {HIL_Engine1: {alive_counter: Engine1Counter, period_ms: 5}, ...}

A value may also be a mapping ``{signal: FRAME.SIGNAL, unit: hPa, page: 2}``: ``unit`` when the
DBC's unit text is missing or unusual, ``page`` to put a sensor quantity on one page of a
multiplexed frame when its signal is on several (default: every page the DBC puts the signal on).
A multiplexed sensor frame is sent one page per period, round-robin in ascending selector order
(:attr:`MappedFrame.pages`), so each page is refreshed every ``len(pages) * period``.

:func:`resolve` checks a map against a loaded DBC and returns a
:class:`CanMap`: the frames each side sends, with their periods (the map's ``period_ms``, else the
DBC's ``GenMsgCycleTime``), alive counters and unit conversions. A map may carry a subset: the
commands it does not carry are listed in :attr:`CanMap.open_loop_commands` (they come from the
open-loop configuration), the sensors it does not carry in :attr:`CanMap.unsent_sensors`
(:func:`hil.io.open_loop.open_loop_listing` adds the open-loop values for the reports).

``frames.<name>.e2e`` is the place reserved for end-to-end protection (CRC and counter profile,
see ``docs/can.md``); the map carries it through to :attr:`MappedFrame.e2e` unread.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hil.can.dbc import Dbc
from hil.can.dtc import with_default_diagnosis
from hil.can.layout import NS_PER_MS, FrameLayout, SignalLayout
from hil.can.quantities import (
    COMMANDS,
    DEFAULT_MAP,
    EGO_QUANTITIES,
    FRAME_KEYS,
    SECTIONS,
    SENSORS,
    STATUS,
    TARGET_KEYS,
)
from hil.can.units import canonical, conversion, dimension, units_of
from hil.errors import DbcError, UnitError


@dataclass(frozen=True)
class MappedSignal:
    """One quantity on one DBC signal, with the conversion to the quantity's unit."""

    quantity: str
    #: ``sensors``, ``status``, ``commands`` or ``diagnosis``
    section: str
    frame: FrameLayout
    signal: SignalLayout
    #: the quantity's unit and the affine map ``quantity = dbc_value * gain + bias``
    unit: str
    gain: float
    bias: float
    #: the page (selector value) the map puts the quantity on; None: every page of its signal
    page: int | None = None

    @property
    def pages(self) -> tuple[int, ...] | None:
        """The pages the quantity travels on (None: a plain frame, or a signal on every page)."""
        return (self.page,) if self.page is not None else self.signal.mux_ids

    def on_page(self, page: int) -> bool:
        """True when the quantity travels on page ``page`` of its (multiplexed) frame."""
        pages = self.pages
        return pages is None or page in pages

    @property
    def key(self) -> str:
        """The map key, ``sensors.map_kpa``."""
        return f"{self.section}.{self.quantity}"

    @property
    def factor(self) -> float:
        """One raw LSB in the quantity's unit."""
        return self.signal.scale * self.gain

    @property
    def offset(self) -> float:
        """The value of raw 0 in the quantity's unit."""
        return self.signal.offset * self.gain + self.bias

    def range(self) -> tuple[float | None, float | None]:
        """The DBC range ``[minimum, maximum]`` in the quantity's unit (None: unbounded)."""
        ends = [None if v is None else v * self.gain + self.bias
                for v in (self.signal.minimum, self.signal.maximum)]
        return (ends[0], ends[1]) if self.gain > 0 else (ends[1], ends[0])


@dataclass(frozen=True)
class MappedFrame:
    """A frame one side sends, with what the map puts on it."""

    layout: FrameLayout
    period_ns: int
    #: the quantities it carries, in DBC signal order
    signals: tuple[MappedSignal, ...]
    counter: SignalLayout | None
    #: reserved for end-to-end protection (``frames.<name>.e2e``), unread here
    e2e: Mapping[str, Any] | None
    #: a multiplexed frame's pages (selector values the DBC defines), ascending: sent one page
    #: per period, round-robin; empty for a plain frame
    pages: tuple[int, ...] = ()

    def page_signals(self, page: int) -> tuple[MappedSignal, ...]:
        """The quantities page ``page`` carries (all of them for a plain frame)."""
        return tuple(ms for ms in self.signals if ms.on_page(page))


@dataclass(frozen=True)
class CanMap:
    """A signal map resolved against a DBC: what each side sends and how it is scaled."""

    dbc: Dbc
    hil_node: str | None
    ecu_node: str | None
    sensors: dict[str, MappedSignal]
    status: dict[str, MappedSignal]
    commands: dict[str, MappedSignal]
    #: frames the HIL sends, DBC order: sensor frames, then the status frame, then (rest bus)
    #: the HIL node's other frames
    sensor_frames: tuple[MappedFrame, ...]
    status_frame: MappedFrame | None
    rest_frames: tuple[MappedFrame, ...]
    command_frame: MappedFrame | None
    #: the commands the map does not carry (from the open-loop configuration), Commands order
    open_loop_commands: tuple[str, ...]
    #: the sensor quantities the map does not carry (not sent)
    unsent_sensors: tuple[str, ...]
    #: the ECU's diagnosis frame (``ECU_Diag``) and signals; none without a ``diagnosis`` section
    diagnosis: dict[str, MappedSignal] = field(default_factory=dict)
    diag_frame: MappedFrame | None = None


def _target(value: Any, key: str, where: str) -> tuple[str, str, str | None, int | None]:
    unit = page = None
    if isinstance(value, Mapping):
        unknown = set(value) - set(TARGET_KEYS)
        if unknown or "signal" not in value:
            raise DbcError(f"{where}: {key}: expected FRAME.SIGNAL or {{signal: FRAME.SIGNAL, "
                           f"unit: UNIT, page: N}}, got {dict(value)!r}")
        unit = value.get("unit")
        page = value.get("page")
        if page is not None and (isinstance(page, bool) or not isinstance(page, int)
                                 or page < 0):
            raise DbcError(f"{where}: {key}.page: expected a selector value (an integer >= 0), "
                           f"got {page!r}")
        value = value["signal"]
    if not isinstance(value, str) or value.count(".") != 1 or value.startswith(".") \
            or value.endswith("."):
        raise DbcError(f"{where}: {key}: expected FRAME.SIGNAL, got {value!r}")
    frame, signal = value.split(".")
    return frame, signal, None if unit is None else str(unit), page


def check_map_structure(signal_map: Mapping[str, Any], where: str) -> None:
    """The map's keys and value forms (no DBC needed): what the configuration validates.

    :raises DbcError: naming the key and what was expected.
    """
    known = {*SECTIONS, "nodes", "frames"}
    for key in signal_map:
        if key not in known:
            raise DbcError(f"{where}: unknown key {key!r} (known: {', '.join(sorted(known))})")
    for section, quantities in SECTIONS.items():
        entries = signal_map.get(section) or {}
        if not isinstance(entries, Mapping):
            raise DbcError(f"{where}: {section}: expected a mapping quantity -> FRAME.SIGNAL")
        for q, value in entries.items():
            if q not in quantities:
                raise DbcError(f"{where}: {section}.{q}: unknown quantity (known: "
                               f"{', '.join(quantities)})")
            _target(value, f"{section}.{q}", where)
    egos = [q for q in EGO_QUANTITIES if q in (signal_map.get("sensors") or {})]
    if len(egos) > 1:
        raise DbcError(f"{where}: sensors: one EGO quantity at most (the narrowband voltage "
                       f"ego_v, or the wideband ego_lambda or ego_afr), got {', '.join(egos)}")
    nodes = signal_map.get("nodes") or {}
    if not isinstance(nodes, Mapping) or set(nodes) - {"hil", "ecu"}:
        raise DbcError(f"{where}: nodes: expected {{hil: NODE, ecu: NODE}}, got {nodes!r}")
    frames = signal_map.get("frames") or {}
    if not isinstance(frames, Mapping):
        raise DbcError(f"{where}: frames: expected a mapping FRAME -> settings")
    for name, settings in frames.items():
        if not isinstance(settings, Mapping) or set(settings) - set(FRAME_KEYS):
            raise DbcError(f"{where}: frames.{name}: expected a mapping with keys "
                           f"{', '.join(FRAME_KEYS)}, got {settings!r}")
        period = settings.get("period_ms")
        if period is not None and (isinstance(period, bool) or not isinstance(period, int | float)
                                   or not 0 < period <= 65535):
            raise DbcError(f"{where}: frames.{name}.period_ms: expected a number in (0, 65535] "
                           f"ms, got {period!r}")


def frame_pages(frame: FrameLayout) -> tuple[int, ...]:
    """The pages (selector values) a multiplexed frame's DBC defines, ascending; () if plain."""
    if frame.selector is None:
        return ()
    return tuple(sorted({i for s in frame.signals if s.mux_ids for i in s.mux_ids}))


def _check_page(dbc: Dbc, frame: FrameLayout, sig: SignalLayout, section: str, key: str,
                page: int | None) -> None:
    """A signal on a page: only sensors, never the selector, and an existing page."""
    where = f'{dbc.path}: signal "{sig.name}" of message {frame.label}'
    if frame.selector is None:
        if page is not None:
            raise DbcError(f"{where}: {key}.page = {page}, but the message is not multiplexed")
        return
    if sig.is_multiplexer:
        raise DbcError(f"{where} is the multiplexer selector: it cannot carry {key} (the HIL "
                       "sets it to the page it sends)")
    if section != "sensors" and sig.mux_ids is not None:
        raise DbcError(f"{where} is on page(s) {', '.join(map(str, sig.mux_ids))} of selector "
                       f'"{frame.selector.name}": multiplexed {section} signals are not '
                       f"supported ({key}); only sensor frames are sent page by page")
    if page is not None:
        pages = sig.mux_ids if sig.mux_ids is not None else frame_pages(frame)
        if page not in pages:
            raise DbcError(
                f"{where} is on page(s) {', '.join(map(str, pages))} of selector "
                f'"{frame.selector.name}": {key}.page = {page} does not exist there')


def _map_signal(dbc: Dbc, section: str, quantity: str, value: Any, where: str) -> MappedSignal:
    key = f"{section}.{quantity}"
    frame_name, signal_name, unit_text, page = _target(value, key, where)
    sig = dbc.signal(frame_name, signal_name, key)
    frame = dbc.frame(frame_name)
    _check_page(dbc, frame, sig, section, key, page)
    want = SECTIONS[section][quantity]
    have = sig.unit if unit_text is None else unit_text
    if section in ("status", "diagnosis"):
        return MappedSignal(quantity, section, frame, sig, "", 1.0, 0.0)
    try:
        gain, bias = conversion(have, want)
    except UnitError as err:
        dim = dimension(want)
        raise UnitError(
            f'{dbc.path}: signal "{signal_name}" of message {frame.label} has unit "{have}", '
            f"expected a {dim} unit ({', '.join(units_of(dim))}) for {key}: {err}"
        ) from None
    return MappedSignal(quantity, section, frame, sig, canonical(want), gain, bias, page)


def _period_ns(frame: FrameLayout, settings: Mapping[str, Any], dbc: Dbc, use: str) -> int:
    period = settings.get("period_ms", frame.cycle_time_ms)
    if not period:
        raise DbcError(
            f"{dbc.path}: message {frame.label} ({use}) has no period: no GenMsgCycleTime in the "
            f"DBC and no signal map frames.{frame.name}.period_ms"
        )
    return round(float(period) * NS_PER_MS)


def resolve(
    dbc: Dbc, signal_map: Mapping[str, Any] | None = None, *, rest_bus: bool = False,
    where: str = "can.signal_map",
) -> CanMap:
    """Check ``signal_map`` (default :data:`DEFAULT_MAP`) against ``dbc`` and compile it.

    :param rest_bus: also send every other frame of the HIL's node at its period (start values).
    :param where: how errors name the map (the configuration key or file).
    :raises DbcError: naming the file, frame, signal and what is wrong: a missing frame or
        signal, a wrong unit (:class:`~hil.errors.UnitError`), a missing period, a frame sent by
        both HIL and ECU, a signal used twice, commands (or diagnosis) spread over frames.
    """
    # no map: the shipped one, with the ECU_Diag frame when the DBC has it (hil.can.dtc)
    smap = signal_map if signal_map is not None else with_default_diagnosis(DEFAULT_MAP, dbc.by_name)
    check_map_structure(smap, where)
    mapped: dict[str, dict[str, MappedSignal]] = {}
    used: dict[tuple[str, str], str] = {}
    for section in SECTIONS:
        mapped[section] = {}
        for quantity, value in (smap.get(section) or {}).items():
            ms = _map_signal(dbc, section, quantity, value, where)
            spot = (ms.frame.name, ms.signal.name)
            if spot in used:
                raise DbcError(f'{where}: {ms.key} and {used[spot]} both name signal '
                               f'"{ms.signal.name}" of message {ms.frame.label}')
            used[spot] = ms.key
            mapped[section][quantity] = ms
    settings: Mapping[str, Mapping[str, Any]] = smap.get("frames") or {}
    for name in settings:
        dbc.frame(name, f"frames.{name}")
    hil_names = {ms.frame.name for s in ("sensors", "status") for ms in mapped[s].values()}
    ecu_names = {ms.frame.name for ms in mapped["commands"].values()}
    diag_names = {ms.frame.name for ms in mapped["diagnosis"].values()}
    if len(diag_names) > 1 or diag_names & (hil_names | ecu_names):
        raise DbcError(f"{where}: the diagnosis signals must travel in one ECU frame of their "
                       f"own, found them in {', '.join(sorted(diag_names))}")
    both = hil_names & ecu_names
    if both:
        name = sorted(both)[0]
        raise DbcError(f"{where}: message {dbc.frame(name).label} carries sensors (HIL) and "
                       "commands (ECU): a frame has one sender")
    if len(ecu_names) > 1:
        raise DbcError(f"{where}: the commands must travel in one frame, found them in "
                       f"{', '.join(sorted(ecu_names))}")
    nodes = smap.get("nodes") or {}
    hil_node = nodes.get("hil") or _common_sender(dbc, hil_names)
    ecu_node = nodes.get("ecu") or _common_sender(dbc, ecu_names)
    if hil_node == ecu_node and not (nodes.get("hil") and nodes.get("ecu")):
        hil_node = ecu_node = None  # a DBC without senders (Vector__XXX): nothing to check
    for names, node, other, side in ((hil_names, hil_node, ecu_node, "HIL"),
                                     (ecu_names | diag_names, ecu_node, hil_node, "ECU")):
        for name in sorted(names):
            frame = dbc.frame(name)
            if other is not None and other in frame.senders and node != other:
                raise DbcError(
                    f"{dbc.path}: message {frame.label} is sent by {', '.join(frame.senders)}: "
                    f"the map makes the {side} ({node}) send it, but {other} sends it too "
                    "(an id sent by both HIL and ECU)"
                )
    if hil_node is not None and ecu_node is not None and hil_node == ecu_node:
        raise DbcError(f"{where}: nodes: HIL and ECU are both {hil_node!r}")

    def frame_of(layout: FrameLayout, section_names: tuple[str, ...], use: str) -> MappedFrame:
        conf = settings.get(layout.name, {})
        counter = None
        if conf.get("alive_counter"):
            counter = dbc.signal(layout.name, str(conf["alive_counter"]),
                                 f"frames.{layout.name}.alive_counter")
            if counter.is_float or counter.is_signed or counter.length > 16:
                raise DbcError(f'{dbc.path}: alive counter "{counter.name}" of message '
                               f"{layout.label}: expected an unsigned integer signal of at most "
                               f"16 bits, got {counter.length} bits"
                               f"{' signed' if counter.is_signed else ''}"
                               f"{' float' if counter.is_float else ''}")
            if (layout.name, counter.name) in used:
                raise DbcError(f'{where}: frames.{layout.name}.alive_counter "{counter.name}" is '
                               f"also {used[(layout.name, counter.name)]}")
            if counter.mux_ids is not None or counter.is_multiplexer:
                raise DbcError(f'{dbc.path}: alive counter "{counter.name}" of message '
                               f"{layout.label} is not on every page of the multiplexed frame "
                               "(it must count every frame sent)")
        sigs = tuple(ms for s in section_names for ms in mapped[s].values()
                     if ms.frame is layout)
        order = {sig.name: i for i, sig in enumerate(layout.signals)}
        sigs = tuple(sorted(sigs, key=lambda ms: order[ms.signal.name]))
        return MappedFrame(layout, _period_ns(layout, conf, dbc, use), sigs, counter,
                           conf.get("e2e"), frame_pages(layout))

    status_names = {ms.frame.name for ms in mapped["status"].values()}
    if len(status_names) > 1:
        raise DbcError(f"{where}: the status signals must travel in one frame, found them in "
                       f"{', '.join(sorted(status_names))}")
    sensor_names = {ms.frame.name for ms in mapped["sensors"].values()}
    if sensor_names & status_names:
        raise DbcError(f"{where}: message {dbc.frame(sorted(sensor_names & status_names)[0]).label}"
                       " carries sensor and status signals: keep the status in its own frame")
    sensor_frames = tuple(frame_of(f, ("sensors",), "sensor frame")
                          for f in dbc.frames if f.name in sensor_names)
    status_frame = next((frame_of(f, ("status",), "status frame")
                         for f in dbc.frames if f.name in status_names), None)
    command_frame = next((frame_of(f, ("commands",), "command frame")
                          for f in dbc.frames if f.name in ecu_names), None)
    diag_frame = next((frame_of(f, ("diagnosis",), "diagnosis frame") for f in dbc.frames
                       if f.name in diag_names), None)
    rest: tuple[MappedFrame, ...] = ()
    if rest_bus:
        if hil_node is None:
            raise DbcError(f"{where}: rest bus: no HIL node (name it in nodes.hil)")
        rest = tuple(frame_of(f, (), "rest-bus frame") for f in dbc.frames
                     if hil_node in f.senders and f.name not in hil_names)
    return CanMap(
        dbc=dbc, hil_node=hil_node, ecu_node=ecu_node,
        sensors=mapped["sensors"], status=mapped["status"], commands=mapped["commands"],
        sensor_frames=sensor_frames, status_frame=status_frame, rest_frames=rest,
        command_frame=command_frame, diagnosis=mapped["diagnosis"], diag_frame=diag_frame,
        open_loop_commands=tuple(q for q in COMMANDS if q not in mapped["commands"]),
        unsent_sensors=tuple(q for q in SENSORS if q not in mapped["sensors"]
                             and not (q in EGO_QUANTITIES and any(
                                 e in mapped["sensors"] for e in EGO_QUANTITIES))),
    )


def _common_sender(dbc: Dbc, names: set[str]) -> str | None:
    senders = {s for n in names for s in dbc.frame(n).senders}
    return senders.pop() if len(senders) == 1 else None


__all__ = [
    "COMMANDS", "DEFAULT_MAP", "EGO_QUANTITIES", "FRAME_KEYS", "SECTIONS", "SENSORS", "STATUS",
    "TARGET_KEYS", "CanMap", "MappedFrame", "MappedSignal", "check_map_structure", "frame_pages",
    "resolve",
]
