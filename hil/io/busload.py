"""Worst-case CAN bus load of a DBC's cyclic frames.

A classic CAN data frame with ``n`` data bytes has 44 fixed bits (11-bit id; 64 with a 29-bit
id) plus ``8n`` data bits, and at most ``floor((34 + 8n - 1)/4)`` stuff bits (``54`` instead of
``34`` for extended ids) (Davis, Burns, Bril, Lukkien 2007, "Controller Area Network (CAN)
schedulability analysis: refuted, revisited and revised", eq. 1), plus the 3-bit interframe space.
"""

from __future__ import annotations

from cantools.database.can import Database


def frame_bits(n_bytes: int, extended: bool = False) -> int:
    """Worst-case bits on the wire of one frame, bit stuffing and interframe space included."""
    fixed, stuffable = (64, 54) if extended else (44, 34)
    return fixed + 8 * n_bytes + (stuffable + 8 * n_bytes - 1) // 4 + 3


def bus_load(db: Database, bitrate: int = 500_000) -> dict[str, float]:
    """Worst-case load per frame and ``"total"``, as a fraction of ``bitrate``.

    Frames without a cycle time are left out (they are not cyclic).
    """
    load: dict[str, float] = {}
    for m in db.messages:
        if m.cycle_time:
            bits_per_s = frame_bits(m.length, m.is_extended_frame) * 1000.0 / m.cycle_time
            load[m.name] = bits_per_s / bitrate
    load["total"] = sum(load.values())
    return load
