"""``hil_shm``: a python-can interface over shared memory for processes on one host.

No kernel module, no sockets, no privileges: every node maps one file in ``/dev/shm`` (see
:mod:`hil.can.shm_segment` for the layout) and the frames go round a ring of slots in it::

    import can
    with can.Bus(interface="hil_shm", channel="bench", receive_own_messages=False) as bus:
        bus.send(can.Message(arbitration_id=0x123, data=b"\\x01\\x02"))
        msg = bus.recv(timeout=0.1)

``python -m can.logger -i hil_shm -c bench`` and ``hil run -i hil_shm -c bench`` open it the same
way (python-can's ``can.interface`` entry point, declared in hil's ``pyproject.toml``).

It behaves like one CAN bus:

- every frame reaches every other node attached to the channel, all in one total order: the
  segment's sequence number, claimed with one atomic compare-and-swap (the compiled lock-free
  ring, :mod:`hil.can._shm_ring`) or under the writers' ``flock`` (the pure-Python fallback);
- the sender sees its own frame only with ``receive_own_messages=True`` (then ``is_rx`` False);
- one clock stamps every frame: ``CLOCK_MONOTONIC`` (:func:`time.monotonic_ns`, which on Linux is
  also :func:`time.perf_counter`'s clock and shared by all processes), taken together with the
  sequence number, so timestamps never decrease along the sequence;
- classic and FD frames (up to 64 bytes, ``bitrate_switch``, ``error_state_indicator``), remote
  and error frames, 11- and 29-bit identifiers; python-can's filters (in software, by
  :class:`can.BusABC`);
- a reader that falls more than the ring behind loses the oldest frames, like a controller
  overrun: counted in :attr:`ShmBus.stats` (``frames_lost_overrun``) and logged once;
- a node killed with SIGKILL leaves the bus working (its claimed, unpublished frame is skipped by
  the readers and its slot taken over by the next writer; the fallback's lock is dropped by the
  kernel); the segment is
  unlinked when the last node shuts down, and one left by crashed runs (every registered pid
  dead) is reinitialised by the next attach.

``recv(timeout)`` sleeps without burning a core, woken by the writer of the next frame. By
default (``wait="auto"``, which is ``"futex"`` on Linux) it sleeps in ``FUTEX_WAIT`` on the
segment's ``published`` word (:mod:`hil.can.shm_wait`); with ``wait="pipe"`` in ``poll(2)`` on a
FIFO of its own, to which writers write a byte (:mod:`hil.can.shm_pipe`); with the lock-free ring
either sleep is one C call (``Ring.wait``). With ``wait="poll"`` or the bit-rate model it
sleep-polls every ``poll_interval_s`` (20 µs; the thread's timer slack is set to 1 ns on Linux so
those sleeps are short), and after ``idle_after_s`` without a frame every ``idle_poll_interval_s``.
"""

from __future__ import annotations

import logging
import os
import threading
import time
import weakref
from typing import Any

import can
from can import BusState, CanProtocol, Message

import hil.can.shm_waiting as _waiting
from hil.can.shm_flock import F_BRS, F_ERR, F_ESI, F_EXT, F_FD, F_RTR, poll_flock, send_flock
from hil.can.shm_pipe import FLAG_FUTEX, FLAG_PIPE
from hil.can.shm_segment import (
    DATA_BYTES,
    W_BUS_BUSY_NS,
    W_WRITE_SEQ,
    Segment,
    list_channels,
)
from hil.can.shm_send import refuse, send_rare, wait_for_tx_queue
from hil.can.shm_stall import frame_missing, send_held
from hil.can.shm_stats import ShmBusStats
from hil.can.shm_waiting import check_wait_mode, resolve_wait_mode, wait_for_frame
from hil.can.shm_wire import wire_time_ns

LOG = logging.getLogger(__name__)
#: python-can's bus logger, where BusABC.recv logs every frame at RECV_LOGGING_LEVEL
_BUS_LOG = logging.getLogger("can.bus")

_now_ns = time.monotonic_ns
_perf_ns = time.perf_counter_ns


DEFAULT_CHANNEL = "shm0"

#: every open bus of this process, so a fork() child can disown its copies
_OPEN_BUSES: weakref.WeakSet[ShmBus] = weakref.WeakSet()


def _after_fork_in_child() -> None:
    for bus in list(_OPEN_BUSES):
        bus._after_fork_in_child()
    _OPEN_BUSES.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)

class ShmBus(can.BusABC):
    """A CAN bus shared by the processes of one host through ``/dev/shm`` (see the module docstring).

    :param channel: the bus name, 1–64 of ``A-Z a-z 0-9 _ . -``; nodes with the same name share a bus.
    :param receive_own_messages: also receive the frames this node sends.
    :param ring_size: slots in the ring (a reader may lag this many frames). None: join the live
        segment with its size, or make one of 4096. Given and different from a live segment's:
        :exc:`can.CanInitializationError`.
    :param max_nodes: node-table size when this node creates the segment (default 64).
    :param fd: False makes :meth:`send` refuse FD frames (a classic controller); receiving is
        unaffected. Default True.
    :param wait: how :meth:`recv` waits: ``"pipe"`` (in ``poll(2)`` on this node's FIFO, woken by
        a byte from the writer), ``"futex"`` (in ``FUTEX_WAIT``, woken by the writer; Linux),
        ``"poll"`` (sleep-poll), ``"auto"`` (default: futex, else pipe, where available and
        without the bit-rate model, else poll). :attr:`wait_mode` says which one runs.
    :param poll_interval_s: sleep between polls while :meth:`recv` waits (``wait="poll"``).
    :param idle_poll_interval_s: the longer sleep after ``idle_after_s`` without any frame.
    :param bitrate: turns on the bit-rate model (bit/s; None joins the live segment's, 0 = off):
        each frame occupies the wire for its worst-case time (:mod:`hil.can.shm_wire`) after every
        frame sent before it, is stamped and delivered when it ends, and :meth:`bus_load` reports
        the load. Frames go on the wire in send order: arbitration by id is not modelled.
    :param data_bitrate: FD data-phase bit/s for ``bitrate_switch`` frames (default ``bitrate``).
    :param tx_queue_s: bit-rate model: :meth:`send` waits (up to its ``timeout``, None = forever)
        while the frames already queued need more than this to drain, then raises
        :exc:`can.CanOperationError`.
    :param stall_timeout_s: lock-free ring: how long a reader holds back the frames after one
        whose writer claimed it but has not published it yet (preempted) before it skips it
        (counted in ``stats.frames_lost_stalled``); one whose writer died is skipped as soon as
        that is seen. A sender whose slot is still held by a live writer one ring lap older waits
        this long too. Default 0.5 s.
    :param can_filters: python-can filters, applied in software.
    :raises can.CanInitializationError: see :class:`hil.can.shm_segment.Segment`.
    :raises ValueError: bad channel name or sizes.
    """

    def __init__(
        self,
        channel: Any = DEFAULT_CHANNEL,
        can_filters: can.typechecking.CanFilters | None = None,
        receive_own_messages: bool = False,
        ring_size: int | None = None,
        max_nodes: int = Segment.DEFAULT_NODES,
        fd: bool = True,
        poll_interval_s: float = 20e-6,
        idle_poll_interval_s: float = 1e-3,
        idle_after_s: float = 1.0,
        bitrate: int | None = None,
        data_bitrate: int | None = None,
        tx_queue_s: float = 0.1,
        wait: str = "auto",
        stall_timeout_s: float = 0.5,
        **kwargs: Any,
    ) -> None:
        name = str(channel if channel is not None else DEFAULT_CHANNEL)
        if not 0 <= poll_interval_s <= idle_poll_interval_s:
            raise ValueError(f"hil_shm poll_interval_s {poll_interval_s}: expected 0 .. "
                             f"idle_poll_interval_s ({idle_poll_interval_s})")
        check_wait_mode(wait)
        self._seg = Segment(name, ring_size, max_nodes, bitrate, data_bitrate)
        self._finalizer = weakref.finalize(self, self._seg.detach)
        self._forked = False
        _OPEN_BUSES.add(self)
        self.channel = name
        self.channel_info = (f"hil_shm channel {name} ({self._seg.path}, {self._seg.n_slots} slots, "
                             f"node {self._seg.node_id}, "
                             f"{'lock-free' if self._seg.ring is not None else 'flock'} writers)")
        self.receive_own_messages = bool(receive_own_messages)
        self._can_protocol = CanProtocol.CAN_FD if fd else CanProtocol.CAN_20
        self._fd = bool(fd)
        self._poll_s = float(poll_interval_s)
        self._idle_poll_s = float(idle_poll_interval_s)
        self._idle_after_s = float(idle_after_s)
        self.stats = ShmBusStats()
        self._overrun_logged = False
        self._send_lock = threading.Lock()  # flock does not exclude threads sharing our fd
        self._u64 = self._seg.u64
        self._mm = self._seg.mm
        self._n = self._seg.n_slots
        self._slots_off = self._seg.slots_off
        self._flags_off = self._seg.flags_off
        self._futex_wake = None if self._seg.futex is None else self._seg.futex.wake
        self._node_id = self._seg.node_id
        self._ring = self._seg.ring  # the compiled lock-free ring, None with flock writers
        self._ring_send = None if self._ring is None else self._ring.send
        # no bit-rate model: the Message read, checked and sent in one C call
        self._ring_send_message = (None if self._ring is None or self._seg.bitrate
                                   else self._ring.send_message)
        self._ring_poll = None if self._ring is None else self._ring.recv
        self._stall_ns = int(stall_timeout_s * 1e9)
        self._pending_k = 0
        self._pending_since_ns = 0
        self._lock_fd = self._seg.fd
        self._bitrate = self._seg.bitrate
        self._data_bitrate = self._seg.data_bitrate or self._bitrate
        self._tx_queue_ns = int(tx_queue_s * 1e9)
        try:
            wait = resolve_wait_mode(wait, self._seg.futex is not None, bool(self._bitrate))
        except ValueError:
            self._seg.detach()
            raise
        #: how recv() waits here: "pipe", "futex" or "poll" (``wait="auto"`` resolved)
        self.wait_mode: str = wait
        self._futex = self._seg.futex if wait == "futex" else None
        # lock-free ring: raise the flag, re-check, sleep, drain and receive in one C call
        self._ring_wait = None if self._ring is None or wait == "poll" else self._ring.wait
        self._wait_flag = FLAG_PIPE if wait == "pipe" else FLAG_FUTEX
        self._fifo_needed = wait == "pipe"  # created on the first recv that may sleep
        self._load_mark = (time.monotonic_ns(), self._u64[W_BUS_BUSY_NS])
        # frames published before we attached are not ours to see (a node joining a running bus)
        self._next_seq = self._u64[W_WRITE_SEQ] + 1
        if self._ring is not None:
            self._ring.next_seq = self._next_seq
            self._ring.configure(Message, name, self.receive_own_messages, bool(self._bitrate), self._fd)
        self._last_frame_s = time.monotonic()
        super().__init__(channel=name, can_filters=can_filters, **kwargs)

    # -- python-can hooks ------------------------------------------------------------------------

    def send(self, msg: Message, timeout: float | None = None) -> None:
        """Put ``msg`` on the bus. Never waits for readers; with the bit-rate model it waits up to
        ``timeout`` (None: forever) while the transmit queue is full.

        :raises can.CanOperationError: on a closed bus, an FD frame with ``fd=False``, or a frame
            whose id or length a CAN controller would refuse.
        """
        if self._is_shutdown:
            raise self._closed_error()
        send_message = self._ring_send_message
        if send_message is not None:  # read, check, claim, stamp, write, publish, wake: one C call
            k = send_message(msg)
            if k.__class__ is not int or k <= 0:
                send_rare(self, msg, k)
            self.stats.frames_sent += 1
            return
        data = msg.data
        length = len(data)
        fd_frame = msg.is_fd
        ext = msg.is_extended_id
        if (length > (DATA_BYTES if fd_frame else 8) or (fd_frame and not self._fd)
                or msg.arbitration_id >> (29 if ext or msg.is_error_frame else 11)):
            refuse(self, msg)
        flags = ((F_EXT if ext else 0) | (F_RTR if msg.is_remote_frame else 0)  # inline: a call costs
                 | (F_ERR if msg.is_error_frame else 0) | (F_FD if fd_frame else 0)  # µs when cold
                 | (F_BRS if msg.bitrate_switch else 0) | (F_ESI if msg.error_state_indicator else 0))
        wire_ns = 0
        if self._bitrate:
            wire_ns = 0 if msg.is_error_frame else wire_time_ns(
                length, ext, fd_frame, msg.bitrate_switch, msg.is_remote_frame, self._bitrate,
                self._data_bitrate)
            wait_for_tx_queue(self, timeout)
        ring_send = self._ring_send
        if ring_send is not None:  # lock-free: claim, stamp, write, publish, wake in one C call
            k = ring_send(msg.arbitration_id, flags, msg.dlc & 0xFF, data, wire_ns)
            if k.__class__ is not int or k < 0:  # a full lap behind an older writer (rare)
                send_held(self, k, msg.arbitration_id, flags, msg.dlc & 0xFF, data)
            self.stats.frames_sent += 1
            return
        send_flock(self, msg, flags, length, wire_ns)

    def bus_load(self) -> float:
        """Bit-rate model: the fraction of time the wire was busy since the previous call (or since
        this node attached); 0.0 without a bit rate. Frames queued for the future count already."""
        now, busy = _now_ns(), self._u64[W_BUS_BUSY_NS]
        t0, busy0 = self._load_mark
        self._load_mark = (now, busy)
        return (busy - busy0) / (now - t0) if now > t0 else 0.0

    def _poll(self) -> Message | None:
        """The next frame for this node, or None when it has seen everything published."""
        recv = self._ring_poll
        if recv is None:
            return poll_flock(self)
        while True:
            got = recv()  # C: skips own frames, builds the Message (see _shm_ring.c)
            if got.__class__ is not tuple:
                if got is not None:
                    self.stats.frames_received += 1
                return got
            if not frame_missing(self, got):  # a status of frame next_seq
                return None

    def _lost(self, n_frames: int) -> None:
        self.stats.frames_lost_overrun += n_frames
        if not self._overrun_logged:
            self._overrun_logged = True
            LOG.warning("hil_shm channel %s: receiver overrun, %d frame(s) lost (the reader lagged "
                        "more than the ring of %d slots; counted in bus.stats.frames_lost_overrun, "
                        "this warning is given once)", self.channel, n_frames, self._n)

    def recv(self, timeout: float | None = None) -> Message | None:
        """python-can's :meth:`can.BusABC.recv` (filters, waiting, ``timeout``). With the lock-free
        ring a waiting reader sleeps in one C call (``Ring.wait``), and the frame that wakes it
        comes back without python-can's loop between (docs/hil_shm.md, "One-way latency").

        :param timeout: seconds to wait for a frame; None waits for ever.
        :raises can.CanOperationError: on a bus shut down (or inherited across ``fork()``).
        """
        wait = self._ring_wait
        if wait is not None and not self._is_shutdown:
            t0_ns = _perf_ns()
            try:
                got = self._ring_poll()  # type: ignore[misc]  # set with _ring_wait; a frame there: done
            except ValueError as err:  # released by shutdown() in another thread
                raise self._closed_error() from err
            if got is not None or timeout == 0:
                if got is not None and got.__class__ is not tuple and self._filters is None:
                    self.stats.frames_received += 1
                    if _BUS_LOG.isEnabledFor(self.RECV_LOGGING_LEVEL):
                        _BUS_LOG.log(self.RECV_LOGGING_LEVEL, "Received: %s", got)
                    return got
                return _waiting.recv_rest(self, got, timeout, t0_ns)
            # all but the frame looked up before the sleep: after the wake-up bytecodes run cold
            if self._fifo_needed:
                self._seg.open_wake_fifo()
                self._fifo_needed = False
            plain = self._filters is None
            stats = self.stats
            log = _BUS_LOG.isEnabledFor(self.RECV_LOGGING_LEVEL)
            try:
                got = wait(self._wait_flag, timeout, _waiting.CHUNK_S)
            except ValueError as err:  # released by shutdown() in another thread
                if self._is_shutdown:
                    raise self._closed_error() from err
                raise
            if got is None or got.__class__ is tuple or not plain:
                return _waiting.recv_rest(self, got, timeout, t0_ns)
            stats.frames_received += 1
            if log:
                _BUS_LOG.log(self.RECV_LOGGING_LEVEL, "Received: %s", got)
            return got
        if self._ring_poll is not None and not self._is_shutdown:  # wait="poll"
            try:
                msg = self._poll()
            except (ValueError, TypeError) as err:  # released by shutdown() in another thread
                raise self._closed_error() from err
            if msg is not None and (self._filters is None or self._matches_filters(msg)):
                self._last_frame_s = time.monotonic()
                if _BUS_LOG.isEnabledFor(self.RECV_LOGGING_LEVEL):
                    _BUS_LOG.log(self.RECV_LOGGING_LEVEL, "Received: %s", msg)
                return msg
        return super().recv(timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[Message | None, bool]:
        if self._is_shutdown:
            raise self._closed_error()
        try:
            msg = self._poll()
            if msg is not None or timeout == 0:
                if msg is not None:
                    self._last_frame_s = time.monotonic()
                return msg, False
            msg = wait_for_frame(self, timeout)
            if msg is not None:
                self._last_frame_s = time.monotonic()
            return msg, False
        except (ValueError, TypeError) as err:  # the mapping was released by shutdown() meanwhile
            if self._is_shutdown:
                raise self._closed_error() from err
            raise

    def _nap_s(self, now_s: float) -> float:
        idle = now_s - self._last_frame_s > self._idle_after_s
        return self._idle_poll_s if idle else self._poll_s

    def _closed_error(self) -> can.CanOperationError:
        if self._forked:
            return can.CanOperationError(
                f"hil_shm channel {self.channel}: this bus was opened before fork(); open a new one "
                "in the child (a forked copy would share the parent's node and lock)")
        return can.CanOperationError(f"hil_shm channel {self.channel}: bus is shut down")

    def _after_fork_in_child(self) -> None:
        """The child of a fork must not act as the parent's node: disown the copy quietly."""
        self._forked = True
        self._finalizer.detach()  # never detach the parent's node entry from the child
        self._is_shutdown = True
        self._seg.close()

    def shutdown(self) -> None:
        """Leave the bus; the last node to leave removes the segment. Safe to call again."""
        if self._is_shutdown:
            return
        super().shutdown()
        _OPEN_BUSES.discard(self)
        self._finalizer()

    @property
    def state(self) -> BusState:
        """Always :attr:`can.BusState.ACTIVE` (no error counters are modelled)."""
        return BusState.ACTIVE

    @state.setter
    def state(self, new_state: BusState) -> None:
        raise NotImplementedError("hil_shm has no controller state to set")

    def flush_tx_buffer(self) -> None:
        """Nothing to flush: :meth:`send` publishes at once."""

    @property
    def nodes_attached(self) -> int:
        """Live nodes on this channel now (this one included)."""
        return self._seg.live_nodes()

    @staticmethod
    def _detect_available_configs() -> list[can.typechecking.AutoDetectedConfig]:
        return [{"interface": "hil_shm", "channel": ch} for ch in list_channels()]
