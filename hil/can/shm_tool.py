"""List hil_shm channels on this host and remove the ones crashed runs left behind.

``python -m hil.can.shm_tool`` prints every segment with its live and registered nodes, ring size,
frame count and wake FIFOs (``/dev/shm/hil_shm_wake.*``, one per node that waits with
``wait="pipe"``); ``--clean`` unlinks the segments whose registered processes are all dead and
every wake FIFO that belongs to no live node (a node killed by a signal cannot remove its files;
the next node to attach would, this removes them without attaching).
"""

from __future__ import annotations

import argparse
import fcntl
import os
import sys

from hil.can.shm_pipe import list_fifos, remove_fifos
from hil.can.shm_segment import (
    HDR_GEOMETRY,
    HEADER_BYTES,
    MAGIC,
    NODE,
    NODE_BYTES,
    SHM_DIR,
    W_CREATED_NS,
    W_WRITE_SEQ,
    W_WRITERS,
    WRITERS_LOCK_FREE,
    list_channels,
    process_alive,
    segment_path,
)


def inspect_channel(channel: str, clean: bool = False) -> dict[str, object]:
    """Nodes (live / registered), ring size, frames published and wake FIFOs of ``channel``.

    :param clean: unlink the segment when no registered node is alive, and the wake FIFOs of
        nodes that are not live (under the attach lock, so a node attaching now is not harmed).
    :returns: the figures, with ``"removed"`` True when the segment was unlinked and
        ``"fifos_removed"`` the number of wake FIFOs unlinked.
    """
    path = segment_path(channel)
    fifos = len(list_fifos(SHM_DIR, channel))
    try:
        fd = os.open(path, os.O_RDWR)
    except FileNotFoundError:  # FIFOs without a segment: all stale
        removed = remove_fifos(SHM_DIR, channel) if clean else 0
        return {"channel": channel, "removed": False, "missing": True, "fifos": fifos,
                "stale_fifos": fifos, "fifos_removed": removed}
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        size = os.fstat(fd).st_size
        info: dict[str, object] = {"channel": channel, "bytes": size, "removed": False}
        live = registered = 0
        live_fifos: set[tuple[int, int]] = set()  # (created_ns, node_id) of live nodes
        if size >= HEADER_BYTES:
            head = os.pread(fd, HEADER_BYTES, 0)
            geometry = HDR_GEOMETRY.unpack_from(head, 0)
            if geometry[0] == MAGIC:
                word = W_WRITERS * 8
                info.update(slots=geometry[3], bitrate=geometry[7], version=geometry[1],
                            frames=int.from_bytes(head[W_WRITE_SEQ * 8:W_WRITE_SEQ * 8 + 8], sys.byteorder),
                            writers="lock-free" if int.from_bytes(head[word:word + 8], sys.byteorder)
                            == WRITERS_LOCK_FREE else "flock")
                created_ns = int.from_bytes(head[W_CREATED_NS * 8:W_CREATED_NS * 8 + 8], sys.byteorder)
                table = os.pread(fd, geometry[5] * NODE_BYTES, HEADER_BYTES)
                for i in range(geometry[5]):
                    node_id, pid, _r, start, _a = NODE.unpack_from(table, i * NODE_BYTES)
                    if node_id:
                        registered += 1
                        if process_alive(pid, start):
                            live += 1
                            live_fifos.add((created_ns, node_id))
        stale = sum((ns, node) not in live_fifos for _c, ns, node, _p in list_fifos(SHM_DIR, channel))
        info.update(live_nodes=live, registered_nodes=registered, fifos=fifos, stale_fifos=stale,
                    fifos_removed=0)
        if clean:
            info["fifos_removed"] = remove_fifos(SHM_DIR, channel, lambda ns, node: (ns, node) in live_fifos)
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
    channels = sorted(set(list_channels()) | {ch for ch, *_ in list_fifos(SHM_DIR)})
    if not channels:
        sys.stdout.write("no hil_shm segments\n")
    for ch in channels:
        info = inspect_channel(ch, clean=args.clean)
        state = "removed (no live node)" if info["removed"] else ""
        fifos = f"{info['fifos']} wake FIFOs ({info['stale_fifos']} stale)"
        if info["fifos_removed"]:
            fifos += f", {info['fifos_removed']} removed"
        if info.get("missing"):
            line = f"{ch:<32} no segment, {fifos}"
        else:
            line = (f"{ch:<32} nodes {info.get('live_nodes', '?')}/{info.get('registered_nodes', '?')} live, "
                    f"{info.get('slots', '?')} slots, {info.get('frames', '?')} frames, "
                    f"bitrate {info.get('bitrate', '?')}, {info.get('writers', '?')} writers, "
                    f"{fifos} {state}")
        sys.stdout.write(line.rstrip() + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
