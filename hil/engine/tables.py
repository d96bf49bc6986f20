"""Table look-up for the plant: 1-D and 2-D linear interpolation, clamped at the table edges.

Every calibration map of the model (TC, PRI, eta_v, sigma_MBT, ...) is a table; outside its
breakpoints the edge value is held (a calibration never extrapolates). The kernels are ``@njit``
and take contiguous ``float64`` arrays with strictly increasing breakpoints (checked in Python by
:func:`hil.engine.params.params_from_config`, not here: the hot path does no validation).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def _segment(xp: np.ndarray, x: float) -> tuple[int, float]:
    """Index ``i`` of the segment ``[xp[i], xp[i+1]]`` holding ``x`` and the weight of ``xp[i+1]``.

    ``x`` outside the breakpoints gives the edge segment with weight 0 or 1 (clamping).
    """
    n = xp.shape[0]
    if n < 2 or x <= xp[0]:
        return 0, 0.0
    if x >= xp[n - 1]:
        return max(n - 2, 0), 1.0
    # binary search: tables have 10-20 breakpoints, so this is 4-5 comparisons
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo, (x - xp[lo]) / (xp[lo + 1] - xp[lo])


@njit(cache=True, error_model="numpy")
def interp1(xp: np.ndarray, fp: np.ndarray, x: float) -> float:
    """Linear interpolation of ``fp(xp)`` at ``x``, holding the edge values outside ``xp``.

    Same result as ``np.interp(x, xp, fp)`` for a scalar ``x``.

    :param xp: float64[::1], strictly increasing breakpoints, length n >= 1.
    :param fp: float64[::1], values at the breakpoints, length n.
    """
    if xp.shape[0] == 1:
        return fp[0]
    i, w = _segment(xp, x)
    return fp[i] + w * (fp[i + 1] - fp[i])


def interp1_py(xp: np.ndarray, fp: np.ndarray, x: float) -> float:
    """:func:`interp1` run by Python, for a value computed once at set-up: the same arithmetic
    (bit for bit), without compiling :func:`interp1` and :func:`_segment` (half a second of the
    first run's compile for one number)."""
    if xp.shape[0] == 1:
        return float(fp[0])
    i, w = _segment.py_func(xp, x)
    return float(fp[i] + w * (fp[i + 1] - fp[i]))


@njit(cache=True, error_model="numpy")
def interp2(xp: np.ndarray, yp: np.ndarray, zp: np.ndarray, x: float, y: float) -> float:
    """Bilinear interpolation of ``zp[i, j] = z(xp[i], yp[j])`` at ``(x, y)``, clamped at the edges.

    :param xp: float64[::1], strictly increasing row breakpoints (e.g. speed, rpm), length nx >= 2.
    :param yp: float64[::1], strictly increasing column breakpoints (e.g. MAP, kPa), length ny >= 2.
    :param zp: float64[:, ::1], shape (nx, ny).
    """
    i, wx = _segment(xp, x)
    j, wy = _segment(yp, y)
    z00 = zp[i, j]
    z01 = zp[i, j + 1]
    z10 = zp[i + 1, j]
    z11 = zp[i + 1, j + 1]
    z0 = z00 + wy * (z01 - z00)
    z1 = z10 + wy * (z11 - z10)
    return z0 + wx * (z1 - z0)


@njit(cache=True, inline="always", error_model="numpy")
def _segment_at(tab: np.ndarray, at: int, n: int, x: float) -> tuple[int, float]:
    """:func:`_segment` for breakpoints stored at ``tab[at:at + n]`` (no view: no refcount)."""
    if n < 2 or x <= tab[at]:
        return 0, 0.0
    if x >= tab[at + n - 1]:
        return n - 2, 1.0
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if tab[at + mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo, (x - tab[at + lo]) / (tab[at + lo + 1] - tab[at + lo])


@njit(cache=True, inline="always", error_model="numpy")
def lookup1(tab: np.ndarray, at: int, n: int, x: float) -> float:
    """:func:`interp1` of a table packed in ``tab``: breakpoints at ``at``, values at ``at + n``.

    The plant keeps all its tables in one array (see :class:`hil.engine.params.EngineParams`):
    every array taken out of a tuple inside njit code costs a reference count, so one array
    with offsets is much cheaper than thirty arrays.
    """
    if n == 1:
        return tab[at + 1]
    i, w = _segment_at(tab, at, n, x)
    f0 = tab[at + n + i]
    return f0 + w * (tab[at + n + i + 1] - f0)


@njit(cache=True, inline="always", error_model="numpy")
def lookup2(tab: np.ndarray, at: int, nx: int, ny: int, x: float, y: float) -> float:
    """:func:`interp2` of a table packed in ``tab``: x at ``at``, y at ``at + nx``, then the
    (nx, ny) values row by row."""
    i, wx = _segment_at(tab, at, nx, x)
    j, wy = _segment_at(tab, at + nx, ny, y)
    z = at + nx + ny + i * ny + j
    z00 = tab[z]
    z01 = tab[z + 1]
    z10 = tab[z + ny]
    z11 = tab[z + ny + 1]
    z0 = z00 + wy * (z01 - z00)
    z1 = z10 + wy * (z11 - z10)
    return z0 + wx * (z1 - z0)


__all__ = ["interp1", "interp1_py", "interp2", "lookup1", "lookup2"]
