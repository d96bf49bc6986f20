"""The plant's parameter record and state as a few flat arrays, for calls from Python.

Numba unboxes a ``NamedTuple`` field by field on every call from Python: ~5 us for
:class:`~hil.engine.params.EngineParams` (56 fields), against ~0.2 us per array. A caller that
crosses the Python/njit boundary every tick (the real-time loop, the lockstep runner) therefore
passes :func:`pack_params` arrays and rebuilds the record inside njit with :func:`unpack_params`,
which costs nothing there (the fields are register copies and the table array is shared).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hil.engine.kernel import EngineState
from hil.engine.params import EngineParams

#: EngineParams field order: N_FLOATS floats, the table array, then N_INTS table offsets/sizes
N_FLOATS = 26
N_INTS = 29


def pack_params(p: EngineParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(floats float64[N_FLOATS], tables float64[:], ints int64[N_INTS])`` of ``p``.

    :raises TypeError: when the record's layout no longer matches this packing (a new field).
    """
    values = list(p)
    floats, tables, ints = values[:N_FLOATS], values[N_FLOATS], values[N_FLOATS + 1 :]
    if (
        len(ints) != N_INTS
        or not all(isinstance(v, float) for v in floats)
        or not isinstance(tables, np.ndarray)
        or not all(isinstance(v, int) for v in ints)
    ):
        raise TypeError("EngineParams layout changed: update hil/engine/packed.py")
    return (
        np.array(floats, dtype=np.float64),
        np.ascontiguousarray(tables, dtype=np.float64),
        np.array(ints, dtype=np.int64),
    )


# inlined by Numba (one block, no loop: a cheap copy) into its caller, the fused loop: as a
# function of its own it cost 0.6 s of the first compile, mostly the Python wrapper that boxes
# the 56 fields it returns
@njit(cache=True, inline="always")
def unpack_params(f: np.ndarray, tables: np.ndarray, i: np.ndarray) -> EngineParams:
    """The :class:`EngineParams` record from :func:`pack_params` arrays (inside njit)."""
    return EngineParams(
        f[0],
        f[1],
        f[2],
        f[3],
        f[4],
        f[5],
        f[6],
        f[7],
        f[8],
        f[9],
        f[10],
        f[11],
        f[12],
        f[13],
        f[14],
        f[15],
        f[16],
        f[17],
        f[18],
        f[19],
        f[20],
        f[21],
        f[22],
        f[23],
        f[24],
        f[25],
        tables,
        i[0],
        i[1],
        i[2],
        i[3],
        i[4],
        i[5],
        i[6],
        i[7],
        i[8],
        i[9],
        i[10],
        i[11],
        i[12],
        i[13],
        i[14],
        i[15],
        i[16],
        i[17],
        i[18],
        i[19],
        i[20],
        i[21],
        i[22],
        i[23],
        i[24],
        i[25],
        i[26],
        i[27],
        i[28],
    )


@njit(cache=True, inline="always")
def state_of(x: np.ndarray, hist: np.ndarray) -> EngineState:
    """The :class:`EngineState` of its two arrays (inside njit; no copy)."""
    return EngineState(x, hist)
