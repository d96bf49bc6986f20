"""Sleeping until a frame arrives: a Linux futex on the segment's ``published`` word.

A reader that finds nothing raises its wait flag (one byte in the segment that only it writes),
checks the ring once more, and sleeps in ``FUTEX_WAIT`` on the low 32 bits of ``published``
(incremented by every writer after it publishes a frame); a writer that finds a raised flag
after that increment calls ``FUTEX_WAKE``. No frame is missed: the kernel queues the reader and
compares the word behind a locked instruction, and the writer's increment is itself a locked
instruction (lock-free ring: ``lock xadd``; flock fallback: the unlock syscall after the store)
that comes before its flag scan. Either the writer's increment comes first, and the kernel's
compare sees it and returns at once, or the compare comes first, and the writer sees the flag
and wakes the queued reader (docs/hil_shm.md, "Memory-ordering argument"). Each sleep is capped
(``CHUNK_S``) so a shut-down bus costs at most that. Shared (not private) futexes work across
processes on the same file; the call goes through ``ctypes`` to ``syscall(2)``, which releases
the GIL while it sleeps.

Where there is no futex (not Linux, unknown architecture) :func:`futex_for` returns None and the
bus sleep-polls instead.
"""

from __future__ import annotations

import ctypes
import mmap
import platform
import sys
import threading
import time
from collections.abc import Callable
from typing import TypeVar

#: syscall number of futex(2) per machine
_SYS_FUTEX = {"x86_64": 202, "aarch64": 98, "arm64": 98, "i686": 240, "armv7l": 240}
_FUTEX_WAIT = 0
_FUTEX_WAKE = 1
_INT_MAX = 0x7FFFFFFF
#: longest single sleep in FUTEX_WAIT
CHUNK_S = 0.1

T = TypeVar("T")
W = TypeVar("W")


_PR_SET_TIMERSLACK = 29
_slack = threading.local()


def precise_sleeps() -> None:
    """Ask Linux for 1 ns timer slack on this thread (default 50 µs), once per thread."""
    if getattr(_slack, "done", False):
        return
    _slack.done = True
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_TIMERSLACK, 1, 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl: sleeps just wake later
            pass


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class Futex:
    """``FUTEX_WAIT`` / ``FUTEX_WAKE`` on one aligned 64-bit word of a shared mapping.

    :param mm: the shared mapping (keeps a ctypes view on it: call :meth:`release` before closing
        the mapping).
    :param word_offset: byte offset of the 64-bit word; the futex is its low 32 bits.
    """

    def __init__(self, mm: mmap.mmap, word_offset: int, syscall: object, nr: int) -> None:
        self._view: ctypes.Array[ctypes.c_char] | None = (ctypes.c_char * len(mm)).from_buffer(mm)
        base = ctypes.addressof(self._view)
        self._addr = ctypes.c_void_p(base + word_offset + (4 if sys.byteorder == "big" else 0))
        self._syscall = syscall
        self._nr = nr

    def wait(self, expected_low32: int, timeout_s: float) -> None:
        """Sleep while the word's low 32 bits equal ``expected_low32``, at most ``timeout_s``
        (capped at :data:`CHUNK_S`). Returns on a wake-up, a changed word, a signal or the timeout."""
        t = min(max(timeout_s, 0.0), CHUNK_S)
        ts = _Timespec(int(t), int((t - int(t)) * 1e9))
        self._syscall(self._nr, self._addr, _FUTEX_WAIT, ctypes.c_uint32(expected_low32),  # type: ignore[operator]
                      ctypes.byref(ts), None, 0)

    def wake(self) -> None:
        """Wake every node asleep on the word."""
        self._syscall(self._nr, self._addr, _FUTEX_WAKE, _INT_MAX, None, None, 0)  # type: ignore[operator]

    def release(self) -> None:
        """Drop the ctypes view so the mapping can be closed."""
        self._view = None


def futex_for(mm: mmap.mmap, word_offset: int) -> Futex | None:
    """A :class:`Futex` on ``mm`` at ``word_offset``, or None where futexes are not available."""
    nr = _SYS_FUTEX.get(platform.machine())
    if not sys.platform.startswith("linux") or nr is None:
        return None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        syscall = libc.syscall
    except (OSError, AttributeError):  # pragma: no cover - a libc without syscall()
        return None
    syscall.restype = ctypes.c_long
    return Futex(mm, word_offset, syscall, nr)


def wait_flagged(poll: Callable[[], T | None], set_flag: Callable[[bool], None],
                 prepare: Callable[[], W], sleep: Callable[[W, float], None],
                 timeout: float | None, still_open: Callable[[], bool]) -> T | None:
    """The waiting reader's loop of both wake-ups (futex here, the FIFO in
    :mod:`hil.can.shm_pipe`): raise the wait flag, then until ``poll()`` gives something or
    ``timeout`` passes (None: never): ``prepare()``, ``poll()``, ``sleep(prepared, seconds)``
    (at most :data:`CHUNK_S` at a time); the flag goes down at the end.

    :param set_flag: raises (True) or lowers (False) this node's wait flag, with a full barrier.
    :param prepare: what the sleep needs from before the poll (the futex word: a frame published
        after it was read changes the word, and FUTEX_WAIT returns at once).
    """
    deadline = None if timeout is None else time.monotonic() + timeout
    set_flag(True)  # a writer publishing after this sees the flag and wakes us
    try:
        while True:
            token = prepare()
            got = poll()
            if got is not None:
                return got
            left = CHUNK_S if deadline is None else deadline - time.monotonic()
            if left <= 0:
                return None
            sleep(token, min(left, CHUNK_S))
    finally:
        if still_open():
            try:
                set_flag(False)
            except (ValueError, IndexError, OSError):  # shut down by another thread meanwhile
                pass


def wait_futex(poll: Callable[[], T | None], futex: Futex, set_waiting: Callable[[bool], None],
               expected: Callable[[], int], timeout: float | None,
               still_open: Callable[[], bool]) -> T | None:
    """Sleep in FUTEX_WAIT until ``poll()`` gives something or ``timeout`` passes (None: never).

    :param set_waiting: raises/lowers this node's wait flag (see the module docstring).
    :param expected: the futex word's value now (read before each ``poll``).
    """
    return wait_flagged(poll, set_waiting, expected, futex.wait, timeout, still_open)


def sleep_poll(poll: Callable[[], T | None], timeout: float | None,
               nap_s: Callable[[float], float]) -> T | None:
    """Sleep ``nap_s(now)`` at a time between calls of ``poll()`` until it gives something or
    ``timeout`` passes (None: never)."""
    precise_sleeps()
    now = time.monotonic()
    deadline = None if timeout is None else now + timeout
    while True:
        nap = nap_s(now)
        if deadline is not None:
            nap = min(nap, deadline - now)
            if nap <= 0:
                return None
        time.sleep(nap)
        got = poll()
        if got is not None:
            return got
        now = time.monotonic()
