"""Where hil_shm's files live and whether a node's process still runs.

A channel's segment is ``/dev/shm/hil_shm.<channel>`` (:mod:`hil.can.shm_segment`); the wake FIFOs
of its ``wait="pipe"`` readers are ``/dev/shm/hil_shm_wake.*`` (:mod:`hil.can.shm_pipe`). A node
is alive while its pid runs with the start time it registered (``/proc/<pid>/stat``), which tells
a reused pid from the node's own process.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

#: where Linux keeps POSIX shared memory (tmpfs); segments are plain files in it
SHM_DIR = Path("/dev/shm")
#: file-name prefix of every hil_shm segment
PREFIX = "hil_shm."
_CHANNEL_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


def segment_path(channel: str) -> Path:
    """The file of ``channel``'s segment.

    :raises ValueError: when the name is not 1–64 characters of ``A-Z a-z 0-9 _ . -`` (first
        one alphanumeric).
    """
    if not _CHANNEL_RE.fullmatch(channel):
        raise ValueError(f"hil_shm channel {channel!r}: expected 1-64 characters of A-Z a-z 0-9 _ . - "
                         "starting with a letter or digit")
    return SHM_DIR / f"{PREFIX}{channel}"


def list_channels() -> list[str]:
    """Channels that have a segment in ``/dev/shm`` now (live or left by a crash)."""
    if not SHM_DIR.is_dir():
        return []
    return sorted(p.name[len(PREFIX):] for p in SHM_DIR.glob(f"{PREFIX}*"))


def _proc_start_ticks(pid: int) -> int | None:
    """The start time of ``pid`` (clock ticks since boot), 0 where unknown, None when dead/zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return None
    except OSError:
        return 0
    fields = stat[stat.rfind(")") + 2:].split()  # the command name may contain spaces and ')'
    if fields[0] in ("Z", "X"):  # a killed child nobody reaped yet is dead for the bus
        return None
    return int(fields[19])  # field 22 of proc(5), counted from field 3 (state)


def process_alive(pid: int, start_ticks: int) -> bool:
    """True when ``pid`` runs and (where known) is the same process that registered."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # exists, belongs to someone else
    now = _proc_start_ticks(pid)
    if now is None:
        return False
    return start_ticks == 0 or now == 0 or now == start_ticks
