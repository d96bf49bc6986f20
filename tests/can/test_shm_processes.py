"""hil_shm across processes: one total order, a SIGKILLed node, exits that must not kill the bus,
and python-can's own logger as a node."""

from __future__ import annotations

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

from hil.can.shm import ShmBus
from hil.can.shm_segment import segment_path

CTX = multiprocessing.get_context("spawn")


def _drain(bus: can.BusABC) -> list[can.Message]:
    return list(iter(lambda: bus.recv(0), None))


@pytest.mark.usefixtures("writers")
def test_every_reader_sees_one_total_order_of_three_writers(channel: str) -> None:
    n_writers, n_frames = 3, 200
    ready, out = CTX.Queue(), CTX.Queue()
    start = CTX.Event()
    with ShmBus(channel) as local_a, ShmBus(channel) as local_b:
        procs = [CTX.Process(target=shm_children.reader, args=(channel, n_writers * n_frames, ready, out))]
        procs += [CTX.Process(target=shm_children.writer, args=(channel, i, n_frames, ready, start))
                  for i in range(n_writers)]
        for p in procs:
            p.start()
        for _ in procs:
            ready.get(timeout=60)
        start.set()
        child_seen, child_lost = out.get(timeout=60)
        for p in procs:
            p.join(30)
            assert p.exitcode == 0
        got_a = _drain(local_a)
        seen_a = [(m.arbitration_id, bytes(m.data)) for m in got_a]
        seen_b = [(m.arbitration_id, bytes(m.data)) for m in _drain(local_b)]
    assert child_lost == 0 and local_a.stats.frames_lost_overrun == 0
    assert len(seen_a) == n_writers * n_frames
    assert seen_a == seen_b == child_seen
    stamps = [m.timestamp for m in got_a]
    assert stamps == sorted(stamps)  # one clock, stamped with the sequence number: never back
    for i in range(n_writers):  # each writer's frames keep their own order inside the total one
        counters = [struct.unpack("<BI", d)[1] for arb, d in seen_a if arb == 0x100 + i]
        assert counters == list(range(n_frames))


@pytest.mark.usefixtures("writers")
def test_a_node_killed_with_sigkill_leaves_the_bus_working(channel: str) -> None:
    # lock-free: a kill between claim and busy mark leaves a frame no writer is known to own,
    # skipped after stall_timeout_s (the flock fallback ignores it)
    with ShmBus(channel) as a, ShmBus(channel, stall_timeout_s=0.1) as b:
        ready = CTX.Event()
        p = CTX.Process(target=shm_children.spammer, args=(channel, ready))
        p.start()
        assert ready.wait(60)
        time.sleep(0.05)
        assert p.pid is not None
        os.kill(p.pid, signal.SIGKILL)
        p.join(10)
        assert p.exitcode == -signal.SIGKILL
        assert a.nodes_attached == 2
        _drain(b)
        received_before = b.stats.frames_received + b.stats.frames_lost_overrun
        assert received_before >= 1
        a.send(can.Message(arbitration_id=0x99, data=b"alive"))
        msg = b.recv(1.0)
        assert msg is not None and bytes(msg.data) == b"alive"
    assert not segment_path(channel).exists()  # the dead node's entry does not keep it alive


def test_a_reader_killed_in_its_sleep_is_no_longer_counted_as_waiting(channel: str) -> None:
    with ShmBus(channel) as a:
        ready = CTX.Event()
        p = CTX.Process(target=shm_children.sleeper, args=(channel, ready))
        p.start()
        assert ready.wait(60)
        deadline = time.monotonic() + 30
        while a._seg.waiting_nodes() != 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert a._seg.waiting_nodes() == 1
        a.send(can.Message(arbitration_id=1))  # wakes it; it sleeps again
        assert p.pid is not None
        time.sleep(0.1)
        os.kill(p.pid, signal.SIGKILL)
        p.join(10)
        with ShmBus(channel) as b:  # attaching reclaims the dead node and recounts the waiters
            assert a._seg.waiting_nodes() == 0
            a.send(can.Message(arbitration_id=2))
            msg = b.recv(1.0)
            assert msg is not None and msg.arbitration_id == 2


@pytest.mark.parametrize("shutdown", [True, False], ids=["shutdown", "plain-exit"])
def test_a_child_that_attaches_and_exits_leaves_the_segment(channel: str, shutdown: bool) -> None:
    # the multiprocessing.shared_memory pitfall: on Python <= 3.12 a child's resource tracker
    # unlinks every segment the child opened when it exits
    with ShmBus(channel) as a:
        inode = os.stat(segment_path(channel)).st_ino
        p = CTX.Process(target=shm_children.attach_send_exit, args=(channel, shutdown))
        p.start()
        p.join(60)
        assert p.exitcode == 0
        assert os.stat(segment_path(channel)).st_ino == inode
        msg = a.recv(1.0)
        assert msg is not None and bytes(msg.data) == b"bye"
        assert a.nodes_attached == 1
        with ShmBus(channel) as b:
            b.send(can.Message(arbitration_id=0x77))
            msg = a.recv(1.0)
            assert msg is not None and msg.arbitration_id == 0x77


def test_a_forked_child_disowns_the_parents_bus(channel: str) -> None:
    with ShmBus(channel) as a, ShmBus(channel) as b:
        pid = os.fork()
        if pid == 0:  # the child: its copy refuses to act as the parent's node, and leaves quietly
            code = 1
            try:
                a.send(can.Message(arbitration_id=1))
            except can.CanOperationError as err:
                code = 0 if "opened before fork()" in str(err) else 2
            a.shutdown()
            os._exit(code)
        _, status = os.waitpid(pid, 0)
        assert os.waitstatus_to_exitcode(status) == 0
        assert a.nodes_attached == 2
        a.send(can.Message(arbitration_id=0x33))
        msg = b.recv(1.0)
        assert msg is not None and msg.arbitration_id == 0x33


def test_python_can_logger_is_a_node(channel: str) -> None:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "can.logger", "-i", "hil_shm", "-c", channel],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")), daemon=True)
    reader.start()
    try:
        with ShmBus(channel) as bus:
            deadline = time.monotonic() + 60
            while bus.nodes_attached < 2 and proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.05)
            assert bus.nodes_attached == 2, proc.stderr.read() if proc.poll() is not None else "timeout"
            bus.send(can.Message(arbitration_id=0x123, is_extended_id=False, data=b"\xde\xad\xbe\xef"))
            bus.send(can.Message(arbitration_id=0x1ABCDE, is_extended_id=True, is_fd=True,
                                 data=bytes(range(12))))
            deadline = time.monotonic() + 30
            while sum("Channel: " + channel in ln for ln in lines) < 2 and time.monotonic() < deadline:
                time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        reader.join(5)
    frames = [ln for ln in lines if "Channel: " + channel in ln]
    assert len(frames) == 2, lines
    assert "ID:      123    S Rx" in frames[0] and "de ad be ef" in frames[0]
    assert "001abcde" in frames[1] and "DL: 12" in frames[1]


def test_without_the_compiled_ring_hil_shm_uses_flock_writers(channel: str) -> None:
    # as after `pip install -e .` on a machine without a C compiler: the import of the ring fails
    code = ("import sys\n"
            "sys.modules['hil.can._shm_ring'] = None  # import now raises ImportError\n"
            "import can\n"
            "from hil.can.shm_segment import helper_status\n"
            "print(helper_status())\n"
            f"with can.Bus(interface='hil_shm', channel={channel!r}, receive_own_messages=True) as b:\n"
            "    b.send(can.Message(arbitration_id=0x42, is_extended_id=False, data=b'x'))\n"
            "    m = b.recv(5.0)\n"
            "    print(b.channel_info, m.arbitration_id)\n")
    env = {k: v for k, v in os.environ.items() if k != "HIL_SHM_LOCK_FREE"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         check=True, env=env).stdout.splitlines()
    assert out[0].startswith("flock writers: hil.can._shm_ring is not built (")
    assert out[1].endswith("flock writers) 66")
