"""Waking a sleeping hil_shm reader through a FIFO of its own (``wait="pipe"``).

A reader that waits creates (once, on its first wait) the FIFO
``/dev/shm/hil_shm_wake.<channel>.<created_ns>.<node_id>`` and opens it ``O_RDWR | O_NONBLOCK``
(it is its own writer too, so the FIFO always has a reader and a writer's non-blocking open
succeeds). To sleep it raises its wait flag to :data:`FLAG_PIPE` with a full barrier, re-checks
the ring, and blocks in ``poll(2)`` on the FIFO (capped at ``CHUNK_S``); it drains the FIFO when
it wakes. A writer, after publishing a frame, writes one byte (non-blocking; a full FIFO is fine)
to the FIFO of each node whose flag is :data:`FLAG_PIPE`, opening it on first use and keeping the
descriptor while that node-table entry holds the same node id; a failed open or write (``ENOENT``,
``ENXIO``, ``EPIPE``: the reader is gone) drops it for that node. The compiled ring does this in C
after its ``lock xadd`` on ``published``; the flock fallback in :class:`PipeWaker`.

Why it exists: a pipe write is a synchronous wake-up (the kernel may run the reader on the
writer's CPU), and a plain pipe had about half hil_shm's futex one-way latency on this project's
VM. Built and measured side by side, it did not beat the futex there (docs/hil_shm.md,
"Measured"), so ``wait="auto"`` stays with the futex; the pipe remains for hosts where it does.

No lost wake-up: the reader stores its flag, then (full barrier) loads ``write_seq``; the writer
stores the slot, then (``lock xadd``, a full barrier) loads the flags. Of two such store-then-load
sequences at least one load sees the other's store: the reader finds the frame, or the writer
sees the flag and writes a byte, which makes the reader's ``poll`` return whether it has started
yet or not (the byte stays in the FIFO).

Names: the segment's ``created_ns`` (its CLOCK_MONOTONIC stamp at initialisation, new for each
file and each re-initialisation of a channel's segment, unlike ``created_ns``, which a new file
starts again at 1) and the node id (never reused within one segment) make a FIFO name unique to
one node of one segment; one with the same name found at creation can only be stale and is
replaced. FIFOs of dead nodes are removed by the same recovery that frees their node-table
entries (:meth:`hil.can.shm_segment.Segment._reclaim_dead`), all of a channel's when its segment is
(re)initialised or unlinked, and by ``python -m hil.can.shm_tool --clean``.
"""

from __future__ import annotations

import math
import mmap
import os
import re
import select
import struct
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from hil.can.shm_wait import wait_flagged

#: file-name prefix of every wake FIFO (not ``hil_shm.``: those are the segments)
WAKE_PREFIX = "hil_shm_wake."
#: wait-flag value of a reader asleep in FUTEX_WAIT on ``published``
FLAG_FUTEX = 1
#: wait-flag value of a reader asleep on its wake FIFO
FLAG_PIPE = 2
#: node-table entries are this many bytes, node_id their first u64 (hil.can.shm_segment)
_NODE_BYTES = 32
_U64 = struct.Struct("@Q")
_FIFO_RE = re.compile(r"(?P<channel>.+)\.(?P<created_ns>[0-9]+)\.(?P<node_id>[0-9]+)")

T = TypeVar("T")


def pipe_available() -> bool:
    """True where FIFOs and ``poll(2)`` exist (Linux and other POSIX systems)."""
    return hasattr(os, "mkfifo") and hasattr(select, "poll")


def fifo_prefix(shm_dir: Path, channel: str, created_ns: int) -> str:
    """The path of a wake FIFO of ``channel`` at ``created_ns``, less its node id."""
    return str(shm_dir / f"{WAKE_PREFIX}{channel}.{created_ns}.")


def fifo_path(shm_dir: Path, channel: str, created_ns: int, node_id: int) -> Path:
    """The wake FIFO of node ``node_id`` of ``channel``'s segment at ``created_ns``."""
    return Path(fifo_prefix(shm_dir, channel, created_ns) + str(node_id))


def list_fifos(shm_dir: Path, channel: str | None = None) -> list[tuple[str, int, int, Path]]:
    """Wake FIFOs in ``shm_dir`` as (channel, created_ns, node_id, path), of one channel or all.

    Parsed from the right, so a channel name with dots (``a.5``) is told from another's FIFO.
    """
    if not shm_dir.is_dir():
        return []
    out = []
    for p in shm_dir.glob(f"{WAKE_PREFIX}*"):
        m = _FIFO_RE.fullmatch(p.name[len(WAKE_PREFIX):])
        if m and (channel is None or m["channel"] == channel):
            out.append((m["channel"], int(m["created_ns"]), int(m["node_id"]), p))
    return sorted(out)


def remove_fifos(shm_dir: Path, channel: str, keep: Callable[[int, int], bool] | None = None) -> int:
    """Unlink ``channel``'s wake FIFOs, except those ``keep(created_ns, node_id)`` is True for.

    :returns: how many were removed.
    """
    removed = 0
    for _ch, created_ns, node_id, path in list_fifos(shm_dir, channel):
        if keep is not None and keep(created_ns, node_id):
            continue
        try:
            path.unlink()
            removed += 1
        except FileNotFoundError:
            pass
    return removed


class WakeFifo:
    """A reader's own wake FIFO: created (replacing a stale one of that name), opened
    ``O_RDWR | O_NONBLOCK``, polled, drained, and unlinked when the node leaves.

    :param path: the FIFO's path (:func:`fifo_path`).
    :raises OSError: when it cannot be created or opened.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        path.unlink(missing_ok=True)  # a crashed node's of an earlier segment file (see above)
        os.mkfifo(path, 0o600)
        try:
            self.fd = os.open(path, os.O_RDWR | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
        except OSError:
            path.unlink(missing_ok=True)
            raise
        self._poller = select.poll()
        self._poller.register(self.fd, select.POLLIN)

    def drain(self) -> None:
        """Read every pending wake-up byte (non-blocking); nothing once closed."""
        if self.fd < 0:
            return
        try:
            while len(os.read(self.fd, 512)) == 512:
                pass
        except BlockingIOError:
            pass

    def sleep(self, timeout_s: float) -> None:
        """Block until a byte arrives or ``timeout_s`` passes (the GIL is released meanwhile);
        at once when closed (by a shutdown in another thread)."""
        if self.fd < 0:
            return
        self._poller.poll(math.ceil(max(timeout_s, 0.0) * 1e6) / 1e3)  # ms, rounded up to 1 µs

    def close(self, unlink: bool) -> None:
        """Close the descriptor; with ``unlink`` remove the FIFO too (not in a fork child,
        whose parent still uses it). Idempotent."""
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1
        if unlink:
            self.path.unlink(missing_ok=True)


class PipeWaker:
    """The writer side of the flock fallback: one byte to the FIFO of each node whose flag is
    :data:`FLAG_PIPE`, descriptors cached per node-table entry (the compiled ring does the same
    in C, ``pipe_wake`` in ``_shm_ring.c``).

    :param mm: the segment mapping.
    :param nodes_off: byte offset of the node table.
    :param prefix: :func:`fifo_prefix` of the segment.
    """

    def __init__(self, mm: mmap.mmap, nodes_off: int, prefix: str) -> None:
        self._mm = mm
        self._nodes_off = nodes_off
        self._prefix = prefix
        self._fds: dict[int, tuple[int, int]] = {}  # entry index -> (node_id, fd; -1 = gone)

    def wake(self, index: int) -> None:
        """Write one wake-up byte to node-table entry ``index``'s FIFO (never blocks, never raises
        for a reader that is gone)."""
        node_id = _U64.unpack_from(self._mm, self._nodes_off + index * _NODE_BYTES)[0]
        cached = self._fds.get(index)
        if cached is None or cached[0] != node_id:
            if cached is not None and cached[1] >= 0:
                os.close(cached[1])
            if node_id == 0:
                self._fds.pop(index, None)
                return
            try:
                fd = os.open(self._prefix + str(node_id), os.O_WRONLY | os.O_NONBLOCK
                             | getattr(os, "O_CLOEXEC", 0))
            except OSError:  # ENOENT, ENXIO: the reader is gone
                fd = -1
            cached = self._fds[index] = (node_id, fd)
        fd = cached[1]
        if fd < 0:
            return
        try:
            os.write(fd, b"\0")
        except (BlockingIOError, InterruptedError):  # full: wake-ups are pending anyway
            pass
        except OSError:  # EPIPE: the reader is gone (Python ignores SIGPIPE)
            os.close(fd)
            self._fds[index] = (node_id, -1)

    def close(self) -> None:
        """Close every cached descriptor."""
        for _node_id, fd in self._fds.values():
            if fd >= 0:
                os.close(fd)
        self._fds.clear()


def wait_pipe(poll: Callable[[], T | None], fifo: WakeFifo, raise_flag: Callable[[int], None],
              timeout: float | None, still_open: Callable[[], bool]) -> T | None:
    """Sleep on ``fifo`` until ``poll()`` gives something or ``timeout`` passes (None: never).

    :param raise_flag: sets this node's wait flag (:data:`FLAG_PIPE` or 0) followed by a full
        barrier (see the module docstring).
    """
    def sleep(_: None, seconds: float) -> None:
        fifo.sleep(seconds)
        fifo.drain()  # bytes written after this wake us once more at worst

    # a writer publishing after the flag is up writes a byte to our FIFO
    return wait_flagged(poll, lambda up: raise_flag(FLAG_PIPE if up else 0), lambda: None, sleep,
                        timeout, still_open)
