"""The shared-memory segment behind :class:`hil.can.shm.ShmBus`: layout, attach, recovery, cleanup.

One segment per channel, the file ``/dev/shm/hil_shm.<channel>``, opened with :func:`os.open` and
:func:`mmap.mmap` directly. Not :class:`multiprocessing.shared_memory.SharedMemory`: on Python
≤ 3.12 it registers every segment it *opens* with the process's resource tracker, whose exit then
unlinks the segment under the feet of every other node (``track=False`` only exists from 3.13).

Layout (native byte order and alignment; the segment never leaves the host)::

    offset 0    header, HEADER_BYTES = 128
                  0  magic  b"HILSHM\\0\\1"      8  u32 version, header_bytes, n_slots, slot_bytes,
                 40  u64 created_ns                  max_nodes, node_bytes, bitrate, data_bitrate
                 48  u64 generation (+1 on every (re)initialisation)
                 56  u64 next_node_id
                 64  u64 write_seq   (last claimed frame; 0 = none)      } one 16-byte pair, changed
                 72  u64 bus_free_ns (stamp of the last claimed frame)   } together (lock-free)
                 80  u64 bus_busy_ns (bit-rate model: total wire time of all frames)
                 88  u64 published   (+1 per published frame; readers sleep on its low 32 bits)
                 96  u64 writers     (WRITERS_LOCK_FREE or WRITERS_FLOCK: how writers exclude)
    offset 128  node table, max_nodes × NODE_BYTES = 32
                  u64 node_id (0 = free) | u32 pid | u32 reserved | u64 start_ticks | u64 attach_ns
    then        wait flags, max_nodes bytes (padded to 8): how node i wants to be woken while it
                  sleeps: 0 awake, 1 FUTEX_WAKE on ``published``, 2 a byte to its wake FIFO
                  ``/dev/shm/hil_shm_wake.<channel>.<created_ns>.<node_id>`` (hil.can.shm_pipe)
    then        ring, n_slots × SLOT_BYTES = 96
                  u64 seq (frame k lives in slot (k-1) % n_slots; see below while being written)
                  u64 timestamp_ns (CLOCK_MONOTONIC) | u64 sender node_id | u32 arbitration_id
                  u16 flags | u8 dlc | u8 length | 64 bytes data

Two ways for writers to share the ring, fixed when the segment is created (``writers``):

- **lock-free** (:data:`WRITERS_LOCK_FREE`, with the compiled helper :mod:`hil.can._shm_ring` on
  x86-64 Linux): a writer claims ``(write_seq, bus_free_ns)`` with one 16-byte compare-and-swap,
  marks its slot ``BUSY | node_index << 48 | k`` with a CAS, writes it and stores ``seq = k``.
  Readers take no lock (seqlock). See ``_shm_ring.c`` and docs/hil_shm.md.
- **flock** (:data:`WRITERS_FLOCK`, the pure-Python fallback): writers serialise with
  :func:`fcntl.flock` on the segment's file (the kernel releases it when its holder dies) and
  publish ``write_seq`` after the slot; slot ``seq`` is 0 while being written.

Attach and detach serialise with ``flock`` in both (rare; writers of the lock-free kind never
take it).
"""

from __future__ import annotations

import fcntl
import mmap
import os
import struct
import time
from typing import Any

import can

from hil.can.shm_files import PREFIX as PREFIX
from hil.can.shm_files import SHM_DIR, _proc_start_ticks, process_alive, segment_path
from hil.can.shm_files import list_channels as list_channels
from hil.can.shm_helper import HELPER_ENV, full_fence, helper_status, lock_free_helper, warn_memory_ordering
from hil.can.shm_pipe import PipeWaker, WakeFifo, fifo_path, fifo_prefix, remove_fifos
from hil.can.shm_wait import futex_for

MAGIC = b"HILSHM\x00\x01"
VERSION = 2
HEADER_BYTES = 128
NODE_BYTES = 32
SLOT_BYTES = 96
DATA_BYTES = 64

# magic, version, header, n_slots, slot, max_nodes, node, bitrate, data_bitrate
HDR_GEOMETRY = struct.Struct("@8s8I")
# u64 word indices into the header (the memoryview over the segment is cast to 'Q')
W_CREATED_NS = 5
W_GENERATION = 6
W_NEXT_NODE_ID = 7
W_WRITE_SEQ = 8
W_BUS_FREE_NS = 9
W_BUS_BUSY_NS = 10
W_PUBLISHED = 11
W_WRITERS = 12
#: ``writers`` of a segment whose writers use the compiled lock-free ring
WRITERS_LOCK_FREE = 2
#: ``writers`` of a segment whose writers take ``flock`` (the pure-Python fallback)
WRITERS_FLOCK = 1
#: bit 63 of a slot's seq word: a lock-free writer is writing it (bits 48-59: its node index)
SLOT_BUSY = 1 << 63
NODE = struct.Struct("@QIIQQ")
#: the slot after its leading seq word: timestamp_ns, sender, arbitration_id, flags, dlc, length, data
SLOT_BODY = struct.Struct("@QQIHBB64s")
assert HDR_GEOMETRY.size == 40 and NODE.size == NODE_BYTES and SLOT_BODY.size + 8 == SLOT_BYTES



def _flags_bytes(max_nodes: int) -> int:
    return (max_nodes + 7) // 8 * 8


def segment_bytes(n_slots: int, max_nodes: int) -> int:
    """Size of a segment with this geometry."""
    return HEADER_BYTES + max_nodes * NODE_BYTES + _flags_bytes(max_nodes) + n_slots * SLOT_BYTES


class Segment:
    """One process's mapping of a channel's segment and its own node entry in it.

    :param channel: the channel name (see :func:`segment_path`).
    :param n_slots: ring size wanted, or None to take the existing segment's (default 4096 when
        this attach creates it).
    :param max_nodes: node-table size used when this attach creates the segment.
    :param bitrate: bit/s of the bit-rate model, 0 for none, None to take the live segment's.
    :param data_bitrate: FD data-phase bit/s (default ``bitrate``), None to take the live one's.
    :raises can.CanInterfaceNotImplementedError: where there is no ``/dev/shm``.
    :raises can.CanInitializationError: when the segment cannot be opened, its node table is full,
        or it was made with another layout version or ring size than asked for.
    """

    DEFAULT_SLOTS = 4096
    DEFAULT_NODES = 64

    def __init__(self, channel: str, n_slots: int | None = None, max_nodes: int = DEFAULT_NODES,
                 bitrate: int | None = None, data_bitrate: int | None = None) -> None:
        self.path = segment_path(channel)
        if not SHM_DIR.is_dir():
            raise can.CanInterfaceNotImplementedError(
                f"hil_shm needs POSIX shared memory as files in {SHM_DIR} (Linux); not found here")
        if n_slots is not None and not 2 <= n_slots <= 1 << 24:
            raise ValueError(f"hil_shm ring_size {n_slots}: expected 2 .. {1 << 24} slots")
        if not 1 <= max_nodes <= 4096:
            raise ValueError(f"hil_shm max_nodes {max_nodes}: expected 1 .. 4096")
        for what, rate in (("bitrate", bitrate), ("data_bitrate", data_bitrate)):
            if rate is not None and not 0 <= rate <= 100_000_000:
                raise ValueError(f"hil_shm {what} {rate}: expected 0 (no bit-rate model) .. 1e8 bit/s")
        self.channel = channel
        warn_memory_ordering()
        for _attempt in range(100):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o600)
            fcntl.flock(fd, fcntl.LOCK_EX)
            try:
                st = os.fstat(fd)
                try:
                    same = os.stat(self.path).st_ino == st.st_ino
                except FileNotFoundError:
                    same = False
                if not same:  # the last node unlinked it between our open and our lock: reopen
                    continue
                self.fd = fd
                self._attach_locked(n_slots, max_nodes, bitrate, data_bitrate)
                fd = -1
                break
            finally:
                if fd >= 0:
                    fcntl.flock(fd, fcntl.LOCK_UN)
                    os.close(fd)
        else:
            raise can.CanInitializationError(f"hil_shm {self.path}: unlinked under us 100 times in a row")
        fcntl.flock(self.fd, fcntl.LOCK_UN)

    # -- attach ----------------------------------------------------------------------------------

    def _attach_locked(self, n_slots: int | None, max_nodes: int, bitrate: int | None,
                       data_bitrate: int | None) -> None:
        size = os.fstat(self.fd).st_size
        geometry = None
        if size >= HEADER_BYTES:
            head = os.pread(self.fd, HDR_GEOMETRY.size, 0)
            geometry = HDR_GEOMETRY.unpack(head)
        valid = (geometry is not None and geometry[0] == MAGIC and geometry[1] == VERSION
                 and size == segment_bytes(geometry[3], geometry[5]))
        if valid:
            assert geometry is not None
            self._map(geometry[3], geometry[5])
            live = self._reclaim_dead()
            if live == 0:  # a crashed run left it: start over with what this attach asks for
                self._unmap()
                valid = False
            elif n_slots is not None and n_slots != self.n_slots:
                self._unmap()
                raise can.CanInitializationError(
                    f"hil_shm channel {self.channel}: ring_size {n_slots} asked for, but the live "
                    f"segment has {geometry[3]} slots (leave ring_size unset to join it)")
            elif (bitrate is not None and bitrate != self.bitrate) or (
                    data_bitrate is not None and data_bitrate != self.data_bitrate):
                have = (self.bitrate, self.data_bitrate)
                self._unmap()
                raise can.CanInitializationError(
                    f"hil_shm channel {self.channel}: bitrate {bitrate}, data_bitrate {data_bitrate} "
                    f"asked for, but the live segment runs at {have[0]}, {have[1]} (0 = no bit-rate "
                    "model; leave them unset to join it)")
        elif geometry is not None and geometry[0] == MAGIC and geometry[1] != VERSION:
            raise can.CanInitializationError(
                f"hil_shm {self.path}: layout version {geometry[1]}, this hil speaks {VERSION}")
        if not valid:
            self._initialise(n_slots or self.DEFAULT_SLOTS, max_nodes, bitrate or 0,
                             data_bitrate or bitrate or 0)
        self.writers = self.u64[W_WRITERS]
        helper = lock_free_helper()
        if self.writers == WRITERS_LOCK_FREE and helper is None:
            self._unmap()
            raise can.CanInitializationError(
                f"hil_shm channel {self.channel}: the live segment has lock-free writers, but this "
                f"process cannot write that way ({helper_status()}); reinstall hil where a C compiler "
                f"is present (pip install -e .), or set {HELPER_ENV}=0 for every node of the channel")
        self.node_id = self._register()
        self.created_ns = self.u64[W_CREATED_NS]  # names this segment's wake FIFOs
        self.wake_fifo: WakeFifo | None = None  # made on this node's first wait="pipe" sleep
        self.ring: Any = None
        self.pipe_waker: PipeWaker | None = None
        prefix = fifo_prefix(SHM_DIR, self.channel, self.created_ns)
        if self.writers == WRITERS_LOCK_FREE:
            assert helper is not None
            self.ring = helper.Ring(self.mm, self.n_slots, self.slots_off,
                                    self.flags_off, _flags_bytes(self.max_nodes), self.node_index,
                                    self.node_id)
            self.ring.set_wake(self.nodes_off, self.max_nodes, os.fsencode(prefix))
        else:
            self.pipe_waker = PipeWaker(self.mm, self.nodes_off, prefix)

    def _initialise(self, n_slots: int, max_nodes: int, bitrate: int, data_bitrate: int) -> None:
        size = segment_bytes(n_slots, max_nodes)
        old = os.pread(self.fd, 8, W_GENERATION * 8)
        generation = struct.unpack("@Q", old)[0] if len(old) == 8 else 0
        os.ftruncate(self.fd, 0)  # zero everything: ring seq 0, node table free
        remove_fifos(SHM_DIR, self.channel)  # every node of the old segment is dead
        os.ftruncate(self.fd, size)
        os.pwrite(self.fd, HDR_GEOMETRY.pack(MAGIC, VERSION, HEADER_BYTES, n_slots, SLOT_BYTES,
                                              max_nodes, NODE_BYTES, bitrate, data_bitrate), 0)
        self._map(n_slots, max_nodes)
        self.u64[W_CREATED_NS] = time.monotonic_ns()
        self.u64[W_GENERATION] = generation + 1
        self.u64[W_NEXT_NODE_ID] = 1
        self.u64[W_WRITERS] = WRITERS_LOCK_FREE if lock_free_helper() is not None else WRITERS_FLOCK

    def _map(self, n_slots: int, max_nodes: int) -> None:
        self.n_slots = n_slots
        self.max_nodes = max_nodes
        self.size = segment_bytes(n_slots, max_nodes)
        self.nodes_off = HEADER_BYTES
        self.flags_off = HEADER_BYTES + max_nodes * NODE_BYTES
        self.slots_off = self.flags_off + _flags_bytes(max_nodes)
        self.mm = mmap.mmap(self.fd, self.size, mmap.MAP_SHARED, mmap.PROT_READ | mmap.PROT_WRITE)
        # aligned 8-byte loads and stores (memcpy of a native 'Q'): the seq words never tear on
        # x86-64 or aarch64, which struct's '<Q' (byte by byte) would not promise
        self.u64 = memoryview(self.mm).cast("Q")
        self.futex = futex_for(self.mm, W_PUBLISHED * 8)
        self.bitrate, self.data_bitrate = HDR_GEOMETRY.unpack_from(self.mm, 0)[7:9]

    def _unmap(self) -> None:
        if getattr(self, "ring", None) is not None:
            self.ring.release()
        if getattr(self, "pipe_waker", None) is not None:
            self.pipe_waker.close()  # type: ignore[union-attr]
        if self.futex is not None:
            self.futex.release()
        self.u64.release()
        self.mm.close()

    def _nodes(self) -> list[tuple[int, int, int, int, int]]:
        """(index, node_id, pid, start_ticks, attach_ns) of every used entry."""
        out = []
        for i in range(self.max_nodes):
            node_id, pid, _r, start, attach = NODE.unpack_from(self.mm, self.nodes_off + i * NODE_BYTES)
            if node_id:
                out.append((i, node_id, pid, start, attach))
        return out

    def _reclaim_dead(self) -> int:
        """Free the entries (and wait flags, and wake FIFOs) of dead processes (lock held);
        returns how many live ones remain. A node killed in its sleep thus stops costing writers
        a wake-up."""
        live = 0
        created_ns = self.u64[W_CREATED_NS]
        for i, node, pid, start, _attach in self._nodes():
            if process_alive(pid, start):
                live += 1
            else:
                NODE.pack_into(self.mm, self.nodes_off + i * NODE_BYTES, 0, 0, 0, 0, 0)
                self.mm[self.flags_off + i] = 0
                fifo_path(SHM_DIR, self.channel, created_ns, node).unlink(missing_ok=True)
        return live

    def set_waiting(self, flag: int) -> None:
        """Set this node's wait flag (0 awake, 1 futex, 2 pipe; hil.can.shm_pipe): only this
        node writes it, so no lock. A plain store: the futex path's barrier is the kernel's."""
        self.mm[self.flags_off + self.node_index] = int(flag)

    def raise_flag(self, flag: int) -> None:
        """Set this node's wait flag followed by a full barrier, so a ring re-check after it
        cannot pass before writers can see the flag (the pipe wait has no kernel compare to lean
        on). Lock-free ring: one ``xchg``; else a store and the compiled ``mfence``; without the
        compiled module a store and a non-blocking read of our FIFO, a syscall whose pipe mutex
        is a locked instruction (an assumption about Linux, see docs/hil_shm.md, Limits)."""
        if self.ring is not None:
            self.ring.set_wait_flag(flag)
            return
        self.mm[self.flags_off + self.node_index] = int(flag)
        if not full_fence() and self.wake_fifo is not None:
            self.wake_fifo.drain()

    def open_wake_fifo(self) -> WakeFifo:
        """This node's wake FIFO, created on first use (hil.can.shm_pipe).

        :raises can.CanOperationError: when it cannot be created (naming the file and why).
        """
        if self.wake_fifo is None:
            path = fifo_path(SHM_DIR, self.channel, self.created_ns, self.node_id)
            try:
                fifo = WakeFifo(path)
            except OSError as err:
                raise can.CanOperationError(f"hil_shm channel {self.channel}: cannot create the wake "
                                            f"FIFO {path} for wait='pipe': {err.strerror}") from err
            if self.ring is not None:  # the ring sleeps on it (Ring.wait) and closes it at release
                self.ring.set_fifo(fifo.fd)
                fifo.fd = -1
            self.wake_fifo = fifo
        return self.wake_fifo

    def waiting_nodes(self) -> int:
        """How many nodes have their wait flag up now (either kind)."""
        flags = self.mm[self.flags_off:self.slots_off]
        return len(flags) - flags.count(0)

    def _register(self) -> int:
        used = {i for i, *_ in self._nodes()}
        free = [i for i in range(self.max_nodes) if i not in used]
        if not free:
            self._unmap()
            raise can.CanInitializationError(
                f"hil_shm channel {self.channel}: node table full ({self.max_nodes} live nodes)")
        node_id = self.u64[W_NEXT_NODE_ID]
        self.u64[W_NEXT_NODE_ID] = node_id + 1
        pid = os.getpid()
        self.node_index = free[0]
        NODE.pack_into(self.mm, self.nodes_off + free[0] * NODE_BYTES, node_id, pid, 0,
                       _proc_start_ticks(pid) or 0, time.monotonic_ns())
        return node_id

    # -- use -------------------------------------------------------------------------------------

    def lock(self) -> None:
        """Take the writers' lock (blocks; released by the kernel if this process dies)."""
        fcntl.flock(self.fd, fcntl.LOCK_EX)

    def unlock(self) -> None:
        """Release the writers' lock."""
        fcntl.flock(self.fd, fcntl.LOCK_UN)

    def node_alive(self, index: int) -> bool:
        """True when node-table entry ``index`` holds a live process (a free entry is dead)."""
        if not 0 <= index < self.max_nodes:
            return False
        node_id, pid, _r, start, _a = NODE.unpack_from(self.mm, self.nodes_off + index * NODE_BYTES)
        return bool(node_id) and pid > 0 and process_alive(pid, start)

    def live_nodes(self) -> int:
        """How many registered nodes are alive now (reads the table without the lock)."""
        return sum(process_alive(pid, start) for _i, _n, pid, start, _a in self._nodes())

    def detach(self) -> bool:
        """Remove this node; unlink the segment when no live node remains. Idempotent.

        :returns: True when this call unlinked the segment.
        """
        if self.fd < 0:
            return False
        unlinked = False
        try:
            self.lock()
            if self.wake_fifo is not None:  # before our entry goes: no writer opens it anew
                self.wake_fifo.close(unlink=True)
            for i, node_id, *_ in self._nodes():
                if node_id == self.node_id:
                    NODE.pack_into(self.mm, self.nodes_off + i * NODE_BYTES, 0, 0, 0, 0, 0)
                    self.mm[self.flags_off + i] = 0
            if self._reclaim_dead() == 0:
                try:
                    if os.stat(self.path).st_ino == os.fstat(self.fd).st_ino:
                        os.unlink(self.path)
                        unlinked = True
                        # this segment's leftovers of crashes (another file of the channel may
                        # already be live beside it: its FIFOs have another created_ns)
                        remove_fifos(SHM_DIR, self.channel, lambda ns, _n: ns != self.created_ns)
                except FileNotFoundError:
                    pass
        finally:
            self.close()
        return unlinked

    def close(self) -> None:
        """Unmap and close without touching the node table (the lock goes with the fd)."""
        if self.fd < 0:
            return
        if getattr(self, "wake_fifo", None) is not None:
            self.wake_fifo.close(unlink=False)  # type: ignore[union-attr]
        if hasattr(self, "mm"):
            try:
                self._unmap()
            except BufferError:  # another thread is mid-copy; the mapping goes with the object
                pass
        os.close(self.fd)
        self.fd = -1
