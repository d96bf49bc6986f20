"""hil_shm's one-call paths of the lock-free ring: ``Ring.send_message`` (a Message read, checked
and sent in C) and ``Ring.wait`` (all of ``recv(timeout)``'s waiting in C, called by
``ShmBus.recv`` itself). Behaviour only: filters and timeouts through the C wait, a signal
handler's exception ending a wait, the wake-up stamps in their order, what ``send_message``
takes and refuses (docs/hil_shm.md, "One-way latency").
"""

from __future__ import annotations

import signal
import threading
import time

import can
import can.typechecking
import pytest

from hil.can.shm import ShmBus
from hil.can.shm_segment import helper_status, lock_free_helper

pytestmark = pytest.mark.skipif(lock_free_helper() is None, reason=f"no lock-free ring: {helper_status()}")

WAITS = ["futex", "pipe"]
#: float seconds of a CLOCK_MONOTONIC stamp are exact to well under a microsecond here
STAMP_SLACK_NS = 1000
#: python-can filters that pass 0x100 only
ONLY_0X100: can.typechecking.CanFilters = [
    {"can_id": 0x100, "can_mask": 0x7FF, "extended": False}]


def _until(cond: object, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():  # type: ignore[operator]
        assert time.monotonic() < deadline, "condition not reached"
        time.sleep(0.001)


def _sender(tx: ShmBus, rx: ShmBus, ids: list[int]) -> threading.Thread:
    """A thread that sends ``ids`` one at a time, each once ``rx`` is asleep again."""

    def run() -> None:
        for i in ids:
            _until(lambda: rx._seg.waiting_nodes() == 1)
            tx.send(can.Message(arbitration_id=i, is_extended_id=False, data=bytes([i & 0xFF])))

    thread = threading.Thread(target=run)
    thread.start()
    return thread


@pytest.mark.parametrize("wait", WAITS)
def test_a_waiting_reader_with_filters_gets_the_match_after_the_others(channel: str, wait: str) -> None:
    with ShmBus(channel) as tx, ShmBus(channel, wait=wait, can_filters=ONLY_0X100) as rx:
        thread = _sender(tx, rx, [0x200, 0x201, 0x100])
        msg = rx.recv(timeout=30.0)
        thread.join()
        assert msg is not None and msg.arbitration_id == 0x100
        assert rx.stats.frames_received == 3  # the two filtered out counted too
        assert rx._seg.waiting_nodes() == 0
        assert rx.recv(timeout=0) is None


@pytest.mark.parametrize("wait", WAITS)
def test_a_reader_whose_filters_match_nothing_times_out(channel: str, wait: str) -> None:
    with ShmBus(channel) as tx, ShmBus(channel, wait=wait, can_filters=ONLY_0X100) as rx:
        stop = threading.Event()

        def chatter() -> None:
            while not stop.wait(0.005):
                tx.send(can.Message(arbitration_id=0x200, is_extended_id=False))

        thread = threading.Thread(target=chatter)
        thread.start()
        try:
            t0 = time.monotonic()
            assert rx.recv(timeout=0.1) is None
            assert time.monotonic() - t0 >= 0.099
        finally:
            stop.set()
            thread.join()
        assert rx._seg.waiting_nodes() == 0


class _Alarm(Exception):
    pass


@pytest.mark.parametrize("wait", WAITS)
def test_a_signal_handlers_exception_ends_a_wait_and_the_bus_goes_on(channel: str, wait: str) -> None:
    def on_alarm(signum: int, frame: object) -> None:
        raise _Alarm

    old = signal.signal(signal.SIGALRM, on_alarm)
    try:
        with ShmBus(channel) as tx, ShmBus(channel, wait=wait) as rx:
            signal.setitimer(signal.ITIMER_REAL, 0.05)
            with pytest.raises(_Alarm):
                rx.recv(timeout=60.0)  # a handler not run until the wait ends would return None
            assert rx._seg.waiting_nodes() == 0
            tx.send(can.Message(arbitration_id=5))
            msg = rx.recv(timeout=5.0)
            assert msg is not None and msg.arbitration_id == 5
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@pytest.mark.parametrize("wait", WAITS)
def test_the_wake_up_stamps_follow_the_frame_in_order(channel: str, wait: str) -> None:
    with ShmBus(channel) as tx, ShmBus(channel, wait=wait) as rx:
        assert (tx._ring.last_wake_ns, rx._ring.last_woken_ns, rx._ring.last_built_ns) == (0, 0, 0)
        thread = _sender(tx, rx, [0x42])
        msg = rx.recv(timeout=30.0)
        thread.join()
        assert msg is not None and msg.arbitration_id == 0x42 and msg.data == bytearray([0x42])
        claim_ns = round(msg.timestamp * 1e9)
        wake_ns, woken_ns, built_ns = tx._ring.last_wake_ns, rx._ring.last_woken_ns, rx._ring.last_built_ns
        assert claim_ns - STAMP_SLACK_NS <= wake_ns <= woken_ns <= built_ns
        assert rx._ring.last_wake_ns == 0  # it never woke anyone


def test_send_message_takes_a_message_subclass_and_refuses_other_objects(channel: str) -> None:
    class Tagged(can.Message):
        __slots__ = ("tag",)

    with ShmBus(channel) as tx, ShmBus(channel) as rx:
        tx.send(Tagged(arbitration_id=0x1ABCDEF0, is_extended_id=True, is_fd=True, bitrate_switch=True,
                       data=bytes(range(12))))
        msg = rx.recv(timeout=1.0)
        assert msg is not None and msg.arbitration_id == 0x1ABCDEF0 and msg.is_extended_id
        assert msg.is_fd and msg.bitrate_switch and msg.data == bytearray(range(12)) and msg.dlc == 12
        with pytest.raises(TypeError, match="hil_shm: send\\(\\) takes a Message, not str"):
            tx.send("not a frame")  # type: ignore[arg-type]
        assert tx.stats.frames_sent == 1


def test_a_bit_rate_bus_sends_through_python(channel: str) -> None:
    with ShmBus(channel, bitrate=500_000) as tx, ShmBus(channel) as rx:
        assert tx._ring_send_message is None  # the wire time is computed in Python
        tx.send(can.Message(arbitration_id=3, data=bytes(8)))
        msg = rx.recv(timeout=1.0)
        assert msg is not None and msg.arbitration_id == 3


def test_a_pipe_readers_leftover_wake_byte_costs_nothing_later(channel: str) -> None:
    """The byte that woke the reader stays in its FIFO (drained at the next wait, before the
    flag goes up): the next wait still sleeps its whole timeout, and the one after that is woken."""
    with ShmBus(channel) as tx, ShmBus(channel, wait="pipe") as rx:
        for round_ in range(3):
            thread = _sender(tx, rx, [0x10 + round_])
            msg = rx.recv(timeout=30.0)
            thread.join()
            assert msg is not None and msg.arbitration_id == 0x10 + round_
            t0 = time.monotonic()
            assert rx.recv(timeout=0.05) is None
            assert time.monotonic() - t0 >= 0.049
        assert rx._seg.waiting_nodes() == 0


class _PropertyDlc(can.Message):
    """A Message whose ``dlc`` is a property (as a later python-can might make a field)."""

    __slots__ = ()

    @property  # type: ignore[override]
    def dlc(self) -> int:
        return can.Message.dlc.__get__(self) + 0  # type: ignore[attr-defined, no-any-return]

    @dlc.setter
    def dlc(self, value: int) -> None:
        can.Message.dlc.__set__(self, value)  # type: ignore[attr-defined]


def test_a_field_behind_a_property_goes_through_its_descriptor(channel: str) -> None:
    with ShmBus(channel) as tx, ShmBus(channel) as rx:
        for bus in (tx, rx):
            bus._ring.configure(_PropertyDlc, channel, False, False, True)
        tx.send(_PropertyDlc(arbitration_id=0x77, is_extended_id=False, data=bytes(3)))
        msg = rx.recv(timeout=1.0)
        assert isinstance(msg, _PropertyDlc) and msg.arbitration_id == 0x77 and msg.dlc == 3
        with pytest.raises(TypeError, match="send\\(\\) takes a _PropertyDlc, not Message"):
            tx.send(can.Message(arbitration_id=1))
