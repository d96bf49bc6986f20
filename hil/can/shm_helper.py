"""Which writers this process can be for hil_shm: the compiled lock-free ring, or the flock fallback.

The ring (:mod:`hil.can._shm_ring`, built by ``pip install -e .`` from ``pyproject.toml``'s
optional ``ext-modules``) is missing where no C compiler was at hand at install time, and has no
lock-free path (``LOCK_FREE = 0``) off x86-64 Linux; ``HIL_SHM_LOCK_FREE=0`` turns it off for the
segments a process creates. See docs/hil_shm.md, "Writers".
"""

from __future__ import annotations

import logging
import os
import platform
from typing import Any

#: what this hil needs of the compiled ring (a build without them is out of date)
#: (``last_built_ns`` came with ``wait(flag, timeout_s, chunk_s)``, which replaced a two-argument ``wait``)
_RING_METHODS = ("send", "send_claimed", "recv", "configure", "release", "set_wake", "set_wait_flag",
                 "set_fifo", "wait", "send_message", "last_built_ns")

try:  # the compiled lock-free ring (optional)
    from hil.can import _shm_ring
except ImportError as _err:  # no compiler at install time: the flock writers
    _shm_ring = None  # type: ignore[assignment]
    _HELPER_MISSING = f"hil.can._shm_ring is not built ({_err})"
else:
    _HELPER_MISSING = "" if _shm_ring.LOCK_FREE else "hil.can._shm_ring has no lock-free ring on this machine"
    if not _HELPER_MISSING and not all(hasattr(_shm_ring.Ring, m) for m in _RING_METHODS):
        # a build from before the wake-up calls (the .so is not rebuilt by a git pull)
        _HELPER_MISSING = "hil.can._shm_ring is out of date (rebuild it: pip install -e .)"

#: the environment variable that turns the lock-free ring off (``0``) for segments this process creates
HELPER_ENV = "HIL_SHM_LOCK_FREE"

_TSO_MACHINES = ("x86_64", "AMD64", "i386", "i686")
_warned_ordering: list[bool] = []


def lock_free_helper() -> Any:
    """The compiled ring module when this process may use it, else None (see :func:`helper_status`)."""
    if _HELPER_MISSING or os.environ.get(HELPER_ENV, "1") == "0":
        return None
    return _shm_ring


def helper_status() -> str:
    """One line on which writers this process uses for the segments it creates, and why."""
    if _HELPER_MISSING:
        return f"flock writers: {_HELPER_MISSING}"
    if os.environ.get(HELPER_ENV, "1") == "0":
        return f"flock writers: {HELPER_ENV}=0"
    return "lock-free writers (hil.can._shm_ring)"


def warn_memory_ordering() -> None:
    """Warn once on machines without x86's store order (docs/hil_shm.md, Limits): there only the
    flock fallback runs, and its Python read path relies on that order."""
    if platform.machine() not in _TSO_MACHINES and not _warned_ordering:
        _warned_ordering.append(True)
        logging.getLogger("hil.can.shm").warning(
            "hil_shm on %s: the lock-free read path relies on x86-64 store ordering; a reader may "
            "see a torn frame here", platform.machine())


_fence = getattr(_shm_ring, "full_fence", None)  # None: not built, or built before it existed


def full_fence() -> bool:
    """A sequentially consistent memory fence from the compiled module (also where its lock-free
    ring is off), for the Python paths that store a wait flag and then re-check the ring.

    :returns: False where the module (or its fence) is missing: the caller needs another barrier.
    """
    return bool(_fence()) if _fence is not None else False
