"""Timed actions of the real-time target (:class:`hil.runner.wallclock.TimedAction`) on a fake
clock: the target runs each at its first tick at or after its model time and stamps the event at
that model time, the clock of its own events, also when the wall clock ran ahead (a host stall
resynchronised the schedule)."""

from __future__ import annotations

import itertools

import can
import numpy as np

from hil.config import Config
from hil.io.actuators import Commands
from hil.rt.record import N_FIELDS
from hil.runner.datapath import DataPath
from hil.runner.wallclock import TargetWork, TimedAction
from hil.scenario import load_scenario

_channels = itertools.count()
CMD = Commands(2.5, 312.0, 30.0, 0.0, 32.5)
TICK_NS = 500_000


def test_actions_run_at_model_time_and_share_the_targets_clock(cfg: Config) -> None:
    dp = DataPath(cfg, load_scenario("idle"), dt_s=5e-4, record_period_s=1e-3, seed=0,
                  with_ecu=True, record_rows=200)
    dp.initialise()
    channel = f"hil-actions-test-{next(_channels)}"
    ecu = can.Bus(interface="virtual", channel=channel)
    hil = can.Bus(interface="virtual", channel=channel)
    silent = [False]
    ran: list[tuple[str, int]] = []

    def act(kind: str, value: bool) -> TimedAction:
        def run() -> None:
            silent[0] = value
            ran.append((kind, dp.step_index))
        return TimedAction(0.030 if value else 0.060, kind, f"ECU {kind}", run)

    work = TargetWork(dp, hil, actions=[act("ecu_resumed", False), act("ecu_silent", True)])
    now = [0]
    work.clock = lambda: now[0]
    stamps = np.zeros(N_FIELDS, dtype=np.int64)
    wall_ns = 0
    try:
        for k in range(200):
            # a host stall at tick 70 (during the silence): the wall clock jumps 40 ms, the
            # schedule resynchronises and the model makes one step, so model time lags by 40 ms
            wall_ns += TICK_NS + (40_000_000 if k == 70 else 0)
            now[0] = wall_ns
            if not silent[0]:
                ecu.send(dp.codec.encode_command(CMD, k))
            work.tick(k, 1, stamps)
            while ecu.recv(0.0) is not None:  # the sensor frames
                pass
    finally:
        ecu.shutdown()
        hil.shutdown()
    # each action once, at the first step at or after its model time (0.030 s = step 60)
    assert ran == [("ecu_silent", 60), ("ecu_resumed", 120)]
    events = {e["kind"]: e for e in reversed(dp.events)}  # the first of each kind
    assert events["ecu_silent"]["t_s"] == 60 * dp.dt_s and events["ecu_silent"]["step"] == 60
    assert events["ecu_resumed"]["t_s"] == 120 * dp.dt_s
    # the target's reactions come after their causes on the one clock, although the timeout was
    # judged on the wall clock that ran 40 ms ahead of the model
    entered = [e["t_s"] for e in dp.events if e["kind"] == "fail_safe_entered"]
    left = [e["t_s"] for e in dp.events if e["kind"] == "fail_safe_left"]
    assert entered and left
    t_silent, t_resumed = events["ecu_silent"]["t_s"], events["ecu_resumed"]["t_s"]
    assert t_silent < entered[-1] <= t_resumed < left[-1]
    # the stall shows: entry came less than io.command_timeout_s of model time after the silence
    assert entered[-1] - t_silent < dp.io.command_timeout_s


def test_without_actions_the_tick_has_nothing_due(cfg: Config) -> None:
    dp = DataPath(cfg, load_scenario("idle"), dt_s=5e-4, record_period_s=1e-3, seed=0,
                  with_ecu=False, record_rows=10)
    dp.initialise()
    work = TargetWork(dp, can.Bus(interface="virtual", channel=f"hil-a-{next(_channels)}"))
    stamps = np.zeros(N_FIELDS, dtype=np.int64)
    try:
        for k in range(3):
            work.tick(k, 1, stamps)
    finally:
        work.bus.shutdown()
    assert dp.step_index == 3 and not [e for e in dp.events if e["kind"].startswith("ecu_")]
