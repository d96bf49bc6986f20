"""The counters of one hil_shm node (:attr:`hil.can.shm.ShmBus.stats`)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class ShmBusStats:
    """Counters of one :class:`hil.can.shm.ShmBus` (this node only)."""

    #: frames this node put on the bus
    frames_sent: int = 0
    #: frames handed to recv (before python-can's software filters; own frames included when
    #: ``receive_own_messages``)
    frames_received: int = 0
    #: frames published that this node never saw because it lagged more than the ring (every
    #: lapped frame, its own included)
    frames_lost_overrun: int = 0
    #: lock-free ring only: frames claimed by a writer that died (or stalled longer than
    #: ``stall_timeout_s``) before publishing them; skipped so the bus goes on
    frames_lost_stalled: int = 0
