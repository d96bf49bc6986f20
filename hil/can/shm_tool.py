"""List hil_shm channels on this host and remove the ones crashed runs left behind.

``python -m hil.can.shm_tool`` prints every segment with its live and registered nodes, ring size
and frame count; ``--clean`` unlinks those whose registered processes are all dead (a node
killed by a signal cannot remove its segment; the next node to attach would reinitialise it, this
removes it without attaching).
"""

from __future__ import annotations

import argparse
import fcntl
import os
import sys

from hil.can.shm_segment import (
    HDR_GEOMETRY,
    HEADER_BYTES,
    MAGIC,
    NODE,
    NODE_BYTES,
    W_WRITE_SEQ,
    W_WRITERS,
    WRITERS_LOCK_FREE,
    list_channels,
    process_alive,
    segment_path,
)


def inspect_channel(channel: str, clean: bool = False) -> dict[str, object]:
    """Nodes (live / registered), ring size and frames published of ``channel``'s segment.

    :param clean: unlink the segment when no registered node is alive (under the writers' lock).
    :returns: the figures, with ``"removed"`` True when it was unlinked.
    """
    path = segment_path(channel)
    try:
        fd = os.open(path, os.O_RDWR)
    except FileNotFoundError:
        return {"channel": channel, "removed": False, "missing": True}
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        size = os.fstat(fd).st_size
        info: dict[str, object] = {"channel": channel, "bytes": size, "removed": False}
        live = registered = 0
        if size >= HEADER_BYTES:
            head = os.pread(fd, HEADER_BYTES, 0)
            geometry = HDR_GEOMETRY.unpack_from(head, 0)
            if geometry[0] == MAGIC:
                word = W_WRITERS * 8
                info.update(slots=geometry[3], bitrate=geometry[7], version=geometry[1],
                            frames=int.from_bytes(head[W_WRITE_SEQ * 8:W_WRITE_SEQ * 8 + 8], sys.byteorder),
                            writers="lock-free" if int.from_bytes(head[word:word + 8], sys.byteorder)
                            == WRITERS_LOCK_FREE else "flock")
                table = os.pread(fd, geometry[5] * NODE_BYTES, HEADER_BYTES)
                for i in range(geometry[5]):
                    node_id, pid, _r, start, _a = NODE.unpack_from(table, i * NODE_BYTES)
                    if node_id:
                        registered += 1
                        live += process_alive(pid, start)
        info.update(live_nodes=live, registered_nodes=registered)
        if clean and live == 0:
            os.unlink(path)
            info["removed"] = True
        return info
    finally:
        os.close(fd)


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(prog="python -m hil.can.shm_tool", description=__doc__.splitlines()[0])
    parser.add_argument("--clean", action="store_true", help="remove segments with no live node")
    args = parser.parse_args(argv)
    channels = list_channels()
    if not channels:
        sys.stdout.write("no hil_shm segments\n")
    for ch in channels:
        info = inspect_channel(ch, clean=args.clean)
        state = "removed (no live node)" if info["removed"] else ""
        line = (f"{ch:<32} nodes {info.get('live_nodes', '?')}/{info.get('registered_nodes', '?')} live, "
                f"{info.get('slots', '?')} slots, {info.get('frames', '?')} frames, "
                f"bitrate {info.get('bitrate', '?')}, {info.get('writers', '?')} writers {state}")
        sys.stdout.write(line.rstrip() + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
