"""The rare paths of hil_shm's lock-free ring: a writer that stalls or dies mid-frame.

A reader that finds frame k claimed but not published holds back (one order for everyone) and
skips it once its writer is seen dead, or after ``stall_timeout_s``; a writer whose slot is still
held by a writer a whole ring lap older waits while that one lives and takes the slot over once
it is dead. See docs/hil_shm.md, "Writers".
"""

from __future__ import annotations

import logging
import time
from typing import TYPE_CHECKING

import can

if TYPE_CHECKING:
    from hil.can.shm import ShmBus

LOG = logging.getLogger("hil.can.shm")
_now_ns = time.monotonic_ns
#: a reader waits this long for a claimed frame before it checks whether its writer still lives
STALL_CHECK_NS = 2_000_000


def send_held(bus: ShmBus, claim: int | tuple[int, int, int], arb: int, flags: int, dlc: int,
               data: bytes | bytearray) -> None:
    """Lock-free ring, the rare case: our frame's slot is still held by a writer a full ring
    lap older (preempted mid-write, or killed). Wait while that writer lives; take the slot
    over once it is dead. A negative ``claim`` means a newer writer has the slot already:
    our frame was lapped before we could write it (counted like any overrun)."""
    ring = bus._ring
    deadline = _now_ns() + bus._stall_ns
    while True:
        if isinstance(claim, int):
            if claim < 0:
                bus._lost(1)
            return
        k, stamp, held = claim
        holder = (held >> 48) & 0xFFF
        steal = 0 if bus._seg.node_alive(holder) else held
        if not steal:
            if _now_ns() > deadline:
                raise can.CanOperationError(
                    f"hil_shm channel {bus.channel}: frame {k} not sent: its slot is still held "
                    f"by node index {holder}, a writer one ring lap ({bus._n} frames) older, "
                    f"after stall_timeout_s={bus._stall_ns / 1e9:g} s")
            time.sleep(20e-6)
        claim = ring.send_claimed(k, stamp, steal, arb, flags, dlc, data)


def frame_missing(bus: ShmBus, status: tuple[int, int, int]) -> bool:
    """Handle a status of the ring's ``recv()``: True when the reader moved on (poll again),
    False while frame k is claimed but not yet published (wait)."""
    code, k, busy = status
    ring = bus._ring
    if code == -1:  # lapped: k is the oldest frame still in the ring
        bus._lost(k - ring.next_seq)
        ring.next_seq = k
        return True
    if code == -3:  # overwritten before or while we copied it
        bus._lost(1)
        ring.next_seq = k
        return True
    now = _now_ns()
    if bus._pending_k != k:
        bus._pending_k, bus._pending_since_ns = k, now
        return False
    waited = now - bus._pending_since_ns
    if waited < STALL_CHECK_NS:
        return False
    writer_dead = busy != 0 and not bus._seg.node_alive((busy >> 48) & 0xFFF)
    if not writer_dead and waited < bus._stall_ns:
        return False
    bus.stats.frames_lost_stalled += 1
    LOG.warning("hil_shm channel %s: frame %d skipped: its writer %s", bus.channel, k,
                "died before publishing it" if writer_dead else
                f"has not published it for {waited / 1e9:.3f} s (stall_timeout_s)")
    ring.next_seq = k + 1
    return True
