"""The fallback writers and reader of hil_shm: ``flock`` around each write, a seqlock read in Python.

Used on segments whose header says ``writers = WRITERS_FLOCK``: those created by a process
without the compiled lock-free ring (:mod:`hil.can._shm_ring` not built: no C compiler at install
time, or not x86-64 Linux) or with ``HIL_SHM_LOCK_FREE=0``. See docs/hil_shm.md, "Writers".
"""

from __future__ import annotations

import fcntl
import time
from typing import TYPE_CHECKING

from can import Message

from hil.can.shm_segment import (
    SLOT_BODY,
    SLOT_BYTES,
    W_BUS_BUSY_NS,
    W_BUS_FREE_NS,
    W_PUBLISHED,
    W_WRITE_SEQ,
)

if TYPE_CHECKING:
    from hil.can.shm import ShmBus

# bound once: the hot paths cost a few µs each
_flock = fcntl.flock
_LOCK_EX = fcntl.LOCK_EX
_LOCK_UN = fcntl.LOCK_UN
_now_ns = time.monotonic_ns
_pack_body = SLOT_BODY.pack_into
_unpack_body = SLOT_BODY.unpack_from
_new_message = Message.__new__

# slot flag bits (the same in _shm_ring.c)
F_EXT, F_RTR, F_ERR, F_FD, F_BRS, F_ESI = 1, 2, 4, 8, 16, 32
#: flag bits -> (is_extended_id, is_remote_frame, is_error_frame, is_fd, bitrate_switch,
#: error_state_indicator): one index instead of six bool() calls per received frame
_FLAG_BITS = tuple(tuple(bool(f & bit) for bit in (F_EXT, F_RTR, F_ERR, F_FD, F_BRS, F_ESI))
                   for f in range(64))


def send_flock(bus: ShmBus, msg: Message, flags: int, length: int, wire_ns: int) -> None:
    """Publish ``msg`` (already checked, its flag bits in ``flags``) under the writers' lock."""
    data = msg.data
    u64 = bus._u64
    fd = bus._lock_fd
    with bus._send_lock:
        _flock(fd, _LOCK_EX)  # the writers' lock: see hil.can.shm_segment
        try:
            k = u64[W_WRITE_SEQ] + 1
            off = bus._slots_off + ((k - 1) % bus._n) * SLOT_BYTES
            u64[off >> 3] = 0  # busy: a reader that copies now sees seq change and drops it
            stamp = _now_ns()
            if wire_ns:  # on the wire after every frame before it; stamped when it ends
                stamp = max(stamp, u64[W_BUS_FREE_NS]) + wire_ns
                u64[W_BUS_FREE_NS] = stamp
                u64[W_BUS_BUSY_NS] += wire_ns
            _pack_body(bus._mm, off + 8, stamp, bus._node_id, msg.arbitration_id, flags,
                       msg.dlc & 0xFF, length, data)
            u64[off >> 3] = k
            u64[W_WRITE_SEQ] = k
            u64[W_PUBLISHED] = k  # the futex word readers sleep on
        finally:
            _flock(fd, _LOCK_UN)
    # after the unlock: its locked instructions make our published store visible before we
    # look at the wait flags (x86-64 TSO), so a reader that raised its flag too late for us
    # to see finds the new published in FUTEX_WAIT and does not sleep (hil.can.shm_wait), or
    # the new write_seq in its re-check after its own barrier (hil.can.shm_pipe)
    mm, lo, hi = bus._mm, bus._flags_off, bus._slots_off
    if bus._futex_wake is not None and mm.find(b"\x01", lo, hi) >= 0:  # FLAG_FUTEX
        bus._futex_wake()
    waker = bus._seg.pipe_waker
    i = mm.find(b"\x02", lo, hi)  # FLAG_PIPE: one byte to each such reader's FIFO
    if i >= 0 and waker is not None:
        with bus._send_lock:  # the waker's descriptor cache is not for two threads at once
            while i >= 0:
                waker.wake(i - lo)
                i = mm.find(b"\x02", i + 1, hi)
    bus.stats.frames_sent += 1


def poll_flock(bus: ShmBus) -> Message | None:
    """:meth:`ShmBus._poll` on a segment with flock writers (``write_seq`` published after the slot)."""
    u64 = bus._u64
    n = bus._n
    while True:
        ws = u64[W_WRITE_SEQ]
        k = bus._next_seq
        if k > ws:
            return None
        if ws - k >= n:  # the writers lapped us: frames k .. ws-n are gone
            bus._lost(ws - n + 1 - k)
            k = bus._next_seq = ws - n + 1
        off = bus._slots_off + ((k - 1) % n) * SLOT_BYTES
        seq = off >> 3
        if u64[seq] != k:  # being overwritten (0) or already overwritten (> k)
            bus._lost(1)
            bus._next_seq = k + 1
            continue
        ts, sender, arb, flags, dlc, length, data = _unpack_body(bus._mm, off + 8)
        if u64[seq] != k:  # overwritten while we copied
            bus._lost(1)
            bus._next_seq = k + 1
            continue
        if bus._bitrate and ts > _now_ns():
            return None  # still on the wire (bit-rate model): deliver when it ends
        bus._next_seq = k + 1
        own = sender == bus._node_id
        if own and not bus.receive_own_messages:
            continue
        bus.stats.frames_received += 1
        return message(bus.channel, ts, arb, flags, dlc, bytearray(data[:length]), own)


def message(channel: str, ts: int, arb: int, flags: int, dlc: int, data: bytearray,
             own: bool) -> Message:
    """A :class:`can.Message` without its ``__init__`` (keyword parsing cost 2 µs a frame):
    every slot set here, as ``Message(..., check=False)`` would."""
    m = _new_message(Message)
    (m.is_extended_id, m.is_remote_frame, m.is_error_frame, m.is_fd, m.bitrate_switch,
     m.error_state_indicator) = _FLAG_BITS[flags & 63]
    m.timestamp = ts / 1e9
    m.arbitration_id = arb
    m.channel = channel
    m.dlc = dlc
    m.data = data
    m.is_rx = not own
    return m
