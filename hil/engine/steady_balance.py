"""The steady-state balances of the plant at a speed: the manifold's and the crankshaft's.

At a steady state every delayed value equals its current value, so the plant reduces to two
algebraic balances in (speed, MAP) (:mod:`hil.engine.trim` solves them):

- manifold: ``mdot_ai + mdot_egri = mdot_port`` (dPman/dt = 0), monotone in MAP at a given speed
  (the inflow falls and the port flow rises with it), solved by bisection
  (:func:`map_at`); the EGR fraction is iterated to its balance ``x = egri/(ai + egri)``
  (:func:`manifold_balance`);
- crankshaft: the net torque ``T_ind - T_fp - T_load`` at the manifold's balance
  (:func:`net_torque`).

Every function is ``@njit`` on the kernel's own ``*_tab`` cores (one compiled copy each, shared
with the step).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hil.engine import layout as lay
from hil.engine.flows import air_in_tab, exhaust_tab, orifice_tab, port_flow_tab
from hil.engine.fuel import injection_tab
from hil.engine.kernel import AF_NO_FUEL
from hil.engine.params import EngineParams
from hil.engine.torque import friction_tab, indicated_tab, mbt_tab

#: bisection steps of the MAP balance (and of the trim's speed search)
BISECT_ITERS = 60


# Compile time: each njit function here is compiled once and calls the next one (LLVM re-optimises
# a callee inside every caller), so the two small steps of the chain (map_at, net_torque) are
# inlined into their callers by Numba instead of being functions of their own.
@njit(cache=True)
def steady_point(
    p: EngineParams, u: np.ndarray, w: float, pman: float, x_egr: float
) -> tuple[float, float, float, float, float, float]:
    """Balances at (w, Pman, x_egr) with every delayed value equal to its current one.

    :return: (manifold imbalance kg/s, net torque N m, ai, egri, port air, injected fuel).
    """
    # the kernel's own *_tab cores (one compiled copy each, shared with step and evaluate)
    tab = p.tables
    pamb = u[lay.U_PAMB_KPA]
    tamb = u[lay.U_TAMB_K]
    m_thr, m_iac, m_leak = air_in_tab(
        tab, p.tc_at, p.tc_n, p.pri_at, p.pri_n, p.pstd_kpa, p.tstd_k, p.max_throttle_kg_s,
        p.r_j_kg_k, p.psi_choked, u[lay.U_THROTTLE_DEG], u[lay.U_IAC_FLOW_STD_KG_S],
        p.leak_area_m2 + u[lay.U_LEAK_AREA_M2], pamb, tamb, pman,
    )
    m_ai = m_thr + m_iac + m_leak
    m_port, _ = port_flow_tab(
        tab, p.ve_at, p.ve_nx, p.ve_ny, p.c1_kg_k_kpa_rad, p.tman_k, w, pman
    )
    m_ao = (1.0 - x_egr) * m_port
    m_fi, _ = injection_tab(
        tab, p.inj_inv_at, p.inj_inv_n, p.ncyl, w, m_ao, u[lay.U_IDEAL_AF],
        u[lay.U_FUEL_PER_PULSE_KG], u[lay.U_PW_S],
    )
    pexh, texh = exhaust_tab(
        tab, p.texh_at, p.texh_nx, p.texh_ny, p.k_exh_kpa_s2_kg2, p.texh_ref_k, w, pman,
        m_port + m_fi, pamb,
    )
    m_egri = orifice_tab(
        tab, p.pri_at, p.pri_n, p.r_j_kg_k, p.psi_choked, u[lay.U_EGR_CDA_M2], pexh, texh, pman
    )
    af = min(m_ao / m_fi, AF_NO_FUEL) if m_fi > 1e-12 else AF_NO_FUEL
    if u[lay.U_SPARK_MBT] > 0.0:
        spark = mbt_tab(
            tab, p.mbt_at, p.mbt_nx, p.mbt_ny, p.egr_mbt_at, p.egr_mbt_n, w, pman, x_egr
        )
    else:
        spark = u[lay.U_SPARK_DEG]
    t_ind, _, _ = indicated_tab(
        tab, p.mbt_at, p.mbt_nx, p.mbt_ny, p.egr_mbt_at, p.egr_mbt_n, p.etaf_at, p.etaf_nx,
        p.etaf_ny, p.afi_at, p.afi_n, p.si_at, p.si_n, p.qlhv_j_kg, p.af_stoich,
        w, pman, m_ao, af, spark, x_egr,
    )
    t_net = t_ind - friction_tab(tab, p.tfp_at, p.tfp_nx, p.tfp_ny, w, pman) - u[lay.U_LOAD_TORQUE_NM]
    return m_ai + m_egri - m_port, t_net, m_ai, m_egri, m_ao, m_fi


@njit(cache=True, inline="always")
def map_at(p: EngineParams, u: np.ndarray, w: float, x_egr: float) -> float:
    """MAP balancing the manifold at speed ``w`` and EGR fraction ``x_egr``; NaN if none."""
    lo = p.min_map_kpa
    hi = u[lay.U_PAMB_KPA]
    if steady_point(p, u, w, hi, x_egr)[0] > 0.0 or steady_point(p, u, w, lo, x_egr)[0] < 0.0:
        return math.nan
    for _ in range(BISECT_ITERS):
        mid = 0.5 * (lo + hi)
        if steady_point(p, u, w, mid, x_egr)[0] > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@njit(cache=True)
def manifold_balance(p: EngineParams, u: np.ndarray, w: float) -> tuple[float, float]:
    """(MAP, x_egr) of the manifold balance at speed ``w``, iterating the EGR fraction."""
    x_egr = 0.0
    pman = map_at(p, u, w, x_egr)
    if u[lay.U_EGR_CDA_M2] <= 0.0 or not math.isfinite(pman):
        return pman, x_egr
    for _ in range(100):
        r = steady_point(p, u, w, pman, x_egr)
        x_new = r[3] / (r[2] + r[3])
        pman = map_at(p, u, w, x_new)
        if not math.isfinite(pman):
            return pman, x_new
        if abs(x_new - x_egr) < 1e-13:
            return pman, x_new
        x_egr = x_new
    return pman, x_egr


@njit(cache=True, inline="always")
def net_torque(p: EngineParams, u: np.ndarray, w: float) -> float:
    """The net torque at speed ``w`` with the manifold balanced there, N m (NaN: no balance)."""
    pman, x_egr = manifold_balance(p, u, w)
    if not math.isfinite(pman):
        return math.nan
    return steady_point(p, u, w, pman, x_egr)[1]


@njit(cache=True)
def balance_no_egr(p: EngineParams, u: np.ndarray, w: float,
                    pman: float) -> tuple[float, float]:
    """``steady_point(p, u, w, pman, 0.0)[0]`` when ``u`` has no EGR (area 0), bit for bit: the
    manifold imbalance from the air flows alone (the EGR flow is a zero there), a fifth of the
    cost of the whole steady point; and the port flow (the flows' scale), kg/s."""
    m_thr, m_iac, m_leak = air_in_tab(
        p.tables, p.tc_at, p.tc_n, p.pri_at, p.pri_n, p.pstd_kpa, p.tstd_k, p.max_throttle_kg_s,
        p.r_j_kg_k, p.psi_choked, u[lay.U_THROTTLE_DEG], u[lay.U_IAC_FLOW_STD_KG_S],
        p.leak_area_m2 + u[lay.U_LEAK_AREA_M2], u[lay.U_PAMB_KPA], u[lay.U_TAMB_K], pman,
    )
    m_port, _ = port_flow_tab(
        p.tables, p.ve_at, p.ve_nx, p.ve_ny, p.c1_kg_k_kpa_rad, p.tman_k, w, pman
    )
    return m_thr + m_iac + m_leak - m_port, m_port


__all__ = ["BISECT_ITERS", "balance_no_egr", "manifold_balance", "map_at", "net_torque",
           "steady_point"]
