"""Torque production and losses (paper Fig. 9, docs/model.md D).

``T_ind = eta_f(N, Pman_d) * QLHV * mdot_ao_d / (AFs * w) * AFI(AF_d) * SI(sigma - sigma_MBT_eff)``
where the ``_d`` values are taken one induction-to-power delay earlier (the kernel reads them from
its delay lines) and ``sigma_MBT_eff = sigma_MBT(N, Pman_d) + dSigma_EGR(x_egr)``. Friction and
pumping come from the T_fp(N, Pman) map. ``*_tab`` cores take the packed tables, their offsets and
the constants they use, not the whole parameter record (see :mod:`hil.engine.flows` for why).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hil.engine.params import EngineParams
from hil.engine.tables import lookup1, lookup2

#: below this speed the torque formula's 1/w is held (the charge per cycle, not the flow, matters)
MIN_TORQUE_SPEED_RAD_S = 5.0


@njit(cache=True, error_model="numpy")
def mbt_tab(
    tab: np.ndarray, mbt_at: int, mbt_nx: int, mbt_ny: int, egr_mbt_at: int, egr_mbt_n: int,
    speed_rad_s: float, pman_kpa: float, x_egr: float,
) -> float:
    """MBT spark advance with the EGR correction, deg BTDC."""
    n_rpm = speed_rad_s * 30.0 / math.pi
    return lookup2(tab, mbt_at, mbt_nx, mbt_ny, n_rpm, pman_kpa) + lookup1(
        tab, egr_mbt_at, egr_mbt_n, x_egr
    )


@njit(cache=True, error_model="numpy")
def indicated_tab(
    tab: np.ndarray,
    mbt_at: int,
    mbt_nx: int,
    mbt_ny: int,
    egr_mbt_at: int,
    egr_mbt_n: int,
    etaf_at: int,
    etaf_nx: int,
    etaf_ny: int,
    afi_at: int,
    afi_n: int,
    si_at: int,
    si_n: int,
    qlhv_j_kg: float,
    af_stoich: float,
    speed_rad_s: float,
    pman_d_kpa: float,
    mdot_ao_d_kg_s: float,
    af_d: float,
    spark_deg: float,
    x_egr: float,
) -> tuple[float, float, float]:
    """Gross indicated torque, N m, the A/F influence AFI (0 = misfire) and the MBT advance used."""
    w = max(speed_rad_s, 0.0)
    sigma_mbt = mbt_tab(tab, mbt_at, mbt_nx, mbt_ny, egr_mbt_at, egr_mbt_n, w, pman_d_kpa, x_egr)
    if w <= 0.0:
        return 0.0, 0.0, sigma_mbt
    n_rpm = w * 30.0 / math.pi
    eta_f = lookup2(tab, etaf_at, etaf_nx, etaf_ny, n_rpm, pman_d_kpa)
    afi = lookup1(tab, afi_at, afi_n, af_d)
    si = lookup1(tab, si_at, si_n, spark_deg - sigma_mbt)
    w_eff = max(w, MIN_TORQUE_SPEED_RAD_S)
    t_ind = eta_f * qlhv_j_kg * mdot_ao_d_kg_s / (af_stoich * w_eff) * afi * si
    return t_ind, afi, sigma_mbt


@njit(cache=True, error_model="numpy")
def friction_tab(
    tab: np.ndarray, tfp_at: int, tfp_nx: int, tfp_ny: int, speed_rad_s: float, pman_kpa: float
) -> float:
    """Friction + pumping torque T_fp(N, Pman), N m (0 at standstill: no rubbing without motion)."""
    if speed_rad_s <= 0.0:
        return 0.0
    n_rpm = speed_rad_s * 30.0 / math.pi
    return lookup2(tab, tfp_at, tfp_nx, tfp_ny, n_rpm, pman_kpa)


@njit(cache=True, error_model="numpy")
def mbt_spark(p: EngineParams, speed_rad_s: float, pman_kpa: float, x_egr: float) -> float:
    """:func:`mbt_tab` with the parameter record's tables."""
    return mbt_tab(p.tables, p.mbt_at, p.mbt_nx, p.mbt_ny, p.egr_mbt_at, p.egr_mbt_n,
                   speed_rad_s, pman_kpa, x_egr)


@njit(cache=True, error_model="numpy")
def indicated_torque(
    p: EngineParams,
    speed_rad_s: float,
    pman_d_kpa: float,
    mdot_ao_d_kg_s: float,
    af_d: float,
    spark_deg: float,
    x_egr: float,
) -> tuple[float, float, float]:
    """:func:`indicated_tab` with the parameter record's tables."""
    return indicated_tab(
        p.tables, p.mbt_at, p.mbt_nx, p.mbt_ny, p.egr_mbt_at, p.egr_mbt_n, p.etaf_at, p.etaf_nx,
        p.etaf_ny, p.afi_at, p.afi_n, p.si_at, p.si_n, p.qlhv_j_kg, p.af_stoich, speed_rad_s,
        pman_d_kpa, mdot_ao_d_kg_s, af_d, spark_deg, x_egr,
    )


@njit(cache=True, error_model="numpy")
def friction_torque(p: EngineParams, speed_rad_s: float, pman_kpa: float) -> float:
    """:func:`friction_tab` with the parameter record's tables."""
    return friction_tab(p.tables, p.tfp_at, p.tfp_nx, p.tfp_ny, speed_rad_s, pman_kpa)


__all__ = [
    "MIN_TORQUE_SPEED_RAD_S",
    "friction_tab",
    "friction_torque",
    "indicated_tab",
    "indicated_torque",
    "mbt_spark",
    "mbt_tab",
]
