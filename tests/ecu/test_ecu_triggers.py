"""The ECU's two triggers on a fake clock: the timer task on hil.rt's loop, the frame trigger's own
loop. Every time is the fake clock's, so these hold on any host."""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable
from typing import Any

import can
import pytest

from hil.ecu import EcuCalibration, EcuNode
from hil.ecu.triggers import RealtimeStats, ecu_loop_settings, run_on_frames, run_on_timer
from hil.rt.report import build_report

ENGINE1 = {"EngineSpeed": 2500.0, "ManifoldPressure": 25.0, "MassAirFlow": 15.2,
           "ThrottlePosition": 5.0, "MafSensorVoltage": 2.0, "Engine1Counter": 0}
ENGINE2 = {"EgoVoltage": 0.45, "ManifoldTemp": 27.0, "CoolantTemp": 90.0, "AmbientTemp": 25.0,
           "BaroPressure": 101.3, "Engine2Counter": 0}
P_NS = 5_000_000


class Clock:
    """Integer-ns fake clock: each read costs 1 us; sleep advances exactly."""

    def __init__(self) -> None:
        self.now_ns = 1_000_000_000

    def __call__(self) -> int:
        self.now_ns += 1_000
        return self.now_ns

    def sleep(self, seconds: float) -> None:
        self.now_ns += max(0, round(seconds * 1e9))


class ScriptedBus:
    """A bus on the fake clock: ``recv`` returns the scripted frames at their times (advancing
    the clock to them) or advances by the timeout; ``send`` records (clock, frame) and may cost
    extra time at chosen sends."""

    def __init__(self, clock: Clock, frames: list[tuple[int, can.Message]]) -> None:
        self.clock = clock
        self.frames = sorted(frames, key=lambda f: f[0])
        self.sent: list[tuple[int, can.Message]] = []
        self.diag_sent = 0
        self.send_cost_ns: dict[int, int] = {}
        self.on_send: Callable[[int], None] | None = None

    def recv(self, timeout: float | None = None) -> can.Message | None:
        limit = self.clock.now_ns + round((timeout or 0.0) * 1e9)
        if self.frames and self.frames[0][0] <= limit:
            at, msg = self.frames.pop(0)
            self.clock.now_ns = max(self.clock.now_ns, at)
            return msg
        self.clock.now_ns = max(self.clock.now_ns, limit)
        return None

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if msg.arbitration_id == 0x202:  # ECU_Diag (tests/ecu/test_diagnosis_node.py): not timed
            self.diag_sent += 1
            return
        n = len(self.sent)
        self.clock.now_ns += self.send_cost_ns.get(n, 0)
        self.sent.append((self.clock.now_ns, can.Message(arbitration_id=msg.arbitration_id,
                                                         data=bytes(msg.data),
                                                         timestamp=msg.timestamp)))
        if self.on_send is not None:
            self.on_send(n + 1)


def _frame(db: Any, name: str, values: dict[str, float]) -> can.Message:
    message = db.get_message_by_name(name)
    return can.Message(arbitration_id=message.frame_id, is_extended_id=False,
                       data=message.encode(values))


def _sensor_frames(db: Any, start_ns: int, n: int, offset_ns: int) -> list[tuple[int, can.Message]]:
    out = []
    for k in range(n):
        out.append((start_ns + k * P_NS + offset_ns, _frame(db, "HIL_Engine1", ENGINE1)))
        out.append((start_ns + k * P_NS + offset_ns + 10_000, _frame(db, "HIL_Engine2", ENGINE2)))
    return out


def _timer_run(db: Any, cal: EcuCalibration, n_ticks: int, bus_setup: Callable[[ScriptedBus], None]
               | None = None) -> tuple[RealtimeStats, ScriptedBus, Any]:
    clock = Clock()
    bus = ScriptedBus(clock, _sensor_frames(db, clock.now_ns, n_ticks + 5, 1_300_000))
    if bus_setup is not None:
        bus_setup(bus)
    node = EcuNode(db, cal)
    stats = RealtimeStats()
    settings = dataclasses.replace(ecu_loop_settings(cal.period_s), startup_s=0.0)
    loop = run_on_timer(node, bus, None, n_ticks * cal.period_s, stats, settings=settings,  # type: ignore[arg-type]
                        clock=clock, sleep=clock.sleep)
    return stats, bus, loop


def test_timer_steps_on_absolute_releases_at_exact_controller_times(
        db: Any, cal: EcuCalibration) -> None:
    stats, bus, loop = _timer_run(db, cal, 100)
    res = loop.result
    assert res is not None and res.stop_reason == "duration"
    assert res.ticks_released == res.ticks_executed == 100
    assert stats.cycles == stats.frames_sent == len(bus.sent) == 100
    assert (stats.overruns, stats.skipped_releases, stats.rx_errors, stats.tx_errors) == (0, 0, 0, 0)
    rows = res.recorder.rows()
    # each command goes out right after its release (the loop's row), at controller time k * P
    for (sent_ns, msg), row in zip(bus.sent, rows, strict=True):
        assert 0 <= sent_ns - row[1] < 100_000
        assert msg.timestamp == pytest.approx(row[0] * cal.period_s, abs=1e-12)
    # the sensor frames were taken in the wait, so the last step saw fresh ones (no fault)
    assert loop.work.node.last_outputs is not None and loop.work.node.last_outputs.faults == 0
    command = db.get_message_by_name("ECU_Command")
    assert [command.decode(m.data)["AliveCounter"] for _, m in bus.sent] == [
        k % 16 for k in range(100)]


def test_timer_overrun_skips_releases_and_counts_them(db: Any, cal: EcuCalibration) -> None:
    def slow_send(bus: ScriptedBus) -> None:
        bus.send_cost_ns[50] = 12_000_000  # the 51st send takes 12 ms: releases 51, 52 pass

    stats, bus, loop = _timer_run(db, cal, 100, slow_send)
    res = loop.result
    assert (stats.overruns, stats.skipped_releases) == (1, 2)
    c = res.counters
    assert (c["overrun_count"], c["skipped_releases"], c["model_steps_lost"]) == (1, 2, 2)
    # released = executed + skipped; the skipped releases are not replayed
    assert res.ticks_released == res.ticks_executed + c["skipped_releases"]
    times = [round(m.timestamp / cal.period_s) for _, m in bus.sent]
    assert 51 not in times and 52 not in times and times[50:52] == [50, 53]
    assert stats.cycles == len(bus.sent) == res.ticks_executed


def test_timer_report_is_a_deadline_report(db: Any, cal: EcuCalibration) -> None:
    stats, _, _ = _timer_run(db, cal, 40)
    assert stats.result is not None
    report = build_report(stats.result, can={})
    assert report["run"]["period_us"] == pytest.approx(cal.period_s * 1e6)
    assert report["run"]["ticks_executed"] == 40
    assert report["counters"]["overrun_count"] == 0
    assert "attribution" in report


def test_timer_stops_on_the_event(db: Any, cal: EcuCalibration) -> None:
    clock = Clock()
    bus = ScriptedBus(clock, [])
    event = threading.Event()
    bus.on_send = lambda n: event.set() if n == 7 else None
    stats = RealtimeStats()
    loop = run_on_timer(EcuNode(db, cal), bus, event, None, stats,  # type: ignore[arg-type]
                        clock=clock, sleep=clock.sleep)
    assert loop.result is not None and loop.result.stop_reason == "stop event"
    assert stats.cycles == stats.frames_sent == 7


def test_ecu_settings_scale_the_windows_to_wall_time() -> None:
    from hil.rt.settings import RtSettings

    base = RtSettings()
    s = ecu_loop_settings(5e-3, base)
    assert s.period_s == 5e-3 and s.overrun_mode == "skip" and s.cpu == -1
    assert s.startup_s == base.startup_s  # the start-up window is wall time already
    assert s.record_ticks * s.period_s == pytest.approx(base.record_ticks * base.period_s)
    assert s.spin_window_s < s.period_s


def test_frame_trigger_on_a_fake_clock(db: Any, cal: EcuCalibration) -> None:
    """``ecu.trigger: frame``: each HIL_Engine1 at least half a period after the last step starts
    a step at once; HIL_Engine2 does not; a second HIL_Engine1 right after the first does not;
    without HIL_Engine1 the ECU steps on its clock 1.5 periods (7.5 ms) after its last step."""
    clock = Clock()
    t0 = clock.now_ns
    frames = []
    # 20 ms of silence (steps at once, then every 7.5 ms), then 10 bursts 4 ms apart
    for i in range(10):
        at = t0 + 20_000_000 + i * 4_000_000
        frames.append((at, _frame(db, "HIL_Engine2", ENGINE2)))
        frames.append((at + 10_000, _frame(db, "HIL_Engine1", ENGINE1)))
        frames.append((at + 20_000, _frame(db, "HIL_Engine1", ENGINE1)))  # too soon
    bus = ScriptedBus(clock, frames)
    node = EcuNode(db, dataclasses.replace(cal, trigger="frame"))
    stats = RealtimeStats()
    run_on_frames(node, bus, None, 60_000_000, P_NS, stats, clock=clock,  # type: ignore[arg-type]
                  sleep=clock.sleep)
    assert stats.frame_triggered == 10
    assert stats.cycles == stats.frame_triggered + stats.timer_fallbacks == len(bus.sent)
    # fallbacks: at 0, 7.5, 15 ms before the frames, and on the clock after the last burst
    assert stats.timer_fallbacks >= 3
    starts = [at for at, m in frames if m.arbitration_id == 0x100][::2]
    answered = [sent for sent, _ in bus.sent if any(0 <= sent - s < 200_000 for s in starts)]
    assert len(answered) == 10  # each answered within 0.2 ms of its frame, not at a 5 ms release
