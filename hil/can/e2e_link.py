"""E2E protection of one node's frames, built from the signal map: protect what it sends, check
what it reads.

A frame is protected when the signal map gives it an ``e2e`` mapping (``frames.<name>.e2e``, the
keys of :class:`~hil.can.e2e_config.E2eConfig`). What the DBC already says is filled in, so a map
entry can be as short as ``e2e: {profile: P11, data_id: 0x200}``:

- ``length_bytes``: the DBC length;
- ``counter``: the position of ``counter_signal``, else of the frame's ``alive_counter``;
- ``crc``: the position of ``crc_signal``, else of the frame's one signal whose name ends in
  ``CRC`` (any case). **A frame whose DBC has no CRC signal is supervised on its counter alone**
  (``counter_only``), and :meth:`E2eLink.summary` says so (``protection: counter only`` and a
  ``note``);
- ``timeout_s``: two periods of the frame (one NONEWDATA or ERROR check per missed period pair).

Both sides use the same class: the HIL (:mod:`hil.io.rx`, :mod:`hil.io.sensor_output`) with
``side="hil"`` protects the sensor and status frames and checks the command frame; the
reference ECU (:mod:`hil.ecu.node`) with ``side="ecu"`` does the opposite.

Receivers run with ``errors_to_sm=False`` (:class:`~hil.can.e2e.E2eReceiver`): a frame that fails
its CRC or length is counted (ERROR) and never applied, and neither moves the counter reference
nor takes a window slot of its own; a period in which only such frames came is one ERROR check
at the timeout. So a flood of foreign or corrupt frames on the id cannot push the genuine
sender's stream out of VALID, while a sender whose every frame is corrupt is INVALID after the
window's worth of periods (docs/e2e.md, *Wired*).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from hil.can.e2e import E2eProtector, E2eReceiver
from hil.can.e2e_config import E2eConfig
from hil.can.e2e_signal import SignalPosition
from hil.can.layout import FrameLayout
from hil.can.signal_map import CanMap, MappedFrame
from hil.errors import ConfigError

__all__ = ["E2eLink", "frame_config", "signal_position"]

#: keys of an e2e mapping a counter-only fallback keeps
_COUNTER_KEYS = ("counter", "counter_signal", "length_bytes", "max_delta_counter", "timeout_s",
                 "window")


def signal_position(layout: FrameLayout, name: str) -> SignalPosition:
    """The raw position of DBC signal ``name`` of ``layout``.

    :raises ConfigError: when the frame has no such signal.
    """
    sig = layout.by_name.get(name)
    if sig is None:
        raise ConfigError(f"e2e frame {layout.name!r}: no signal {name!r} in the DBC (it has "
                          f"{', '.join(layout.by_name)})")
    return SignalPosition(sig.start, sig.length, "big_endian" if sig.big_endian else "little_endian")


def frame_config(mf: MappedFrame) -> tuple[E2eConfig, str | None]:
    """The frame's :class:`E2eConfig` with the DBC's facts filled in, and a note for the report
    (why the frame is counter only), or None.

    :raises ConfigError: a bad e2e mapping (named by frame and key).
    """
    layout = mf.layout
    raw = mf.e2e
    if not isinstance(raw, Mapping):
        raise ConfigError(f"e2e frame {layout.name!r}: expected a mapping of E2E keys, got {raw!r}")
    conf: dict[str, Any] = dict(raw)
    conf.setdefault("length_bytes", layout.length)
    counter = conf.get("counter_signal") or (mf.counter.name if mf.counter is not None else None)
    if "counter" not in conf and counter is not None:
        conf["counter"] = _as_mapping(signal_position(layout, counter))
        conf.setdefault("counter_signal", counter)
    if "timeout_s" not in conf and mf.period_ns > 0:
        conf["timeout_s"] = 2 * mf.period_ns / 1e9
    note = None
    profile = str(conf.get("profile", "")).lower()
    if profile != "counter_only" and "crc" not in conf:
        crc = conf.get("crc_signal") or next(
            (s.name for s in layout.signals if s.name.lower().endswith("crc")), None)
        if crc is None:
            note = (f"counter only: the DBC gives {layout.name} no CRC signal, so its "
                    f"{conf.get('profile')} protection falls back to the alive counter")
            conf = {k: v for k, v in conf.items() if k in _COUNTER_KEYS}
            conf["profile"] = "counter_only"
        else:
            conf["crc"] = _as_mapping(signal_position(layout, crc))
            conf["crc_signal"] = crc
    return E2eConfig.from_mapping(layout.name, conf), note


def _as_mapping(pos: SignalPosition) -> dict[str, Any]:
    return {"start_bit": pos.start_bit, "length": pos.length_bits, "byte_order": pos.byte_order}


class E2eLink:
    """The E2E protectors and receivers of one side of the link.

    :param cmap: the resolved signal map.
    :param side: ``"hil"`` (protect sensor and status frames, check the command frame) or
        ``"ecu"`` (the opposite).
    :raises ConfigError: a bad e2e mapping.
    """

    def __init__(self, cmap: CanMap, side: str) -> None:
        hil_frames = [*cmap.sensor_frames, *([cmap.status_frame] if cmap.status_frame else [])]
        ecu_frames = [cmap.command_frame] if cmap.command_frame is not None else []
        sent, read = (hil_frames, ecu_frames) if side == "hil" else (ecu_frames, hil_frames)
        self.configs: dict[str, E2eConfig] = {}
        self.notes: dict[str, str] = {}
        self.protectors: dict[tuple[int, bool], E2eProtector] = {}
        self.receivers: dict[tuple[int, bool], E2eReceiver] = {}
        for mf, into in [*((m, "tx") for m in sent), *((m, "rx") for m in read)]:
            if mf.e2e is None:
                continue
            config, note = frame_config(mf)
            key = (mf.layout.frame_id, mf.layout.is_extended)
            self.configs[mf.layout.name] = config
            if note is not None:
                self.notes[mf.layout.name] = note
            if into == "tx":
                self.protectors[key] = E2eProtector(config)
            else:
                self.receivers[key] = E2eReceiver(config, errors_to_sm=False)

    @property
    def active(self) -> bool:
        """True when some frame of this side is protected or checked."""
        return bool(self.configs)

    def protect(self, frame_id: int, is_extended: bool, data: bytearray) -> None:
        """Write counter and CRC into a frame this side sends (nothing for unprotected frames)."""
        p = self.protectors.get((frame_id, is_extended))
        if p is not None:
            p.protect(data)

    def check(self, frame_id: int, is_extended: bool, data: bytes | bytearray, now_ns: int) -> bool:
        """True when a received frame may be used: unprotected frames always, protected ones
        when :meth:`E2eReceiver.receive` accepts them."""
        r = self.receivers.get((frame_id, is_extended))
        return True if r is None else r.receive(data, now_ns)

    def poll(self, now_ns: int) -> None:
        """Feed the timeout checks of every receiver (once per cycle)."""
        for r in self.receivers.values():
            r.poll(now_ns)

    def valid(self, frame_id: int, is_extended: bool = False) -> bool:
        """True when the frame's state machine is VALID (or the frame is not checked)."""
        r = self.receivers.get((frame_id, is_extended))
        return True if r is None else r.valid

    def all_valid(self) -> bool:
        """True when every checked frame is VALID (the fail-safe decision)."""
        return all(r.valid for r in self.receivers.values())

    def summary(self) -> dict[str, Any]:
        """Per checked frame: :meth:`E2eReceiver.summary` (protection, statuses, states) plus the
        note of a counter-only fallback; per protected frame sent: its protection."""
        out: dict[str, Any] = {}
        for r in self.receivers.values():
            s = r.summary()
            if r.config.name in self.notes:
                s["note"] = self.notes[r.config.name]
            out[r.config.name] = s
        for p in self.protectors.values():
            name = p.config.name
            out[name] = {"frame": name, "protection": p.config.protection, "sent": True,
                         **({"note": self.notes[name]} if name in self.notes else {})}
        return out
