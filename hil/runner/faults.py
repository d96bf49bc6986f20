"""The faults of one run: the sensor/actuator injector, the bus-fault gateway, events, log columns.

:class:`RunFaults` is built by :class:`~hil.runner.datapath.DataPath` from the scenario's
``faults:`` list plus any entries the caller adds (the Python API: ``simulate(..., faults=[...])``
or :meth:`RunFaults.insert`). The list is read once: :func:`~hil.can.bus_faults_schedule.
parse_can_faults` takes the ``can.*`` entries, :func:`~hil.io.faults_spec.parse_io_faults` the
rest, both through the one entry parser :func:`hil.can.fault_entry.parse_entry`.

- **Sensor faults** act on the sensor state the ADC samples (:meth:`SensorOutput.encode_due`),
  at the frame's own sample time.
- **Actuator faults** are the last writer of ``u``, applied to the composed values at every
  command service (:class:`~hil.io.command_input.CommandInput`).
- **Bus faults** wrap the HIL's bus in a :class:`~hil.can.bus_faults_bus.FaultBus`: the frames
  the HIL sends go through the send side, the command frames through the receive side before the
  receiver reads them (a gateway between bus and target).

Every fault runs on the **model clock** (virtual time in lockstep; the real-time target's model
time, which follows the wall clock from the start of the run), so one schedule means the same in
both clocks. Random draws come from streams spawned from the run seed (the ADC noise keeps its own
stream): the same seed and schedule give the same run. Nothing here runs when no fault is
configured.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Final

import can
import numpy as np

from hil.can.bus_faults import FaultFrame, FaultGateway
from hil.can.bus_faults_bus import FaultBus
from hil.can.bus_faults_schedule import (
    BusFault,
    FaultEvent,
    FaultKind,
    FaultTimeline,
    parse_can_faults,
)
from hil.can.e2e_config import E2eConfig
from hil.can.e2e_signal import SignalPosition
from hil.can.layout import FrameLayout
from hil.config import Config
from hil.io.actuators import ActuatorModel
from hil.io.faults import LOG_COLUMNS as IO_COLUMNS
from hil.io.faults import IoFaultInjector, log_column
from hil.io.faults_spec import KIND_CODES, parse_io_faults
from hil.scenario import Scenario

__all__ = ["BUS_KIND_CODES", "RunFaults", "counter_position", "needs_python_path"]

#: the code of each bus-fault kind in its ``fault_can_<Frame>`` log column (0 = none)
BUS_KIND_CODES: Final = {k.value: i for i, k in enumerate(FaultKind, start=1)}


def needs_python_path(cfg: Config, scenario: Scenario, faults: Sequence[Any] = ()) -> bool:
    """True when a run of ``scenario`` under ``cfg`` (plus the caller's ``faults`` entries)
    needs the Python data path of :class:`~hil.runner.datapath.DataPath` at its I/O events:
    it has faults, or the signal map gives some frame AUTOSAR E2E (``frames.<name>.e2e``).
    False: nothing of either is configured, and a faster path that leaves them out (a fused
    lockstep loop) may take the run. :attr:`DataPath.needs_python_path` is the same answer for
    a built data path.

    :param cfg: the validated configuration.
    :param scenario: the scenario (its ``faults`` list).
    :param faults: entries the caller adds (``simulate(..., faults=...)``).
    """
    if scenario.faults or faults:
        return True
    smap = cfg.tree.get("can", {}).get("signal_map") or {}
    frames = smap.get("frames") or {}
    return any(isinstance(conf, Mapping) and conf.get("e2e") is not None
               for conf in frames.values())


def counter_position(layout: FrameLayout, name: str | None) -> SignalPosition | None:
    """The raw position of a frame's counter signal (for the counter faults), or None."""
    if name is None:
        return None
    sig = layout.by_name[name]
    return SignalPosition(sig.start, sig.length, "big_endian" if sig.big_endian else "little_endian")


class RunFaults:
    """The sensor, actuator and bus faults of one run.

    :param entries: the ``faults`` entries (scenario list and caller's), in order.
    :param seed: the run seed (None: not reproducible, as the ADC noise).
    :param vref_v: the ADC reference (``sensors.adc.vref_v``).
    :param actuators: the run's actuator model (``stuck`` with ``value_pct``).
    :raises ConfigError: a bad entry, named by its index.
    """

    def __init__(
        self,
        entries: Sequence[Any],
        *,
        seed: int | None,
        vref_v: float,
        actuators: ActuatorModel,
    ) -> None:
        self.entries = list(entries)
        can_faults, others = parse_can_faults(self.entries)
        self.can_faults: list[BusFault] = can_faults
        streams = np.random.SeedSequence(seed).spawn(2) if seed is not None else [None, None]
        io_rng = np.random.default_rng(streams[0])
        self._bus_seed = streams[1]
        self.io = IoFaultInjector(parse_io_faults(others), seed=io_rng, vref_v=vref_v,
                                  actuators=actuators)
        self.gateway: FaultGateway | None = None
        self._timeline = FaultTimeline(self.can_faults)
        #: the model time the bus faults are judged at, ns (set by the data path before each
        #: send and receive)
        self.now_ns = 0

    # ---- what is configured --------------------------------------------------------------------
    @property
    def has_sensor_faults(self) -> bool:
        """Some sensor fault is scheduled (the ADC samples through :meth:`IoFaultInjector.apply_sensors`)."""
        return any(not f.target.startswith(("actuators.", "engine.")) for f in self.io.faults)

    @property
    def has_actuator_faults(self) -> bool:
        """Some actuator or engine fault is scheduled (the command input re-applies every service)."""
        return any(f.target.startswith(("actuators.", "engine.")) for f in self.io.faults)

    def insert(self, target: str, kind: str, *, at_s: float = 0.0, until_s: float | None = None,
               **params: Any) -> None:
        """Schedule one more sensor or actuator fault before the run (the Python API; bus faults
        go in the entries): ``faults.insert("sensors.map", "short_to_ground", at_s=1.5)``.

        :raises ConfigError: as the scenario form.
        """
        self.io.insert(target, kind, at_s=at_s, until_s=until_s, **params)

    # ---- the bus ------------------------------------------------------------------------------
    def wrap_bus(
        self,
        bus: can.BusABC,
        tx: Sequence[tuple[FrameLayout, str | None, E2eConfig | None]],
        rx: Sequence[tuple[FrameLayout, str | None, E2eConfig | None]],
    ) -> can.BusABC:
        """``bus`` behind the bus-fault gateway, or ``bus`` itself without bus faults.

        :param tx: per frame the HIL sends: its layout, counter signal and E2E configuration.
        :param rx: the same for the command frames.
        :raises ConfigError: a target that is not one of these frames, or a fault it cannot take.
        """
        if not self.can_faults:
            return bus

        def frames(items: Sequence[tuple[FrameLayout, str | None, E2eConfig | None]]
                   ) -> list[FaultFrame]:
            out = []
            for layout, counter, e2e in items:
                if e2e is not None:
                    out.append(FaultFrame.from_e2e(e2e, layout.frame_id, layout.is_extended))
                else:
                    pos = counter_position(layout, counter)
                    out.append(FaultFrame(layout.name, layout.frame_id, layout.is_extended, pos,
                                          None if pos is None else 1 << pos.length_bits))
            return out

        self.gateway = FaultGateway(bus, self.can_faults, tx_frames=frames(tx),
                                    rx_frames=frames(rx), rng=np.random.default_rng(self._bus_seed))
        clock: Callable[[], int] = lambda: self.now_ns  # noqa: E731 - the model clock
        return FaultBus(self.gateway, clock, shutdown_inner=False)

    # ---- events, log, report -------------------------------------------------------------------
    def events(self, t_s: float) -> list[FaultEvent]:
        """The fault window boundaries reached by ``t_s`` (model time) and not returned before."""
        self.io.active(t_s)  # moves the injector's marks up to t_s
        out = self.io.events()
        if self.can_faults:
            out += self._timeline.events(round(t_s * 1e9))
        out.sort(key=lambda e: (e.t_s, e.event != "fault_ended", e.index))
        return out

    def event_records(self, t_s: float, step: int) -> list[dict[str, Any]]:
        """:meth:`events` as the run's event records (``fault_started`` / ``fault_ended``)."""
        return [{"t_s": e.t_s, "step": step, "kind": e.event,
                 "text": f"fault {'started' if e.event == 'fault_started' else 'ended'} at "
                         f"t = {e.t_s:.4f} s: {e.kind} on {e.target} (faults[{e.index}])",
                 "target": e.target, "fault": e.kind, "index": e.index}
                for e in self.events(t_s)]

    def columns(self) -> tuple[str, ...]:
        """The log columns: ``fault_active``, one per sensor/actuator target, one per faulted frame."""
        frames = dict.fromkeys(f.target for f in self.can_faults)
        return (*IO_COLUMNS, *(log_column(t) for t in frames))

    def column_values(self, t_s: np.ndarray) -> np.ndarray:
        """The :meth:`columns` at the log's times ``t_s`` (the windows are known in advance, so
        the columns are computed from them after the run, exactly, at no cost per step).

        A column holds the kind code of the active fault on its target (the later entry's when
        several are active; :data:`~hil.io.faults_spec.KIND_CODES`, :data:`BUS_KIND_CODES`).
        """
        cols = self.columns()
        out = np.zeros((t_s.size, len(cols)))
        index = {name: j for j, name in enumerate(cols)}
        windows: list[tuple[str, float, float, int]] = []
        for f in self.io.faults:
            windows.append((f.target, f.at_s, math.inf if f.until_s is None else f.until_s,
                            KIND_CODES[f.kind]))
        for b in self.can_faults:
            windows.append((b.target, b.at_ns / 1e9,
                            math.inf if b.until_ns is None else b.until_ns / 1e9,
                            BUS_KIND_CODES[b.kind.value]))
        # the log's time column is rounded to the record period: judge the windows on the
        # step time the row was recorded at, as the run did
        for target, lo, hi, code in windows:
            on = (t_s >= lo - 1e-12) & (t_s < hi - 1e-12)
            out[on, index[log_column(target)]] = code
            out[on, 0] = 1.0
        return out

    def summary(self) -> dict[str, Any]:
        """The report's ``faults`` section: the schedule and what the bus faults did."""
        sched = [{"index": f.index, "target": f.target, "kind": f.kind, "at_s": f.at_s,
                  "until_s": f.until_s} for f in self.io.faults]
        sched += [{"index": b.index, "target": b.target, "kind": b.kind.value,
                   "at_s": b.at_ns / 1e9, "until_s": None if b.until_ns is None else b.until_ns / 1e9}
                  for b in self.can_faults]
        out: dict[str, Any] = {"scheduled": sorted(sched, key=lambda d: d["index"])}
        if self.gateway is not None:
            out["bus"] = {
                "acted": {f"{t} {k}": n for (t, k), n in sorted(self.gateway.counts.items())},
                "sent": self.gateway.sent,
                "error_frames_sent": self.gateway.error_frames_sent,
                "error_frames_not_sent": self.gateway.error_frames_not_sent,
            }
        return out

