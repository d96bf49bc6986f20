"""Table look-ups inside njit on the ECU's packed tables, operation for operation as :mod:`hil.lookup`.

The calibration's :class:`~hil.lookup.Lookup1D` / :class:`~hil.lookup.Lookup2D` tables are packed
into one ``float64`` array located by an ``int64`` offsets array
(:func:`hil.ecu.packed.pack_calibration`, slots ``TB_*`` of :mod:`hil.ecu.layout`). These kernels
evaluate them with the same segment search (``bisect_right`` semantics, edges held) and the same
interpolation formulas in the same order as the Python look-ups, so the results are bit-identical:
``y[i] + w*(y[i+1] - y[i])`` and, bilinear, ``z0 + wx*(z1 - z0)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hil.ecu import layout as lay


@njit(cache=True, inline="always", error_model="numpy")
def _segment(tables: np.ndarray, x0: int, n: int, x: float) -> tuple[int, float]:
    """Index ``i`` of the segment holding ``x`` on the axis ``tables[x0:x0+n]`` and the weight of
    ``i+1``: :func:`hil.lookup._segment` (edges held, ``bisect_right`` inside)."""
    last = n - 1
    if x <= tables[x0]:
        return 0, 0.0
    if x >= tables[x0 + last]:
        return last - 1, 1.0
    # bisect_right: the first breakpoint > x, minus one
    lo = 0
    hi = n
    while lo < hi:
        mid = (lo + hi) >> 1
        if x < tables[x0 + mid]:
            hi = mid
        else:
            lo = mid + 1
    # a NaN x ends with lo = n; never reached (inputs are conditioned), but stay inside the table
    i = min(lo - 1, last - 1)
    a = tables[x0 + i]
    return i, (x - a) / (tables[x0 + i + 1] - a)


@njit(cache=True, inline="always", error_model="numpy")
def lookup1d(tables: np.ndarray, offsets: np.ndarray, table: int, x: float) -> float:
    """:class:`hil.lookup.Lookup1D` of table ``table`` (``T_*``) at ``x``.

    :param tables: ``float64[:]`` from :func:`hil.ecu.packed.pack_calibration`.
    :param offsets: ``int64[N_TABLES*TB_STRIDE]``, the tables' positions in ``tables``.
    """
    base = table * lay.TB_STRIDE
    i, w = _segment(tables, offsets[base + lay.TB_X], offsets[base + lay.TB_NX], x)
    y = offsets[base + lay.TB_Y] + i
    return tables[y] + w * (tables[y + 1] - tables[y])


@njit(cache=True, inline="always", error_model="numpy")
def lookup2d(tables: np.ndarray, offsets: np.ndarray, table: int, x: float, y: float) -> float:
    """:class:`hil.lookup.Lookup2D` of table ``table`` (``T_*``) at ``(x, y)`` (bilinear, clamped).

    :param tables: ``float64[:]`` from :func:`hil.ecu.packed.pack_calibration`.
    :param offsets: ``int64[N_TABLES*TB_STRIDE]``, the tables' positions in ``tables``.
    """
    base = table * lay.TB_STRIDE
    i, wx = _segment(tables, offsets[base + lay.TB_X], offsets[base + lay.TB_NX], x)
    ny = offsets[base + lay.TB_NY]
    j, wy = _segment(tables, offsets[base + lay.TB_Y], ny, y)
    r0 = offsets[base + lay.TB_Z] + i * ny + j
    r1 = r0 + ny
    z0 = tables[r0] + wy * (tables[r0 + 1] - tables[r0])
    z1 = tables[r1] + wy * (tables[r1 + 1] - tables[r1])
    return z0 + wx * (z1 - z0)
