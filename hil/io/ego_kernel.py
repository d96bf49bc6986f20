"""The EGO sensor models of :mod:`hil.io.sensor_kernel`: narrowband characteristic, wideband raw.

The EGO is either a narrowband (switching zirconia) sensor whose voltage goes through the ADC, or
a **wideband** sensor with its own controller (an LSU-type cell and its pump-current electronics)
that reports the measured lambda digitally: a first-order lag ``sensors.ego.wideband_tau_s`` after
the exhaust mixing, quantised at the resolution of the DBC signal that carries it, as lambda or as
AFR = lambda * ``engine.af_stoich``. Which one is sent is the signal map's choice
(``ego_v``, ``ego_lambda`` or ``ego_afr``); :meth:`hil.io.sensors.SensorModel.configure_ego` puts
the wideband signal's scaling into the parameters (``ego_wb_*``; ``ego_wb_on = 0`` skips the
wideband lag, so a narrowband map pays nothing for it).
"""

from __future__ import annotations

import math
from typing import Final

from numba import njit

_EXP_MAX: Final = 700.0  # exp(700) ~ 1e304: the EGO characteristic saturates without overflow


@njit(cache=True)
def ego_static_v(lam: float, v_lean: float, v_rich: float, slope: float) -> float:
    """The switching EGO characteristic: v_rich well below lambda 1, v_lean well above it."""
    arg = slope * (lam - 1.0)
    arg = min(max(arg, -_EXP_MAX), _EXP_MAX)
    return v_lean + (v_rich - v_lean) / (1.0 + math.exp(arg))


@njit(cache=True)
def wideband_raw(value: float, lsb: float, offset: float, raw_min: float, raw_max: float) -> int:
    """The wideband signal's raw value of a measured lambda or AFR ``value``:
    ``round((value - offset) / lsb)`` saturated at ``[raw_min, raw_max]`` (the signal's DBC range:
    the sensor reports within its measuring range; a non-finite value reads as the top, air).
    """
    x = (value - offset) / lsb + 0.5
    if not x < raw_max:  # NaN and +inf too (checked before floor: an int cannot hold them)
        return int(raw_max)
    if x < raw_min:
        return int(raw_min)
    return math.floor(x)


__all__ = ["ego_static_v", "wideband_raw"]
