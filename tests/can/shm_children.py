"""Child-process bodies for tests/can/test_shm_processes.py (importable by the "spawn" context)."""

from __future__ import annotations

import struct
import time
from typing import Any

import can


def writer(channel: str, index: int, n_frames: int, ready: Any, start: Any) -> None:
    """Attach, report ready, wait for the start signal, send ``n_frames`` tagged (index, counter)."""
    with can.Bus(interface="hil_shm", channel=channel) as bus:
        ready.put(("writer", index))
        start.wait(30)
        for i in range(n_frames):
            bus.send(can.Message(arbitration_id=0x100 + index, is_extended_id=False,
                                 data=struct.pack("<BI", index, i)))
            if i % 16 == 0:
                time.sleep(0)  # let the writers interleave on a 2-core host


def reader(channel: str, n_frames: int, ready: Any, out: Any) -> None:
    """Attach, report ready, return the first ``n_frames`` frames seen as (id, data) through ``out``."""
    got: list[tuple[int, bytes]] = []
    with can.Bus(interface="hil_shm", channel=channel) as bus:
        ready.put(("reader", 0))
        deadline = time.monotonic() + 30
        while len(got) < n_frames and time.monotonic() < deadline:
            msg = bus.recv(0.5)
            if msg is not None:
                got.append((msg.arbitration_id, bytes(msg.data)))
        out.put((got, bus.stats.frames_lost_overrun))


def spammer(channel: str, ready: Any) -> None:
    """Attach and send as fast as possible until killed (SIGKILL often lands inside send)."""
    bus = can.Bus(interface="hil_shm", channel=channel)
    msg = can.Message(arbitration_id=0x7E0, is_extended_id=False, data=bytes(8))
    bus.send(msg)
    ready.set()
    while True:
        bus.send(msg)


def attach_send_exit(channel: str, shutdown: bool) -> None:
    """Attach, send one frame, and leave: with shutdown(), or by a plain interpreter exit."""
    bus = can.Bus(interface="hil_shm", channel=channel)
    bus.send(can.Message(arbitration_id=0x5A, is_extended_id=False, data=b"bye"))
    if shutdown:
        bus.shutdown()


def sleeper(channel: str, ready: Any, wait: str = "auto") -> None:
    """Attach and wait in recv for ever (killed by the test while asleep)."""
    bus = can.Bus(interface="hil_shm", channel=channel, wait=wait)
    ready.set()
    while True:
        bus.recv(None)


def ponger(channel: str, wait: str, chunk_s: float, n_rounds: int, ready: Any) -> None:
    """Attach with ``wait``, every sleep capped at ``chunk_s``; answer each of ``n_rounds`` pings
    with a pong carrying its data, after a short spin that varies from round to round (so the
    pongs land at different points of the pinger's way into its sleep)."""
    import hil.can.shm_wait
    import hil.can.shm_waiting

    for mod in (hil.can.shm_waiting, hil.can.shm_wait):  # the Python loops read shm_wait.CHUNK_S
        mod.CHUNK_S = chunk_s  # type: ignore[attr-defined]
    with can.Bus(interface="hil_shm", channel=channel, wait=wait) as bus:
        ready.set()
        for k in range(n_rounds):
            msg = bus.recv(timeout=4 * chunk_s)
            if msg is None:
                return  # the pinger sees the silence and names the round
            t_end = time.perf_counter_ns() + (k * 5 % 71) * 1_000
            while time.perf_counter_ns() < t_end:
                pass
            bus.send(can.Message(arbitration_id=0x200, is_extended_id=False, data=msg.data))


def wait_once_and_die(channel: str, wait: str) -> None:
    """Attach, wait in recv once (a pipe waiter creates its wake FIFO), leave without clean-up."""
    import os

    bus = can.Bus(interface="hil_shm", channel=channel, wait=wait)
    bus.recv(0.01)
    os._exit(0)


def pipe_sleeper(channel: str, ready: Any, woke: Any) -> None:
    """Attach with wait="pipe", report ready; set ``woke`` after the first frame; then wait in
    recv for ever (killed by the test while asleep)."""
    bus = can.Bus(interface="hil_shm", channel=channel, wait="pipe")
    ready.set()
    while bus.recv(None) is None:
        pass
    woke.set()
    while True:
        bus.recv(None)
