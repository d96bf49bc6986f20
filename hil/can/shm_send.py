"""The sending side of :class:`hil.can.shm.ShmBus` beyond its one C call: the slot's flag bits,
refusing a frame a controller would refuse (naming why), the rare held or lapped claim of the
lock-free ring, and the bit-rate model's transmit queue.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import can
from can import Message

from hil.can.shm_flock import F_BRS, F_ERR, F_ESI, F_EXT, F_FD, F_RTR
from hil.can.shm_segment import DATA_BYTES, W_BUS_FREE_NS
from hil.can.shm_stall import send_held
from hil.can.shm_wait import precise_sleeps

if TYPE_CHECKING:
    from hil.can.shm import ShmBus

_now_ns = time.monotonic_ns


def frame_flags(msg: Message) -> int:
    """The slot's flag bits of ``msg`` (:mod:`hil.can.shm_flock`)."""
    return ((F_EXT if msg.is_extended_id else 0) | (F_RTR if msg.is_remote_frame else 0)
            | (F_ERR if msg.is_error_frame else 0) | (F_FD if msg.is_fd else 0)
            | (F_BRS if msg.bitrate_switch else 0) | (F_ESI if msg.error_state_indicator else 0))


def refuse(bus: ShmBus, msg: Message) -> None:
    """:raises can.CanOperationError: naming why ``msg`` cannot go on ``bus`` (always raises)."""
    if msg.is_fd and not bus._fd:
        why = "FD frame on a bus opened with fd=False"
    elif len(msg.data) > (DATA_BYTES if msg.is_fd else 8):
        why = f"{len(msg.data)} data bytes, at most {DATA_BYTES if msg.is_fd else 8} in this frame type"
    else:
        why = (f"identifier 0x{msg.arbitration_id:X} exceeds "
               f"{'29' if msg.is_extended_id else '11'} bits")
    raise can.CanOperationError(f"hil_shm channel {bus.channel}: cannot send: {why}")


def send_rare(bus: ShmBus, msg: Message, k: int | tuple[int, int, int]) -> None:
    """``Ring.send_message`` gave 0 (a frame to refuse: raises), -k (lapped: counted) or a held
    claim (finished by :func:`hil.can.shm_stall.send_held`).

    :raises can.CanOperationError: for a refused frame, or a slot held past ``stall_timeout_s``.
    """
    if k == 0:
        refuse(bus, msg)
    send_held(bus, k, msg.arbitration_id, frame_flags(msg), msg.dlc & 0xFF, msg.data)


def wait_for_tx_queue(bus: ShmBus, timeout: float | None) -> None:
    """Bit-rate model: wait while the frames already queued occupy the wire > ``tx_queue_s``.

    :raises can.CanOperationError: when ``timeout`` (None: never) passes first.
    """
    deadline = None if timeout is None else _now_ns() + int(timeout * 1e9)
    while True:
        now = _now_ns()
        backlog_ns = bus._u64[W_BUS_FREE_NS] - now
        if backlog_ns <= bus._tx_queue_ns:
            return
        if deadline is not None and now >= deadline:
            raise can.CanOperationError(
                f"hil_shm channel {bus.channel}: transmit queue full: the bus is busy for "
                f"{backlog_ns / 1e6:.1f} ms more (limit tx_queue_s={bus._tx_queue_ns / 1e9:g} s)")
        precise_sleeps()
        time.sleep(min(bus._poll_s * 5, (backlog_ns - bus._tx_queue_ns) / 1e9))
