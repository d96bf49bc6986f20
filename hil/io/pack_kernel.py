"""Bit packing of the HIL's sensor frames as a Numba kernel: raw values in, the frame's integer out.

A sensor frame is a handful of little-endian unsigned integer signals. :func:`pack_raw` saturates
each raw value at 0 and the signal's largest value, masks it to its length and shifts it to its
start bit, for every signal of one frame in one call from the per-tick path (a Python loop over
the signals costs about a microsecond per frame, this call a third of it). The table is built once
from the DBC by :class:`hil.io.codec.Codec`; the golden-byte tests compare the bytes with
cantools'.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import numpy.typing as npt
from numba import njit

#: columns of a frame's packing table (int64[n_signals, N_COLS])
T_INDEX: Final = 0  # index of the raw value in the counts array (C_* of hil.io.sensor_kernel)
T_SHIFT: Final = 1  # start bit (little-endian)
T_MASK: Final = 2  # (1 << length) - 1
T_MAX: Final = 3  # largest raw value (saturation)
N_COLS: Final = 4


@njit(cache=True)
def pack_raw(counts: npt.NDArray[np.int64], table: npt.NDArray[np.int64]) -> np.uint64:
    """The frame's payload as one unsigned integer (byte 0 in the low bits).

    :param counts: raw values, int64[N_C].
    :param table: int64[n, N_COLS], one row per signal (T_* columns).
    """
    raw = np.uint64(0)
    for r in range(table.shape[0]):
        v = counts[table[r, T_INDEX]]
        hi = table[r, T_MAX]
        if v > hi:
            v = hi
        elif v < 0:
            v = 0
        raw |= np.uint64(v & table[r, T_MASK]) << np.uint64(table[r, T_SHIFT])
    return raw
