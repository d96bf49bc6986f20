"""hil_shm wake-ups: no wake-up is lost, a reader that dies or never drains its wake FIFO costs the
writers nothing, and wake FIFOs left by crashed nodes are removed (docs/hil_shm.md, "Waking a
reader").

A lost wake-up would show as a reader asleep while a frame waits, until its sleep cap ends
(normally 0.1 s). Here the cap is 30 s, so a lost one turns into a recv that sleeps ≥ 10 s with
the other side's frame long on the bus: a hang the test names, not a latency figure (a round
trip is ~0.1 ms even on a loaded host).
"""

from __future__ import annotations

import fcntl
import multiprocessing
import os
import signal
import struct
import subprocess
import sys
import threading
import time

import can
import pytest
import shm_children  # tests/can/shm_children.py, importable by the spawned children too

import hil.can.shm_pipe
import hil.can.shm_wait
import hil.can.shm_waiting
from hil.can.shm import ShmBus
from hil.can.shm_pipe import FLAG_PIPE, list_fifos
from hil.can.shm_segment import SHM_DIR, segment_path
from hil.can.shm_waiting import AUTO_ORDER

CTX = multiprocessing.get_context("spawn")
#: ping-pong rounds per case: each one a short wait on both sides
ROUNDS = 2000
#: the sleep cap while these tests run (normally hil.can.shm_wait.CHUNK_S = 0.1 s)
LONG_CHUNK_S = 30.0
#: a recv that slept this long had lost its wake-up (the ping-pong's round trip is ~0.1 ms)
HANG_S = 10.0


def _spin_ns(ns: int) -> None:
    t_end = time.perf_counter_ns() + ns
    while time.perf_counter_ns() < t_end:
        pass


def _fifos(channel: str) -> list[str]:
    return [p.name for ch, _ns, _node, p in list_fifos(SHM_DIR) if ch == channel]


def test_a_pipe_waiter_makes_one_fifo_on_its_first_sleep(channel: str) -> None:
    with ShmBus(channel) as tx, ShmBus(channel, wait="pipe") as rx, ShmBus(channel) as auto:
        assert auto.wait_mode == AUTO_ORDER[0]
        assert rx.wait_mode == "pipe" and _fifos(channel) == []  # made on the first sleep only
        assert rx.recv(0.001) is None
        assert _fifos(channel) == [f"hil_shm_wake.{channel}.{rx._seg.created_ns}.{rx._seg.node_id}"]
        tx.send(can.Message(arbitration_id=1))
        assert rx.recv(5.0) is not None
    assert _fifos(channel) == []  # gone with its node


@pytest.mark.usefixtures("writers")
@pytest.mark.parametrize("wait", ["pipe", "futex"])
def test_no_wake_up_is_lost_in_a_ping_pong_of_short_waits(channel: str, wait: str,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    for mod in (hil.can.shm_waiting, hil.can.shm_wait):  # the Python loops read shm_wait.CHUNK_S
        monkeypatch.setattr(mod, "CHUNK_S", LONG_CHUNK_S)
    with ShmBus(channel, wait=wait) as bus:
        ready = CTX.Event()
        p = CTX.Process(target=shm_children.ponger, args=(channel, wait, LONG_CHUNK_S, ROUNDS, ready))
        p.start()
        try:
            assert ready.wait(60)
            for k in range(ROUNDS):
                bus.send(can.Message(arbitration_id=0x100, is_extended_id=False, data=struct.pack("<I", k)))
                _spin_ns((k * 7 % 101) * 1_000)  # 0-100 µs: the pong lands before, in, after our way to sleep
                t0 = time.monotonic()
                msg = bus.recv(timeout=2 * LONG_CHUNK_S)
                slept_s = time.monotonic() - t0
                assert msg is not None and slept_s < HANG_S, (
                    f"round {k} of {ROUNDS}: the pong took {slept_s:.1f} s: a wake-up was lost "
                    f"(wait={wait!r}, sleeps capped at {LONG_CHUNK_S} s)")
                assert (msg.arbitration_id, struct.unpack("<I", msg.data)[0]) == (0x200, k)
            p.join(30)
            assert p.exitcode == 0
        finally:
            if p.is_alive():
                p.kill()
                p.join(10)
        assert bus.stats.frames_received == ROUNDS and bus.stats.frames_lost_overrun == 0
        assert bus._seg.waiting_nodes() == 0


@pytest.mark.usefixtures("writers")
def test_a_pipe_reader_killed_in_its_sleep_leaves_the_writers_working(channel: str) -> None:
    with ShmBus(channel) as a, ShmBus(channel, wait="futex") as b:
        ready, woke = CTX.Event(), CTX.Event()
        p = CTX.Process(target=shm_children.pipe_sleeper, args=(channel, ready, woke))
        p.start()
        assert ready.wait(60)
        while a._seg.waiting_nodes() != 1:  # the child is asleep on its FIFO (bounded by the join)
            p.join(0.01)
            assert p.exitcode is None
        assert len(_fifos(channel)) == 1
        a.send(can.Message(arbitration_id=1))  # wakes it (the writer opens and caches its FIFO)
        assert b.recv(5.0) is not None
        assert woke.wait(60)  # it had the frame: its first sleep's flag is down
        while a._seg.waiting_nodes() != 1:  # asleep again
            p.join(0.01)
            assert p.exitcode is None
        assert p.pid is not None
        os.kill(p.pid, signal.SIGKILL)
        p.join(10)
        assert p.exitcode == -signal.SIGKILL
        assert a._seg.waiting_nodes() == 1 and len(_fifos(channel)) == 1  # its flag and FIFO stay
        for i in range(50):  # the cached descriptor fails (EPIPE) and is dropped: no error here
            a.send(can.Message(arbitration_id=2, data=bytes([i])))
        assert [m.data[0] for m in iter(lambda: b.recv(0), None)] == list(range(50))
        with ShmBus(channel) as c:  # attaching reclaims the dead node: its flag and its FIFO
            assert a._seg.waiting_nodes() == 0 and _fifos(channel) == []
            a.send(can.Message(arbitration_id=3))
            msg = c.recv(5.0)
            assert msg is not None and msg.arbitration_id == 3


@pytest.mark.usefixtures("writers")
def test_a_full_wake_fifo_never_blocks_a_writer(channel: str) -> None:
    with ShmBus(channel, ring_size=8192) as a, ShmBus(channel, wait="pipe") as b:
        fifo = b._seg.open_wake_fifo()
        fd = os.open(fifo.path, os.O_RDWR | os.O_NONBLOCK)
        try:
            page = fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, 4096)  # the smallest pipe: one page
            b._seg.raise_flag(FLAG_PIPE)  # asleep as far as writers can tell, but never draining
            for i in range(page + 100):  # the last 100 wake-ups find the FIFO full (EAGAIN)
                a.send(can.Message(arbitration_id=0x10, data=struct.pack("<I", i)))
            b._seg.raise_flag(0)
        finally:
            os.close(fd)
        got = [struct.unpack("<I", m.data)[0] for m in iter(lambda: b.recv(0), None)]
        assert got == list(range(page + 100))
        timer = threading.Timer(0.05, lambda: a.send(can.Message(arbitration_id=0x11)))
        timer.start()  # the stale bytes cost b one spurious wake-up at most, then it sleeps again
        msg = b.recv(5.0)
        timer.join()
        assert msg is not None and msg.arbitration_id == 0x11


def test_fifos_of_crashed_nodes_are_removed_by_reinit_and_by_shm_tool(
        channel: str, capsys: pytest.CaptureFixture[str]) -> None:
    from hil.can.shm_tool import inspect_channel, main

    def crash() -> None:
        code = (f"import shm_children; shm_children.wait_once_and_die({channel!r}, 'pipe')")
        subprocess.run([sys.executable, "-c", code], check=True, timeout=60,
                       cwd=os.path.dirname(shm_children.__file__))

    crash()
    assert len(_fifos(channel)) == 1
    with ShmBus(channel):  # every node dead: reinitialised, and its FIFOs go with it
        assert _fifos(channel) == []
    crash()
    orphan = SHM_DIR / f"hil_shm_wake.{channel}-gone.12.3"  # a FIFO whose segment is gone
    os.mkfifo(orphan, 0o600)
    with ShmBus(f"{channel}-live", wait="pipe") as live:
        live.recv(0.001)  # a live node's FIFO: listed, never removed
        main([])
        out = capsys.readouterr().out
        assert any(ln.startswith(channel + " ") and "nodes 0/1 live" in ln
                   and ln.endswith("1 wake FIFOs (1 stale)") for ln in out.splitlines())
        assert f"{channel}-gone" in out and "no segment, 1 wake FIFOs (1 stale)" in out
        main(["--clean"])
        out = capsys.readouterr().out
        assert "1 wake FIFOs (1 stale), 1 removed removed (no live node)" in out
        assert inspect_channel(f"{channel}-live")["fifos"] == 1
        assert len(_fifos(f"{channel}-live")) == 1
    assert _fifos(channel) == [] and not orphan.exists() and not segment_path(channel).exists()
