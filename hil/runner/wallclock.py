"""The real-time HIL target: the data path at a 0.5 ms tick on the wall clock, over any python-can bus.

One tick (docs/architecture.md section 2): drain the command frames (bounded) -> actuators -> plant step(s)
-> sensors -> ADC -> encode the frames that are due -> send -> (bus log) -> wait. Sensor frames go
out from the loop itself at their DBC periods; there are no threads and no periodic tasks. While
the loop waits for the next release it waits on the bus (:meth:`TargetWork.wait`) and handles the
ECU's frames as they arrive, as a CAN receive interrupt would, so a tick does not pay for
reading (on a socket bus 15-40 us a frame); what arrives in the last part of the wait is left to
the tick's bounded drain. The
scheduler (:mod:`hil.rt.scheduler`) owns the clock, the overrun policy and the per-tick record;
this module owns the work of a tick and the run around it (bus, logs, report).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import can
import numpy as np

from hil.can.bus import open_bus
from hil.config import Config
from hil.errors import BusError, HilError
from hil.rt.record import PH_ENCODE, PH_MODEL, PH_RECORD, PH_RX, PH_TX
from hil.rt.report import build_report, plot_histogram, write_report
from hil.rt.scheduler import LIVE_OVERRUNS, RealTimeLoop, StopFlag, install_stop_handlers
from hil.rt.settings import RtSettings
from hil.runner.datapath import DataPath
from hil.runner.recorder import write_log
from hil.scenario import Scenario, load_scenario

LOGGER = logging.getLogger(__name__)

#: a run without a duration keeps the first MAX_LOG_S of signal log (86 float64 columns at the
#: record period: 83 MB at 1 ms, all locked in RAM by mlockall); the deadline record is separate
MAX_LOG_S = 120.0


class TimedAction(NamedTuple):
    """Something a caller has the target do at a model time of the run (``hil test`` stopping
    the ECU process). The target runs it at its first tick whose model time (the log's
    ``time_s``) has reached ``at_s`` and logs the event ``kind`` at that model time, so the
    action and the target's own events share one clock even after a real-time violation."""

    at_s: float
    kind: str
    text: str
    #: called in the tick, before the bus is read: it must be short and must not raise
    run: Callable[[], None]


@dataclass(frozen=True)
class TargetOptions:
    """What one ``hil run`` does besides the configuration and the bus."""

    scenario: str = "paper_tipin"
    duration_s: float | None = None
    loop: bool = False
    report: str | None = None
    log: str | None = None
    record_period_s: float = 1e-3
    bus_log: str | None = None
    seed: int | None = 0
    open_loop: bool = False
    #: install SIGINT/SIGTERM handlers (only possible in the main thread)
    handle_signals: bool = True
    #: print progress lines (start, end)
    verbose: bool = True
    #: seconds of the host-floor probe before the run (:func:`hil.rt.attribution.probe_host_floor`)
    host_floor_s: float | None = None
    #: ``faults`` entries added to the scenario's own (docs/faults.md)
    faults: tuple[Any, ...] = ()
    #: actions at model times of the run, each logged as an event (:class:`TimedAction`)
    actions: tuple[TimedAction, ...] = ()

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> TargetOptions:
        """The options of ``hil run`` / ``hil demo``."""
        return cls(
            scenario=args.scenario,
            duration_s=args.duration,
            loop=bool(args.loop),
            report=args.report,
            log=args.log,
            record_period_s=args.record_period,
            bus_log=args.bus_log,
            seed=args.seed,
            open_loop=bool(getattr(args, "open_loop", False)),
            host_floor_s=getattr(args, "host_floor", None),
        )


class TargetWork:
    """The work of one tick, for :class:`hil.rt.scheduler.RealTimeLoop`.

    :param dp: the data path (initialised).
    :param bus: the CAN bus.
    :param writer: an optional python-can writer (``can.Logger``) for the bus log.
    :param settings: the ``realtime`` section (default: from ``dp.cfg``).
    :param actions: actions at model times of the run (:class:`TimedAction`).
    """

    def __init__(
        self,
        dp: DataPath,
        bus: can.BusABC,
        writer: can.Listener | None = None,
        settings: RtSettings | None = None,
        actions: Sequence[TimedAction] = (),
    ) -> None:
        self.dp = dp
        self.rt = settings if settings is not None else RtSettings.from_config(dp.cfg)
        self.bus = bus
        self.writer = writer
        self.loop: RealTimeLoop | None = None
        self._n_events = 0
        self._rx_for_log: list[can.Message] = []
        self.clock = time.perf_counter_ns
        self._rx_budget_ns = dp.io.rx_budget_ns
        self._rx_guard_ns = round(self.rt.rx_wait_guard_s * 1e9)
        self.sleep = time.sleep
        self._tap: _Tap | None = None
        self._actions = sorted(actions, key=lambda a: a.at_s)
        self._next_action_step = self._action_step()

    def _action_step(self) -> int:
        """The first model step at which the next action is due (never, when none is left)."""
        if not self._actions:
            return sys.maxsize
        return max(0, math.ceil(self._actions[0].at_s / self.dp.dt_s - 1e-9))

    def _run_actions(self) -> None:
        """Run the actions due at this tick's model time and log each as an event at it."""
        dp = self.dp
        t_s = dp.step_index * dp.dt_s
        while self._actions and self._action_step() <= dp.step_index:
            action = self._actions.pop(0)
            action.run()
            dp.events.append({"t_s": t_s, "step": dp.step_index, "kind": action.kind,
                              "text": f"{action.text} at t = {t_s:.4f} s"})
        self._next_action_step = self._action_step()

    def _reading_bus(self) -> Any:
        """The bus to read from: itself, or (with a bus log) a tap that also logs what it reads,
        built once per bus."""
        if self.writer is None:
            return self.bus
        if self._tap is None or self._tap.bus is not self.bus:
            self._tap = _Tap(self.bus, self.writer)
        return self._tap

    def wait(self, seconds: float) -> None:
        """The loop's coarse sleep (``realtime.rx_while_waiting``): wait on the bus and handle
        each command frame as it arrives, until ``rx_wait_guard_s`` before the end, then sleep
        the rest. Without an ECU, or with the setting off, a plain sleep.

        :param seconds: how long to wait, s.
        """
        clock = self.clock
        end = clock() + round(seconds * 1e9)
        dp = self.dp
        if dp.with_ecu and self.rt.rx_while_waiting:
            stop = end - self._rx_guard_ns
            bus = self._reading_bus()
            receive = dp.receiver.receive
            now = clock()
            while now < stop and receive(bus, (stop - now) * 1e-9, clock):
                now = clock()
        rest = end - clock()
        if rest > 0:
            self.sleep(rest * 1e-9)

    def tick(self, k: int, n_model_steps: int, stamps: np.ndarray) -> None:
        """Release ``k``: rx, ``n_model_steps`` plant steps, encode, tx, bus log.

        :param k: the release (tick) number.
        :param n_model_steps: model steps this tick (more than one when catching up).
        :param stamps: int64 phase time stamps of the tick, filled at the ``PH_*`` indices.
        """
        dp, clock = self.dp, self.clock
        now = clock()
        if dp.step_index >= self._next_action_step:
            self._run_actions()
        bus = self._reading_bus() if dp.with_ecu else None
        # reading and sending are the costly phases on a socket bus: by default a tick that
        # sends does not read (realtime.rx_on_tx_ticks), so no tick pays for both
        drain = self.rt.rx_on_tx_ticks or not dp.transmitter.due_now(now)
        dp.service_commands(bus, now, drain=drain, rx_budget_ns=self._rx_budget_ns)
        stamps[PH_RX] = clock()
        dp.advance(n_model_steps)
        stamps[PH_MODEL] = clock()
        loop = self.loop
        overruns = int(loop.live[LIVE_OVERRUNS]) if loop is not None else 0
        msgs = dp.encode_due_frames(now, k, overruns)
        if msgs:
            wall_s = time.time()  # bus logs and receivers expect epoch timestamps
            for msg in msgs:
                msg.timestamp = wall_s
        stamps[PH_ENCODE] = clock()
        dp.send_frames(self.bus, msgs)
        stamps[PH_TX] = clock()
        if self.writer is not None:
            for msg in msgs:
                self.writer.on_message_received(msg)
        if len(dp.events) != self._n_events and loop is not None:
            for e in dp.events[self._n_events :]:
                loop.add_event(k, str(e["kind"]), t_s=round(float(e["t_s"]), 6), text=e["text"])
            self._n_events = len(dp.events)
        stamps[PH_RECORD] = clock()


class _Tap:
    """A read-only view of a bus whose ``recv`` also hands every frame to a bus-log writer."""

    def __init__(self, bus: can.BusABC, writer: can.Listener) -> None:
        self.bus = bus
        self._writer = writer

    def recv(self, timeout: float | None = None) -> can.Message | None:
        msg = self.bus.recv(timeout)
        if msg is not None:
            self._writer.on_message_received(msg)
        return msg


def _discard_queued(bus: can.BusABC, max_frames: int = 100_000) -> int:
    """Drop what queued up during the set-up (JIT, trim): commands computed before any sensor
    frame existed must not be applied as fresh ones at the first ticks."""
    n = 0
    while n < max_frames and bus.recv(0.0) is not None:
        n += 1
    return n


def prepare(cfg: Config, options: TargetOptions) -> tuple[DataPath, Scenario, float | None]:
    """Build and initialise the data path for a real-time run (not real-time work: JIT, trim)."""
    scenario = load_scenario(options.scenario)
    if options.loop and not scenario.loop:
        scenario = dataclasses.replace(scenario, loop=True)
    duration_s = options.duration_s
    if duration_s is None and not scenario.loop:
        duration_s = scenario.duration_s
    log_s = duration_s if duration_s is not None else MAX_LOG_S
    dp = DataPath(
        cfg, scenario, dt_s=float(cfg.get("realtime.period_s")),
        record_period_s=options.record_period_s, seed=options.seed,
        with_ecu=not options.open_loop,
        record_rows=math.ceil(log_s / options.record_period_s) + 2, faults=options.faults,
    )
    dp.initialise()
    _warm_up(dp)
    return dp, scenario, duration_s


def _warm_up(dp: DataPath) -> None:
    """Run every code path once (JIT, cantools, python-can) on a throw-away copy of the state.

    The state arrays are restored afterwards, so the run starts exactly at the trimmed state.
    """
    saved = [a.copy() for a in dp.engine.st]
    saved_u, saved_y = dp.u.copy(), dp.y.copy()
    saved_ss = dp.sensors.state.copy()
    saved_row, saved_step = dp.rec_row, dp.step_index
    bus = can.Bus(interface="virtual", channel=f"hil-warmup-{id(dp)}")
    try:
        for k in range(20):
            dp.service_commands(bus if dp.with_ecu else None, k * dp.dt_ns)
            dp.advance(1)
            dp.encode_due_frames(k * dp.dt_ns, k, 0)
    finally:
        bus.shutdown()
    for arr, old in zip(dp.engine.st, saved, strict=True):
        arr[...] = old
    dp.u[:], dp.y[:] = saved_u, saved_y
    dp.sensors.state[:] = saved_ss
    dp.rec_row, dp.step_index = saved_row, saved_step
    dp.rec[saved_row:] = 0.0
    dp.reset_run_state()


def run_target(
    cfg: Config,
    bus_config: dict[str, Any],
    options: TargetOptions,
    *,
    bus: can.BusABC | None = None,
    stop_flag: StopFlag | None = None,
    before_start: Callable[[], None] | None = None,
) -> dict[str, Any]:
    """Run the real-time target and return the deadline report (also written when asked).

    :param bus_config: keyword arguments for :func:`can.Bus` (ignored when ``bus`` is given).
    :param bus: an already open bus (tests, the demo's in-process virtual bus).
    :param stop_flag: set it from another thread to end the run (default: the loop's own).
    :param before_start: called once everything is set up and the bus is open, just before the
        clock starts (the demo waits there for its ECU process's first command, so the ECU's
        start-up and the target's set-up overlap); a :class:`HilError` it raises ends the call
        with no report.
    :raises BusError: when the bus cannot be opened.
    :raises RealTimeViolation: under ``on_violation: stop`` (the report is written first).
    """
    dp, scenario, duration_s = prepare(cfg, options)
    settings = RtSettings.from_config(cfg.tree["realtime"])
    host_floor = None  # before the bus opens: nothing queues up on it meanwhile
    if options.host_floor_s:
        from hil.rt.attribution import probe_host_floor

        host_floor = probe_host_floor(options.host_floor_s, settings)
        if options.verbose:
            sys.stderr.write(f"hil run: host floor ({options.host_floor_s:g} s of a 40 us loop): "
                             f"wake-up p99 {host_floor['wakeup_p99_us']} us, overruns "
                             f"{host_floor['overrun_pct']} %\n")
    own_bus = bus is None
    if bus is None:
        # no kernel filters: a frame with an unknown id must reach the receiver to be counted
        # (the drain is bounded per tick, so foreign traffic cannot starve the loop)
        bus = open_bus(**bus_config)
    raw_bus = bus
    bus = dp.wrap_bus(bus)  # behind the bus-fault gateway when bus faults are configured
    writer: can.Listener | None = None
    if options.bus_log:
        Path(options.bus_log).parent.mkdir(parents=True, exist_ok=True)
        writer = can.Logger(options.bus_log)
    work = TargetWork(dp, bus, writer, settings, options.actions)
    loop = RealTimeLoop(settings, work, sleep=work.wait)
    if stop_flag is not None:
        loop.stop_flag = stop_flag
    work.loop = loop
    restore = None
    if options.handle_signals:
        try:
            restore = install_stop_handlers(loop.stop_flag)
        except ValueError:  # not the main thread: the caller stops us through stop_flag
            restore = None
    if options.verbose:
        until = f"{duration_s:g} s" if duration_s is not None else "Ctrl-C"
        sys.stderr.write(
            f"hil run: {scenario.source or options.scenario} at {settings.period_s * 1e3:g} ms "
            f"on {getattr(bus, 'channel_info', bus)}, until {until}\n"
        )
    violation: HilError | None = None
    try:
        if before_start is not None:
            before_start()
        _discard_queued(raw_bus)
        loop.run(duration_s=duration_s)
    except HilError as err:  # RealTimeViolation under the stop policy: report, then re-raise
        if loop.result is None:  # before the clock started: nothing to report
            raise
        violation = err
    finally:
        if restore is not None:
            restore()
        if writer is not None:
            writer.stop()
        if bus is not raw_bus:
            bus.shutdown()  # the gateway's front (leaves the real bus alone)
        if own_bus:
            raw_bus.shutdown()
    assert loop.result is not None
    # the loop's events (fail-safe, stall, violations) are in loop.result already
    report = build_report(loop.result, config_digest=cfg.digest, can=dp.can_counters(),
                          host_floor=host_floor)
    report["run"]["scenario"] = str(scenario.source or options.scenario)
    report["run"]["model_time_s"] = dp.step_index * dp.dt_s
    if dp.stalled_at_s is not None:
        report["run"]["engine_stalled_at_s"] = dp.stalled_at_s
    else:  # absent with the reason, never a null (a formatter takes every figure as a number)
        report["run"].setdefault("absent", {})["engine_stalled_at_s"] = "the engine did not stall"
    if dp.faults is not None:
        report["faults"] = dp.faults.summary()
    if options.report:
        path = write_report(report, options.report)
        try:
            plot_histogram(report, Path(path).with_suffix(".png"))
        except ImportError as err:  # the plot extra is optional
            LOGGER.warning("no histogram plot: %s", err)
    if options.log:
        Path(options.log).parent.mkdir(parents=True, exist_ok=True)
        write_log(dp.result({"mode": "real time", "dt_s": dp.dt_s}), options.log)
    if violation is not None:
        raise violation
    return report


__all__ = ["BusError", "TargetOptions", "TargetWork", "TimedAction", "prepare", "run_target"]
