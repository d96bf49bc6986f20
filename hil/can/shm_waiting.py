"""How a hil_shm reader waits in ``recv(timeout)``: the ``wait=`` modes and the sleep loops.

``"futex"`` sleeps in ``FUTEX_WAIT`` on the segment's ``published`` word (:mod:`hil.can.shm_wait`),
``"pipe"`` in ``poll(2)`` on a FIFO of the node's own (:mod:`hil.can.shm_pipe`), ``"poll"``
sleep-polls; ``"auto"`` takes the first available of :data:`AUTO_ORDER`, and polls with the
bit-rate model (its frames are due at their end time: a clock, not a wake-up). With the
lock-free ring both wake-up kinds sleep in one C call, ``Ring.wait`` (flag, re-check, sleep with
the GIL released, drain, receive, until a frame or the timeout), called by ``ShmBus.recv``
itself; flock segments use the Python loops. See docs/hil_shm.md,
"Waking a reader".
"""

from __future__ import annotations

import logging
import time
from typing import TYPE_CHECKING

from can import Message

from hil.can.shm_pipe import FLAG_FUTEX, pipe_available, wait_pipe
from hil.can.shm_segment import W_PUBLISHED
from hil.can.shm_stall import frame_missing
from hil.can.shm_wait import CHUNK_S, sleep_poll, wait_futex

if TYPE_CHECKING:
    from hil.can.shm import ShmBus

#: python-can's bus logger, where BusABC.recv logs every frame at RECV_LOGGING_LEVEL
_BUS_LOG = logging.getLogger("can.bus")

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
    """Sleep the bus's way until a frame for it arrives or ``timeout`` passes (None: never); no
    filters (python-can applies them after ``_recv_internal``)."""
    seg = bus._seg
    if bus._ring_wait is not None:  # ShmBus.recv waits in Ring.wait itself; this is the base path
        t0_ns = time.perf_counter_ns()
        if bus._fifo_needed:
            seg.open_wake_fifo()
            bus._fifo_needed = False
        got = bus._ring_wait(bus._wait_flag, timeout, CHUNK_S)
        return recv_rest(bus, got, timeout, t0_ns, filtered=False)
    if bus.wait_mode == "pipe":
        return wait_pipe(bus._poll, seg.open_wake_fifo(), seg.raise_flag, timeout,
                         lambda: not bus._is_shutdown)
    if bus._futex is not None:
        u64 = bus._u64
        return wait_futex(bus._poll, bus._futex, lambda up: seg.set_waiting(FLAG_FUTEX if up else 0),
                          lambda: u64[W_PUBLISHED] & 0xFFFFFFFF,  # the futex: published's low 32 bits
                          timeout, lambda: not bus._is_shutdown)
    return sleep_poll(bus._poll, timeout, bus._nap_s)


def recv_rest(bus: ShmBus, got: Message | tuple[int, int, int] | None, timeout: float | None,
              t0_ns: int, filtered: bool = True) -> Message | None:
    """The rest of :meth:`ShmBus.recv` with the lock-free ring, after ``Ring.wait`` returned
    ``got`` and it was not simply the frame to return: None (the timeout passed), a status of
    the ring (handled as :meth:`ShmBus._poll` does), or a frame for python-can's filters. Waits
    on in ``Ring.wait`` for what is left of ``timeout`` (counted from ``t0_ns``, perf_counter).

    :param filtered: apply the bus's filters (False: the caller does, as python-can's
        ``BusABC.recv`` after ``_recv_internal``).
    :raises can.CanOperationError: when the bus is shut down meanwhile.
    """
    wait = bus._ring_wait
    assert wait is not None
    while True:
        if got is None:  # Ring.wait gives None only once the timeout has passed
            return None
        if got.__class__ is tuple:
            moved_on = frame_missing(bus, got)
        else:
            msg: Message = got  # type: ignore[assignment]
            bus.stats.frames_received += 1
            if not filtered or bus._filters is None or bus._matches_filters(msg):
                if filtered and _BUS_LOG.isEnabledFor(bus.RECV_LOGGING_LEVEL):
                    _BUS_LOG.log(bus.RECV_LOGGING_LEVEL, "Received: %s", msg)
                return msg
            moved_on = True  # filtered out: the next one may be there already
        left = None
        if timeout is not None:
            left = timeout - (time.perf_counter_ns() - t0_ns) / 1e9
            if left <= 0:
                if not moved_on:  # frame k still claimed, unpublished: time is up
                    return None
                left = 0.0  # one more look, no sleep
        try:
            got = wait(bus._wait_flag, left, CHUNK_S)
        except ValueError as err:  # released by shutdown() in another thread
            if bus._is_shutdown:
                raise bus._closed_error() from err
            raise
