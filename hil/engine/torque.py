"""Torque production and losses (paper Fig. 9, spec/model.md D).

``T_ind = eta_f(N, Pman_d) * QLHV * mdot_ao_d / (AFs * w) * AFI(AF_d) * SI(sigma - sigma_MBT_eff)``
where the ``_d`` values are taken one induction-to-power delay earlier (the kernel reads them from
its delay lines) and ``sigma_MBT_eff = sigma_MBT(N, Pman_d) + dSigma_EGR(x_egr)``. Friction and
pumping come from the T_fp(N, Pman) map.
"""

from __future__ import annotations

import math

from numba import njit

from hil.engine.params import EngineParams
from hil.engine.tables import interp1, interp2

#: below this speed the torque formula's 1/w is held (the charge per cycle, not the flow, matters)
MIN_TORQUE_SPEED_RAD_S = 5.0


@njit(cache=True)
def mbt_spark(p: EngineParams, speed_rad_s: float, pman_kpa: float, x_egr: float) -> float:
    """MBT spark advance with the EGR correction, deg BTDC."""
    n_rpm = speed_rad_s * 30.0 / math.pi
    return interp2(p.mbt_n_rpm, p.mbt_p_kpa, p.mbt_deg, n_rpm, pman_kpa) + interp1(
        p.egr_mbt_x, p.egr_mbt_deg, x_egr
    )


@njit(cache=True)
def indicated_torque(
    p: EngineParams,
    speed_rad_s: float,
    pman_d_kpa: float,
    mdot_ao_d_kg_s: float,
    af_d: float,
    spark_deg: float,
    x_egr: float,
) -> tuple[float, float, float]:
    """Gross indicated torque, N m, the A/F influence AFI (0 = misfire) and the MBT advance used."""
    if speed_rad_s <= 0.0:
        return 0.0, 0.0, mbt_spark(p, 0.0, pman_d_kpa, x_egr)
    n_rpm = speed_rad_s * 30.0 / math.pi
    eta_f = interp2(p.etaf_n_rpm, p.etaf_p_kpa, p.etaf, n_rpm, pman_d_kpa)
    afi = interp1(p.afi_af, p.afi, af_d)
    sigma_mbt = mbt_spark(p, speed_rad_s, pman_d_kpa, x_egr)
    si = interp1(p.si_deg, p.si, spark_deg - sigma_mbt)
    w_eff = max(speed_rad_s, MIN_TORQUE_SPEED_RAD_S)
    t_ind = eta_f * p.qlhv_j_kg * mdot_ao_d_kg_s / (p.af_stoich * w_eff) * afi * si
    return t_ind, afi, sigma_mbt


@njit(cache=True)
def friction_torque(p: EngineParams, speed_rad_s: float, pman_kpa: float) -> float:
    """Friction + pumping torque T_fp(N, Pman), N m (0 at standstill: no rubbing without motion)."""
    if speed_rad_s <= 0.0:
        return 0.0
    return interp2(p.tfp_n_rpm, p.tfp_p_kpa, p.tfp_nm, speed_rad_s * 30.0 / math.pi, pman_kpa)


__all__ = ["MIN_TORQUE_SPEED_RAD_S", "friction_torque", "indicated_torque", "mbt_spark"]
