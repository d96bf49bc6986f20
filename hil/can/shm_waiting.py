"""How a hil_shm reader waits in ``recv(timeout)``: the ``wait=`` modes and the sleep loops.

``"futex"`` sleeps in ``FUTEX_WAIT`` on the segment's ``published`` word (:mod:`hil.can.shm_wait`),
``"pipe"`` in ``poll(2)`` on a FIFO of the node's own (:mod:`hil.can.shm_pipe`), ``"poll"``
sleep-polls; ``"auto"`` takes the first available of :data:`AUTO_ORDER`, and polls with the
bit-rate model (its frames are due at their end time: a clock, not a wake-up). With the
lock-free ring both wake-up kinds sleep in one C call, ``Ring.wait`` (flag, re-check, sleep with
the GIL released, drain, receive); flock segments use the Python loops. See docs/hil_shm.md,
"Waking a reader".
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from can import Message

from hil.can.shm_pipe import FLAG_FUTEX, FLAG_PIPE, pipe_available, wait_pipe
from hil.can.shm_segment import W_PUBLISHED
from hil.can.shm_stall import frame_missing
from hil.can.shm_wait import CHUNK_S, sleep_poll, wait_futex

if TYPE_CHECKING:
    from hil.can.shm import ShmBus

#: the ways :meth:`hil.can.shm.ShmBus.recv` can wait (``wait=``)
WAIT_MODES = ("auto", "pipe", "futex", "poll")
#: what ``wait="auto"`` prefers, best first: side by side the futex had the lower median one-way
#: latency in 13 of 16 paired rounds (by 4.4 µs; docs/hil_shm.md, "Pipe or futex")
AUTO_ORDER = ("futex", "pipe")


def check_wait_mode(wait: str) -> None:
    """:raises ValueError: when ``wait`` is none of :data:`WAIT_MODES`."""
    if wait not in WAIT_MODES:
        raise ValueError(f"hil_shm wait {wait!r}: expected 'auto', 'pipe', 'futex' or 'poll'")


def resolve_wait_mode(wait: str, have_futex: bool, bitrate_model: bool) -> str:
    """The mode ``wait`` means here: ``"pipe"``, ``"futex"`` or ``"poll"``.

    :raises ValueError: for ``"pipe"`` or ``"futex"`` where it is not available or with the
        bit-rate model.
    """
    check_wait_mode(wait)
    available = {"pipe": pipe_available(), "futex": have_futex, "poll": True}
    if wait in ("pipe", "futex") and (not available[wait] or bitrate_model):
        need = "FIFOs and poll(2)" if wait == "pipe" else "Linux futexes"
        raise ValueError(f"hil_shm wait={wait!r}: needs {need} and no bit-rate model")
    if wait == "auto":
        return "poll" if bitrate_model else next(m for m in (*AUTO_ORDER, "poll") if available[m])
    return wait


def wait_for_frame(bus: ShmBus, timeout: float | None) -> Message | None:
    """Sleep the bus's way until a frame for it arrives or ``timeout`` passes (None: never)."""
    seg = bus._seg
    if bus._ring_wait is not None:
        return _wait_ring(bus, timeout)
    if bus.wait_mode == "pipe":
        return wait_pipe(bus._poll, seg.open_wake_fifo(), seg.raise_flag, timeout,
                         lambda: not bus._is_shutdown)
    if bus._futex is not None:
        u64 = bus._u64
        return wait_futex(bus._poll, bus._futex, lambda up: seg.set_waiting(FLAG_FUTEX if up else 0),
                          lambda: u64[W_PUBLISHED] & 0xFFFFFFFF,  # the futex: published's low 32 bits
                          timeout, lambda: not bus._is_shutdown)
    return sleep_poll(bus._poll, timeout, bus._nap_s)


def _wait_ring(bus: ShmBus, timeout: float | None) -> Message | None:
    """Lock-free ring, pipe or futex: sleep in ``Ring.wait`` (C), each sleep capped at
    ``CHUNK_S``, handling the ring's status tuples as :meth:`ShmBus._poll` does."""
    flag = FLAG_PIPE if bus.wait_mode == "pipe" else FLAG_FUTEX
    if flag == FLAG_PIPE:
        bus._seg.open_wake_fifo()  # once: created on this node's first sleep
    wait = bus._ring_wait
    assert wait is not None
    deadline = None if timeout is None else time.monotonic() + timeout
    while True:
        left = CHUNK_S if deadline is None else deadline - time.monotonic()
        if left <= 0:
            return None
        got = wait(flag, left if left < CHUNK_S else CHUNK_S)
        if got is None:  # a timeout or a spurious wake-up
            continue
        if got.__class__ is tuple:  # a status of frame next_seq
            if frame_missing(bus, got):
                msg = bus._poll()
                if msg is not None:
                    return msg
            continue
        bus.stats.frames_received += 1
        return got
