"""One real-time tick's rx policy (:class:`hil.target.realtime.TargetWork`) on a fake clock:
a tick that sends frames does not read the bus unless ``realtime.rx_on_tx_ticks`` says so."""

from __future__ import annotations

import itertools

import can
import numpy as np

from hil.config import load_config
from hil.io.actuators import Commands
from hil.rt.record import N_FIELDS
from hil.scenario import load_scenario
from hil.target.datapath import DataPath
from hil.target.realtime import TargetWork

_channels = itertools.count()
CMD = Commands(2.5, 312.0, 30.0, 0.0, 32.5)
TICK_NS = 500_000


def _tick_reads(rx_on_tx_ticks: bool) -> list[bool]:
    """For ticks 0..5 (HIL_Engine1 due at tick 0, HIL_Engine2 at tick 5): whether a command
    frame sent just before the tick had been read by the end of it."""
    cfg = load_config(overrides=[f"realtime.rx_on_tx_ticks={str(rx_on_tx_ticks).lower()}"])
    dp = DataPath(cfg, load_scenario("idle"), dt_s=5e-4, record_period_s=1e-3, seed=0,
                  with_ecu=True, record_rows=100)
    dp.initialise()
    channel = f"hil-tick-test-{next(_channels)}"
    ecu = can.Bus(interface="virtual", channel=channel)
    hil = can.Bus(interface="virtual", channel=channel)
    work = TargetWork(dp, hil)
    now = [0]
    work.clock = lambda: now[0]
    stamps = np.zeros(N_FIELDS, dtype=np.int64)
    read = []
    try:
        for k in range(6):
            now[0] = k * TICK_NS
            ecu.send(dp.codec.encode_command(CMD, k))
            before = dp.receiver.counters["ECU_Command"]["received"]
            work.tick(k, 1, stamps)
            read.append(dp.receiver.counters["ECU_Command"]["received"] > before)
            while ecu.recv(0.0) is not None:  # the sensor frames
                pass
    finally:
        ecu.shutdown()
        hil.shutdown()
    return read


def test_transmitting_ticks_leave_the_bus_unread_by_default() -> None:
    # tick 0 sends (nothing read), tick 1 reads both waiting frames, tick 5 sends HIL_Engine2
    assert _tick_reads(False) == [False, True, True, True, True, False]


def test_rx_on_tx_ticks_reads_every_tick() -> None:
    assert _tick_reads(True) == [True] * 6
