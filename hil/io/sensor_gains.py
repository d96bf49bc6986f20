"""The sensor lags' gains for one step: computed once per step size instead of every step.

Each first-order lag of :func:`hil.io.sensor_kernel.sensor_step` advances by the exact
first-order-hold gain ``1 - exp(-dt/tau)``. With a fixed step the gains are the same every step,
and their seven ``exp`` calls were about a sixth of a plant step's cost in the fused loop, so
:func:`sensor_gains` computes them once for a run of steps (the fused loop calls it once per
call) and the step reads them from the tuple. The values are the very ones a per-step call gives:
same function, same arguments, so the logs do not change.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Final

from numba import njit

if TYPE_CHECKING:
    from hil.io.sensor_kernel import SensorParams

#: the gains of :func:`sensor_gains`, by lag
G_MAP: Final = 0
G_BARO: Final = 1
G_MAF: Final = 2
G_TEMP: Final = 3
G_EGO_MIX: Final = 4
G_EGO_LEAN_TO_RICH: Final = 5
G_EGO_RICH_TO_LEAN: Final = 6
G_EGO_WB: Final = 7

#: the tuple :func:`sensor_gains` returns (one float per ``G_*``)
Gains = tuple[float, float, float, float, float, float, float, float]


@njit(cache=True)
def lag_gain(dt_s: float, tau_s: float) -> float:
    """The exact first-order-hold gain 1 - exp(-dt/tau); 1 (no lag) when tau is 0."""
    if tau_s <= 0.0:
        return 1.0
    return 1.0 - math.exp(-dt_s / tau_s)


@njit(cache=True)
def sensor_gains(sp: SensorParams, dt_s: float) -> Gains:
    """Every sensor lag's gain for a step of ``dt_s`` (indexed by the ``G_*`` constants).

    :param sp: the sensor parameters (:class:`~hil.io.sensor_kernel.SensorParams`).
    :param dt_s: the step, s (0: every gain 0, the state holds).
    """
    return (lag_gain(dt_s, sp.map_tau_s), lag_gain(dt_s, sp.baro_tau_s),
            lag_gain(dt_s, sp.maf_tau_s), lag_gain(dt_s, sp.temp_tau_s),
            lag_gain(dt_s, sp.ego_mix_tau_s), lag_gain(dt_s, sp.ego_tau_lean_to_rich_s),
            lag_gain(dt_s, sp.ego_tau_rich_to_lean_s), lag_gain(dt_s, sp.ego_wb_tau_s))
