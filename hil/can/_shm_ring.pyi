"""Type stub of the compiled lock-free ring (hil/can/_shm_ring.c)."""

import mmap

import can

#: 1 where the lock-free ring is compiled in (x86-64 Linux), 0 elsewhere
LOCK_FREE: int

class Ring:
    """One node's lock-free access to a hil_shm segment."""

    #: the next frame :meth:`recv` looks at
    next_seq: int

    def __init__(self, mm: mmap.mmap, n_slots: int, slots_off: int, flags_off: int,
                 flags_bytes: int, node_index: int, node_id: int) -> None: ...
    def configure(self, message_type: type[can.Message], channel: str, receive_own: bool,
                  deliver_at_stamp: bool) -> None: ...
    def send(self, arbitration_id: int, flags: int, dlc: int, data: bytes | bytearray,
             wire_ns: int) -> int | tuple[int, int, int]: ...
    def send_claimed(self, k: int, stamp: int, steal_word: int, arbitration_id: int, flags: int,
                     dlc: int, data: bytes | bytearray) -> int | tuple[int, int, int]: ...
    def recv(self) -> can.Message | tuple[int, int, int] | None: ...
    def release(self) -> None: ...
