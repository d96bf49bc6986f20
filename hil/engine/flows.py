"""Gas flows of the plant: throttle, IAC, leaks, EGR valve, port (speed-density) flow and exhaust.

Paper sections A, B and E (docs/model.md). Every orifice uses the same isentropic compressible
flow law, normalised to its choked value by the PRI table: ``mdot = CdA * P_up / sqrt(R T_up) *
psi_choked * PRI(P_down/P_up)``. The throttle and IAC calibrations are choked flows at standard
conditions, corrected by ``(Pamb/Pstd) * sqrt(Tstd/Tamb)``. Flow reversal is not modelled (PRI = 0
for a pressure ratio >= 1).

The ``*_tab`` functions are the cores the kernel calls: they take the packed table array ``tab``
(``p.tables``), the offsets of their tables in it and the few constants they use, never the whole
:class:`~hil.engine.params.EngineParams`. A non-inlined njit call passes a tuple argument field by
field (the record has 56 fields and an array), so a core that took the record cost more to call
than to run; taking an array out of the record also costs a reference count, which the kernel pays
once per step. The plain functions (``orifice_flow``, ``port_flow``, ...) are their twins on the
record, for tests and tools.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hil.engine.params import EngineParams
from hil.engine.tables import lookup1, lookup2


@njit(cache=True, error_model="numpy")
def orifice_tab(
    tab: np.ndarray, pri_at: int, pri_n: int, r_j_kg_k: float, psi_choked: float,
    cda_m2: float, pup_kpa: float, tup_k: float, pdown_kpa: float,
) -> float:
    """Flow through an effective area ``cda_m2`` from ``pup`` to ``pdown``, kg/s (no reversal)."""
    if cda_m2 <= 0.0:
        return 0.0
    return (
        cda_m2 * pup_kpa * 1e3 / math.sqrt(r_j_kg_k * tup_k) * psi_choked
        * lookup1(tab, pri_at, pri_n, pdown_kpa / pup_kpa)
    )


@njit(cache=True, error_model="numpy")
def air_in_tab(
    tab: np.ndarray, tc_at: int, tc_n: int, pri_at: int, pri_n: int, pstd_kpa: float,
    tstd_k: float, max_throttle_kg_s: float, r_j_kg_k: float, psi_choked: float,
    alpha_deg: float, iac_std_kg_s: float, leak_m2: float, pamb_kpa: float, tamb_k: float,
    pman_kpa: float,
) -> tuple[float, float, float]:
    """Air into the manifold, kg/s: (throttle incl. plate clearance, IAC, extra leak).

    ``mdot_throt = MAX * TC(alpha) * (Pamb/Pstd) * sqrt(Tstd/Tamb) * PRI(Pman/Pamb)``; the IAC
    value is its choked flow at std conditions with the same corrections; the leak is an orifice
    from ambient.
    """
    amb = (pamb_kpa / pstd_kpa) * math.sqrt(tstd_k / tamb_k)
    pri_man = lookup1(tab, pri_at, pri_n, pman_kpa / pamb_kpa)
    m_thr = max_throttle_kg_s * lookup1(tab, tc_at, tc_n, alpha_deg) * amb * pri_man
    m_iac = iac_std_kg_s * amb * pri_man
    m_leak = orifice_tab(tab, pri_at, pri_n, r_j_kg_k, psi_choked, leak_m2, pamb_kpa, tamb_k,
                         pman_kpa)
    return m_thr, m_iac, m_leak


@njit(cache=True, error_model="numpy")
def port_flow_tab(
    tab: np.ndarray, ve_at: int, ve_nx: int, ve_ny: int, c1_kg_k_kpa_rad: float, tman_k: float,
    speed_rad_s: float, pman_kpa: float,
) -> tuple[float, float]:
    """Speed-density flow into the cylinders, kg/s, and the volumetric efficiency used.

    ``mdot_port = C1 * w * eta_v(N, Pman) * Pman / Tman`` (paper Eq. 1).
    """
    eta_v = lookup2(tab, ve_at, ve_nx, ve_ny, speed_rad_s * 30.0 / math.pi, pman_kpa)
    return c1_kg_k_kpa_rad * speed_rad_s * eta_v * pman_kpa / tman_k, eta_v


@njit(cache=True, error_model="numpy")
def exhaust_tab(
    tab: np.ndarray, texh_at: int, texh_nx: int, texh_ny: int, k_exh_kpa_s2_kg2: float,
    texh_ref_k: float, speed_rad_s: float, pman_kpa: float, mdot_exh_kg_s: float,
    pamb_kpa: float,
) -> tuple[float, float]:
    """Quasi-static exhaust manifold: (Pexh kPa, Texh K) from the Texh map and the back pressure."""
    n_rpm = speed_rad_s * 30.0 / math.pi
    texh_k = lookup2(tab, texh_at, texh_nx, texh_ny, n_rpm, pman_kpa)
    pexh_kpa = pamb_kpa + k_exh_kpa_s2_kg2 * mdot_exh_kg_s**2 * (texh_k / texh_ref_k)
    return pexh_kpa, texh_k


@njit(cache=True, error_model="numpy")
def pri(p: EngineParams, pressure_ratio: float) -> float:
    """Pressure-ratio influence PRI(P_down/P_up): 1 when choked, 0 at equal pressures."""
    return lookup1(p.tables, p.pri_at, p.pri_n, pressure_ratio)


@njit(cache=True, error_model="numpy")
def air_in(
    p: EngineParams, alpha_deg: float, iac_std_kg_s: float, leak_m2: float, pamb_kpa: float,
    tamb_k: float, pman_kpa: float,
) -> tuple[float, float, float]:
    """:func:`air_in_tab` with the parameters taken from the record."""
    return air_in_tab(
        p.tables, p.tc_at, p.tc_n, p.pri_at, p.pri_n, p.pstd_kpa, p.tstd_k, p.max_throttle_kg_s,
        p.r_j_kg_k, p.psi_choked, alpha_deg, iac_std_kg_s, leak_m2, pamb_kpa, tamb_k, pman_kpa,
    )


@njit(cache=True, error_model="numpy")
def throttle_flow(
    p: EngineParams, alpha_deg: float, pamb_kpa: float, tamb_k: float, pman_kpa: float
) -> float:
    """Air through the throttle plate (clearance included), kg/s."""
    return air_in(p, alpha_deg, 0.0, 0.0, pamb_kpa, tamb_k, pman_kpa)[0]


@njit(cache=True, error_model="numpy")
def iac_flow(
    p: EngineParams, flow_std_kg_s: float, pamb_kpa: float, tamb_k: float, pman_kpa: float
) -> float:
    """IAC air, kg/s, from its choked flow at std conditions (the IAC table value)."""
    return air_in(p, 0.0, flow_std_kg_s, 0.0, pamb_kpa, tamb_k, pman_kpa)[1]


@njit(cache=True, error_model="numpy")
def orifice_flow(
    p: EngineParams, cda_m2: float, pup_kpa: float, tup_k: float, pdown_kpa: float
) -> float:
    """:func:`orifice_tab` with the parameter record's tables."""
    return orifice_tab(p.tables, p.pri_at, p.pri_n, p.r_j_kg_k, p.psi_choked, cda_m2, pup_kpa,
                       tup_k, pdown_kpa)


@njit(cache=True, error_model="numpy")
def port_flow(p: EngineParams, speed_rad_s: float, pman_kpa: float) -> tuple[float, float]:
    """:func:`port_flow_tab` with the parameter record's tables."""
    return port_flow_tab(p.tables, p.ve_at, p.ve_nx, p.ve_ny, p.c1_kg_k_kpa_rad, p.tman_k,
                         speed_rad_s, pman_kpa)


@njit(cache=True, error_model="numpy")
def exhaust_state(
    p: EngineParams, speed_rad_s: float, pman_kpa: float, mdot_exh_kg_s: float, pamb_kpa: float
) -> tuple[float, float]:
    """:func:`exhaust_tab` with the parameter record's tables."""
    return exhaust_tab(p.tables, p.texh_at, p.texh_nx, p.texh_ny, p.k_exh_kpa_s2_kg2,
                       p.texh_ref_k, speed_rad_s, pman_kpa, mdot_exh_kg_s, pamb_kpa)


__all__ = [
    "air_in",
    "air_in_tab",
    "exhaust_state",
    "exhaust_tab",
    "iac_flow",
    "orifice_flow",
    "orifice_tab",
    "port_flow",
    "port_flow_tab",
    "pri",
    "throttle_flow",
]
